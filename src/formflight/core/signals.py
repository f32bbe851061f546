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

    # Python runs the handler of a signal that arrived meanwhile inside pthread_sigmask and signal.signal,
    # after the one has changed the mask and before the other changes the handler: taken first, the mask
    # is put back whatever the block's entry raises, and each handler is put back even if one raises.
    old = signal.pthread_sigmask(signal.SIG_BLOCK, ())
    previous = {}
    raised: list[BaseException] = []
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, STOPPING)
        for s in STOPPING:
            previous[s] = signal.signal(s, note)
        yield
    finally:
        for s, handler in previous.items():
            _made_to_take_effect(raised, signal.signal, s, handler)
        _made_to_take_effect(raised, signal.pthread_sigmask, signal.SIG_SETMASK, old)
        for s in noted:
            handler = previous[s]
            try:
                if callable(handler):
                    handler(s, None)
                elif handler == signal.SIG_DFL:
                    os.kill(os.getpid(), s)  # its default action, now that it is no longer blocked
            except BaseException as err:  # (raised once every noted signal is handed on)
                raised.append(err)
        if raised:
            raise raised[0]


def _made_to_take_effect(raised: list[BaseException], fn, *args) -> None:
    """``fn(*args)``, ``signal.signal`` or ``signal.pthread_sigmask``, called until it returns: the
    exception a signal's handler raises inside it (Python runs handlers there, before the one changes
    the handler and after the other has changed the mask) is appended to ``raised``."""
    while True:
        try:
            fn(*args)
            return
        except BaseException as err:  # (raised by signals_held once everything is put back)
            raised.append(err)


def as_worker() -> None:
    """A worker process's signals: the parent decides about interrupts (it terminates its workers
    before it cleans up), so SIGINT is ignored here, SIGTERM and SIGHUP end the process, and
    :data:`STOPPING`, held back by a parent that started it inside :func:`signals_held`, is let through."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOPPING)
