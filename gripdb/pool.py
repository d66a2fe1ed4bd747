"""One worker pool for everything gripdb spreads over processes (a part's face pairs, whole
parts of a batch).

Workers are *forked*: they inherit what the parent holds (the part's geometry, the
registry, the store's settings, the items themselves) instead of having them pickled; each
is sent the index of its next item and only the result travels back.  A worker dies with
the process that started it (Linux ``PR_SET_PDEATHSIG``), so a killed ingest leaves none
behind holding its output pipes.  Closing the generator early stops the workers.

Hand-written over :mod:`multiprocessing` primitives rather than
``concurrent.futures.ProcessPoolExecutor``: when a worker of that pool dies, every pending
item fails with ``BrokenProcessPool`` and the pool cannot say which item killed it; here
each worker holds one item at a time, so a dead worker names its item, which is retried
once in a fresh worker (``retries``) and then reported as
:class:`~gripdb.errors.WorkerLost` while the other items go on.
"""

from __future__ import annotations

import os
import signal
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .errors import WorkerLost

#: what the workers of the running pool read (set before the fork, cleared after)
_SHARED: dict[str, Any] = {}


def _describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


def _worker(conn, parent: int, setup: Callable[[Any], None] | None) -> None:
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: workers end when their pipe closes
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    if setup is not None:
        setup(_SHARED["state"])
    fn, state, items = _SHARED["fn"], _SHARED["state"], _SHARED["items"]
    while True:
        try:
            i = conn.recv()
        except EOFError:
            return
        if i is None:
            return
        try:
            msg = (i, True, fn(state, items[i]))
        except BaseException as exc:  # sent back and raised in the parent, as it was
            msg = (i, False, exc)
        try:
            conn.send(msg)
        except Exception as exc:  # an unpicklable result or exception
            conn.send((i, False, RuntimeError(f"{type(exc).__name__}: {exc}")))


def fork_map(fn: Callable[[Any, Any], Any], items: Iterable, jobs: int, *, state: Any = None,
             setup: Callable[[Any], None] | None = None, retries: int = 1
             ) -> Iterator[tuple[Any, Any]]:
    """``fn(state, item)`` for every item over ``jobs`` forked processes; yields
    ``(item, result)`` as each one completes (not in order).  ``setup(state)`` runs once in
    each worker first (e.g. to drop database connections inherited from the parent).
    Exceptions ``fn`` raises are raised here as they are; ``fn`` should return expected
    errors rather than raise them when the other items must go on.  An item whose worker
    dies is given to a fresh worker up to ``retries`` more times; after that its result is
    a :class:`~gripdb.errors.WorkerLost` (yielded, not raised: the others go on)."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    items = list(items)
    if not items:
        return
    ctx = mp.get_context("fork")
    _SHARED.update(fn=fn, state=state, items=items)
    todo = deque(range(len(items)))
    deaths = [0] * len(items)
    workers: dict[Any, list] = {}  # connection -> [process, index or None]

    def start() -> None:
        mine, theirs = ctx.Pipe()
        proc = ctx.Process(target=_worker, args=(theirs, os.getpid(), setup), daemon=True)
        proc.start()
        theirs.close()
        workers[mine] = [proc, None]

    def feed(conn) -> None:
        w = workers[conn]
        if todo:
            w[1] = todo.popleft()
            conn.send(w[1])
        else:
            w[1] = None

    try:
        for _ in range(max(1, min(jobs, len(items)))):
            start()
        for conn in list(workers):
            feed(conn)
        while any(w[1] is not None for w in workers.values()):
            busy = {c: w for c, w in workers.items() if w[1] is not None}
            ready = wait(list(busy) + [w[0].sentinel for w in busy.values()])
            for conn, (proc, i) in busy.items():
                if conn in ready or proc.sentinel in ready:
                    try:
                        got = conn.recv() if conn.poll() else None
                    except Exception:  # closed, or a message cut off by the worker's death
                        got = None
                    if got is not None:
                        j, ok, value = got
                        feed(conn)
                        if not ok:
                            raise value
                        yield items[j], value
                        continue
                    # the worker died holding item i
                    proc.join()
                    conn.close()
                    del workers[conn]
                    deaths[i] += 1
                    if deaths[i] <= retries:
                        todo.appendleft(i)
                    else:
                        yield items[i], WorkerLost(
                            f"the worker computing it was {_describe_exit(proc.exitcode)}, "
                            f"{deaths[i]} times", hint="out of memory? see the system log")
                    if todo:
                        start()
                        feed(list(workers)[-1])
    finally:
        for conn in workers:
            try:
                conn.send(None)
            except OSError:
                pass
        for conn, (proc, i) in workers.items():
            if i is not None:  # closed early: do not wait for unfinished work
                proc.kill()
            proc.join()
            conn.close()
        _SHARED.clear()
