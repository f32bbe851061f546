"""Holding back the signals that stop a run (SIGINT, SIGTERM, SIGHUP) over a step that must not be cut in two."""

from __future__ import annotations

import functools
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

    # Python runs a signal's handler between bytecodes, and inside pthread_sigmask and signal.signal
    # (after the one has changed the mask, before the other changes the handler). So the handlers and the
    # mask to put back are taken before anything changes, and putting them back goes on to the last step
    # whatever a handler raises meanwhile; what it raised comes after. A handler that Python did not
    # install (getsignal gives None: a host program's own) cannot be put back from Python: that signal is
    # held by the mask alone.
    old = signal.pthread_sigmask(signal.SIG_BLOCK, ())
    previous = {s: h for s in STOPPING if (h := signal.getsignal(s)) is not None}
    put_back = [functools.partial(signal.signal, s, h) for s, h in previous.items()]
    put_back.append(functools.partial(signal.pthread_sigmask, signal.SIG_SETMASK, old))
    raised: list[BaseException] = []
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, STOPPING)
        for s in previous:
            signal.signal(s, note)
        yield
    finally:
        _every_step(raised, put_back, again=True)
        _every_step(raised, [functools.partial(_hand_on, s, previous[s]) for s in noted], again=False)
        if raised:
            raise raised[0]


#: How many signals' exceptions putting the handlers and the mask back goes on through.
MAX_INTERRUPTIONS = 64


def _every_step(raised: list[BaseException], steps: list, again: bool) -> None:
    """Each of ``steps`` (callables) once, in order, whatever a signal's handler raises meanwhile: what
    it raises is appended to ``raised`` and the steps go on, the one cut short made ``again`` (putting a
    handler or the mask back twice is the same as once) or taken as done (a noted signal handed on).
    An error of a step's own (TypeError, ValueError), or more than :data:`MAX_INTERRUPTIONS`
    interruptions, is raised at once."""
    pending = list(steps)
    while pending:
        try:
            while pending:
                step = pending[0] if again else pending.pop(0)
                step()
                if again:
                    pending.pop(0)
        except (TypeError, ValueError):
            raise
        except BaseException as err:
            raised.append(err)
            if len(raised) > MAX_INTERRUPTIONS:
                raise


def _hand_on(s: int, handler) -> None:
    """A signal noted during the hold, handed to the handler it was meant for."""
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
