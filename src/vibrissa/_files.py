"""Writing files so that an interrupted or failed write never leaves a partial file
under the final name."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator


def umask() -> int:
    """The process's umask, read without changing it (Linux ``/proc``), else the usual 022."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return 0o022


@contextlib.contextmanager
def replacing(target: Path, mode: int = 0o666) -> Iterator[Path]:
    """A temporary path next to ``target`` to write to; when the block ends without an
    error it gets ``mode & ~umask`` and is renamed to ``target`` (so ``target`` is either
    as it was or complete); otherwise it is removed."""
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, mode & ~umask())
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()


def fsync_dir(path: Path) -> None:
    """Make the entries of folder ``path`` durable (its renames survive a power loss);
    a no-op where folders cannot be opened."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def netcdf_bytes(ds: Any) -> memoryview | bytes:
    """The netCDF-4 file of the xarray Dataset ``ds`` (engine h5netcdf), built in memory.

    Written to a file that fails (a full disk, a file size limit), HDF5 leaves h5py's
    handles in a state whose clean-up crashes the interpreter after the error has been
    raised; so the file is built here and written with plain I/O (:func:`write_bytes`),
    where such a failure is an ordinary OSError."""
    return ds.to_netcdf(engine="h5netcdf")


def write_bytes(target: Path, data: bytes | memoryview, *, durable: bool = False) -> None:
    """Write ``data`` to ``target`` through :func:`replacing`. ``durable``: the data are
    fsynced before the rename and the folder after it, so that a crash of the machine
    leaves ``target`` old or complete too (a sweep's parts and manifest)."""
    with replacing(target) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            if durable:
                fh.flush()
                os.fsync(fh.fileno())
    if durable:
        fsync_dir(target.parent)


def unwritable(folder: Path) -> str | None:
    """Why files cannot be created in ``folder`` (existing, or to be created with its
    parents), or None if they can: the nearest existing ancestor must be a folder this
    process may write to (on a read-only file system it may not), and every name must
    be one the file system takes."""
    try:
        at = Path(os.path.abspath(folder))
        while not at.exists():
            at = at.parent
        if not at.is_dir():
            return f"{str(at)!r} is a file, not a folder"
        if not os.access(at, os.W_OK | os.X_OK):
            return f"{str(at)!r} is not writable"
        for name in Path(folder).parts:
            if len(os.fsencode(name)) > os.pathconf(at, "PC_NAME_MAX"):
                return f"the name {name[:20]!r}... is longer than the file system allows"
    except OSError as exc:
        return exc.strerror or str(exc)
    except (ValueError, AttributeError):  # pathconf unknown here: the names are not checked
        pass
    return None


def output_folder(out: str | os.PathLike[str], what: str, create: bool = True) -> Path:
    """The folder ``out`` for outputs, created if missing unless ``create`` is false
    (ValueError naming ``what`` for an empty name, which would mean the current folder, for
    an existing file, or for a place where it cannot be created: :func:`unwritable`)."""
    try:
        text = os.fsdecode(os.fspath(out))
    except TypeError:
        raise ValueError(f"{what} must be a folder path, got {out!r}") from None
    if not text.strip():
        raise ValueError(f"{what} must name a folder, got {text!r} (use '.' for the current folder)")
    path = Path(text)
    try:
        is_file = path.exists() and not path.is_dir()
    except OSError:
        is_file = False  # a name too long, say: unwritable() tells
    if is_file:
        raise ValueError(f"{what} {text!r} is an existing file, not a folder")
    why = unwritable(path)
    if why is None and create:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            why = exc.strerror or str(exc)
    if why is not None:
        raise ValueError(f"{what} {text!r} cannot be used: {why}")
    return path
