"""The spatial reference systems of a GeoPackage: rows copied between files, and the OGC CRS WKT extension filled in."""

from __future__ import annotations

import sqlite3
import struct

from urbangng._errors import OutputExistsError


# ------------------------------------------------------------------- the merge
def with_srs_id(blob: bytes | None, srs_id: int) -> bytes | None:
    """A GeoPackage geometry blob with its header's SRS id replaced (bytes 4-7, byte order from the flags)."""
    if blob is None or len(blob) < 8 or blob[:2] != b"GP":
        return blob
    out = bytearray(blob)
    struct.pack_into("<i" if out[3] & 1 else ">i", out, 4, srs_id)
    return bytes(out)


def wkt2(definition: str | None) -> str:
    """The WKT2 (ISO 19162:2019) of a CRS given in ``definition`` (WKT1), or ``"undefined"``.

    What the GeoPackage CRS WKT extension's ``definition_12_063`` holds (it allows ``"undefined"``).
    """
    from pyproj import CRS
    from pyproj.exceptions import CRSError as PyprojCRSError

    if not definition or definition.strip().lower() == "undefined":
        return "undefined"
    try:
        return CRS.from_wkt(definition).to_wkt("WKT2_2019")
    except PyprojCRSError:
        return "undefined"


def needs_wkt2(conn: sqlite3.Connection, srs_ids: set[int]) -> bool:
    """Whether one of src's CRSs ``srs_ids`` is described in WKT2 only (WKT1 cannot hold it: S-JTSK/05's Krovak)."""
    if "definition_12_063" not in columns_of(conn, "src", "gpkg_spatial_ref_sys") or not srs_ids:
        return False
    marks = ", ".join("?" * len(srs_ids))
    return conn.execute(f"SELECT 1 FROM src.gpkg_spatial_ref_sys WHERE srs_id IN ({marks}) AND "
                        "lower(trim(definition)) = 'undefined' AND lower(trim(definition_12_063)) != 'undefined'",
                        sorted(srs_ids)).fetchone() is not None


def add_crs_wkt_extension(conn: sqlite3.Connection) -> None:
    """Give main's ``gpkg_spatial_ref_sys`` the OGC CRS WKT extension, as GDAL does when a CRS needs WKT2.

    The table is made anew with the extension's columns (GeoPackage 1.4: the
    WKT 1.1 extension, with ``epoch``), its rows kept and their WKT2 filled
    in, and the extension registered in ``gpkg_extensions``. Inside the
    caller's transaction: a failure leaves the file as it was.
    """
    version = conn.execute("PRAGMA main.user_version").fetchone()[0]
    epoch = version >= 10400
    columns = columns_of(conn, "main", "gpkg_spatial_ref_sys")
    conn.execute("CREATE TABLE main.urbangng_srs_new (srs_name TEXT NOT NULL, srs_id INTEGER NOT NULL PRIMARY KEY, "
                 "organization TEXT NOT NULL, organization_coordsys_id INTEGER NOT NULL, definition TEXT NOT NULL, "
                 f"description TEXT, definition_12_063 TEXT NOT NULL{', epoch DOUBLE' if epoch else ''})")
    kept = [c for c in ("srs_name", "srs_id", "organization", "organization_coordsys_id", "definition",
                        "description") if c in columns]
    names = ", ".join(kept)
    rows = conn.execute(f"SELECT {names} FROM main.gpkg_spatial_ref_sys").fetchall()
    conn.executemany(f"INSERT INTO main.urbangng_srs_new ({names}, definition_12_063) VALUES "
                     f"({', '.join('?' * (len(kept) + 1))})",
                     [(*row, wkt2(row[kept.index("definition")])) for row in rows])
    conn.execute("DROP TABLE main.gpkg_spatial_ref_sys")
    conn.execute("ALTER TABLE main.urbangng_srs_new RENAME TO gpkg_spatial_ref_sys")
    if not has_table(conn, "main", "gpkg_extensions"):
        conn.execute("CREATE TABLE main.gpkg_extensions (table_name TEXT, column_name TEXT, extension_name TEXT "
                     "NOT NULL, definition TEXT NOT NULL, scope TEXT NOT NULL, CONSTRAINT ge_tce UNIQUE "
                     "(table_name, column_name, extension_name))")
    name = "gpkg_crs_wkt_1_1" if epoch else "gpkg_crs_wkt"
    rows = [("definition_12_063", "http://www.geopackage.org/spec120/#extension_crs_wkt")]  # as GDAL writes them
    if epoch:
        rows.append(("epoch", "http://www.geopackage.org/spec/#extension_crs_wkt"))
    for column, spec in rows:
        conn.execute("INSERT OR IGNORE INTO main.gpkg_extensions VALUES ('gpkg_spatial_ref_sys', ?, ?, ?, "
                     "'read-write')", (column, name, spec))


def srs_map(conn: sqlite3.Connection, srs_ids: set[int]) -> dict[int, int]:
    """Source SRS id -> the id it has (or gets) in main; the rows main lacks are inserted.

    An authority's CRS (EPSG:25830) is matched by its code, a custom one
    (organisation ``NONE``) by its definition, so writing the same layer again
    adds no row. A custom CRS numbered like another one in main is renumbered.
    """
    if needs_wkt2(conn, srs_ids) and "definition_12_063" not in columns_of(conn, "main", "gpkg_spatial_ref_sys"):
        add_crs_wkt_extension(conn)
    common = [c for c in columns_of(conn, "src", "gpkg_spatial_ref_sys")
              if c in columns_of(conn, "main", "gpkg_spatial_ref_sys")]
    cols = ", ".join(quote_name(c) for c in common)
    # Columns main requires that src lacks: the OGC CRS WKT extension's definition_12_063 (GDAL adds it for
    # CRSs beyond WKT1; so do QGIS and the bundled Bubeneč sample), which a new row must fill.
    required = [row[1] for row in conn.execute("PRAGMA main.table_info(gpkg_spatial_ref_sys)")
                if row[3] and row[4] is None and row[1] not in common and row[5] == 0]
    unknown = [c for c in required if c != "definition_12_063"]
    if unknown:
        raise OutputExistsError(f"the GeoPackage's CRS table requires column(s) {', '.join(unknown)} of an "
                                "extension urbangng does not know; nothing was changed: choose another output path")
    mapping = {}
    for srs_id in sorted(srs_ids):
        row = conn.execute(f"SELECT {cols} FROM src.gpkg_spatial_ref_sys WHERE srs_id = ?", (srs_id,)).fetchone()
        if row is None:
            mapping[srs_id] = srs_id
            continue
        rec = dict(zip(common, row, strict=True))
        custom = rec["organization"].lower() == "none"
        if custom:
            same = conn.execute("SELECT srs_id FROM main.gpkg_spatial_ref_sys WHERE lower(organization) = 'none' "
                                "AND definition = ? ORDER BY srs_id = ? DESC", (rec["definition"], srs_id)).fetchone()
        else:
            same = conn.execute("SELECT srs_id FROM main.gpkg_spatial_ref_sys WHERE lower(organization) = lower(?) "
                                "AND organization_coordsys_id = ? ORDER BY srs_id = ? DESC",
                                (rec["organization"], rec["organization_coordsys_id"], srs_id)).fetchone()
        if same is not None:
            mapping[srs_id] = same[0]
            continue
        new_id = srs_id
        if conn.execute("SELECT 1 FROM main.gpkg_spatial_ref_sys WHERE srs_id = ?", (srs_id,)).fetchone():
            new_id = max(100000, conn.execute("SELECT max(srs_id) FROM main.gpkg_spatial_ref_sys").fetchone()[0] + 1)
            if custom:
                rec["organization_coordsys_id"] = new_id
        rec["srs_id"] = new_id
        names = [*common, *required]
        values = [rec[c] for c in common] + [wkt2(rec["definition"]) for _ in required]
        conn.execute(f"INSERT INTO main.gpkg_spatial_ref_sys ({', '.join(quote_name(c) for c in names)}) "
                     f"VALUES ({', '.join('?' * len(names))})", values)
        mapping[srs_id] = new_id
    return mapping


# ------------------------------------------------------------------- what a file holds
def quote_name(name: str) -> str:
    """An SQL identifier, quoted."""
    return '"' + name.replace('"', '""') + '"'


def columns_of(conn: sqlite3.Connection, schema: str, table: str) -> list[str]:
    """The columns of ``schema.table``."""
    return [row[1] for row in conn.execute(f"PRAGMA {schema}.table_info({quote_name(table)})")]


def has_table(conn: sqlite3.Connection, schema: str, table: str) -> bool:
    """Whether ``schema`` holds ``table``."""
    return conn.execute(f"SELECT 1 FROM {schema}.sqlite_master WHERE type = 'table' AND lower(name) = lower(?)",
                        (table,)).fetchone() is not None
