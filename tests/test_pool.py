"""The worker pools of gripdb.pool: beside_map (items in order, some computed by one forked
helper process); fork_map's are in test_batches.py."""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gripdb import pool
from gripdb.pool import beside_map

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="fork")


@pytest.fixture
def two_cpus(monkeypatch):
    """A helper is forked on a runner of one CPU too, and beside the idle thread that a
    Dask test leaves in this process (its offload pool: with it, the helper would never be
    forked; test_no_helper_on_one_cpu_or_beside_another_thread checks that refusal)."""
    monkeypatch.setattr(pool, "cpus", lambda: 2)
    monkeypatch.setattr(pool, "_may_fork", lambda: True)


def _square_where(state, item):
    """``(item², pid)``; ``state``: seconds an item costs, by item (the helper's share
    depends on them)."""
    time.sleep(state.get(item % 5, 0.0))
    return item * item, os.getpid()


@settings(max_examples=15, deadline=None)
@given(n=st.integers(0, 30), costs=st.dictionaries(st.integers(0, 4), st.sampled_from([0.0, 0.002, 0.01])),
       depth=st.integers(1, 4), start_after=st.integers(0, 5))
def test_results_come_in_the_items_order(n, costs, depth, start_after):
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pool, "cpus", lambda: 2)
        got = list(beside_map(_square_where, range(n), state=costs, depth=depth, start_after=start_after))
    assert [v for v, _ in got] == [k * k for k in range(n)]
    here = [k for k, (_, pid) in enumerate(got) if pid == os.getpid()]
    # the first start_after items are computed here
    assert here[:min(n, start_after)] == list(range(min(n, start_after)))


def _slow_here(state, item):
    """``(item, pid)``; an item costs ``state[1]`` seconds in the parent ``state[0]`` and
    nothing in the helper (so the helper is never the one that holds things up)."""
    parent, cost = state
    if os.getpid() == parent:
        time.sleep(cost)
    return item, os.getpid()


def test_the_helper_takes_a_share(two_cpus):
    got = list(beside_map(_slow_here, range(40), state=(os.getpid(), 0.005)))
    assert [k for k, _ in got] == list(range(40))
    pids = {pid for _, pid in got}
    assert len(pids) == 2 and os.getpid() in pids
    helper = (pids - {os.getpid()}).pop()
    # items 2-5 are always given to it (fewer than depth = 4 wait there); the rest as it
    # keeps up, which it does: its items cost nothing
    assert [pid == helper for _, pid in got[2:6]] == [True] * 4
    assert sum(pid == helper for _, pid in got) >= 4


def test_results_wait_behind_a_slow_helper_in_bounded_number(two_cpus):
    """Past 2 × depth results waiting behind the helper's, no more items are read."""
    read = []

    def items():
        for k in range(60):
            read.append(k)
            yield k

    parent = os.getpid()
    it = beside_map(_slow_helper, items(), state=parent, depth=2)
    lag, pids = [], set()
    for k, pid in it:
        lag.append(len(read) - k)
        pids.add(pid)
    assert len(pids) == 2  # the helper took part
    assert max(lag) <= 2 * 2 + 1, max(lag)  # (the item read when the wait begins)


def _slow_helper(parent, item):
    if os.getpid() != parent:
        time.sleep(0.02)
    return item, os.getpid()


def test_a_short_run_forks_nothing(two_cpus):
    assert {pid for _, pid in beside_map(_square_where, range(2), state={})} == {os.getpid()}


def test_no_helper_on_one_cpu_or_beside_another_thread(monkeypatch):
    monkeypatch.setattr(pool, "cpus", lambda: 1)
    assert {pid for _, pid in beside_map(_square_where, range(20), state={})} == {os.getpid()}
    monkeypatch.setattr(pool, "cpus", lambda: 2)
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:  # (forking a process with another thread running can deadlock the child)
        assert {pid for _, pid in beside_map(_square_where, range(20), state={})} == {os.getpid()}
    finally:
        stop.set()
        other.join()


def _raise_on(state, item):
    """Raises at item ``at``: with ``in_helper``, only in the helper (here it is computed)."""
    parent, at, in_helper = state
    if item == at and (not in_helper or os.getpid() != parent):
        raise ValueError(f"item {item} in {'the helper' if os.getpid() != parent else 'the parent'}")
    time.sleep(0.002)
    return item


def test_what_the_helper_raises_is_raised_here_in_its_turn(two_cpus):
    parent = os.getpid()
    for at in (2, 3):  # items 0 and 1 come before the helper is forked; 2 to 5 go to it
        got = []
        with pytest.raises(ValueError, match=f"item {at} in the helper") as err:
            for value in beside_map(_raise_on, range(40), state=(parent, at, True)):
                got.append(value)
        assert got == list(range(at))  # what came before it, all of it
        cause = err.value.__cause__
        assert isinstance(cause, pool.HelperTraceback) and "_raise_on" in str(cause)
    with pytest.raises(ValueError, match="item 0 in the parent"):
        list(beside_map(_raise_on, range(40), state=(parent, 0, False)))  # before any helper


def test_what_this_process_raises_comes_after_the_values_before_it(two_cpus):
    """An item computed here that fails behind one the helper holds: the values before it
    come first, as they would from one process."""
    parent = os.getpid()

    def fails_here_at_7(state, item):
        if os.getpid() != parent:
            time.sleep(0.05)  # (the helper is slow: items wait behind its)
        elif item == 7:
            raise ValueError("item 7 here")
        return item

    got = []
    with pytest.raises(ValueError, match="item 7 here"):  # (item 7 never goes to the helper)
        for value in beside_map(fails_here_at_7, range(40), depth=2, fits=lambda item: item != 7):
            got.append(value)
    assert got == list(range(7))


def _needs_the_parent(state, item):
    """What a layout needing a database read does in the helper."""
    if pool.in_helper() and item % 3 == 0:
        raise pool.ComputeHere(f"item {item}")
    return item, pool.in_helper()


def test_an_item_the_helper_cannot_compute_is_computed_here(two_cpus):
    got = list(beside_map(_needs_the_parent, range(30)))
    assert [k for k, _ in got] == list(range(30))
    assert all(not there for k, there in got if k % 3 == 0)
    assert any(there for _, there in got)


def test_an_item_that_cannot_be_pickled_is_this_processs_error(two_cpus):
    with pytest.raises((TypeError, pickle.PicklingError)):
        list(beside_map(lambda state, item: 1, [threading.Lock() for _ in range(10)]))


def test_before_fork_sees_the_helpers_first_item(two_cpus):
    seen = []
    assert [v for v, _ in beside_map(_square_where, range(10), state={}, before_fork=seen.append)] == \
        [k * k for k in range(10)]
    assert seen == [2]
    with pytest.raises(ValueError, match="depth"):
        list(beside_map(_square_where, range(3), state={}, depth=0))


def _kill_helper_at(state, item):
    """Kills the helper (not this process) when it is given ``state``."""
    parent, at = state
    if item == at and os.getpid() != parent:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.002)
    return item, os.getpid()


def test_what_a_dead_helper_held_is_computed_here(two_cpus):
    got = list(beside_map(_kill_helper_at, range(40), state=(os.getpid(), 5), depth=4))
    assert [k for k, _ in got] == list(range(40))
    assert got[5][1] == os.getpid()


def _children() -> set[int]:
    path = f"/proc/{os.getpid()}/task/{os.getpid()}/children"
    if not os.path.exists(path):
        pytest.skip("the kernel does not list a process's children (CONFIG_PROC_CHILDREN)")
    with open(path) as fh:
        return {int(p) for p in fh.read().split()}


def test_closing_early_ends_the_helper(two_cpus):
    before = _children()
    it = beside_map(_square_where, range(1000), state={k: 0.002 for k in range(5)})
    for _ in zip(range(30), it, strict=False):
        pass
    assert _children() - before  # the helper is running
    it.close()
    assert _children() - before == set()  # killed and reaped


def test_no_helper_to_be_had_computes_everything_here(two_cpus, monkeypatch):
    """A fork or a thread that cannot be started: no helper, every item here, no process
    left behind."""
    import multiprocessing.context

    def no_thread(self):
        raise RuntimeError("can't start new thread")

    for target, name, fake in ((threading.Thread, "start", no_thread),
                               (multiprocessing.context.ForkProcess, "_Popen",
                                staticmethod(lambda p: (_ for _ in ()).throw(OSError(11, "fork failed"))))):
        before = _children()
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(target, name, fake)
            got = list(beside_map(_square_where, range(20), state={}))
        assert {pid for _, pid in got} == {os.getpid()} and [v for v, _ in got] == [k * k for k in range(20)]
        assert _children() - before == set()


def test_a_stuck_helper_is_killed_and_its_items_computed_here(two_cpus):
    parent = os.getpid()

    def stuck_at_3(state, item):
        if item == 3 and os.getpid() != parent:
            time.sleep(60)
        return item, os.getpid()

    got = list(beside_map(stuck_at_3, range(12), timeout=0.5))
    assert [k for k, _ in got] == list(range(12)) and got[3][1] == parent


def test_the_helper_ignores_ctrl_c(two_cpus):
    """Ctrl-C reaches the whole process group: the helper goes on (this process decides),
    so the run ends as this process ends it."""
    parent = os.getpid()

    def interrupt_helper(state, item):
        if os.getpid() == parent:
            time.sleep(0.01)  # (so that the helper gets item 10: it keeps up)
        elif item in (2, 10):
            os.kill(os.getpid(), signal.SIGINT)
        return item, os.getpid()

    got = list(beside_map(interrupt_helper, range(30)))
    assert [k for k, _ in got] == list(range(30))
    assert got[2][1] != parent  # the helper's first item: it took the signal and went on
