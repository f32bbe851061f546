"""Holding back the signals that stop a run (SIGINT, SIGTERM, SIGHUP) over a step that must not be cut in two."""

from __future__ import annotations

import os
import signal
import threading
from contextlib import contextmanager

#: The signals a user or a system sends to stop a run.
STOPPING = frozenset({signal.SIGINT, signal.SIGTERM, signal.SIGHUP})


@contextmanager
def signals_held():
    """:data:`STOPPING` held back for the duration, in the main thread (delivered when it ends): a
    commit, a cleanup or a fork is not cut in two. Elsewhere (signals go to the main thread), nothing.

    Two things hold them: the main thread's signal mask, and, because Python runs a signal's handler in
    the main thread whichever thread the system delivered it to (another thread that does not block it,
    a library's worker), handlers that only note the signal. When the block ends the handlers are put
    back, the mask lifted (a signal still pending reaches its own handler), and each noted signal is
    handed to the handler it was meant for.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []

    def note(signum, frame) -> None:
        if signum not in noted:
            noted.append(signum)

    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOPPING)
    previous = {}
    try:
        for s in STOPPING:
            previous[s] = signal.signal(s, note)
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
        for s in noted:
            handler = previous[s]
            if callable(handler):
                handler(s, None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), s)  # its default action, now that it is no longer blocked


def as_worker() -> None:
    """A worker process's signals: the parent decides about interrupts (it terminates its workers
    before it cleans up), so SIGINT is ignored here, SIGTERM and SIGHUP end the process, and
    :data:`STOPPING`, held back by a parent that started it inside :func:`signals_held`, is let through."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOPPING)
