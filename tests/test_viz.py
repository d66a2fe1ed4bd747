"""``gripdb plot`` and ``gripdb export-scene`` on the three samples, from one database."""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner
from conftest import SAMPLES
from PIL import Image

from gripdb import viz
from gripdb.cli import cli

NAMES = ("object_1", "object_2", "object_3")
GRIPPER = "jaw-20x30"


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    """One database with the three samples ingested (once for the whole module)."""
    from gripdb import api, plugins
    from gripdb.store import open_store

    url = f"sqlite:///{tmp_path_factory.mktemp('viz') / 'viz.sqlite'}"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GRIPDB_LOAD_PLUGINS", "")
        plugins.reset_registry()
        store = open_store(url)
        try:
            for name in NAMES:
                api.ingest(store, str(SAMPLES / f"{name}.stl"), GRIPPER)
        finally:
            store.dispose()
        plugins.reset_registry()
    return url


def run(db, args, code=0):
    res = CliRunner().invoke(cli, ["--db", db, *args], catch_exceptions=False)
    assert res.exit_code == code, (res.stdout, res.stderr)
    return res


def rgb(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)


def red_pixels(img: np.ndarray, tol: float = 14.0) -> int:
    """Pixels of the intersection fill: red at INTERSECTION_ALPHA over face A's fill."""
    a = viz.INTERSECTION_ALPHA
    want = 255 * (a * np.array(viz.INTERSECTION_RGB) + (1 - a) * np.array(viz.FACE_A_FILL))
    return int((np.abs(img - want).max(axis=2) < tol).sum())


@pytest.mark.parametrize("name", NAMES)
def test_plot_default_pair(db, name, tmp_path):
    out = tmp_path / f"{name}.png"
    res = run(db, ["plot", name, "--gripper", GRIPPER, "-o", str(out)])
    assert "pair 0" in res.stderr  # the pair with most grasps comes first
    img = rgb(out)
    h, w, _ = img.shape
    assert w >= 800 and h >= 500
    assert img.std() > 20  # not blank
    assert red_pixels(img) > 2000  # jaw ∩ face A drawn


@pytest.mark.parametrize("name", NAMES)
def test_plot_all_pairs_and_svg(db, name, tmp_path):
    with _store(db) as store:
        data = viz.load_plot_data(store, name, GRIPPER, 100.0)
    out = tmp_path / f"{name}_all.png"
    run(db, ["plot", name, "-g", GRIPPER, "--all-pairs", "-o", str(out)])
    img = rgb(out)
    n = len(data.panels)
    assert n >= 1 and all(p.count > 0 for p in data.panels)
    assert img.shape[1] >= 800 and img.std() > 20
    assert red_pixels(img) > 1000 * n
    svg = tmp_path / f"{name}.svg"
    run(db, ["plot", name, "-g", GRIPPER, "--min-overlap", "90", "-o", str(svg)])
    text = svg.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text and text.count("<path") > 20


def test_plot_one_pair_no_footprints_is_not_red(db, tmp_path):
    out = tmp_path / "p1.png"
    res = run(db, ["plot", "object_1", "-g", GRIPPER, "--pair", "1", "--max-footprints", "0",
                   "-o", str(out)])
    assert "pair 1" in res.stderr
    img = rgb(out)
    assert img.std() > 10 and red_pixels(img) == 0


def test_plot_data_matches_the_database(db):
    from gripdb import api

    with _store(db) as store:
        for name in NAMES:
            data = viz.load_plot_data(store, name, GRIPPER, 100.0)
            n = len(api.query(store, part=name, gripper=GRIPPER, min_overlap=100.0))
            assert data.total == n == sum(p.count for p in data.panels)
            counts = [p.count for p in data.panels]
            assert counts == sorted(counts, reverse=True)
            for p in data.panels:
                # grasp centres lie in face A; face B's projection overlaps face A
                assert p.region_a.contains(p.placements[:, :2]).all()
                assert viz.intersection(p.region_a, p.region_b.rings)


def test_pick_footprints_spread_out():
    xs, ys = np.meshgrid(np.arange(0, 100, 5.0), np.arange(0, 60, 5.0))
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    placements = np.column_stack([np.repeat(pts, 3, axis=0),
                                  np.tile(np.radians([0, 60, 120]), len(pts))])
    idx = viz.pick_footprints(placements, 12, min_distance=20.0)
    assert len(idx) == 12
    c = placements[idx, :2]
    d = np.linalg.norm(c[:, None] - c[None], axis=2) + np.eye(len(c)) * 1e9
    assert d.min() >= 20.0
    assert len({round(float(a), 6) for a in placements[idx, 2]}) == 3  # angles vary
    assert viz.pick_footprints(placements, 0) == []


@pytest.mark.parametrize("name", NAMES)
def test_export_scene_glb(db, name, tmp_path):
    from gripdb import api

    top = 6
    out = tmp_path / f"{name}.glb"
    run(db, ["export-scene", name, "-g", GRIPPER, "--top", str(top), "-o", str(out)])
    scene = trimesh.load(str(out))
    assert isinstance(scene, trimesh.Scene)
    names = set(scene.geometry)
    with _store(db) as store:
        grasps = api.query(store, part=name, gripper=GRIPPER, min_overlap=100.0, limit=top)
    n = len(grasps)
    assert n == min(top, n) and n > 0
    assert names == {"part"} | {f"grasp_{k}_{s}" for k in range(n) for s in "ab"}
    part = scene.geometry["part"]
    assert len(part.faces) > 100 and part.is_watertight
    for k, g in enumerate(grasps):
        y = np.asarray(g["pose"])[:3, 1]
        origin = np.asarray(g["position"])
        for side, sign in (("a", -1), ("b", 1)):
            plate = scene.geometry[f"grasp_{k}_{side}"]
            assert plate.is_watertight
            assert plate.volume == pytest.approx(600 * viz.PLATE_THICKNESS, rel=1e-3)
            # outside the part, just off the face, on the side of its finger
            off = (plate.vertices.mean(axis=0) - origin) @ y
            want = sign * (g["width"] / 2 + viz.PLATE_GAP + viz.PLATE_THICKNESS / 2)
            assert off == pytest.approx(want, abs=0.05)


def test_export_scene_html_is_self_contained(db, tmp_path):
    out = tmp_path / "scene.html"
    run(db, ["export-scene", "object_2", "-g", GRIPPER, "--top", "2", "-o", str(out)])
    html = out.read_text()
    assert "<html" in html and "THREE" in html
    lowered = html.lower()
    for ref in ('src="http', "src='http", 'href="http', "import(", "cdn"):
        assert ref not in lowered


@pytest.mark.parametrize(
    ("args", "code", "words"),
    [
        (["plot", "no_such_part", "-g", GRIPPER, "-o", "x.png"], 4, "no part of that name is stored"),
        (["export-scene", "no_such_part", "-g", GRIPPER, "-o", "x.glb"], 4, "no part of that name is stored"),
        (["plot", "object_1", "-g", "no-such-gripper", "-o", "x.png"], 4, "no stored grasps"),
        (["plot", "object_1", "-g", GRIPPER, "--pair", "99", "-o", "x.png"], 4, "pair 99"),
        (["plot", "object_1", "-g", GRIPPER, "--pair", "0", "--all-pairs", "-o", "x.png"], 2, "exclude"),
        (["plot", "object_1", "-g", GRIPPER, "-o", "x.jpg2"], 2, "cannot write"),
        (["plot", "object_1", "-g", GRIPPER, "--min-overlap", "10", "-o", "x.png"], 2, "storage floor"),
        (["export-scene", "object_1", "-g", GRIPPER, "-o", "x.obj"], 2, "cannot write"),
    ],
)
def test_errors_are_one_line(db, tmp_path, monkeypatch, args, code, words):
    monkeypatch.chdir(tmp_path)
    res = run(db, args, code=code)
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and words in lines[0], res.stderr
    assert not list(tmp_path.iterdir())  # nothing written


@contextmanager
def _store(url):
    from gripdb.store import open_store

    store = open_store(url)
    try:
        yield store
    finally:
        store.dispose()


def test_runs_without_shapely(db, tmp_path):
    """shapely is test-only: plot and export-scene work with it blocked (trimesh imports it
    when it is installed, gripdb does not need it)."""
    import subprocess
    import sys

    code = (
        "import sys; sys.modules['shapely'] = None\n"
        "from gripdb.cli import main\n"
        f"main(['--db', {db!r}, '-q', sys.argv[1], 'object_3', '-g', {GRIPPER!r}, '-o', sys.argv[2]])\n"
    )
    for cmd, out in (("plot", "p.png"), ("export-scene", "s.glb")):
        proc = subprocess.run([sys.executable, "-c", code, cmd, str(tmp_path / out)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert (tmp_path / out).stat().st_size > 1000
