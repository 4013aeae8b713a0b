"""Stopping work that Ctrl-C does not reach: runs on worker threads (which never see signals)
and chunks on an executor's workers.

Python delivers SIGINT to the main thread only, so a sweep's chunk on a thread pool, or a
:func:`mmac.simulate_many` run on one of its threads, would compute to its end after the main
thread has raised ``KeyboardInterrupt``. Each long core call takes a ``poll`` callback that it
calls about every 0.1 s without the interpreter lock held the rest of the time; a
:class:`Cancellation` is such a callback: it raises :class:`Cancelled` once the flag is set, and
the core stops that run within a few milliseconds.

The flag is a marker file, not a ``threading.Event``, because it must cross into other
processes: a chunk pickled to a process pool or a Dask worker carries only the marker's path,
and a worker on this machine (or on a filesystem shared with it) sees the marker appear. A
check costs one ``stat`` every 0.1 s.
"""

from __future__ import annotations

import concurrent.futures
import os
import tempfile
import uuid
from typing import Any, Iterable

__all__ = ["STOP_WAIT", "Cancellation", "Cancelled", "stop"]

#: How long (s) an interrupted call waits for work already running to see the flag and stop.
STOP_WAIT = 5.0


class Cancelled(Exception):
    """Raised inside a run whose call was interrupted; the interrupted call raises
    ``KeyboardInterrupt`` itself, so this is never what the user sees."""


class Cancellation:
    """A cancellation flag that pickles: the path of a marker file that does not exist until
    :meth:`cancel`. Calling the object (with any arguments, so that it also serves as a
    progress callback) raises :class:`Cancelled` once cancelled."""

    def __init__(self) -> None:
        self.path = os.path.join(tempfile.gettempdir(), f"mmac-cancel-{uuid.uuid4().hex}")

    def cancel(self) -> None:
        with open(self.path, "w", encoding="utf-8"):
            pass

    def __call__(self, *_: Any) -> None:
        if os.path.exists(self.path):
            raise Cancelled("interrupted")

    def clear(self) -> None:
        """Removes the marker (once the work it stopped has stopped)."""
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass


def stop(futures: Iterable[concurrent.futures.Future[Any]], cancellation: Cancellation) -> None:
    """After an interrupt: cancels the futures that have not started, sets ``cancellation``
    for those that have, and waits up to :data:`STOP_WAIT` for them to end. The marker is
    removed only once every future is done: a chunk a process pool had already queued (its
    future can no longer be cancelled) may start later, and must still see it."""
    pending = list(futures)
    for future in pending:
        future.cancel()
    cancellation.cancel()
    _, not_done = concurrent.futures.wait(pending, timeout=STOP_WAIT)
    if not not_done:
        cancellation.clear()
