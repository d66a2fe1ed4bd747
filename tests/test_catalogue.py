"""Catalogue input without Dask: the seeded synthetic catalogue, manifests (and their
errors, one line), folders and patterns as ingest inputs, and a manifest's items over
forked processes storing what one process stores."""

from __future__ import annotations

import importlib.util
import json

import pytest
import sqlalchemy as sa
from click.testing import CliRunner
from conftest import ROOT, SAMPLES

from gripdb import api
from gripdb.cli import cli
from gripdb.errors import InputError


def _catalogue_module():
    spec = importlib.util.spec_from_file_location("gripdb_bench_catalogue", ROOT / "bench" / "catalogue.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    return _catalogue_module().make_catalogue(tmp_path_factory.mktemp("cat"), 4, seed=1,
                                              grippers=("jaw-20x30", "soft-20x40"))


def test_the_catalogue_is_seeded_watertight_and_of_every_family(tmp_path, catalogue):
    import trimesh

    again = _catalogue_module().make_catalogue(tmp_path, 4, seed=1, grippers=("jaw-20x30", "soft-20x40"))
    assert again.read_text() == catalogue.read_text()
    names = [it.name for it in api.read_manifest(str(catalogue))]
    assert {n.split("-")[0] for n in names} == {"bracket", "plate", "profile", "housing"}
    for it in api.read_manifest(str(catalogue))[::2]:
        with open(it.path, "rb") as fh:
            assert (tmp_path / (it.name + ".stl")).read_bytes() == fh.read()
        mesh = trimesh.load(it.path)
        assert mesh.is_watertight and mesh.volume > 0 and max(mesh.extents) <= 160


def test_manifest_items_and_their_errors(tmp_path, catalogue):
    items = api.read_manifest(str(catalogue))
    assert len(items) == 8 and items[0].gripper == "jaw-20x30" and items[1].gripper == "soft-20x40"
    assert items[0].path.startswith(str(catalogue.parent)) and items[0].units == "mm"
    bad = {
        "nothing.csv": "",
        "header.csv": "file,name\na.stl,a\n",
        "twice.csv": "path,name\na.stl,x\nb.stl,x\n",
        "nopath.csv": "path,name\n,x\n",
        "extra.csv": "path,name\na.stl,x,y\n",
    }
    for fname, text in bad.items():
        (tmp_path / fname).write_text(text)
        with pytest.raises(InputError) as exc:
            api.read_manifest(str(tmp_path / fname))
        assert exc.value.path == str(tmp_path / fname)
    res = CliRunner().invoke(cli, ["--db", str(tmp_path / "x.sqlite"), "ingest", "--manifest",
                                   str(tmp_path / "twice.csv"), "-g", "jaw-20x30"])
    assert res.exit_code == 3 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "line 3" in res.stderr


def test_folders_and_patterns_are_their_files(tmp_path):
    r = CliRunner()
    db = str(tmp_path / "f.sqlite")
    res = r.invoke(cli, ["--db", db, "-q", "ingest", str(SAMPLES), "-g", "jaw-20x30", "-j", "1",
                         "--format", "json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    names = [p["part"] for p in json.loads(res.stdout)["parts"]]
    assert names == ["jaw_20x30", "object_1", "object_2", "object_3"]
    res = r.invoke(cli, ["--db", db, "-q", "ingest", str(SAMPLES / "object_*.stl"), "-g", "jaw-20x30",
                         "--format", "json"], catch_exceptions=False)
    assert [p["status"] for p in json.loads(res.stdout)["parts"]] == ["already stored"] * 3
    for arg in (str(tmp_path / "none-*.stl"), str(tmp_path)):
        res = r.invoke(cli, ["--db", db, "ingest", arg, "-g", "jaw-20x30"])
        assert res.exit_code == 3 and len(res.stderr.strip().splitlines()) == 1, res.stderr


def test_a_manifest_over_processes_stores_what_one_process_stores(tmp_path, catalogue):
    def grasps(url):
        e = sa.create_engine(url)
        with e.connect() as c:
            rows = sorted(tuple(r) for r in c.exec_driver_sql(
                "SELECT p.name, gr.name, g.pair_idx, g.reversed, g.x, g.y, g.angle_deg, g.overlap_a, "
                "g.overlap_b FROM grasps g JOIN runs r ON g.run_id = r.id JOIN grippers gr ON "
                "r.gripper_id = gr.id JOIN analyses a ON r.analysis_id = a.id JOIN parts p ON a.part_id = p.id"))
        e.dispose()
        return rows

    urls = []
    for jobs in ("1", "2"):
        url = f"sqlite:///{tmp_path / f'j{jobs}.sqlite'}"
        # a user's gripper, from the database, beside a built-in one
        res = CliRunner().invoke(cli, ["--db", url, "gripper", "add", "soft-20x40", "--rect", "20x40",
                                       "--opening", "0..85"], catch_exceptions=False)
        assert res.exit_code == 0, res.output
        res = CliRunner().invoke(cli, ["--db", url, "-q", "ingest", "--manifest", str(catalogue), "-j", jobs,
                                       "--format", "json"], catch_exceptions=False)
        assert res.exit_code == 0, res.output
        assert len(json.loads(res.stdout)["parts"]) == 8
        urls.append(url)
    one, two = grasps(urls[0]), grasps(urls[1])
    assert one == two and {g[1] for g in one} == {"jaw-20x30", "soft-20x40"}
