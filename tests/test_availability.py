"""A stage is listed as available only if it works; known causes never print "internal error"."""

import json
import types

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES

from gripdb.cli import cli
from gripdb.clipping import base
from gripdb.clipping.base import ClippingBackend
from gripdb.clipping.manifold import ManifoldBackend, cross_section
from gripdb.plugins import get_registry, reset_registry


class _Moved(ClippingBackend):
    """A backend whose library's API moved: importing works, the first call fails."""

    name = "moved"
    requires = ("numpy",)

    def overlap_areas(self, region, jaw, placements):
        raise AttributeError("module 'lib' has no attribute 'FillRule'")


class _Wrong(ClippingBackend):
    name = "wrong"

    def overlap_areas(self, region, jaw, placements):
        return np.full(len(placements), 1.0)


def test_the_probe_catches_a_failing_or_wrong_backend():
    moved = _Moved()
    reason = moved.unavailable_reason()
    assert reason.startswith("its check call failed (numpy ") and "FillRule" in reason
    assert moved.unavailable_reason() is reason  # computed once per backend object
    assert "not [12.0, 4.0, 0.0]" in _Wrong().unavailable_reason()


@pytest.mark.parametrize("name", ["fast", "vatti", "manifold", "weiler-atherton", "triangles"])
def test_every_exact_builtin_passes_its_probe(name):
    be = get_registry().get("backend", name)
    assert be.unavailable_reason() is None


def test_manifold_on_both_apis(monkeypatch):
    """3.x takes FillRule.NonZero, 4.x has no FillRule and fills Positive: same areas."""
    import manifold3d

    rings = [np.array([[0.0, 0], [10, 0], [10, 10], [0, 10]]), np.array([[4.0, 4], [4, 6], [6, 6], [6, 4]])]
    calls = []

    class CS:
        def __init__(self, contours, *rule):
            calls.append(rule)
            self.cs = manifold3d.CrossSection(contours)

    fake3 = types.SimpleNamespace(CrossSection=CS, FillRule=types.SimpleNamespace(NonZero="nz"))
    fake4 = types.SimpleNamespace(CrossSection=CS)
    assert cross_section(fake3, rings).cs.area() == pytest.approx(96.0)
    assert cross_section(fake4, rings).cs.area() == pytest.approx(96.0)
    assert calls == [("nz",), ()]
    assert ManifoldBackend().unavailable_reason() is None


def test_a_broken_backend_is_listed_unavailable_and_refused(tmp_path, monkeypatch):
    """What manifold3d 4.0 did to gripdb 0.1: the import works, the call fails."""
    monkeypatch.setattr(ManifoldBackend, "overlap_areas", _Moved.overlap_areas)
    reset_registry()
    try:
        runner = CliRunner()
        stages = json.loads(runner.invoke(cli, ["plugins", "--format", "json"]).output)["stages"]
        row = [s for s in stages if s["name"] == "manifold"][0]
        assert row["available"] is False
        assert "manifold3d " in row["reason"] and "FillRule" in row["reason"]
        res = runner.invoke(cli, ["--db", str(tmp_path / "b.sqlite"), "ingest",
                                  str(SAMPLES / "object_1.stl"), "-g", "jaw-20x30", "--backend", "manifold"])
        assert res.exit_code == 2, res.output
        assert "internal error" not in res.output
        assert "backend 'manifold' is unavailable" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    finally:
        reset_registry()


@pytest.mark.parametrize("url, words", [
    ("mysql://u@localhost/x", "unsupported database 'mysql'"),
    ("oracle+cx_oracle://u@h/x", "unsupported database 'oracle'"),
    ("postgresql+pg8000://u@localhost/x", "pg8000 is not installed"),
])
def test_database_urls_we_cannot_use(url, words):
    res = CliRunner().invoke(cli, ["--db", url, "query"])
    assert res.exit_code == 5, res.output
    assert words in res.stderr and "internal error" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_export_into_a_missing_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    db = str(tmp_path / "e.sqlite")
    runner = CliRunner()
    assert runner.invoke(cli, ["--quiet", "--db", db, "ingest", str(SAMPLES / "object_1.stl"),
                               "-g", "jaw-20x30"]).exit_code == 0
    res = runner.invoke(cli, ["--db", db, "export", "-p", "object_1", "-g", "jaw-20x30",
                              "-o", "missing/dir/x.json"])
    assert res.exit_code == 3, res.output
    assert "does not exist" in res.stderr and "internal error" not in res.stderr
    assert not (tmp_path / "missing").exists()


def test_writes_refuse_a_link_instead_of_following_it(tmp_path):
    from gripdb.errors import InputError
    from gripdb.files import write_atomic

    target = tmp_path / "target.txt"
    target.write_text("keep me")
    link = tmp_path / "out.json"
    link.symlink_to(target)
    with pytest.raises(InputError, match="symbolic link"):
        write_atomic(link, "{}")
    assert target.read_text() == "keep me"
    assert link.is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json", "target.txt"]


def test_probe_region_is_what_it_says():
    """The probe's own expectations, against shapely (an independent oracle)."""
    shapely = pytest.importorskip("shapely")
    outer, hole = base._PROBE_REGION
    region = shapely.Polygon(outer, [hole])
    assert region.area == pytest.approx(96.0)
    tris = base._probe_triangles()
    assert shapely.union_all([shapely.Polygon(t) for t in tris]).area == pytest.approx(96.0)
    from gripdb.geometry import place

    for pl, want in zip(base._PROBE_PLACEMENTS, base._PROBE_AREAS, strict=True):
        jaw = shapely.Polygon(place(base._PROBE_JAW, pl))
        assert region.intersection(jaw).area == pytest.approx(want, abs=1e-12)
