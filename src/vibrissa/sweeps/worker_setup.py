"""Loaded into each worker process of a ``--cluster local:N`` LocalCluster (a dask
preload): the workers share the terminal's process group, so a Ctrl-C reaches them too.
They ignore it; the sweep's own process handles it (saves the finished chunks, cancels
the other tasks, closes the cluster, which stops the workers). The cancelled tasks are
not reported by each worker either."""
from __future__ import annotations

import logging
import signal
import threading
from typing import Any


def dask_setup(worker: Any) -> None:
    """Called by dask in the worker process as it starts."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("distributed.worker.state_machine").setLevel(logging.ERROR)
