"""Output paths that are checked before the work, and files that are replaced all or nothing.

What every writer in urbangng relies on (the guarantees are listed in
``docs/reliability.md``):

* :func:`check_path_text` refuses a path that is not valid UTF-8 or holds a
  control character (both checks below call it);
* :func:`check_input_path` refuses a missing, unreadable or non-regular input;
* :func:`check_output_path` refuses, before any work, an output whose folder is
  missing or not writable, whose name is too long for the file system, or which
  exists and is not a regular file (a folder, a FIFO, a device);
* temporary files have short hidden names in the output's folder
  (``.urbangng-<random>.tmp<suffix>``), so they never make a name too long and a
  rename never crosses file systems; every way out of a writer removes them;
* :func:`replace_together` puts several finished files in place as one step: if
  one cannot be replaced, those already replaced get their old content back;
* :func:`deferred_signals` holds SIGINT, SIGTERM and SIGHUP back during such a
  step, and :func:`signals_as_exceptions` turns SIGTERM and SIGHUP into an
  exception, so the clean-up code runs whatever signal ends the process.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
import uuid
from collections.abc import Iterator, Sequence
from os import PathLike
from pathlib import Path

from urbangng._errors import InputFileError, OutputExistsError, ParameterError, UrbanGNGError
from urbangng._support.signals import Terminated, deferred_signals, query_on_every_core, signals_as_exceptions

__all__ = [
    "check_output_path",
    "check_input_path",
    "check_path_text",
    "temporary_sibling",
    "remove_quietly",
    "replacing",
    "replace_together",
    "describe_os_error",
    "fsync_file",
    "fsync_folder",
    "NO_HARD_LINKS",
    "as_write_error",
    "storage_trouble",
    "write_reason",
    "Terminated",
    "signals_as_exceptions",
    "deferred_signals",
    "query_on_every_core",
]


#: ``os.link`` errors that mean "this file system has no hard links" (FAT, exFAT, some network shares).
NO_HARD_LINKS = {errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK, errno.ENOSYS}


def fsync_file(path: str | PathLike[str]) -> None:
    """Flush ``path``'s content to the disk, so a rename after a power cut never names a truncated file."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_folder(folder: str | PathLike[str]) -> None:
    """Flush a folder's entries (its renames) to the disk, where the system allows it."""
    with contextlib.suppress(OSError):  # not every system can open a folder (Windows)
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def temporary_sibling(path: str | PathLike[str], suffix: str | None = None) -> Path:
    """A fresh hidden name in ``path``'s folder: ``.urbangng-<12 hex>.tmp<suffix>``.

    Short whatever ``path`` is, so it fits every file system that ``path`` fits.
    """
    path = Path(path)
    return path.with_name(f".urbangng-{uuid.uuid4().hex[:12]}.tmp{path.suffix if suffix is None else suffix}")


def remove_quietly(*paths: str | PathLike[str]) -> None:
    """Remove files that may not exist, never raising: clean-up must not hide the error that caused it."""
    for p in paths:
        with contextlib.suppress(OSError):
            os.unlink(p)


def describe_os_error(exc: BaseException) -> str:
    """A one-line reason for a failed write, without library internals."""
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code in (errno.ENOSPC, errno.EDQUOT) or "disk is full" in text or "No space left" in text:
        return "the disk is full (or the quota reached): free some space and try again"
    if code == errno.EFBIG or "File too large" in text:
        return "the file grew past the size this file system or process may write"
    if code in (errno.EACCES, errno.EPERM, errno.EROFS) or "readonly" in text or "read-only" in text:
        return "permission denied: the folder or file is read-only"
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    lines = text.strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _name_limit(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


#: Characters a path may not hold: the control characters (a newline would split the lines that record it).
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def check_path_text(path: str | PathLike[str], *, what: str, error: type[UrbanGNGError] = ParameterError) -> None:
    """Raise ``error`` unless ``path`` is text urbangng can carry everywhere: valid UTF-8, no control character.

    A Linux file name is any bytes but ``/`` and NUL; Python gives the bytes
    that are not UTF-8 as lone surrogates, which GDAL, the reports and a
    UTF-8 terminal cannot take, and a newline would split the one-line records
    (the resolved case's, the report's). Such a path is refused before any
    work, naming what to rename.
    """
    text = os.fspath(path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    what = what.rstrip(":")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise error(f"{what} {text!r}: the path is not valid UTF-8 (a name in another system's encoding); urbangng "
                    "reads and writes UTF-8 paths only: rename the file or folder") from None
    found = _CONTROL.search(text)
    if found:
        raise error(f"{what} {text!r}: the path holds a control character ({found.group()!r}); urbangng takes "
                    "paths without newlines, tabs or other control characters: rename the file or folder")


def check_output_path(path: str | PathLike[str], *, what: str = "output", reserve: int = 0) -> Path:
    """Raise unless a file could be written at ``path``; return it as a ``Path``.

    Checked: the folder exists and a file can be created in it (by creating and
    removing a probe, which is the only test that also holds for read-only mounts
    and for root), the name fits the file system with ``reserve`` bytes to spare
    (SQLite puts its ``-journal`` beside a database), and what is at ``path``
    now, if anything, is a regular file. Nothing at ``path`` is opened, so a FIFO
    or a device there cannot hang the check.
    """
    check_path_text(path, what=what)
    check_path_text(Path(path).absolute(), what=what)
    path = Path(path)
    limit = _name_limit(path.parent if str(path.parent) else Path("."))
    size = len(os.fsencode(path.name))
    if size + reserve > limit:
        extra = f" (and {reserve} more for the database's journal file beside it)" if reserve else ""
        raise ParameterError(f"the {what} name {path.name[:40]!r}... is {size} bytes long, more than this file "
                             f"system allows{extra}: at most {limit - reserve}; choose a shorter name")
    try:
        folder_ok = path.parent.is_dir()
    except OSError as exc:
        raise ParameterError(f"cannot use the {what} path {str(path)[:80]!r}...: {describe_os_error(exc)}") from None
    if not folder_ok:
        raise ParameterError(f"the {what} folder {str(path.parent)!r} does not exist; create it first")
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:  # ENAMETOOLONG for the whole path, ELOOP, EACCES on the folder...
        raise ParameterError(f"cannot use the {what} path {str(path)[:80]!r}: {describe_os_error(exc)}") from None
    if mode is not None and stat.S_ISDIR(mode):
        raise OutputExistsError(f"the {what} {str(path)!r} is a folder; give a file path")
    if mode is not None and not stat.S_ISREG(mode):
        raise OutputExistsError(f"the {what} {str(path)!r} is not a regular file (a pipe, socket or device); "
                                "choose another path")
    probe = temporary_sibling(path, ".probe")
    # Created and removed with the ending signals held back: a SIGTERM raised between the two (in the finally)
    # would leave the probe behind in the planner's folder.
    with deferred_signals():
        try:
            fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
            os.close(fd)
        except OSError as exc:
            raise ParameterError(f"cannot write in the {what} folder {str(path.parent)!r}: "
                                 f"{describe_os_error(exc)}") from None
        finally:
            remove_quietly(probe)
    if mode is not None and not os.access(path, os.W_OK):
        raise ParameterError(f"the {what} {str(path)!r} is read-only; choose another path or make it writable")
    return path


def check_input_path(path: str | PathLike[str], *, what: str = "input file") -> Path:
    """Raise :class:`~urbangng.InputFileError` unless ``path`` is a file (or a folder GDAL may read) that exists.

    Cheap and done before any data is read, so that a typo in the last of
    several inputs fails at once. A FIFO or device is refused: reading it could
    wait forever.
    """
    check_path_text(path, what=what, error=InputFileError)
    check_path_text(Path(path).absolute(), what=what, error=InputFileError)
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise InputFileError(f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise InputFileError(f"cannot read {what} {str(path)[:120]!r}: {describe_os_error(exc)}") from None
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise InputFileError(f"{what} {str(path)!r} is not a regular file (a pipe, socket or device); "
                             "save the data to a file first")
    if not os.access(path, os.R_OK):
        raise InputFileError(f"{what} {str(path)!r} is not readable: permission denied")
    return path


@contextlib.contextmanager
def replacing(moves: Sequence[tuple[Path, Path]]) -> Iterator[None]:
    """Rename each finished temporary file over its target; put the old files back if the block raises.

    ``moves`` is a list of ``(temporary, target)``. Before a target is replaced,
    its old content is kept under a hidden name (a hard link, where the file
    system has them). If a rename fails, or the code inside the ``with`` block
    raises (a commit that must go with the renames), every target already
    replaced gets its old content back, or is removed if it did not exist, and
    the error propagates. Signals are held back meanwhile
    (:func:`deferred_signals`). The temporary files are consumed on success and
    left to the caller on failure.
    """
    done: list[tuple[Path, Path | None]] = []  # (target, backup of its old content or None)
    with deferred_signals():
        try:
            for tmp, target in moves:
                backup = None
                fsync_file(tmp)  # the content on disk before the name points at it
                if os.path.lexists(target):
                    if not os.path.isfile(target) or os.path.islink(target):
                        raise OutputExistsError(f"{str(target)!r} is no longer a regular file; nothing was changed")
                    backup = temporary_sibling(target, ".old")
                    try:
                        os.link(target, backup)
                    except OSError as exc:
                        if exc.errno not in NO_HARD_LINKS:
                            raise
                        os.replace(target, backup)  # no hard links here: move the old file aside instead
                done.append((target, backup))
                os.replace(tmp, target)
            for folder in {target.parent for _, target in moves}:
                fsync_folder(folder)
            yield
        except BaseException:
            for target, backup in reversed(done):
                with contextlib.suppress(OSError):
                    if backup is not None:
                        os.replace(backup, target)
                    else:
                        os.unlink(target)
            raise
        finally:
            remove_quietly(*(b for _, b in done if b is not None))


def replace_together(moves: Sequence[tuple[Path, Path]]) -> None:
    """Rename each ``(temporary, target)`` of ``moves``, all or none (see :func:`replacing`)."""
    with replacing(moves):
        pass


#: Room (bytes) a write keeps free beyond what it writes: with less, a failure of SQLite or GDAL (which say
#: "disk I/O error", "Failed to commit transaction", "no such table") is taken for a full disk.
SPARE_BYTES = 8 << 20


def storage_trouble(folder: str | PathLike[str], need: int = 0) -> str | None:
    """Why a write into ``folder`` of about ``need`` bytes may have failed for lack of room, or None.

    A full disk (less free than twice ``need`` and :data:`SPARE_BYTES`: SQLite's journal holds a copy of
    what changes) or a file-size limit of this process (``ulimit -f``).
    """
    import shutil

    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        free = None
    if free is not None and free < 2 * need + SPARE_BYTES:
        return f"the disk is full ({free / 2**20:,.1f} MiB free; the quota may be reached): free some space and " \
               "try again"
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    except (ImportError, OSError, ValueError):
        return None
    if soft != resource.RLIM_INFINITY:
        return (f"the file grew past the size this process may write ({soft:,} bytes, a file-size limit: ulimit "
                "-f); raise the limit, or free the room, and try again")
    return None


def write_reason(exc: BaseException, folder: str | PathLike[str], need: int = 0) -> str:
    """The one-line reason of a failed write: the OS's when it says one, else lack of room when that is why."""
    reason = describe_os_error(exc)
    code = getattr(exc, "errno", None)
    if code in (errno.EACCES, errno.EPERM, errno.EROFS) or reason.startswith(("the disk is full", "the file grew")):
        return reason
    return storage_trouble(folder, need) or reason


def as_write_error(exc: BaseException, path: Path, need: int = 0) -> UrbanGNGError:
    """An :class:`UrbanGNGError` for a failed write of ``path``, with a one-line reason."""
    return UrbanGNGError(f"could not write {str(path)!r}: {write_reason(exc, path.parent, need)}; nothing was "
                         "changed")
