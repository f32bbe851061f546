"""Drawing a set of figures on every core.

matplotlib draws on one thread and holds the GIL; a run's ten figures are independent, so
they are shared out among forked processes, which see the recordings copy-on-write (nothing
is pickled but the paths written). Each process, this one included, takes the next figure
from a shared counter until none is left; the list is ordered by expected cost, largest
first, so the last figure taken is a small one. Where ``fork`` is not the platform's way to
start a process (macOS, Windows), or one core is available, the figures are drawn here,
one after the other. The figures are the same either way: each is drawn by the same code
from the same arrays.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from ..core.signals import as_worker, signals_held

FigureTask = Callable[[list[Path]], None]  # draws one figure, appending the files it wrote


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _can_fork() -> bool:
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


Progress = Callable[[int, int], None]  # (figures drawn, figures in all)


def _take(tasks: Sequence[FigureTask], counter, done, written: list[Path], progress: Progress | None = None) -> None:
    while True:
        with counter.get_lock():
            k = counter.value
            counter.value += 1
        if k >= len(tasks):
            return
        tasks[k](written)
        with done.get_lock():
            done.value += 1
            n_done = done.value
        if progress is not None:
            progress(n_done, len(tasks))


def transportable(err: BaseException) -> BaseException:
    """``err`` as it can be sent to another process and raised there: itself where it pickles and can be
    rebuilt, else an OSError it carries (a full disk, a permission) as a plain OSError, else a
    RuntimeError naming it."""
    try:
        pickle.loads(pickle.dumps(err))  # some exceptions pickle but cannot be rebuilt
        return err
    except Exception:
        for e in (err, err.__cause__, err.__context__):
            if isinstance(e, OSError):
                return OSError(e.errno, e.strerror or str(e), e.filename)
        return RuntimeError(f"{type(err).__name__}: {err}")


def _worker(tasks: Sequence[FigureTask], counter, done, conn) -> None:
    as_worker()  # (forked with the stop signals held back)
    written: list[Path] = []
    try:
        _take(tasks, counter, done, written)
        conn.send(written)
    except BaseException as err:  # sent to the parent, which raises it
        conn.send(transportable(err))
    finally:
        conn.close()


def draw(tasks: Sequence[FigureTask], written: list[Path], jobs: int | None = None,
         meanwhile: Callable[[], None] | None = None, progress: Progress | None = None) -> None:
    """Run every task once, on up to ``jobs`` processes (default: one per core), this one included.

    Parameters
    ----------
    tasks
        Callables, each drawing one figure and appending the paths it wrote to its argument.
    written
        Extended by every path written, in no set order.
    jobs
        The number of processes; 1 draws here, one figure after the other.
    meanwhile
        Other work for this process, done once the workers have started (so that no thread
        it starts is running when they are forked) and before it takes a figure itself.
    progress
        Called here (never in a worker) with the number of figures drawn so far and the total,
        after each figure this process draws and while it waits for the others.

    Raises
    ------
    BaseException
        The first error a task raised, in whichever process; or ``RuntimeError`` when a
        worker died without a word. On any error or signal the workers are stopped and
        waited for before this returns, so no file is written after it.
    """
    n = min(cores() if jobs is None else jobs, len(tasks))
    if n <= 1 or not _can_fork():
        if meanwhile is not None:
            meanwhile()
        for k, task in enumerate(tasks):
            task(written)
            if progress is not None:
                progress(k + 1, len(tasks))
        return
    ctx = multiprocessing.get_context("fork")
    counter, done = ctx.Value("l", 0), ctx.Value("l", 0)
    procs = []
    try:
        for _ in range(n - 1):
            receive, send = ctx.Pipe(duplex=False)
            p = ctx.Process(target=_worker, args=(tasks, counter, done, send), daemon=True)
            # a stopping signal arriving as the worker is forked is delivered once the worker is on the list
            # of those to stop (else it would go on drawing into a staging folder already removed)
            with signals_held():
                p.start()
                procs.append((p, receive))
            send.close()
        if meanwhile is not None:
            meanwhile()
        _take(tasks, counter, done, written, progress)
        for p, receive in procs:
            while progress is not None and not receive.poll(0.1):
                progress(done.value, len(tasks))
            try:
                got = receive.recv()
            except EOFError:
                p.join()
                raise RuntimeError(f"a figure-drawing process ended without a result (exit status {p.exitcode})") \
                    from None
            if isinstance(got, BaseException):
                raise got
            written.extend(got)
        if progress is not None:  # (the last figure may have been a worker's)
            progress(done.value, len(tasks))
    finally:
        with signals_held():  # (a second Ctrl-C does not cut this short)
            for p, receive in procs:
                if p.is_alive():
                    p.terminate()
                p.join()
                receive.close()
