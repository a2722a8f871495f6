"""Crash-safe storage of a sweep's results while it runs, and of the finished result.

Layout, for a sweep written to ``OUT`` (``something.zarr`` or ``something.nc``)::

    OUT.parts/manifest.json               what is being swept (scenarios, axes, options)
    OUT.parts/part-<start>-<stop>.npz     results of the flat points [start, stop)
    OUT.parts/lock                        held (flock) by the process running the sweep;
                                          holds that process's pid, host and start time
    OUT                                   the assembled xarray Dataset, written once complete

Every file becomes visible only through ``os.replace`` of a fully written and fsynced
temporary file in the same folder, so a process killed at any instant (SIGKILL included)
leaves either the complete file or no file; a visible part is always whole. Temporaries
(``*.tmp*``, files and folders, the final Dataset's included) live inside ``OUT.parts``;
they are removed by the next run and with the folder when the sweep is complete, so no
temporary outlives a sweep that completes.

The part files are keyed by the range of flat point indices they hold, not by a chunk
number, so a resumed sweep may use another chunk size: it evaluates the complement of the
ranges already on disk. Every part also records the sweep's id (the SHA-256 of the
manifest entries that determine the results, :func:`sweep_id`): a part is only ever used
by the sweep that wrote it, even when the manifest was lost. The final ``OUT`` is written
(to a temporary inside ``OUT.parts``, then ``os.replace``) only when every point is on
disk; the parts folder is removed after that. A run killed between those two steps leaves
both; the next ``resume`` rebuilds ``OUT`` from the parts.

Refusals are raised as :class:`SweepExistsError` / :class:`SweepStoreError` whose text
names the Python keywords (``resume=True``) and whose ``cli`` attribute is the same message
in the command line's flags (``--resume``).
"""
from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import re
import shutil
import socket
import tempfile
import time
import warnings
import zipfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from vibrissa._files import fsync_dir, netcdf_bytes, write_bytes

#: Identifies the layout of the parts folder; a different value is refused on resume.
#: 2: the manifest's ``options`` are ``SolverOptions.to_dict()`` (every solver option,
#: concrete values) and ``transient`` is a manifest entry of its own. Parts written since
#: may also hold ``sweep_id`` (parts without it are accepted when the manifest is there).
FORMAT = "vibrissa-sweep-parts/2"

_PART = re.compile(r"^part-(\d{10})-(\d{10})\.npz$")
_PART_KEYS = {"start", "stop", "metrics", "status", "messages"}


# ----------------------------------------------------------------------------- wording
#: How a refusal names the ways out: as the Python API's keywords or the CLI's flags.
API_WORDS = {"resume": "resume=True", "overwrite": "overwrite=True", "out_arg": "out"}
CLI_WORDS = {"resume": "--resume", "overwrite": "--overwrite", "out_arg": "--out"}


class _Worded:
    """A message in two wordings: ``str(exc)`` for the API, ``exc.cli`` for the CLI."""

    cli: str

    @classmethod
    def say(cls, template: str, **values: Any) -> Any:
        """The exception with ``template`` formatted once with :data:`API_WORDS` and once
        (as ``cli``) with :data:`CLI_WORDS`; ``values`` fill the other fields."""
        exc = cls(template.format(**API_WORDS, **values))
        exc.cli = template.format(**CLI_WORDS, **values)
        return exc


class SweepExistsError(_Worded, FileExistsError):
    """The sweep output (or an interrupted sweep's parts) exists and may not be replaced."""


class SweepStoreError(_Worded, ValueError):
    """The stored sweep cannot be used as asked (running elsewhere, damaged, different)."""


class SweepAborted(_Worded, RuntimeError):
    """The sweep could not go on (e.g. its dask scheduler was lost); what is saved stays."""


class SweepInterrupted(_Worded, KeyboardInterrupt):
    """Ctrl-C during a sweep with ``out``: what was saved and how to go on."""


def cli_message(exc: BaseException) -> str:
    """The command line's wording of ``exc`` (its ``cli`` attribute, else ``str(exc)``)."""
    return getattr(exc, "cli", None) or str(exc)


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


def identity(manifest: dict[str, Any]) -> dict[str, Any]:
    """The manifest entries that determine the results (the chunk size does not)."""
    return {k: v for k, v in manifest.items() if k != "chunk"}


def sweep_id(manifest: dict[str, Any]) -> str:
    """SHA-256 (hex) of :func:`identity` as sorted JSON: equal ids, equal results."""
    return hashlib.sha256(json.dumps(identity(manifest), sort_keys=True).encode()).hexdigest()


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
    # compared as the JSON text the sweep id hashes (-0.0 and 0.0, 1 and 1.0 differ there)
    if json.dumps(stored) != json.dumps(requested):
        return [f"{where or 'value'} (stored {_short(stored)}, requested {_short(requested)})"]
    return []


def _short(value: Any, limit: int = 120) -> str:
    text = json.dumps(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _part_name(start: int, stop: int) -> str:
    return f"part-{start:010d}-{stop:010d}.npz"


class PartsStore:
    """The parts folder of one sweep output (see the module docstring)."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.dir = parts_dir(self.out)
        self._lock_fd: int | None = None

    # ------------------------------------------------------------------ lifetime
    def exists(self) -> bool:
        """A manifest is stored (an interrupted or unfinished sweep)."""
        return (self.dir / "manifest.json").is_file()

    def create(self, manifest: dict[str, Any]) -> None:
        """Start a new parts folder holding ``manifest``; the contents of an old one are
        removed, unless another process holds its lock (then SweepStoreError)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        self.acquire()
        try:
            for path in self.dir.iterdir():
                if path.name == "lock":
                    continue
                if path.is_dir() and not path.is_symlink():
                    shutil.rmtree(path)
                else:
                    path.unlink()
            self.write_manifest(manifest)
        except BaseException:
            self.release()  # a failed start must not leave this process holding the lock
            raise

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        write_bytes(self.dir / "manifest.json", json.dumps(manifest, indent=1, sort_keys=True).encode(),
                    durable=True)

    def manifest(self) -> dict[str, Any]:
        path = self.dir / "manifest.json"
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise SweepStoreError.say(
                "cannot read the sweep manifest {path!r} ({why}); delete it and run again with "
                "{resume} (the parts are checked against the sweep you ask for) or discard "
                "the stored sweep with {overwrite}", path=str(path), why=exc) from None
        if not isinstance(data, dict):
            raise SweepStoreError.say(
                "the sweep manifest {path!r} is not a JSON object; delete it and run again with "
                "{resume} (the parts are checked against the sweep you ask for) or discard "
                "the stored sweep with {overwrite}", path=str(path))
        return data

    def acquire(self) -> None:
        """Take the folder's lock, refusing if another process runs this sweep; the lock
        file then names this process (pid, host, start time) for such a refusal."""
        import fcntl

        if self._lock_fd is not None:
            return
        fd = os.open(self.dir / "lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise SweepStoreError.say(
                    "another process is running the sweep in {dir!r}{who}; wait for it to "
                    "finish (or stop it) before starting, resuming or overwriting this sweep",
                    dir=str(self.dir), who=self.holder()) from None
            raise
        self._lock_fd = fd
        with contextlib.suppress(OSError):
            info = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                               "since": time.strftime("%Y-%m-%d %H:%M:%S")}).encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, info, 0)

    def holder(self) -> str:
        """' (pid N on host H, since T)' from the lock file, or '' if it names nobody."""
        try:
            info = json.loads((self.dir / "lock").read_text())
            return f" (pid {int(info['pid'])} on host {info['host']}, since {info['since']})"
        except (OSError, ValueError, KeyError, TypeError):
            return ""

    def release(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing the descriptor releases the flock
            self._lock_fd = None

    def remove(self) -> None:
        """Delete the parts folder (after the final output is in place)."""
        self.release()
        shutil.rmtree(self.dir, ignore_errors=True)

    def clean_temporaries(self) -> None:
        """Remove what a killed writer may have left behind: temporary files and folders
        in the parts folder, and (written by versions that kept the final Dataset's
        temporary next to ``out``) sibling ``OUT.tmp*``/``OUT.old*`` folders that hold
        nothing but a copy named like ``out``. Call only while holding the lock."""
        for path in self.dir.glob("*.tmp*"):
            with contextlib.suppress(OSError):
                if path.is_dir() and not path.is_symlink():
                    shutil.rmtree(path)
                else:
                    path.unlink()
        for pattern in (self.out.name + ".tmp*", self.out.name + ".old*"):
            for path in self.out.parent.glob(glob_escape(pattern)):
                with contextlib.suppress(OSError):
                    if (path.is_dir() and not path.is_symlink()
                            and {p.name for p in path.iterdir()} <= {self.out.name}):
                        shutil.rmtree(path)

    def created_nothing(self) -> bool:
        """The folder holds no finished part (only the manifest, the lock, temporaries)."""
        return self.dir.is_dir() and not self.ranges()

    # ------------------------------------------------------------------ parts
    def part_files(self) -> list[Path]:
        return sorted(p for p in self.dir.iterdir() if _PART.match(p.name)) if self.dir.is_dir() else []

    def ranges(self) -> list[tuple[int, int]]:
        """The [start, stop) ranges on disk, sorted."""
        found = []
        for path in self.part_files():
            m = _PART.match(path.name)
            assert m is not None
            found.append((int(m.group(1)), int(m.group(2))))
        return sorted(found)

    def write_part(self, start: int, stop: int, metrics: np.ndarray, status: np.ndarray,
                   messages: list[str], sweep: str = "") -> None:
        """Store the results of the flat points [start, stop) atomically; ``sweep`` is the
        :func:`sweep_id` they belong to."""
        import io

        buf = io.BytesIO()
        np.savez(buf, start=np.int64(start), stop=np.int64(stop),
                 metrics=np.asarray(metrics, dtype=np.float64),
                 status=np.asarray(status, dtype=np.int64),
                 messages=np.asarray(list(messages), dtype=np.str_),
                 sweep_id=np.str_(sweep))
        write_bytes(self.dir / _part_name(start, stop), buf.getvalue(), durable=True)

    def _load(self, path: Path, start: int, stop: int, n_metrics: int, n_points: int | None,
              sweep: str | None) -> tuple[tuple[np.ndarray, np.ndarray, list[str]] | None, str, str]:
        """``(results, '', id)`` or ``(None, why, id)``: the checked contents of one part."""
        n = stop - start
        try:
            size = path.stat().st_size
        except OSError as exc:
            return None, f"cannot be read: {exc.strerror or exc}", ""
        if size == 0:
            return None, "empty file", ""
        try:
            with zipfile.ZipFile(path) as zf:
                if zf.testzip() is not None:  # CRC-32 of every member
                    return None, "its contents do not match their checksums (bytes changed)", ""
                names = {name[:-4] for name in zf.namelist() if name.endswith(".npy")}
            if not _PART_KEYS <= names:
                return None, "not a sweep part (arrays missing)", ""
            with np.load(path, allow_pickle=False) as z:
                stored_id = str(z["sweep_id"]) if "sweep_id" in names else ""
                head = (int(z["start"]), int(z["stop"]))
                metrics, status, messages = z["metrics"], z["status"], z["messages"]
        except OSError as exc:
            return None, f"cannot be read: {exc.strerror or exc}", ""
        except (zipfile.BadZipFile, EOFError):
            return None, "not a complete .npz archive (truncated or overwritten)", ""
        except Exception:  # noqa: BLE001 - any other failure to parse: damaged contents
            return None, "its arrays are damaged", ""
        if head != (start, stop):
            return None, f"it holds points {head[0]}..{head[1]}, not those in its name", stored_id
        if n_points is not None and not 0 <= start < stop <= n_points:
            return None, f"its points {start}..{stop} are outside this sweep of {n_points}", stored_id
        if (metrics.dtype != np.float64 or status.dtype != np.int64 or messages.dtype.kind != "U"
                or metrics.shape != (n, n_metrics) or status.shape != (n,) or messages.shape != (n,)):
            return None, f"it does not hold {n} points x {n_metrics} metrics", stored_id
        if sweep is not None and stored_id and stored_id != sweep:
            return None, "it was written by a different sweep", stored_id
        return (metrics, status, [str(m) for m in messages]), "", stored_id

    def read_part(self, start: int, stop: int, n_metrics: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
        path = self.dir / _part_name(start, stop)
        data, why, _ = self._load(path, start, stop, n_metrics, None, None)
        if data is None:
            raise SweepStoreError.say("sweep part {path!r} is unreadable ({why}); delete it and run "
                                      "again with {resume} to recompute its {n} points",
                                      path=str(path), why=why, n=stop - start)
        return data

    def verify(self, n_points: int, n_metrics: int, sweep: str, *,
               require_id: bool = False) -> None:
        """Check every part on disk before any computation: readable, whole (checksums),
        the points its name says, inside the sweep, and written by ``sweep`` (a part
        without an id passes unless ``require_id``, as when the manifest is lost). One
        SweepStoreError, in one line, names every file that fails and what to do."""
        damaged, foreign = [], []
        for path in self.part_files():
            m = _PART.match(path.name)
            assert m is not None
            a, b = int(m.group(1)), int(m.group(2))
            data, why, stored_id = self._load(path, a, b, n_metrics, n_points,
                                              None if require_id else sweep)
            if data is None:
                damaged.append((path, why, b - a))
            elif require_id and stored_id != sweep:
                foreign.append((path, "it records no sweep id" if not stored_id
                                else "it was written by a different sweep", b - a))
        if damaged:
            if len(damaged) == 1:
                path, why, n = damaged[0]
                raise SweepStoreError.say(
                    "sweep part {path!r} is unreadable ({why}); delete it and run again with "
                    "{resume} to recompute its {n} points", path=str(path), why=why, n=n)
            listed = ", ".join(f"{p.name} ({why})" for p, why, _ in damaged)
            raise SweepStoreError.say(
                "{k} sweep parts in {dir!r} are unreadable: {listed}; delete them and run "
                "again with {resume} to recompute their {n} points", k=len(damaged),
                dir=str(self.dir), listed=listed, n=sum(n for _, _, n in damaged))
        if foreign:
            listed = ", ".join(f"{p.name} ({why})" for p, why, _ in foreign)
            k = len(foreign)
            raise SweepStoreError.say(
                "{k} sweep part{s} in {dir!r} cannot be shown to belong to this sweep (its "
                "manifest.json is missing): {listed}; move them away to keep them, or discard "
                "them with {overwrite}", k=k, s="" if k == 1 else "s", dir=str(self.dir),
                listed=listed)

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


def glob_escape(text: str) -> str:
    """``text`` with glob metacharacters escaped, the ``*`` of a trailing pattern kept."""
    import glob

    head, star, tail = text.partition("*")
    return glob.escape(head) + star + tail


@contextlib.contextmanager
def _quiet_zarr() -> Iterator[None]:
    with warnings.catch_warnings():
        # Consolidated metadata is an xarray convenience the zarr 3 spec does not cover yet.
        warnings.filterwarnings("ignore", message=".*[Cc]onsolidated metadata.*")
        yield


def write_dataset(ds: Any, out: Path, scratch: Path | None = None) -> None:
    """Write ``ds`` to ``out`` (.zarr or .nc) atomically, replacing an existing file.

    The temporary copy (and the replaced ``out`` until it is deleted) lives in ``scratch``
    (a folder on the same file system, e.g. the parts folder, which is removed after the
    write), default ``out``'s folder."""
    fmt = output_format(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    where = scratch if scratch is not None else out.parent
    tmp = Path(tempfile.mkdtemp(prefix=out.name + ".tmp", dir=where))
    target = tmp / out.name
    try:
        if fmt == "zarr":
            with _quiet_zarr():
                ds.to_zarr(target, mode="w", consolidated=True)
        else:
            with open(target, "wb") as fh:
                fh.write(netcdf_bytes(ds))
                fh.flush()
                os.fsync(fh.fileno())
        old = None
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=out.name + ".old.tmp", dir=where))
            os.replace(out, old / out.name)
        os.replace(target, out)
        fsync_dir(out.parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


#: Attribute of a finished sweep file: :func:`data_digest` of its variables when written.
DIGEST_ATTR = "sweep_digest"


def data_digest(ds: Any) -> str:
    """SHA-256 over every variable and coordinate of ``ds`` (name, dims, dtype, values; text
    as UTF-8), in name order: what a resumed sweep file must still hold. A chunk file lost
    from a .zarr (read back as its fill value) or a changed value changes it."""
    h = hashlib.sha256()
    for name in sorted(map(str, ds.variables)):
        var = ds.variables[name]
        values = np.asarray(var.values)
        h.update(json.dumps([name, list(var.dims), list(values.shape)]).encode())
        if values.dtype.kind in ("T", "U", "S", "O"):
            h.update(b"text")
            for v in values.ravel():
                h.update(str(v).encode("utf-8") + b"\0")
        else:
            h.update(values.dtype.str.encode())
            h.update(np.ascontiguousarray(values).tobytes())
    return h.hexdigest()


def check_digest(ds: Any, out: Path) -> None:
    """Raise :class:`SweepStoreError` if the finished sweep ``ds`` read from ``out`` no
    longer holds what was written (files written without a digest are not checked)."""
    stored = ds.attrs.get(DIGEST_ATTR)
    if stored is not None and data_digest(ds) != stored:
        raise SweepStoreError.say(
            "{out!r} is damaged: its values do not match the digest written with them (a "
            "chunk file lost or changed); replace it with {overwrite} or write this sweep "
            "elsewhere", out=str(out))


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
