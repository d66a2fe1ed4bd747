"""The worker pools of gripdb.pool: beside_map (items in order, some computed by one forked
helper process); fork_map's are in test_batches.py."""

from __future__ import annotations

import os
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
    """A helper is forked on a runner of one CPU too."""
    monkeypatch.setattr(pool, "cpus", lambda: 2)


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
    # the first start_after items are computed here; no fork for fewer items than that
    assert here[:min(n, start_after)] == list(range(min(n, start_after)))


def test_the_helper_takes_a_share(two_cpus):
    got = list(beside_map(_square_where, range(40), state={k: 0.005 for k in range(5)}))
    pids = {pid for _, pid in got}
    assert len(pids) == 2 and os.getpid() in pids
    helper = (pids - {os.getpid()}).pop()
    assert sum(pid == helper for _, pid in got) >= 5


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


def test_what_the_helper_raises_is_raised_here(two_cpus):
    parent = os.getpid()
    # item 3 is the helper's first (items 0, 1 come before it is forked, 2 is its first)
    for at in (2, 3):
        with pytest.raises(ValueError, match=f"item {at} in the helper"):
            list(beside_map(_raise_on, range(40), state=(parent, at, True)))
    with pytest.raises(ValueError, match="item 0 in the parent"):
        list(beside_map(_raise_on, range(40), state=(parent, 0, False)))  # before any helper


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
    with open(f"/proc/{os.getpid()}/task/{os.getpid()}/children") as fh:
        return {int(p) for p in fh.read().split()}


def test_closing_early_ends_the_helper(two_cpus):
    before = _children()
    it = beside_map(_square_where, range(1000), state={k: 0.002 for k in range(5)})
    for _ in zip(range(30), it, strict=False):
        pass
    assert _children() - before  # the helper is running
    it.close()
    assert _children() - before == set()  # killed and reaped


def test_the_helper_ignores_ctrl_c(two_cpus):
    """Ctrl-C reaches the whole process group: the helper goes on (this process decides),
    so the run ends as this process ends it."""
    parent = os.getpid()

    def interrupt_helper(state, item):
        if item == 10 and os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGINT)
        return item

    assert list(beside_map(interrupt_helper, range(30))) == list(range(30))
