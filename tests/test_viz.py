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
        # glTF is in metres: the scene is compared with the query's records in metres
        grasps = api.query(store, part=name, gripper=GRIPPER, min_overlap=100.0, limit=top, units="m")
    n = len(grasps)
    assert n == min(top, n) and n > 0
    assert names == {"part"} | {f"grasp_{k}_{s}" for k in range(n) for s in "ab"}
    part = scene.geometry["part"]
    assert len(part.faces) > 100 and part.is_watertight
    mesh = trimesh.load(str(SAMPLES / f"{name}.stl"))
    assert part.extents == pytest.approx(mesh.extents * 1e-3, rel=1e-6)  # mm on disk, m in the scene
    mm = 1e-3
    for k, g in enumerate(grasps):
        y = np.asarray(g["pose"])[:3, 1]
        origin = np.asarray(g["position"])
        for side, sign in (("a", -1), ("b", 1)):
            plate = scene.geometry[f"grasp_{k}_{side}"]
            assert plate.is_watertight
            assert plate.volume == pytest.approx(600 * viz.PLATE_THICKNESS * mm ** 3, rel=1e-3)
            # outside the part, just off the face, on the side of its finger
            off = (plate.vertices.mean(axis=0) - origin) @ y
            want = sign * (g["width"] / 2 + (viz.PLATE_GAP + viz.PLATE_THICKNESS / 2) * mm)
            assert off == pytest.approx(want, abs=0.05 * mm)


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
        (["plot", "no_such_part", "-g", GRIPPER, "-o", "x.png"], 4, "no part named 'no_such_part'"),
        (["export-scene", "no_such_part", "-g", GRIPPER, "-o", "x.glb"], 4, "no part named 'no_such_part'"),
        (["plot", "object_1", "-g", "no-such-gripper", "-o", "x.png"], 4, "no stored grasps"),
        (["plot", "object_1", "-g", GRIPPER, "--pair", "99", "-o", "x.png"], 4, "pair 99"),
        (["plot", "object_1", "-g", GRIPPER, "--pair", "0", "--all-pairs", "-o", "x.png"], 2, "exclude"),
        (["plot", "object_1", "-g", GRIPPER, "-o", "x.jpg2"], 2, "cannot write"),
        (["plot", "object_1", "-g", GRIPPER, "--min-overlap", "10", "-o", "x.png"], 2, "storage floor"),
        (["export-scene", "object_1", "-g", GRIPPER, "-o", "x.obj"], 2, "cannot write"),
        (["export-scene", "object_1", "-g", GRIPPER, "--body", "-o", "x.glb"], 2, "has no body"),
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


# --- a gripper with a body ----------------------------------------------------------------

BODIED = "bodied"


def _bodied_gripper():
    from gripdb.body import GripperBody
    from gripdb.grippers import Gripper, rectangle

    return Gripper(name=BODIED, jaw_a=rectangle(20, 30), opening_max=200,
                   body=GripperBody(finger_thickness=10, finger_length=40, palm_depth=30, clearance=0))


@pytest.fixture(scope="module")
def bodied_db(tmp_path_factory):
    """object_1 ingested for a gripper with fingers and a palm (and for GRIPPER, without)."""
    from gripdb import api, plugins
    from gripdb.plugins import Entry
    from gripdb.store import open_store

    url = f"sqlite:///{tmp_path_factory.mktemp('viz-body') / 'body.sqlite'}"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GRIPDB_LOAD_PLUGINS", "")
        plugins.reset_registry()
        reg = plugins.get_registry()
        reg.entries["gripper"][BODIED] = Entry("gripper", BODIED, _bodied_gripper(), "test")
        store = open_store(url)
        try:
            api.ingest(store, str(SAMPLES / "object_1.stl"), BODIED, registry=reg)
            api.ingest(store, str(SAMPLES / "object_1.stl"), GRIPPER, registry=reg)
        finally:
            store.dispose()
        plugins.reset_registry()
    return url


def _drawn_panel(p: viz.Panel, max_footprints: int = 12):
    """``p`` drawn on a fresh Axes: (the Axes, its figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    viz.draw_panel(ax, p, max_footprints)
    return ax, fig


def _markers(ax) -> dict[str, np.ndarray]:
    """The centre markers of a drawn panel by label: their points ``(n, 2)``."""
    return {line.get_label(): np.asarray(line.get_xydata()) for line in ax.lines
            if not line.get_label().startswith("_")}


def test_plot_data_of_a_bodied_gripper_counts_collisions(bodied_db):
    from gripdb import api

    with _store(bodied_db) as store:
        data = viz.load_plot_data(store, "object_1", BODIED, 100.0)
        free = api.query(store, part="object_1", gripper=BODIED, min_overlap=100.0)
        every = api.query(store, part="object_1", gripper=BODIED, min_overlap=100.0,
                          include_colliding=True)
        plain = viz.load_plot_data(store, "object_1", GRIPPER, 100.0)
    assert data.bodied and not plain.bodied and plain.reachable is None
    assert data.total == len(every) == sum(p.count for p in data.panels)
    assert data.reachable == len(free) == sum(p.reachable for p in data.panels)
    assert 0 < data.reachable < data.total  # some grasps collide, some do not
    for p in data.panels:
        assert p.bodied and p.collision.shape == (p.count,) and (p.collision >= 0).all()
    # most collision-free grasps first
    reach = [p.reachable for p in data.panels]
    assert reach == sorted(reach, reverse=True)
    for p in plain.panels:
        assert not p.bodied and (p.collision == -1).all() and p.reachable == p.count


def test_bodied_plot_marks_reachable_and_colliding_centres(bodied_db):
    with _store(bodied_db) as store:
        data = viz.load_plot_data(store, "object_1", BODIED, 100.0)
    p = data.panels[0]
    ax, fig = _drawn_panel(p)
    try:
        marks = _markers(ax)
        kinds = {lab: line for line in ax.lines if (lab := line.get_label()) in marks}
        every, some, none = p.centre_split()
        assert len(none) and (len(every) or len(some))  # both marker kinds on this pair
        assert "colliding at every angle" in marks and "grasp centres" not in marks
        cross = kinds["colliding at every angle"]
        assert cross.get_marker() == "x"
        assert tuple(cross.get_color()) == viz.COLLIDING_RGB
        for label, pts, filled in (("reachable at every angle", every, True),
                                   ("reachable at some angles", some, False)):
            if not len(pts):
                assert label not in marks
                continue
            line = kinds[label]
            assert line.get_marker() == "o"
            assert tuple(line.get_markeredgecolor()) == viz.REACHABLE_RGB
            assert (line.get_markerfacecolor() == viz.REACHABLE_RGB) if filled else \
                line.get_markerfacecolor() == "none"
        # every centre marked once, by its kind
        n = sum(len(marks.get(x, ())) for x in ("reachable at every angle", "reachable at some angles",
                                               "colliding at every angle"))
        assert n == len(p.centres)
        np.testing.assert_allclose(np.sort(marks["colliding at every angle"], axis=0), np.sort(none, axis=0))
        # footprints of collision-free grasps only
        assert p.drawn and p.free[p.drawn].all()
        assert "reachable" in ax.get_title() and f"{p.reachable} reachable of {p.count}" in ax.get_title()
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_bodied_plot_png(bodied_db, tmp_path):
    out = tmp_path / "bodied.png"
    res = run(bodied_db, ["plot", "object_1", "-g", BODIED, "-o", str(out)])
    assert "reachable of" in res.stderr
    img = rgb(out)
    assert img.shape[1] >= 800 and img.std() > 20
    assert red_pixels(img) > 2000
    green = 255 * np.array(viz.REACHABLE_RGB)
    assert int((np.abs(img - green).max(axis=2) < 40).sum()) > 200  # the reachable centres
    # all pairs: one legend entry per kind, once
    out = tmp_path / "bodied_all.png"
    run(bodied_db, ["plot", "object_1", "-g", BODIED, "--all-pairs", "-o", str(out)])
    assert rgb(out).std() > 20


def test_unbodied_plot_is_as_before(bodied_db):
    with _store(bodied_db) as store:
        p = viz.load_plot_data(store, "object_1", GRIPPER, 100.0).panels[0]
    ax, fig = _drawn_panel(p)
    try:
        marks = _markers(ax)
        assert set(marks) == {"grasp centres"}
        (line,) = [x for x in ax.lines if x.get_label() == "grasp centres"]
        assert line.get_markerfacecolor() == "none" and tuple(line.get_markeredgecolor()) == viz.CENTRE_COLOUR
        assert len(marks["grasp centres"]) == len(p.centres)
        _, labels = ax.get_legend_handles_labels()
        assert labels == ["face A", "face B (projected)", "grasp centres", "jaw ∩ face A",
                          "jaw ∩ face B", "jaw footprint (tick: approach)"]
        assert "reachable" not in ax.get_title()
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def _winding(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """The generalized winding number of a closed mesh at ``points`` (1 inside, 0 outside),
    from the triangles' solid angles (van Oosterom and Strackee)."""
    tri = mesh.triangles[None] - points[:, None, None, :]  # (p, t, 3, 3)
    a, b, c = tri[:, :, 0], tri[:, :, 1], tri[:, :, 2]
    la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
    num = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ptk,ptk->pt", a, b) * lc + np.einsum("ptk,ptk->pt", b, c) * la
           + np.einsum("ptk,ptk->pt", c, a) * lb)
    return 2 * np.arctan2(num, den).sum(axis=1) / (4 * np.pi)


def _inside_points(corners: np.ndarray, n: int = 5) -> np.ndarray:
    """A grid of points well inside a box from its 8 corners (footprint at y_lo, then y_hi)."""
    o = corners[0]
    eu, ev, ey = corners[1] - o, corners[3] - o, corners[4] - o
    f = np.linspace(0.1, 0.9, n)
    g = np.stack(np.meshgrid(f, f, f, indexing="ij"), axis=-1).reshape(-1, 3)
    return o + g[:, :1] * eu + g[:, 1:2] * ev + g[:, 2:] * ey


def _expected_body(grasps) -> list[np.ndarray]:
    """Each grasp's body corners in the part's frame, the way the query's resting-pose
    filter computes them (api._body_points)."""
    from types import SimpleNamespace

    from gripdb import api

    g = _bodied_gripper()
    geo = SimpleNamespace(jaw_a=g.jaw_a, jaw_b=g.jaw_b)
    fr = {"width": np.array([x["width"] for x in grasps]), "pose": np.array([x["pose"] for x in grasps])}
    return list(api._body_points(g.body, geo, fr, g.opening_max))


def test_export_scene_with_body(bodied_db, tmp_path):
    from gripdb import api

    top = 8
    out = tmp_path / "body.glb"
    res = run(bodied_db, ["export-scene", "object_1", "-g", BODIED, "--top", str(top), "--body",
                          "-o", str(out)])
    assert f"{top} bodies" in res.stderr
    scene = trimesh.load(str(out)).scaled(1e3)  # written in metres; compared in mm
    with _store(bodied_db) as store:
        grasps = api.query(store, part="object_1", gripper=BODIED, min_overlap=100.0, limit=top)
    assert len(grasps) == top and all(g["collision_free"] for g in grasps)
    assert set(scene.geometry) == {"part"} | {f"grasp_{k}_{s}" for k in range(top) for s in ("a", "b", "body")}
    part = scene.geometry["part"]
    for k, want in enumerate(_expected_body(grasps)):
        body = scene.geometry[f"grasp_{k}_body"]
        assert body.is_watertight and body.volume > 0
        assert body.visual.material.alphaMode == "BLEND"
        assert body.visual.material.baseColorFactor[3] == viz.BODY_ALPHA
        # the fingers' and palm's corners, in the order of GripperBody.corners (float32 in glb)
        np.testing.assert_allclose(body.vertices, want, atol=1e-3)
        # three boxes: 20 x 70 x 10 fingers, a 20 x 30 x (width + 20) palm
        w = grasps[k]["width"]
        assert body.volume == pytest.approx(2 * 20 * 70 * 10 + 20 * 30 * (w + 20), rel=1e-4)
        # collision-free: no point well inside a box is inside the part
        pts = np.concatenate([_inside_points(c) for c in np.split(np.asarray(body.vertices), 3)])
        assert (_winding(part, pts) < 0.5).all()


def test_export_scene_with_colliding_bodies(bodied_db, tmp_path):
    """--include-colliding shows the best grasps whatever their bodies meet: the palms of
    colliding ones do reach into the part (the check above can fail)."""
    from gripdb import api

    top = 30
    out = tmp_path / "colliding.glb"
    run(bodied_db, ["export-scene", "object_1", "-g", BODIED, "--top", str(top), "--body",
                    "--include-colliding", "-o", str(out)])
    scene = trimesh.load(str(out)).scaled(1e3)  # written in metres; compared in mm
    with _store(bodied_db) as store:
        grasps = api.query(store, part="object_1", gripper=BODIED, min_overlap=100.0, limit=top,
                           include_colliding=True)
    assert len([k for k in scene.geometry if k.endswith("_body")]) == len(grasps) == top
    part = scene.geometry["part"]
    inside = []  # per grasp: does a point well inside one of its boxes lie in the part?
    for k in range(top):
        boxes = np.split(np.asarray(scene.geometry[f"grasp_{k}_body"].vertices), 3)
        inside.append(bool((_winding(part, np.concatenate([_inside_points(c) for c in boxes])) > 0.5).any()))
    free = [g["collision_free"] for g in grasps]
    assert not any(i for i, f in zip(inside, free, strict=True) if f)
    hit = [i for i, f in zip(inside, free, strict=True) if not f]
    assert hit and sum(hit) >= 0.8 * len(hit)


def test_export_scene_without_body_has_no_body(bodied_db, tmp_path):
    out = tmp_path / "plain.glb"
    run(bodied_db, ["export-scene", "object_1", "-g", BODIED, "--top", "3", "-o", str(out)])
    assert set(trimesh.load(str(out)).geometry) == {"part"} | {f"grasp_{k}_{s}" for k in range(3) for s in "ab"}
