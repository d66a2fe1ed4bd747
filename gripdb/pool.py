"""One worker pool for everything gripdb spreads over processes (a part's face pairs, whole
parts of a batch).

Workers are *forked*: they inherit what the parent holds (the part's geometry, the
registry, the store's settings, the items themselves) instead of having them pickled; each
is sent the index of its next item and only the result travels back.  A worker dies with
the process that started it (Linux ``PR_SET_PDEATHSIG``), so a killed ingest leaves none
behind holding its output pipes.  Closing the generator early stops the workers.

:func:`beside_map` is the other shape: items that arrive one by one (a large answer's
blocks of rows), each computed either here or by one forked helper process, and yielded
in their order.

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


def cpus() -> int:
    """The CPUs this process may run on (its affinity, not the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


def _die_with(parent: int) -> None:
    """Make this forked process die with ``parent`` (Linux ``PR_SET_PDEATHSIG``)."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: workers end when their pipe closes
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _send_result(conn, msg: tuple) -> None:
    """Send a worker's ``(i, ok, value, ...)`` to its parent; a result or exception that
    cannot be pickled goes as a RuntimeError saying so (pickling comes before any byte is
    written).  OSError (the parent is gone) is raised."""
    try:
        conn.send(msg)
    except OSError:
        raise
    except Exception as exc:  # an unpicklable result or exception
        conn.send((msg[0], False, RuntimeError(f"{type(exc).__name__}: {exc}"), *msg[3:]))


def _worker(conn, parent: int, setup: Callable[[Any], None] | None) -> None:
    _die_with(parent)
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
        _send_result(conn, msg)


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


#: an entry of beside_map: waiting for the helper, done, to be computed here, failed
_WAIT, _DONE, _HERE, _FAILED = range(4)

#: true in beside_map's helper process
_IN_HELPER = False


class HelperTraceback(Exception):
    """The traceback of an exception raised in :func:`beside_map`'s helper process (the
    exception's ``__cause__``, as ``concurrent.futures`` gives a worker's)."""

    def __str__(self) -> str:
        return f"\n\n(in gripdb's helper process)\n{self.args[0]}"


class ComputeHere(Exception):
    """Raised by a :func:`beside_map` function in the helper process (see
    :func:`in_helper`): that item is computed by the calling process instead -- it needs
    what only that process may do, such as a database read."""


def in_helper() -> bool:
    """Whether this is :func:`beside_map`'s helper process."""
    return _IN_HELPER


def beside_map(fn: Callable[[Any, Any], Any], items: Iterable, *, state: Any = None,
               start_after: int = 2, depth: int = 4, before_fork: Callable[[Any], None] | None = None,
               fits: Callable[[Any], bool] | None = None, timeout: float = 60.0) -> Iterator[Any]:
    """``fn(state, item)`` of every item, yielded in the items' order, with one forked
    helper process beside this one once more than ``start_after`` items have come (a
    short run never forks): an item goes to the helper while fewer than ``depth`` wait
    there, else it is computed here -- so the work shares itself out whatever the items
    cost to make here (a database read) and to compute.  At most ``2 * depth`` results
    wait to be yielded: past that this waits for the helper.

    The helper inherits ``fn`` and ``state`` (``before_fork(item)`` runs just before it
    is forked, with the item it is to get first: to read what it will need; only items
    ``fits(item)`` says it can compute go to it).  It must not use what cannot cross a
    fork, such as a database connection: an item ``fn`` raises :class:`ComputeHere` for
    there is computed here.  Items and results are pickled
    through pipes.  The helper ignores Ctrl-C (this process handles it) and dies with this
    process.  If it dies, or gives no result for ``timeout`` seconds (then it is killed),
    the items it held are computed here.  An exception ``fn`` raises, there or here, is
    raised when its item's turn comes, after every value before it (one raised there has
    the helper's traceback as its cause).  There is no helper
    off Linux, beside another Python thread (forking then can deadlock the child), on one
    CPU, or when one cannot be started: everything is computed here."""
    if depth < 1:
        raise ValueError(f"depth must be >= 1, got {depth}")
    pending: deque[list] = deque()  # [item, value, _WAIT/_DONE/_HERE/_FAILED], in order
    helper: _Helper | None = None
    tried = False
    try:
        for n, item in enumerate(items):
            if not tried and n >= start_after:
                tried = True  # (asked once)
                if _may_fork():
                    if before_fork is not None:
                        before_fork(item)
                    helper = _Helper.started(fn, state, timeout)
            if helper is not None and helper.alive and helper.waiting < depth \
                    and (fits is None or fits(item)):
                entry = [item, None, _WAIT]
                helper.submit(entry)
            else:
                entry = _here(fn, state, item)
            pending.append(entry)
            yield from _ready(pending, helper, fn, state, block=False)
            while len(pending) >= 2 * depth:  # results here wait behind the helper's
                yield from _ready(pending, helper, fn, state, block=True)
        while pending:
            yield from _ready(pending, helper, fn, state, block=True)
    finally:
        if helper is not None:
            helper.close()


def _here(fn, state, item) -> list:
    """The entry of ``item`` computed here: done, or failed with what ``fn`` raised."""
    try:
        return [item, fn(state, item), _DONE]
    except Exception as exc:  # raised in its turn (Ctrl-C and the like at once)
        return [item, exc, _FAILED]


def _ready(pending: deque, helper: _Helper | None, fn, state, block: bool) -> list:
    """The values at the head of ``pending`` that are done, taken off it, after taking in
    the helper's results (with ``block``, waiting for its next one if the head waits for
    it); an item to be computed here is computed when it comes to the head, and a failed
    one raises its exception then -- each only once the values before it are given."""
    if helper is not None and helper.waiting:
        helper.collect(block and pending[0][2] == _WAIT)
    out = []
    while pending:
        if pending[0][2] == _HERE:
            if out:
                break
            pending[0][:] = _here(fn, state, pending[0][0])
        item, value, status = pending[0]
        if status == _WAIT:
            break
        if status == _FAILED:
            if out:
                break
            pending.popleft()
            raise value
        pending.popleft()
        out.append(value)
    return out


def _may_fork() -> bool:
    import sys
    import threading

    # (Linux: the helper dies with this process, PR_SET_PDEATHSIG; macOS forks unsafely
    # once system frameworks are loaded, which is why Python spawns there)
    return sys.platform == "linux" and threading.active_count() == 1 and cpus() > 1


def _widen(conn) -> None:
    """A pipe's buffer as large as Linux lets a user make it (1 MiB by default, 64 KiB
    without this): a large message then takes a few writes, not dozens -- each of which,
    from a thread, waits for the GIL."""
    try:
        import fcntl

        with open("/proc/sys/fs/pipe-max-size") as f:
            size = int(f.read())
        fcntl.fcntl(conn.fileno(), 1031, size)  # F_SETPIPE_SZ
    except (OSError, ValueError, AttributeError):
        pass


def _helper(rconn, wconn, parent: int, parents_ends: tuple) -> None:
    """:func:`beside_map`'s helper: items in, results out, each side on its own thread
    (this one computes the next item while a result is still on its way)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    global _IN_HELPER
    _IN_HELPER = True
    for end in parents_ends:  # so that its death is this one's end of file or broken pipe
        end.close()
    import queue
    import threading
    import traceback

    _die_with(parent)
    _widen(wconn)
    fn, state = _SHARED["beside"]
    done: queue.Queue = queue.Queue()

    def send() -> None:
        while (out := done.get()) is not None:
            try:
                _send_result(wconn, out)
            except OSError:  # the parent is gone
                return

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    while True:
        try:
            msg = rconn.recv()
        except (EOFError, OSError):
            break
        if msg is None:
            break
        seq, item = msg
        try:
            out = (seq, True, fn(state, item), None)
        except BaseException as exc:  # sent back and raised in the parent
            out = (seq, False, exc, traceback.format_exc())
        done.put(out)
    done.put(None)
    sender.join()


class _Helper:
    """:func:`beside_map`'s helper process.  Items go to it from a thread of this process
    (pickled here first, so that an item that cannot be is this process's error) and its
    results come back from a thread of its own, so that neither side's work waits on a
    full pipe: this process reads results whenever it looks (:meth:`collect`), the helper
    computes its next item while its last result is still on the way, and only the two
    threads wait to send.  (A result larger than the pipe holds would otherwise stop the
    helper until this process looked.)"""

    def __init__(self, timeout: float):
        import queue

        self._proc = self._thread = None
        self._to = self._from = None
        self.timeout = timeout
        self._held: dict[int, list] = {}  # sequence number -> entry, sent and not back
        self._seq = 0
        self.alive = True
        self._queue: queue.Queue = queue.Queue()

    def _start(self, fn, state) -> None:
        import multiprocessing as mp
        import threading

        ctx = mp.get_context("fork")
        to_r = from_w = None
        _SHARED["beside"] = (fn, state)
        try:
            to_r, self._to = ctx.Pipe(duplex=False)
            self._from, from_w = ctx.Pipe(duplex=False)
            self._proc = ctx.Process(target=_helper, args=(to_r, from_w, os.getpid(), (self._to, self._from)),
                                     daemon=True)
            self._proc.start()
        finally:
            del _SHARED["beside"]
            for end in (to_r, from_w):  # (the helper's ends: its own copies are open there)
                if end is not None:
                    end.close()
        _widen(self._to)
        self._thread = threading.Thread(target=self._send, name="gripdb-beside", daemon=True)
        self._thread.start()

    @classmethod
    def started(cls, fn, state, timeout: float) -> _Helper | None:
        """A running helper, or None when one cannot be started (no process or thread to
        be had, or this is a daemonic process, which may have no children)."""
        helper = cls(timeout)
        try:
            helper._start(fn, state)
        except (OSError, RuntimeError, AssertionError):
            helper.close()
            return None
        except BaseException:  # Ctrl-C while it started: nothing is left behind
            helper.close()
            raise
        return helper

    @property
    def waiting(self) -> int:
        return len(self._held)

    def _send(self) -> None:
        while True:
            buf = self._queue.get()
            try:
                if buf is None:
                    self._to.send(None)  # the end
                    return
                self._to.send_bytes(buf)
            except (OSError, ValueError):  # the helper died (its end closed): collect sees it
                return

    def submit(self, entry: list) -> None:
        from multiprocessing.reduction import ForkingPickler

        buf = ForkingPickler.dumps((self._seq, entry[0]))  # what Connection.send pickles
        self._held[self._seq] = entry
        self._queue.put(buf)
        self._seq += 1

    def collect(self, block: bool) -> None:
        """Take in the results that have come (with ``block``, wait for one, or for the
        helper's death or ``timeout``: then :attr:`alive` is false and what it held is
        to be computed here)."""
        from multiprocessing.connection import wait

        while self._held:
            if not self._from.poll():
                if not block:
                    return
                if not wait([self._from, self._proc.sentinel], self.timeout):
                    self._proc.kill()  # stuck: what it held is computed here
                    self._died()
                    return
                if not self._from.poll():
                    self._died()
                    return
            try:
                seq, ok, value, trace = self._from.recv()
            except (EOFError, OSError):
                self._died()
                return
            entry = self._held.pop(seq)
            if ok:
                entry[1:] = [value, _DONE]
            elif isinstance(value, ComputeHere):
                entry[1:] = [None, _HERE]
            else:
                if trace:
                    value.__cause__ = HelperTraceback(trace.rstrip())
                entry[1:] = [value, _FAILED]
            block = False

    def _died(self) -> None:
        """The helper is gone: what it held is computed here."""
        self.alive = False
        self._proc.join()
        for entry in self._held.values():
            entry[1:] = [None, _HERE]
        self._held.clear()

    def close(self) -> None:
        sending = self._thread is not None and self._thread.ident is not None  # (it started)
        if sending:
            self._queue.put(None)  # the end, after what is queued
        if self._proc is not None and self._proc.pid is not None:
            if self._held or not self.alive or not sending:  # ended early, dead, or never fed
                self._proc.kill()
            self._proc.join(timeout=5)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join()
        if sending:
            self._thread.join(timeout=5)
        for end in (self._to, self._from):
            if end is not None:
                end.close()
