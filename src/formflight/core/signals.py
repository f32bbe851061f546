"""Holding back the signals that stop a run (SIGINT, SIGTERM, SIGHUP) over a step that must not be cut in two."""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

#: The signals a user or a system sends to stop a run.
STOPPING = frozenset({signal.SIGINT, signal.SIGTERM, signal.SIGHUP})


@contextmanager
def signals_held():
    """:data:`STOPPING` held back for the duration, in the main thread (delivered when it ends): a
    commit, a cleanup or a fork is not cut in two. Elsewhere (signals go to the main thread), nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOPPING)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
