"""The ``vibrissa`` logger: library code logs, the command line decides what is shown.

Library modules log to ``logging.getLogger("vibrissa.<module>")`` and never print; as a
library vibrissa adds only a :class:`logging.NullHandler`, so an application's logging
setup decides. The ``vibrissa`` command calls :func:`configure` (``-v``/``-q``).
"""
from __future__ import annotations

import logging
import sys
from typing import TextIO

__all__ = ["get_logger", "configure", "LOGGER_NAME"]

LOGGER_NAME = "vibrissa"

logging.getLogger(LOGGER_NAME).addHandler(logging.NullHandler())


def get_logger(name: str = LOGGER_NAME) -> logging.Logger:
    """The logger ``name`` (a child of ``vibrissa``)."""
    return logging.getLogger(name if name.startswith(LOGGER_NAME) else f"{LOGGER_NAME}.{name}")


class _CommandHandler(logging.StreamHandler):
    """Writes to the *current* ``sys.stderr`` (so that redirections and test captures of
    stderr made after configuration see the messages)."""

    def __init__(self, stream: TextIO | None = None):
        super().__init__(stream)
        self._fixed = stream

    @property  # type: ignore[override]
    def stream(self) -> TextIO:
        return self._fixed if self._fixed is not None else sys.stderr

    @stream.setter
    def stream(self, value: TextIO | None) -> None:
        self._fixed = value


def configure(verbosity: int = 0, stream: TextIO | None = None) -> logging.Logger:
    """Show the ``vibrissa`` logger's messages on stderr, for the command line.

    ``verbosity`` 0 shows INFO (progress lines) and above, 1 or more DEBUG, -1 WARNING,
    -2 or less ERROR. Calling it again replaces the handler it installed.
    """
    logger = logging.getLogger(LOGGER_NAME)
    level = {-1: logging.WARNING, 0: logging.INFO}.get(verbosity,
                                                         logging.DEBUG if verbosity > 0 else logging.ERROR)
    for h in list(logger.handlers):
        if isinstance(h, _CommandHandler):
            logger.removeHandler(h)
    handler = _CommandHandler(stream)
    handler.setFormatter(logging.Formatter("%(message)s" if verbosity <= 0
                                           else "%(asctime)s %(name)s %(levelname)s: %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(level)
    return logger
