"""Catalogue ingests on Dask distributed (the optional extra ``gripdb[dask]``).

:func:`dask_mapper` gives :func:`gripdb.api.ingest_catalogue` a ``mapper`` that computes
each part on a Dask worker -- an existing cluster (``scheduler="tcp://HOST:PORT"``) or a
``LocalCluster`` of worker processes started for the run -- while the results come back and
are written by the calling process only (one short transaction per part: a part is stored
whole or not at all).  A worker that dies has its parts computed again elsewhere (the
scheduler reschedules them; ``retries`` covers other failures of a task), and a re-run
skips what is stored.  Workers read the database (what is stored already, user grippers):
with several machines use PostgreSQL, or a SQLite file every worker reaches.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

from . import api
from .errors import GripdbError, SettingsError

#: what a worker process opened: database URL -> Store, and (URL, plan) -> prepared plan
_WORKER_STORES: dict = {}
_WORKER_PREPS: dict = {}


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise SettingsError("the dask executor needs Dask distributed", field="executor",
                            hint="pip install 'gripdb[dask]'") from None
    return distributed


def compute_part(url: str, plan, path: str):
    """On a worker: one part's computation, for the client to write (never written here)."""
    from .store import open_store

    try:
        store = _WORKER_STORES.get(url)
        if store is None:
            store = _WORKER_STORES[url] = open_store(url, migrate=False)
        key = (url, repr(plan))
        prep = _WORKER_PREPS.get(key)
        if prep is None:
            prep = _WORKER_PREPS[key] = api.prepare(store, plan)
        return api.compute_for(store, prep, path)
    except GripdbError as exc:
        return exc


def dask_mapper(scheduler: str | None = None, workers: int = 2, retries: int = 2,
                allowed_failures: int = 3):
    """A ``mapper`` for :func:`gripdb.api.ingest_catalogue` computing parts on Dask:
    the cluster at ``scheduler`` (``tcp://HOST:PORT``), else a ``LocalCluster`` of
    ``workers`` processes (one thread each) for the run.  A task is retried ``retries``
    times when it raises, and computed again when its worker dies, up to
    ``allowed_failures`` deaths (then the run stops: the part kills its workers)."""
    distributed = _import_distributed()
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise SettingsError(f"a scheduler address is tcp://HOST:PORT, got {scheduler!r}", field="scheduler")
    if not (isinstance(workers, int) and workers >= 1):
        raise SettingsError(f"the number of workers must be >= 1, got {workers}", field="jobs")

    def mapper(url: str, jobs: list) -> Iterator[tuple[int, object]]:
        import dask

        # every task goes to a worker at once ("inf"): with the default queueing a worker
        # waits for the scheduler, which shares this process with the writes, between parts;
        # and glibc's own malloc trimming (Dask's MALLOC_TRIM_THRESHOLD_ makes every large
        # numpy array an mmap: a part computed a third slower)
        with dask.config.set({"distributed.scheduler.allowed-failures": allowed_failures,
                              "distributed.scheduler.worker-saturation": "inf",
                              "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
            cluster = None
            try:
                if scheduler is None:
                    cluster = distributed.LocalCluster(n_workers=min(workers, max(1, len(jobs))),
                                                       threads_per_worker=1, processes=True,
                                                       dashboard_address=":0")  # any free port
                try:
                    client = distributed.Client(cluster if cluster is not None else scheduler,
                                                timeout="30s")
                except OSError as exc:
                    raise SettingsError(f"cannot reach the Dask scheduler {scheduler}: {exc}",
                                        field="scheduler") from None
                with client:
                    stamp = time.time_ns()
                    futures = {client.submit(compute_part, url, plan, path, key=f"gripdb-part-{stamp}-{k}",
                                             retries=retries, pure=False): k
                               for k, (plan, path) in enumerate(jobs)}
                    try:
                        for fut in distributed.as_completed(futures):
                            k = futures[fut]
                            try:
                                got = fut.result()
                            except distributed.KilledWorker:
                                got = GripdbError(f"the part killed {allowed_failures} workers",
                                                  path=jobs[k][1])
                            yield k, got
                            fut.release()
                    finally:
                        client.cancel(list(futures))
            finally:
                if cluster is not None:
                    cluster.close()

    return mapper
