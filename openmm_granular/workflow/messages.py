"""The package's messages: Python ``logging``, and the lines the command shows of them.

Every module logs to its own logger, ``logging.getLogger(__name__)``, under the
package's, ``openmm_granular`` (:data:`PACKAGE`): progress at ``INFO`` ("making",
"reused", a sweep's size, a protocol finished and the time left), what was chosen at
``DEBUG`` (which Dask client, which key), problems at ``WARNING``.  As a library should,
the package adds only a ``NullHandler`` at its root: a program that imports it decides
what is shown (``logging.basicConfig(level=logging.INFO)``, a notebook's handler,
pytest's ``caplog``), and without that nothing below ``WARNING`` is.

:func:`console` is the command's handler (``openmm-granular`` installs it around every
command; a notebook may too): each record one line on stderr, stamped with the
wall-clock time, as ``[HH:MM:SS] message`` (runs last for hours), or ``[HH:MM:SS]
warning: message`` above ``INFO`` and ``[HH:MM:SS] debug: message`` below it, written
above any progress bar instead of through it.  A task on a Dask worker process shows
its records the same way when the command that submitted it did
(:func:`console_level`): Dask workers do not forward them by themselves.
"""

from __future__ import annotations

import logging
import sys
import threading
from contextlib import contextmanager

__all__ = ["PACKAGE", "console", "console_level"]

#: The package's root logger; every module's logger is below it.
PACKAGE = "openmm_granular"
_LOCK = threading.Lock()  # the blocks of the threads of one process share one handler


class _Lines(logging.Formatter):
    """``[HH:MM:SS] message``; the level's name after the time unless it is ``INFO``."""

    def __init__(self):
        super().__init__("[%(asctime)s] %(level)s%(message)s", datefmt="%H:%M:%S")

    def format(self, record):
        record.level = ("" if record.levelno == logging.INFO
                        else f"{record.levelname.lower()}: ")
        return super().format(record)


class _Console(logging.Handler):
    """Lines on this moment's ``sys.stderr``, above any tqdm progress bar."""

    def emit(self, record):
        try:
            from tqdm.auto import tqdm

            tqdm.write(self.format(record), file=sys.stderr)
            sys.stderr.flush()
        except Exception:  # noqa: BLE001 - logging's own contract: report, never raise
            self.handleError(record)


def _installed():
    return next((h for h in logging.getLogger(PACKAGE).handlers if isinstance(h, _Console)),
                None)


def console_level():
    """The level of the console lines this process shows (:func:`console`), or None."""
    handler = _installed()
    return None if handler is None else handler.level


@contextmanager
def console(level=logging.INFO):
    """Show the package's records of ``level`` and above on stderr, for a ``with`` block.

    Parameters
    ----------
    level : int or None
        ``logging.INFO`` (the command's default), ``logging.WARNING`` (``--quiet``),
        ``logging.DEBUG`` (``--verbose``); None shows nothing (and changes nothing).

    Notes
    -----
    The package logger's level is set to ``level`` for the block and restored after it;
    its records still reach the handlers of the root logger too.  Blocks that overlap (a
    Dask worker thread of this process inside the command's; two tasks on the threads of
    one worker) share the first one's handler and level, removed when the last ends.
    """
    if level is None:
        yield
        return
    logger = logging.getLogger(PACKAGE)
    with _LOCK:
        handler = _installed()
        if handler is None:
            handler = _Console(level)
            handler.setFormatter(_Lines())
            handler.users, handler.before = 0, logger.level
            logger.addHandler(handler)
            logger.setLevel(level)
        handler.users += 1
    try:
        yield
    finally:
        with _LOCK:
            handler.users -= 1
            if handler.users == 0:
                logger.removeHandler(handler)
                logger.setLevel(handler.before)
