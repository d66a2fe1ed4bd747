"""Catalogue ingests on Dask (gripdb.cluster; skipped without ``gripdb[dask]``): a
LocalCluster stores exactly the grasps of one process, a re-run skips what is stored, and a
worker killed mid-run has its parts computed elsewhere, each stored once and whole."""

from __future__ import annotations

import importlib.util
import os
import signal

import pytest
import sqlalchemy as sa
from click.testing import CliRunner

from gripdb import api
from gripdb.cli import cli
from gripdb.settings import IngestPlan
from gripdb.store import open_store

distributed = pytest.importorskip("distributed")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _catalogue_module():
    spec = importlib.util.spec_from_file_location("gripdb_bench_catalogue",
                                                  os.path.join(ROOT, "bench", "catalogue.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    """6 seeded catalogue parts (every family) and their manifest."""
    return _catalogue_module().make_catalogue(tmp_path_factory.mktemp("catalogue"), 6, seed=3)


def stored(url: str) -> tuple[dict, list]:
    """Runs per part name, and every grasp as (part, pair, side, x, y, angle, overlaps,
    width, collision), sorted: what two ingests must agree on."""
    e = sa.create_engine(url)
    with e.connect() as c:
        runs = dict(c.exec_driver_sql(
            "SELECT p.name, count(*) FROM runs r JOIN analyses a ON r.analysis_id = a.id "
            "JOIN parts p ON a.part_id = p.id GROUP BY p.name").all())
        grasps = sorted(tuple(r) for r in c.exec_driver_sql(
            "SELECT p.name, g.pair_idx, g.reversed, g.x, g.y, g.angle_deg, g.overlap_a, g.overlap_b, "
            "g.width, g.collision FROM grasps g JOIN runs r ON g.run_id = r.id "
            "JOIN analyses a ON r.analysis_id = a.id JOIN parts p ON a.part_id = p.id").all())
    e.dispose()
    return runs, grasps


@pytest.fixture(scope="module")
def one_process(catalogue, tmp_path_factory):
    """The catalogue ingested by one process, as the reference."""
    url = f"sqlite:///{tmp_path_factory.mktemp('ref') / 'ref.sqlite'}"
    res = CliRunner().invoke(cli, ["--db", url, "-q", "ingest", "--manifest", str(catalogue), "-j", "1"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return stored(url)



def assert_stored_once_and_whole(out, items, url, one_process) -> None:
    """Every item reported, every part stored once, and whole: exactly the grasps of one
    process."""
    assert [type(got).__name__ for _, _, got in out] == ["IngestReport"] * len(items)
    assert sorted(k for k, _, _ in out) == list(range(len(items)))
    runs, grasps = stored(url)
    assert runs == {it.name: 1 for it in items}  # every part once
    assert grasps == one_process[1]  # whole: exactly the grasps of one process

def test_a_local_cluster_stores_the_grasps_of_one_process(catalogue, one_process, any_db):
    r = CliRunner()
    args = ["--db", any_db, "-q", "ingest", "--manifest", str(catalogue), "--executor", "dask", "-j", "2",
            "--format", "json"]
    res = r.invoke(cli, args, catch_exceptions=False)
    assert res.exit_code == 0, res.output
    runs, grasps = stored(any_db)
    assert runs == one_process[0] and set(runs.values()) == {1}
    assert grasps == one_process[1] and len(grasps) > 1000
    # resumable: a re-run computes nothing and stores nothing more
    res = r.invoke(cli, args, catch_exceptions=False)
    assert res.exit_code == 0, res.output
    import json

    assert {p["status"] for p in json.loads(res.stdout)["parts"]} == {"already stored"}
    assert stored(any_db) == (runs, grasps)



def kill_the_first_busy_worker(cluster) -> list[int]:
    """SIGKILL the worker a task is first sent to, as the scheduler sends it (a scheduler
    plugin: the kill does not wait on this process's progress callbacks, which on a loaded
    machine could come when every task was done); the killed worker's pid, once it is."""
    from distributed.diagnostics.plugin import SchedulerPlugin

    killed: list[int] = []
    scheduler = cluster.scheduler

    class KillFirstBusy(SchedulerPlugin):
        def transition(self, key, start, finish, *args, **kwargs):
            if killed or finish != "processing":
                return
            ws = scheduler.tasks[key].processing_on
            for nanny in cluster.workers.values():
                if ws is not None and nanny.worker_address == ws.address and not killed:
                    pid = nanny.process.process.pid
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)  # (after the kill: a kill that raised is no kill)

    scheduler.add_plugin(KillFirstBusy(), name="kill-first-busy")
    return killed


def test_a_killed_worker_has_its_parts_computed_elsewhere(catalogue, one_process, tmp_path):
    from gripdb.cluster import dask_mapper

    url = f"sqlite:///{tmp_path / 'killed.sqlite'}"
    items = api.read_manifest(str(catalogue))
    plan = IngestPlan(gripper="jaw-20x30", jobs=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        mapper = dask_mapper(cluster.scheduler_address)
        killed = kill_the_first_busy_worker(cluster)
        with open_store(url) as store:
            out = list(api.ingest_catalogue(store, items, plan, mapper=mapper))
    assert killed
    assert_stored_once_and_whole(out, items, url, one_process)


def test_batches_are_consecutive_bounded_and_spread(catalogue, tmp_path):
    from gripdb import cluster

    items = api.read_manifest(str(catalogue))
    jobs = [(IngestPlan(gripper="jaw-20x30"), it.path) for it in items] * 70  # 420 parts
    got = cluster.batches(jobs, workers=2)
    assert [k for b in got for k, _, _ in b] == list(range(len(jobs)))  # each once, in order
    assert max(map(len, got)) == cluster.BATCH_PARTS and len(got) >= 2 * cluster.TASKS_PER_WORKER
    assert [len(b) for b in cluster.batches(jobs[:20], workers=2)] == [1] * 20  # few: one a task
    big = tmp_path / "big.stl"
    big.write_bytes(b"\0" * (cluster.BATCH_BYTES // 2 + 1))
    heavy = [(IngestPlan(gripper="jaw-20x30"), str(big))] * 240
    assert {len(b) for b in cluster.batches(heavy, workers=2)} == {1}  # large files: one a task


def test_a_worker_killed_with_a_batch_has_each_of_its_parts_computed_alone(
        catalogue, one_process, tmp_path, monkeypatch):
    """With ``allowed-failures`` 0 the first death marks the killed worker's tasks bad: each
    batch of them is then split into one task per part, and the run still stores every part
    once and whole (were a batch failed instead, its parts would be errors)."""
    import dask

    from gripdb import cluster as gc

    monkeypatch.setattr(gc, "TASKS_PER_WORKER", 1)
    monkeypatch.setattr(gc, "BATCH_PARTS", 2)  # 6 parts: 3 tasks of 2
    url = f"sqlite:///{tmp_path / 'killed.sqlite'}"
    items = api.read_manifest(str(catalogue))
    plan = IngestPlan(gripper="jaw-20x30", jobs=1)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0,
                          "distributed.scheduler.worker-saturation": "inf"}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=":0") as cluster:
        mapper = gc.dask_mapper(cluster.scheduler_address)
        killed = kill_the_first_busy_worker(cluster)
        with open_store(url) as store:
            out = list(api.ingest_catalogue(store, items, plan, mapper=mapper))
    assert killed
    assert_stored_once_and_whole(out, items, url, one_process)


def test_dask_settings_are_one_line_errors(catalogue, tmp_path):
    r = CliRunner()
    res = r.invoke(cli, ["--db", str(tmp_path / "x.sqlite"), "ingest", "--manifest", str(catalogue),
                         "--scheduler", "localhost:1"])
    assert res.exit_code == 2 and res.stderr.strip().startswith("error: --scheduler:"), res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
