"""Writing files so that an interrupted or failed write never leaves a partial file
under the final name."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator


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
