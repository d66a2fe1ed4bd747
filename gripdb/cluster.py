"""Catalogue ingests on Dask distributed (the optional extra ``gripdb[dask]``).

:func:`dask_mapper` gives :func:`gripdb.api.ingest_catalogue` a ``mapper`` that computes
the parts on Dask workers -- an existing cluster (``scheduler="tcp://HOST:PORT"``) or a
``LocalCluster`` of worker processes started for the run -- while the results come back and
are written by the calling process only (one short transaction per part: a part is stored
whole or not at all), as they arrive, while the workers go on computing.  Small parts go
several to a task (:func:`batches`): a task costs the scheduler, the worker and the client
a few milliseconds each, as much as computing a small part.  A worker that dies has its
tasks computed again elsewhere (the scheduler reschedules them; ``retries`` covers other
failures of a task); a batch that killed workers is split into one task per part, so only
the part that kills them fails.  A re-run skips what is stored.  Workers read the database
(what is stored already, user grippers): with several machines use PostgreSQL, or a SQLite
file every worker reaches.
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import replace

from . import api
from .errors import GripdbError, SettingsError

#: what a worker process opened: database URL -> Store, and run -> {(URL, gripper,
#: backend): prepared plan} for the last few runs (a run resolves its grippers anew: a user
#: gripper changed between two runs on a long-lived cluster is not served stale)
_WORKER_STORES: dict = {}
_WORKER_PREPS: OrderedDict = OrderedDict()
_RUNS_KEPT = 4

#: a task holds at most this many parts, and about this many bytes of part files
BATCH_PARTS = 16
BATCH_BYTES = 4 << 20
#: ... and at most 1/TASKS_PER_WORKER of a worker's share of the parts, so the work stays
#: spread evenly to the end
TASKS_PER_WORKER = 8


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise SettingsError("the dask executor needs Dask distributed", field="executor",
                            hint="pip install 'gripdb[dask]'") from None
    return distributed


def _prepared(run: str, url: str, store, plan):
    """The worker's prepared plan for ``plan`` in run ``run``: resolved once per gripper
    and backend of the run, as :func:`gripdb.api.ingest_catalogue` does."""
    preps = _WORKER_PREPS.get(run)
    if preps is None:
        preps = _WORKER_PREPS[run] = {}
        while len(_WORKER_PREPS) > _RUNS_KEPT:
            _WORKER_PREPS.popitem(last=False)
    key = (url, plan.gripper, plan.backend)
    prep = preps.get(key)
    if prep is None:
        prep = preps[key] = api.prepare(store, plan)
    return replace(prep, plan=plan)


def compute_parts(url: str, run: str, batch: list) -> list:
    """On a worker: each ``(k, plan, path)`` of ``batch`` computed, for the client to write
    (never written here): ``[(k, computed part, stored run's report or GripdbError)]``."""
    from .store import open_store

    out = []
    for k, plan, path in batch:
        try:
            store = _WORKER_STORES.get(url)
            if store is None:
                store = _WORKER_STORES[url] = open_store(url, migrate=False)
            got = api.compute_for(store, _prepared(run, url, store, plan), path)
        except GripdbError as exc:
            got = exc
        out.append((k, got))
    return out


def batches(jobs: list, workers: int) -> list[list]:
    """``[(k, plan, path), ...]`` cut into tasks: consecutive parts, at most
    :data:`BATCH_PARTS` and about :data:`BATCH_BYTES` of files per task, and at least
    :data:`TASKS_PER_WORKER` tasks per worker while there are parts enough."""
    cap = max(1, min(BATCH_PARTS, len(jobs) // max(1, workers * TASKS_PER_WORKER)))
    out, cur, size = [], [], 0
    for k, (plan, path) in enumerate(jobs):
        try:
            n = os.path.getsize(path)
        except OSError:
            n = 0
        if cur and (len(cur) >= cap or size + n > BATCH_BYTES):
            out.append(cur)
            cur, size = [], 0
        cur.append((k, plan, path))
        size += n
    if cur:
        out.append(cur)
    return out


def dask_mapper(scheduler: str | None = None, workers: int = 2, retries: int = 2,
                allowed_failures: int = 3):
    """A ``mapper`` for :func:`gripdb.api.ingest_catalogue` computing parts on Dask:
    the cluster at ``scheduler`` (``tcp://HOST:PORT``), else a ``LocalCluster`` of
    ``workers`` processes (one thread each) for the run.  A task is retried ``retries``
    times when it raises, and computed again when its worker dies, up to
    ``allowed_failures`` deaths (then its parts are tried one per task, and a part that
    kills ``allowed_failures`` workers on its own fails alone)."""
    distributed = _import_distributed()
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise SettingsError(f"a scheduler address is tcp://HOST:PORT, got {scheduler!r}", field="scheduler")
    if not (isinstance(workers, int) and workers >= 1):
        raise SettingsError(f"the number of workers must be >= 1, got {workers}", field="jobs")

    def mapper(url: str, jobs: list) -> Iterator[tuple[int, object]]:
        import dask

        # every task goes to a worker at once ("inf"): with the default queueing a worker
        # waits for the scheduler, which shares this process with the writes, between
        # tasks; no glibc malloc trimming (Dask's MALLOC_TRIM_THRESHOLD_ makes every large
        # numpy array an mmap: a part computed a third slower); and no statistical
        # profiler sampling the workers' stacks every 10 ms (nobody reads it here)
        with dask.config.set({"distributed.scheduler.allowed-failures": allowed_failures,
                              "distributed.scheduler.worker-saturation": "inf",
                              "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                              "distributed.worker.profile.enabled": False}):
            cluster = None
            try:
                if scheduler is None:
                    # gripdb is imported as each worker starts, while the others start
                    cluster = distributed.LocalCluster(n_workers=min(workers, max(1, len(jobs))),
                                                       threads_per_worker=1, processes=True,
                                                       dashboard_address=":0",  # any free port
                                                       preload=["gripdb.cluster"])
                try:
                    client = distributed.Client(cluster if cluster is not None else scheduler,
                                                timeout="30s")
                except OSError as exc:
                    raise SettingsError(f"cannot reach the Dask scheduler {scheduler}: {exc}",
                                        field="scheduler") from None
                with client:
                    yield from _run(distributed, client, url, jobs, retries, allowed_failures)
            finally:
                if cluster is not None:
                    cluster.close()

    return mapper


def _run(distributed, client, url: str, jobs: list, retries: int, allowed_failures: int):
    run = f"gripdb-{time.time_ns()}-{os.getpid()}"
    threads = sum(client.nthreads().values()) or 1
    tasks: dict = {}  # future -> its batch
    seq = iter(range(1 << 62))

    def submit(batch: list):
        fut = client.submit(compute_parts, url, run, batch, key=f"{run}-{next(seq)}",
                            retries=retries, pure=False)
        tasks[fut] = batch
        return fut

    # results are fetched by Dask's event loop as tasks end (with_results), not one
    # round trip per part from here
    done = distributed.as_completed([submit(b) for b in batches(jobs, threads)],
                                    with_results=True, raise_errors=False)
    try:
        for fut, got in done:
            batch = tasks.pop(fut)
            failed = fut.status == "error"  # ``got`` is then Dask's (type, value, traceback)
            if failed and not isinstance(fut.exception(), distributed.KilledWorker):
                fut.result()  # a bug, not bad input: raised here, as it was raised
            fut.release()
            if failed and len(batch) > 1:  # which of its parts kills workers? each on its own
                for item in batch:
                    done.add(submit([item]))
                continue
            if failed:
                got = [(batch[0][0], GripdbError(f"the part killed {allowed_failures} workers",
                                                 path=batch[0][2]))]
            yield from got
    finally:
        client.cancel(list(tasks))
