"""Crash-safe storage of a sweep's results while it runs, and of the finished result.

Layout, for a sweep written to ``OUT`` (``something.zarr`` or ``something.nc``)::

    OUT.parts/manifest.json               what is being swept (scenarios, axes, options)
    OUT.parts/part-<start>-<stop>.npz     results of the flat points [start, stop)
    OUT.parts/lock                        held (flock) by the process running the sweep
    OUT                                   the assembled xarray Dataset, written once complete

Every file becomes visible only through ``os.replace`` of a fully written and fsynced
temporary file in the same folder, so a process killed at any instant (SIGKILL included)
leaves either the complete file or no file; a visible part is always whole. Temporary
files of a killed writer (``*.tmp*``) are ignored and removed by the next run.

The part files are keyed by the range of flat point indices they hold, not by a chunk
number, so a resumed sweep may use another chunk size: it evaluates the complement of the
ranges already on disk. The final ``OUT`` is written (to a temporary sibling, then
``os.replace``) only when every point is on disk; the parts folder is removed after that.
A run killed between those two steps leaves both; the next ``resume`` rebuilds ``OUT`` from
the parts.
"""
from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any, Iterator

import numpy as np

#: Identifies the layout of the parts folder; a different value is refused on resume.
#: 2: the manifest's ``options`` are ``SolverOptions.to_dict()`` (every solver option,
#: concrete values) and ``transient`` is a manifest entry of its own.
FORMAT = "vibrissa-sweep-parts/2"

_PART = re.compile(r"^part-(\d{10})-(\d{10})\.npz$")


def parts_dir(out: Path) -> Path:
    """The folder that holds the finished chunks of the sweep written to ``out``."""
    return out.with_name(out.name + ".parts")


def output_format(out: Path) -> str:
    """``'zarr'`` or ``'netcdf'`` from the suffix of ``out``; anything else is refused."""
    suffix = out.suffix.lower()
    if suffix == ".zarr":
        return "zarr"
    if suffix in (".nc", ".nc4", ".netcdf"):
        return "netcdf"
    raise ValueError(f"sweep output {str(out)!r} must end in .zarr or .nc")


def _fsync_dir(path: Path) -> None:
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


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that ``path`` is either absent/old or complete."""
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def describe_differences(stored: Any, requested: Any, where: str = "") -> list[str]:
    """Human-readable list of the places where two JSON-like values differ."""
    if isinstance(stored, dict) and isinstance(requested, dict):
        out = []
        for key in sorted(set(stored) | set(requested), key=str):
            sub = f"{where}.{key}" if where else str(key)
            if key not in stored:
                out.append(f"{sub} (not in the stored sweep; requested {requested[key]!r})")
            elif key not in requested:
                out.append(f"{sub} (stored {stored[key]!r}; not requested)")
            else:
                out.extend(describe_differences(stored[key], requested[key], sub))
        return out
    if stored != requested:
        return [f"{where or 'value'} (stored {_short(stored)}, requested {_short(requested)})"]
    return []


def _short(value: Any, limit: int = 120) -> str:
    text = json.dumps(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class PartsStore:
    """The parts folder of one sweep output (see the module docstring)."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.dir = parts_dir(self.out)
        self._lock_fd: int | None = None

    # ------------------------------------------------------------------ lifetime
    def exists(self) -> bool:
        return (self.dir / "manifest.json").is_file()

    def create(self, manifest: dict[str, Any]) -> None:
        """Start a new parts folder holding ``manifest``; the contents of an old one are
        removed, unless another process holds its lock (then ValueError)."""
        if self.dir.is_dir():
            self.acquire()
            for path in self.dir.iterdir():
                if path.name == "lock":
                    continue
                if path.is_dir():
                    shutil.rmtree(path)
                else:
                    path.unlink()
        else:
            self.dir.mkdir(parents=True)
            self.acquire()
        atomic_write_bytes(self.dir / "manifest.json",
                           json.dumps(manifest, indent=1, sort_keys=True).encode())

    def manifest(self) -> dict[str, Any]:
        path = self.dir / "manifest.json"
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"cannot read the sweep manifest {str(path)!r}: {exc}") from None

    def acquire(self) -> None:
        """Take the folder's lock, refusing if another process runs this sweep."""
        import fcntl

        if self._lock_fd is not None:
            return
        fd = os.open(self.dir / "lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise ValueError(f"another process is running the sweep in {str(self.dir)!r}") from None
            raise
        self._lock_fd = fd

    def release(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing the descriptor releases the flock
            self._lock_fd = None

    def remove(self) -> None:
        """Delete the parts folder (after the final output is in place)."""
        self.release()
        shutil.rmtree(self.dir, ignore_errors=True)

    def clean_temporaries(self) -> None:
        """Remove the temporary files a killed writer may have left behind."""
        for path in self.dir.glob("*.tmp*"):
            with contextlib.suppress(OSError):
                path.unlink()

    # ------------------------------------------------------------------ parts
    def ranges(self) -> list[tuple[int, int]]:
        """The [start, stop) ranges on disk, sorted."""
        found = []
        for path in self.dir.iterdir():
            m = _PART.match(path.name)
            if m:
                found.append((int(m.group(1)), int(m.group(2))))
        return sorted(found)

    def write_part(self, start: int, stop: int, metrics: np.ndarray, status: np.ndarray,
                   messages: list[str]) -> None:
        """Store the results of the flat points [start, stop) atomically."""
        import io

        buf = io.BytesIO()
        np.savez(buf, start=np.int64(start), stop=np.int64(stop),
                 metrics=np.asarray(metrics, dtype=np.float64),
                 status=np.asarray(status, dtype=np.int64),
                 messages=np.asarray(list(messages), dtype=np.str_))
        atomic_write_bytes(self.dir / f"part-{start:010d}-{stop:010d}.npz", buf.getvalue())

    def read_part(self, start: int, stop: int, n_metrics: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
        path = self.dir / f"part-{start:010d}-{stop:010d}.npz"
        try:
            with np.load(path, allow_pickle=False) as z:
                metrics, status, messages = z["metrics"], z["status"], [str(m) for m in z["messages"]]
                ok = (int(z["start"]) == start and int(z["stop"]) == stop)
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(f"sweep part {str(path)!r} is unreadable ({exc}); delete it to "
                             "recompute its points") from None
        n = stop - start
        if not ok or metrics.shape != (n, n_metrics) or status.shape != (n,) or len(messages) != n:
            raise ValueError(f"sweep part {str(path)!r} does not hold {n} points x {n_metrics} "
                             "metrics; delete it to recompute its points")
        return metrics, status, messages

    def missing(self, n_points: int) -> list[tuple[int, int]]:
        """Maximal [start, stop) ranges of the points not on disk."""
        covered = np.zeros(n_points, dtype=bool)
        for a, b in self.ranges():
            if 0 <= a < b <= n_points:
                covered[a:b] = True
        out, i = [], 0
        while i < n_points:
            if covered[i]:
                i += 1
                continue
            j = i
            while j < n_points and not covered[j]:
                j += 1
            out.append((i, j))
            i = j
        return out

    def assemble(self, n_points: int, n_metrics: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """All results in flat point order; every point must be on disk."""
        metrics = np.full((n_points, n_metrics), np.nan)
        status = np.zeros(n_points, dtype=np.int64)
        messages = [""] * n_points
        covered = np.zeros(n_points, dtype=bool)
        for a, b in self.ranges():
            if not (0 <= a < b <= n_points) or covered[a:b].any():
                continue  # out of range or overlapping: results are identical, keep the first
            m, s, msg = self.read_part(a, b, n_metrics)
            metrics[a:b], status[a:b], messages[a:b] = m, s, msg
            covered[a:b] = True
        if not covered.all():
            raise ValueError(f"sweep parts in {str(self.dir)!r} are incomplete "
                             f"({int(covered.sum())} of {n_points} points)")
        return metrics, status, messages


@contextlib.contextmanager
def _quiet_zarr() -> Iterator[None]:
    with warnings.catch_warnings():
        # Consolidated metadata is an xarray convenience the zarr 3 spec does not cover yet.
        warnings.filterwarnings("ignore", message=".*[Cc]onsolidated metadata.*")
        yield


def write_dataset(ds: Any, out: Path) -> None:
    """Write ``ds`` to ``out`` (.zarr or .nc) atomically, replacing an existing file."""
    fmt = output_format(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=out.name + ".tmp", dir=out.parent))
    target = tmp / out.name
    try:
        if fmt == "zarr":
            with _quiet_zarr():
                ds.to_zarr(target, mode="w", consolidated=True)
        else:
            ds.to_netcdf(target, engine="h5netcdf")
            with open(target, "rb+") as fh:
                os.fsync(fh.fileno())
        old = None
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=out.name + ".old", dir=out.parent))
            os.replace(out, old / out.name)
        os.replace(target, out)
        _fsync_dir(out.parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def open_dataset(path: Path) -> Any:
    """Load a finished sweep file fully into memory (the file is closed afterwards)."""
    import xarray as xr

    path = Path(path)
    if output_format(path) == "zarr":
        with _quiet_zarr(), xr.open_zarr(path) as ds:
            ds = ds.load()
    else:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            ds = ds.load()
    return _strings_as_objects(ds)


def _strings_as_objects(ds: Any) -> Any:
    """Text variables as object arrays of str, as the sweep builds them in memory (the
    stores hand back numpy's StringDType or fixed-width unicode depending on the format)."""
    out = ds.copy()
    for name, var in list(ds.variables.items()):
        if var.dtype.kind in ("T", "U", "S", "O"):
            values = np.array([str(v) for v in var.values.ravel()], dtype=object).reshape(var.shape)
            out[name] = var.copy(data=values) if name not in ds.indexes else (var.dims, values, var.attrs)
    return out
