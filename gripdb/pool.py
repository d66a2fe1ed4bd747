"""One worker pool for everything gripdb spreads over processes (a part's face pairs, whole
parts of a batch).

Workers are *forked*: they inherit what the parent holds (the part's geometry, the
registry, the store's settings) instead of having it pickled, and only each item's result
travels back.  A worker dies with the process that started it (Linux ``PR_SET_PDEATHSIG``),
so a killed ingest leaves none behind holding its output pipes.  Closing the generator early
cancels what has not started.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterable, Iterator
from typing import Any

#: what the workers of the running pool read (set before the fork, cleared after)
_SHARED: dict[str, Any] = {}


def _init(parent: int, setup: Callable[[Any], None] | None) -> None:
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: workers end when their queue closes
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    if setup is not None:
        setup(_SHARED["state"])


def _call(item):
    return _SHARED["fn"](_SHARED["state"], item)


def fork_map(fn: Callable[[Any, Any], Any], items: Iterable, jobs: int, *, state: Any = None,
             setup: Callable[[Any], None] | None = None) -> Iterator[tuple[Any, Any]]:
    """``fn(state, item)`` for every item over ``jobs`` forked processes; yields
    ``(item, result)`` as each one completes (not in order).  ``setup(state)`` runs once in
    each worker first (e.g. to drop database connections inherited from the parent).
    Exceptions ``fn`` raises come back as they are; ``fn`` should return expected errors
    rather than raise them when the other items must go on."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    items = list(items)
    _SHARED.update(fn=fn, state=state)
    ex = ProcessPoolExecutor(max_workers=max(1, min(jobs, len(items))),
                             mp_context=mp.get_context("fork"),
                             initializer=_init, initargs=(os.getpid(), setup))
    try:
        futures = {ex.submit(_call, item): item for item in items}
        for f in as_completed(futures):
            yield futures[f], f.result()
    finally:
        ex.shutdown(wait=True, cancel_futures=True)
        _SHARED.clear()
