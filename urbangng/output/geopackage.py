"""Adding layers to a GeoPackage as a database client: one SQLite transaction on the file itself.

A GeoPackage is an SQLite database, and other programs (QGIS, GDAL, sqlite3,
another urbangng) may have it open while urbangng writes. So urbangng never
copies or replaces the file. GDAL writes the new layers into a private
temporary GeoPackage; then one connection to the target:

1. waits, up to ``timeout`` seconds, for SQLite's write lock, ``BEGIN
   EXCLUSIVE``: in rollback-journal mode the commit then never waits for
   readers, in WAL mode readers go on reading. It tries in attempts of 0.1 s, at a steady pace so
   that no writer is starved by newcomers, and Python runs its signal
   handlers between attempts, so Ctrl-C and SIGTERM are acted on at once.
   Concurrent writers are serialised by SQLite itself;
2. checks, inside the transaction, that the file is a GeoPackage and which of
   the layers exist, so the answer cannot change before the commit;
3. drops the layers being replaced (their tables, R-tree indexes, metadata
   rows and styles), copies the new ones in from the temporary file (tables,
   rows, R-tree index and triggers, ``gpkg_*`` metadata, the spatial
   reference system, QGIS styles) and records them as urbangng's in the table
   ``urbangng_layers``. Only layers recorded there are ever replaced: a layer
   of the same name that urbangng did not write (a planner's own) is refused,
   even with ``overwrite``;
4. commits. SQLite's journal makes the commit atomic: after a crash, a power
   cut or a signal the file holds either all of the new layers or none.

Edits that other connections committed are never lost, since nothing but the
layers named is touched, and their connections stay valid (no file is
replaced under them). A file locked for longer than ``timeout`` gives
:class:`~urbangng.OutputBusyError` and is left as it was.
"""

from __future__ import annotations

import contextlib
import os
import random
import sqlite3
import stat
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from os import PathLike
from pathlib import Path

from urbangng._errors import OutputBusyError, OutputExistsError, ParameterError, UrbanGNGError
from urbangng._support.safefiles import describe_os_error, write_reason
from urbangng._support.signals import deferred_signals
from urbangng._support.validation import env_seconds
from urbangng.output.srs import columns_of, has_table, quote_name, srs_map, with_srs_id

__all__ = [
    "DEFAULT_LOCK_TIMEOUT",
    "MAX_LOCK_TIMEOUT",
    "OWNERS_TABLE",
    "Inventory",
    "check_layer_names",
    "fold",
    "inventory",
    "is_geopackage",
    "lock_timeout",
    "merge_layers",
    "record_owner",
    "refusal",
]

#: Seconds to wait for another program's lock on a GeoPackage before giving up.
DEFAULT_LOCK_TIMEOUT = 30.0
#: The longest wait accepted, in seconds (about 11 days).
MAX_LOCK_TIMEOUT = 1_000_000.0
#: Which layers urbangng wrote, and for which case study: the only layers it ever replaces.
OWNERS_TABLE = "urbangng_layers"
#: Where that record may live in a file: the first name that is free or holds urbangng's own record (a planner
#: may have a layer called ``urbangng_layers`` of their own: it is theirs, and the record goes beside it).
OWNERS_TABLES = (OWNERS_TABLE, "urbangng_written_layers", "urbangng_written_layers_2")
_OWNERS_COLUMNS = "(table_name TEXT NOT NULL PRIMARY KEY COLLATE NOCASE, study TEXT, written TEXT NOT NULL)"
_OWNERS_SQL = f"CREATE TABLE IF NOT EXISTS {OWNERS_TABLE} {_OWNERS_COLUMNS}"
#: Seconds SQLite may wait inside one attempt at a lock. While it waits it holds its place: in
#: rollback-journal mode its PENDING lock keeps new readers out, so a stream of brief reads cannot
#: starve the writer. Between attempts Python runs signal handlers, so Ctrl-C waits at most this long.
_ATTEMPT = 0.1
#: Seconds between two attempts, at random in this range: a steady pace, with none of the growing
#: back-off of SQLite's own busy handler, which lets newcomers overtake a writer that waited long.
_POLL = (0.002, 0.010)
_JITTER = random.Random()  # its own generator: the caller's random module state stays as it was
#: ``application_id`` values of GeoPackage 1.0 ("GP10"), 1.1 ("GP11") and 1.2+ ("GPKG").
_APPLICATION_IDS = {0x47503130, 0x47503131, 0x47504B47}
_RESERVED_PREFIXES = ("gpkg_", "rtree_", "sqlite_")
_STYLES = "layer_styles"
_ASCII_LOWER = str.maketrans("ABCDEFGHIJKLMNOPQRSTUVWXYZ", "abcdefghijklmnopqrstuvwxyz")


def lock_timeout(timeout: float | None = None) -> float:
    """``timeout``, or the environment's ``URBANGNG_LOCK_TIMEOUT``, or :data:`DEFAULT_LOCK_TIMEOUT` seconds."""
    if timeout is None:
        return env_seconds("URBANGNG_LOCK_TIMEOUT", DEFAULT_LOCK_TIMEOUT, high=MAX_LOCK_TIMEOUT, zero=True)
    if not (0 <= timeout <= MAX_LOCK_TIMEOUT):
        raise ParameterError(f"the lock timeout must be a number of seconds from 0 to {MAX_LOCK_TIMEOUT:,.0f}, "
                             f"got {timeout!r}")
    return float(timeout)


def fold(name: str) -> str:
    """``name`` in lower case as SQLite compares table names: ASCII letters only (``Ärea`` is not ``ärea``)."""
    return name.translate(_ASCII_LOWER)


def is_geopackage(path: str | PathLike[str]) -> bool:
    """True when the regular file ``path`` is an SQLite database with a GeoPackage ``application_id``.

    Reads the header through SQLite with ``immutable=1``: no lock is taken, so
    a file another program holds locked is recognised at once. (Not with a
    plain ``open``: closing any descriptor of a database file drops every POSIX
    lock this process holds on it, those of its other SQLite connections too;
    SQLite's own descriptors avoid that.) Without a lock a read can catch a
    page half-written by another program's commit; it is read again then.
    """
    try:
        if not stat.S_ISREG(os.stat(path).st_mode) or os.stat(path).st_size < 100:
            return False
    except OSError:
        return False
    uri = f"{Path(path).resolve().as_uri()}?mode=ro&immutable=1"
    for _ in range(50):
        try:
            conn = sqlite3.connect(uri, uri=True)
            try:
                return conn.execute("PRAGMA application_id").fetchone()[0] & 0xFFFFFFFF in _APPLICATION_IDS
            finally:
                conn.close()
        except sqlite3.Error as exc:
            if getattr(exc, "sqlite_errorcode", None) != sqlite3.SQLITE_CORRUPT:
                return False  # not a database (SQLITE_NOTADB), unreadable, ...
            time.sleep(0.01)  # a torn read of a page being written: read again
    return False


def check_layer_names(names: Sequence[str]) -> None:
    """Raise ParameterError for a layer name a GeoPackage reserves, or two names that differ only in case."""
    seen: dict[str, str] = {}
    for name in names:
        low = fold(name)
        if not name or low.startswith(_RESERVED_PREFIXES) or low in (_STYLES, OWNERS_TABLE):
            raise ParameterError(f"{name!r} cannot be a layer name: GeoPackage or urbangng reserves it (and names "
                                 "starting with gpkg_, rtree_ or sqlite_); choose another")
        if low in seen:
            raise ParameterError(f"layer names {seen[low]!r} and {name!r} differ only in case, which a GeoPackage "
                                 "does not tell apart")
        seen[low] = name


# ------------------------------------------------------------------- connections and locks
def _busy(path: Path, timeout: float) -> OutputBusyError:
    """The error for a lock not had within ``timeout`` seconds."""
    return OutputBusyError(
        f"{str(path)!r} is locked by another program (QGIS editing it, or another urbangng run); waited "
        f"{timeout:g} s. Save or stop the edits there and try again, or wait longer with URBANGNG_LOCK_TIMEOUT; "
        "nothing was changed"
    )


def _is_lock_error(exc: sqlite3.Error) -> bool:
    """True for SQLite's "busy" and "locked" results, told by their codes, not by words in a message."""
    code = getattr(exc, "sqlite_errorcode", None)
    return code is not None and code & 0xFF in (sqlite3.SQLITE_BUSY, sqlite3.SQLITE_LOCKED)


@contextlib.contextmanager
def _connect(path: Path) -> Iterator[sqlite3.Connection]:
    """A read-write connection in manual transactions.

    Read-write even to look: opening so rolls back the hot journal that a
    writer killed mid-commit left, which a read-only connection cannot.
    """
    conn = sqlite3.connect(f"{path.resolve().as_uri()}?mode=rw", uri=True, timeout=_ATTEMPT, isolation_level=None)
    try:
        yield conn
    finally:
        conn.close()


def _begin(conn: sqlite3.Connection, path: Path, timeout: float, *, write: bool, attach: str | None = None) -> None:
    """Start a transaction, retrying until ``timeout``; for a write, take the lock its commit will need.

    ``attach`` is a database URI to attach first as ``src``: attaching reads the
    main database's schema, so it too waits for the lock, in the same retries.
    """
    # EXCLUSIVE: in rollback-journal mode the commit then never waits for readers; in WAL mode it is the
    # same as IMMEDIATE (readers go on reading). Reading the journal mode first would take a lock itself.
    statement = "BEGIN EXCLUSIVE" if write else "BEGIN"
    deadline = time.monotonic() + timeout
    while True:
        left = max(deadline - time.monotonic(), 0.0)
        conn.execute(f"PRAGMA busy_timeout = {int(1000 * min(_ATTEMPT, left))}")
        try:
            if attach is not None and not any(row[1] == "src" for row in conn.execute("PRAGMA database_list")):
                conn.execute("ATTACH DATABASE ? AS src", (attach,))
            conn.execute(statement)
            conn.execute("SELECT count(*) FROM sqlite_master").fetchone()  # a plain BEGIN locks only on a read
            return
        except sqlite3.Error as exc:
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            if not _is_lock_error(exc):
                raise
            if time.monotonic() >= deadline:
                raise _busy(path, timeout) from None
            time.sleep(_JITTER.uniform(*_POLL))


@dataclass(frozen=True)
class Inventory:
    """What a GeoPackage holds, each keyed by :func:`fold`-ed name."""

    layers: dict[str, str]  # registered in gpkg_contents -> name as written
    kinds: dict[str, str]  # layer -> gpkg_contents.data_type
    tables: dict[str, str]  # every table and view
    owners: dict[str, str | None]  # layer urbangng wrote -> its case study (None: none)


def _owners_table(conn: sqlite3.Connection, path: Path) -> tuple[str, bool]:
    """Main's table of urbangng's record (:data:`OWNERS_TABLES`), and whether it exists already."""
    registered = {fold(r[0]) for r in conn.execute("SELECT table_name FROM main.gpkg_contents")}
    for name in OWNERS_TABLES:
        if not has_table(conn, "main", name):
            return name, False
        if fold(name) not in registered and {"table_name", "study", "written"} <= set(columns_of(conn, "main", name)):
            return name, True
    raise OutputExistsError(f"{str(path)!r} has tables {', '.join(OWNERS_TABLES)} of its own, where urbangng "
                            "would record the layers it writes; nothing was changed: choose another output path")


def _inventory(conn: sqlite3.Connection, path: Path) -> Inventory:
    for table in ("gpkg_contents", "gpkg_spatial_ref_sys"):
        if not has_table(conn, "main", table):
            raise OutputExistsError(f"{str(path)!r} is not a complete GeoPackage (it has no {table} table); "
                                    "choose another output path")
    rows = conn.execute("SELECT table_name, data_type FROM main.gpkg_contents").fetchall()
    tables = {fold(r[0]): r[0] for r in
              conn.execute("SELECT name FROM main.sqlite_master WHERE type IN ('table', 'view')")}
    owners: dict[str, str | None] = {}
    record, exists = _owners_table(conn, path)
    if exists:
        owners = {fold(r[0]): r[1] for r in conn.execute(f"SELECT table_name, study FROM main.{quote_name(record)}")}
    layers = {fold(r[0]): r[0] for r in rows}
    return Inventory(layers, {fold(r[0]): r[1] for r in rows}, tables,
                     {k: v for k, v in owners.items() if k in layers})


def inventory(path: str | PathLike[str], *, timeout: float | None = None) -> Inventory:
    """The layers, tables and urbangng-written layers of the GeoPackage ``path``, waiting up to ``timeout`` s."""
    path, timeout = Path(path), lock_timeout(timeout)
    try:
        with _connect(path) as conn:
            _begin(conn, path, timeout, write=False)
            try:
                return _inventory(conn, path)
            finally:
                conn.execute("ROLLBACK")
    except sqlite3.Error as exc:
        raise OutputExistsError(f"{str(path)!r} is not a readable GeoPackage ({describe_os_error(exc)}); choose "
                                "another output path") from None


def refusal(path: Path, inv: Inventory, names: Sequence[str], *, overwrite: bool,
            study: str | None = None) -> OutputExistsError | None:
    """Why ``names`` cannot be written into ``path`` as it is now (``inv``), or None when they can.

    A name taken by a table that is not a layer, by a raster or tile layer, or
    by a layer that urbangng did not write is always refused; a layer urbangng
    wrote is replaced only with ``overwrite``. With ``study``, a file holding
    an earlier run of that case study also needs ``overwrite``.
    """
    def named(keys: list[str], source: dict[str, str]) -> str:
        return ", ".join(sorted(source[k] for k in keys))

    keys = [fold(n) for n in names]
    foreign = [k for k in keys if k in inv.tables and k not in inv.layers]
    if foreign:
        return OutputExistsError(f"{str(path)!r} has table(s) {named(foreign, inv.tables)} that are not "
                                 "GeoPackage layers; choose other layer names or another output path")
    tiles = [k for k in keys if inv.kinds.get(k, "features") not in ("features", "attributes")]
    if tiles:
        return OutputExistsError(f"{str(path)!r} has raster or tile layer(s) {named(tiles, inv.layers)} of these "
                                 "names; choose another output path")
    theirs = [k for k in keys if k in inv.layers and k not in inv.owners]
    if theirs:
        return OutputExistsError(
            f"{str(path)!r} already has layer(s) {named(theirs, inv.layers)} that urbangng did not write; they are "
            "never replaced, even with --overwrite: rename or delete them (e.g. in QGIS), or choose another output "
            "path")
    if study is not None and not overwrite and study in inv.owners.values():
        return OutputExistsError(f"{str(path)!r} holds the layers of an earlier run of this case study; pass "
                                 "overwrite=True (--overwrite) to replace them (other layers are kept)")
    clash = [k for k in keys if k in inv.layers]
    if clash and not overwrite:
        return OutputExistsError(f"{str(path)!r} already has layer(s) {named(clash, inv.layers)}; pass "
                                 "overwrite=True (--overwrite) to replace them (other layers are kept)")
    return None


def record_owner(gpkg: str | PathLike[str], names: Sequence[str], study: str | None) -> None:
    """Record ``names`` as written by urbangng (for ``study``) in the fresh temporary GeoPackage ``gpkg``."""
    written = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    conn = sqlite3.connect(gpkg)
    try:
        with conn:
            conn.execute(_OWNERS_SQL)
            conn.executemany(f"INSERT OR REPLACE INTO {OWNERS_TABLE} VALUES (?, ?, ?)",
                             [(name, study, written) for name in names])
    finally:
        conn.close()


def _drop_layer(conn: sqlite3.Connection, name: str, record: str = OWNERS_TABLE) -> None:
    """Remove layer ``name`` from main: table or view, R-tree index, metadata rows, styles, ownership (``record``)."""
    if has_table(conn, "main", "gpkg_extensions"):
        rtrees = conn.execute("SELECT 'rtree_' || table_name || '_' || column_name FROM main.gpkg_extensions "
                              "WHERE lower(table_name) = lower(?) AND extension_name = 'gpkg_rtree_index'",
                              (name,)).fetchall()
        for (rtree,) in rtrees:
            conn.execute(f"DROP TABLE IF EXISTS main.{quote_name(rtree)}")
    row = conn.execute("SELECT type, name FROM main.sqlite_master WHERE type IN ('table', 'view') "
                       "AND lower(name) = lower(?)", (name,)).fetchone()
    if row is not None:
        conn.execute(f"DROP {row[0].upper()} main.{quote_name(row[1])}")
    for table, column in (("gpkg_extensions", "table_name"), ("gpkg_data_columns", "table_name"),
                          ("gpkg_metadata_reference", "table_name"), ("gpkg_ogr_contents", "table_name"),
                          ("gpkg_geometry_columns", "table_name"), (_STYLES, "f_table_name"),
                          (record, "table_name"), ("gpkg_contents", "table_name")):
        if has_table(conn, "main", table) and column in columns_of(conn, "main", table):
            conn.execute(f"DELETE FROM main.{table} WHERE lower({column}) = lower(?)", (name,))


def _copy_rows(conn: sqlite3.Connection, table: str, name: str, replace: dict[str, object] | None = None) -> None:
    """Copy the rows of ``table`` about layer ``name`` from src to main, on the columns both have."""
    replace = replace or {}
    common = [c for c in columns_of(conn, "src", table) if c in columns_of(conn, "main", table)]
    select = ", ".join("?" if c in replace else quote_name(c) for c in common)
    values = [replace[c] for c in common if c in replace]
    conn.execute(f"INSERT INTO main.{table} ({', '.join(quote_name(c) for c in common)}) "
                 f"SELECT {select} FROM src.{table} WHERE table_name = ?", [*values, name])


def _ensure_table(conn: sqlite3.Connection, table: str) -> bool:
    """Create ``table`` in main as src has it, if main lacks it; False when src lacks it too."""
    if has_table(conn, "main", table):
        return True
    row = conn.execute("SELECT sql FROM src.sqlite_master WHERE type = 'table' AND name = ?", (table,)).fetchone()
    if row is None:
        return False
    conn.execute(row[0])
    return True


def _copy_layer(conn: sqlite3.Connection, name: str, srs: dict[int, int]) -> None:
    """Copy layer ``name`` of src into main, where no table of that name exists any more."""
    objects = conn.execute("SELECT type, name, sql FROM src.sqlite_master WHERE tbl_name = ? AND sql IS NOT NULL "
                           "ORDER BY CASE type WHEN 'table' THEN 0 WHEN 'index' THEN 1 ELSE 2 END",
                           (name,)).fetchall()
    conn.execute(objects[0][2])  # CREATE TABLE, unqualified: it goes to main
    geometry = conn.execute("SELECT column_name, srs_id FROM src.gpkg_geometry_columns WHERE table_name = ?",
                            (name,)).fetchone()
    columns = [quote_name(c) for c in columns_of(conn, "src", name)]
    layer_srs = None if geometry is None else srs.get(geometry[1], geometry[1])
    if geometry is not None and layer_srs != geometry[1]:  # renumbered: every geometry's header says so too
        columns = [f"ug_with_srs_id({c}, {int(layer_srs)})" if c == quote_name(geometry[0]) else c for c in columns]
    conn.execute(f"INSERT INTO main.{quote_name(name)} SELECT {', '.join(columns)} FROM src.{quote_name(name)}")
    for kind, obj, sql in objects[1:]:
        if kind == "index" and not obj.startswith("sqlite_autoindex"):
            conn.execute(sql)
    # gpkg_contents.identifier is UNIQUE: another layer may already go by this one (then the layer gets none).
    taken = conn.execute("SELECT 1 FROM main.gpkg_contents WHERE identifier = (SELECT identifier FROM "
                         "src.gpkg_contents WHERE table_name = ?)", (name,)).fetchone() is not None
    _copy_rows(conn, "gpkg_contents", name, {"identifier": None} if taken else None)
    if geometry is not None:
        conn.execute("UPDATE main.gpkg_contents SET srs_id = ? WHERE table_name = ?", (layer_srs, name))
        if _ensure_table(conn, "gpkg_geometry_columns"):
            _copy_rows(conn, "gpkg_geometry_columns", name, {"srs_id": layer_srs})
    if has_table(conn, "src", "gpkg_extensions"):
        rtrees = conn.execute("SELECT column_name FROM src.gpkg_extensions WHERE table_name = ? AND "
                              "extension_name = 'gpkg_rtree_index'", (name,)).fetchall()
        _ensure_table(conn, "gpkg_extensions")
        for (column,) in rtrees:
            rtree = f"rtree_{name}_{column}"
            sql = conn.execute("SELECT sql FROM src.sqlite_master WHERE name = ?", (rtree,)).fetchone()
            if sql is not None:
                conn.execute(f"DROP TABLE IF EXISTS main.{quote_name(rtree)}")  # an orphan a hand deletion left
                conn.execute(sql[0])
                conn.execute(f"INSERT INTO main.{quote_name(rtree)} SELECT * FROM src.{quote_name(rtree)}")
        _copy_rows(conn, "gpkg_extensions", name)
    counted = has_table(conn, "main", "gpkg_ogr_contents")
    if counted and has_table(conn, "src", "gpkg_ogr_contents"):
        _copy_rows(conn, "gpkg_ogr_contents", name)
    for kind, _, sql in objects[1:]:
        # GDAL's feature-count triggers update gpkg_ogr_contents, which a file of another program may lack.
        if kind == "trigger" and (counted or "gpkg_ogr_contents" not in sql):
            conn.execute(sql)


def _copy_styles(conn: sqlite3.Connection, names: Sequence[str]) -> None:
    """The QGIS styles of ``names`` from src into main's ``layer_styles`` (created as src has it if missing)."""
    if not has_table(conn, "src", _STYLES):
        return
    if not has_table(conn, "main", _STYLES):
        _copy_layer(conn, _STYLES, {})  # an attributes table, registered in gpkg_contents
        return
    main_cols = columns_of(conn, "main", _STYLES)
    if not {"f_table_name", "styleQML", "useAsDefault"} <= set(main_cols):
        return  # not QGIS's table: leave it alone, the layers are written without styles
    common = ", ".join(quote_name(c) for c in columns_of(conn, "src", _STYLES)
                       if c in main_cols and c not in ("fid", "id"))
    marks = ", ".join("?" * len(names))
    conn.execute(f"DELETE FROM main.{_STYLES} WHERE lower(f_table_name) IN ({marks})", [fold(n) for n in names])
    conn.execute(f"INSERT INTO main.{_STYLES} ({common}) SELECT {common} FROM src.{_STYLES} "
                 f"WHERE lower(f_table_name) IN ({marks})", [fold(n) for n in names])
    if has_table(conn, "main", "gpkg_ogr_contents"):  # keep GDAL's cached feature count true
        conn.execute(f"UPDATE main.gpkg_ogr_contents SET feature_count = (SELECT count(*) FROM main.{_STYLES}) "
                     f"WHERE lower(table_name) = '{_STYLES}'")


def _merge(conn: sqlite3.Connection, target: Path, names: Sequence[str], *, overwrite: bool,
           study: str | None) -> None:
    """Steps 2 and 3 of the module's list, inside the transaction that ``conn`` holds."""
    inv = _inventory(conn, target)
    refused = refusal(target, inv, names, overwrite=overwrite, study=study)
    if refused is not None:
        raise refused
    stale = [] if study is None else [inv.layers[k] for k, owner in inv.owners.items()
                                      if owner == study and k not in {fold(n) for n in names}]
    # Every name is cleared, not only the layers found: a layer deleted by hand can leave its R-tree and
    # metadata rows behind, and those would clash with the new ones. (A table that is not a layer was refused.)
    record, _ = _owners_table(conn, target)
    for name in [inv.layers.get(fold(n), n) for n in names] + stale:
        _drop_layer(conn, name, record)
    srs_ids = {row[0] for row in conn.execute(
        f"SELECT srs_id FROM src.gpkg_geometry_columns WHERE table_name IN ({', '.join('?' * len(names))})", names)}
    srs = srs_map(conn, srs_ids)
    for name in names:
        _copy_layer(conn, name, srs)
    _copy_styles(conn, names)
    conn.execute(f"CREATE TABLE IF NOT EXISTS main.{quote_name(record)} {_OWNERS_COLUMNS}")
    conn.execute(f"INSERT OR REPLACE INTO main.{quote_name(record)} SELECT * FROM src.{OWNERS_TABLE}")


def merge_layers(
    target: str | PathLike[str],
    source: str | PathLike[str],
    names: Sequence[str],
    *,
    overwrite: bool = False,
    timeout: float | None = None,
    study: str | None = None,
    with_commit: Callable[[], contextlib.AbstractContextManager] | None = None,
) -> None:
    """Copy layers ``names`` (and their styles) of GeoPackage ``source`` into GeoPackage ``target``, atomically.

    Parameters
    ----------
    target : path-like
        An existing GeoPackage. Its other layers and every edit other programs
        committed to it are kept.
    source : path-like
        A GeoPackage holding the new layers and their :func:`record_owner` rows
        (urbangng's temporary file).
    names : sequence of str
        The layers to copy.
    overwrite : bool, default False
        Replace layers of ``target`` of the same names (compared as SQLite
        does, ASCII letters without regard to case) that urbangng wrote.
    timeout : float, optional
        Seconds to wait for another connection's lock (see :func:`lock_timeout`).
    study : str, optional
        The case study the layers belong to: the layers an earlier run of it
        wrote and this one does not are dropped, in the same transaction.
    with_commit : callable, optional
        Returns a context manager entered around the commit, once the lock is
        held (so the commit does not wait): if the commit fails, the context
        manager sees the exception. The case-study runner renames its report
        files in it, so that they change with the layers.

    Raises
    ------
    OutputBusyError
        The lock was not had within ``timeout`` seconds. Nothing changed.
    OutputExistsError
        See :func:`refusal`; or ``target`` is not a GeoPackage. Nothing changed.
    """
    target, timeout = Path(target), lock_timeout(timeout)
    if not is_geopackage(target):
        raise OutputExistsError(f"{str(target)!r} exists and is not a GeoPackage; choose another output path")
    try:
        with _connect(target) as conn:
            conn.create_function("ug_with_srs_id", 2, with_srs_id, deterministic=True)
            _begin(conn, target, timeout, write=True, attach=Path(source).resolve().as_uri() + "?mode=ro")
            try:
                _merge(conn, target, names, overwrite=overwrite, study=study)
                with deferred_signals(), (with_commit() if with_commit else contextlib.nullcontext()):
                    conn.execute("COMMIT")
            except BaseException:
                if conn.in_transaction:
                    with contextlib.suppress(sqlite3.Error):
                        conn.execute("ROLLBACK")
                raise
    except sqlite3.Error as exc:
        if _is_lock_error(exc):
            raise _busy(target, timeout) from None
        need = Path(source).stat().st_size if Path(source).exists() else 0
        raise UrbanGNGError(f"could not write into {str(target)!r}: {write_reason(exc, target.parent, need)}; "
                            "nothing was changed") from None
