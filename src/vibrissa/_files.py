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


def output_folder(out: str | os.PathLike[str], what: str, create: bool = True) -> Path:
    """The folder ``out`` for outputs, created if missing unless ``create`` is false
    (ValueError naming ``what`` for an empty name, which would mean the current folder, or
    for an existing file)."""
    try:
        text = os.fsdecode(os.fspath(out))
    except TypeError:
        raise ValueError(f"{what} must be a folder path, got {out!r}") from None
    if not text.strip():
        raise ValueError(f"{what} must name a folder, got {text!r} (use '.' for the current folder)")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what} {text!r} is an existing file, not a folder")
    if create:
        path.mkdir(parents=True, exist_ok=True)
    return path
