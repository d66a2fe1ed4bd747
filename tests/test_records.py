"""Records a robot program can trust (issue 16): part identity (a name points at one
version; other content is refused unless --replace or --name), one rule for the runs that
answer (query, export, plot, export-scene, stats), runs and their selection, ids and units
in every record, metres for glTF and ROS, and MoveIt grasps in the messages' layout."""

import json
import math

import numpy as np
import pytest
import trimesh
import yaml
from click.testing import CliRunner
from conftest import SAMPLES, box_mesh, write_mesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gripdb import api
from gripdb.cli import cli
from gripdb.store import open_store

GRIPPER = "jaw-20x30"


def run(args, code=0):
    res = CliRunner().invoke(cli, args, catch_exceptions=False)
    assert res.exit_code == code, (res.stdout, res.stderr)
    return res


def errors(res) -> list[str]:
    return [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]


def rows(url: str) -> dict[str, int]:
    """Row counts of every table: what 'nothing changed' is checked by."""
    import sqlalchemy as sa

    eng = sa.create_engine(url)
    with eng.connect() as c:
        names = [r[0] for r in c.exec_driver_sql("SELECT name FROM sqlite_master WHERE type='table'")]
        out = {n: c.exec_driver_sql(f'SELECT COUNT(*) FROM "{n}"').scalar() for n in names}
    eng.dispose()
    return out


@pytest.fixture
def versions(tmp_path):
    """bracket.stl as object_1, then the same file name holding object_3."""
    v1, v2 = tmp_path / "v1" / "bracket.stl", tmp_path / "v2" / "bracket.stl"
    for path, src in ((v1, "object_1.stl"), (v2, "object_3.stl")):
        path.parent.mkdir()
        path.write_bytes((SAMPLES / src).read_bytes())
    return str(v1), str(v2)


def _hash(path: str) -> str:
    from gripdb.mesh import file_hash

    return file_hash(path)


def test_other_content_under_a_stored_name_is_refused_and_changes_nothing(tmp_path, db_url, versions):
    v1, v2 = versions
    run(["--db", db_url, "ingest", v1, "-g", GRIPPER])
    before = rows(db_url)
    res = run(["--db", db_url, "ingest", v2, "-g", GRIPPER], code=6)
    (line,) = errors(res)
    h1, h2 = _hash(v1), _hash(v2)
    assert "part 'bracket'" in line and h1[:12] in line and h2[:12] in line and "--replace" in line
    assert res.stdout == ""  # every part failed: no table
    assert rows(db_url) == before
    # --name stores it beside, under another name
    run(["--db", db_url, "ingest", v2, "-g", GRIPPER, "--name", "bracket-b"])
    doc = json.loads(run(["--db", db_url, "query", "-p", "bracket-b", "--format", "json"]).stdout)
    assert {g["part_hash"] for g in doc["grasps"]} == {h2} and {g["part"] for g in doc["grasps"]} == {"bracket-b"}
    doc = json.loads(run(["--db", db_url, "query", "-p", "bracket", "--format", "json"]).stdout)
    assert {g["part_hash"] for g in doc["grasps"]} == {h1}


def test_replace_gives_one_answer_in_query_plot_export_and_scene(tmp_path, db_url, versions):
    v1, v2 = versions
    run(["--db", db_url, "ingest", v1, "-g", GRIPPER])
    res = run(["--db", db_url, "ingest", v2, "-g", GRIPPER, "--replace", "--format", "json"])
    rep = json.loads(res.stdout)["parts"][0]
    h1, h2 = _hash(v1), _hash(v2)
    assert rep["part_hash"] == h2 and "now " + h2[:12] in res.stderr and h1[:12] in res.stderr
    doc = json.loads(run(["--db", db_url, "query", "-p", "bracket", "--format", "json"]).stdout)
    assert doc["count"] == 150  # object_3's suitable grasps, none of object_1's
    assert {g["part_hash"] for g in doc["grasps"]} == {h2}
    assert [r["part_hash"] for r in doc["runs"]] == [h2]
    # export: the same grasps
    out = tmp_path / "x.json"
    run(["--db", db_url, "export", "-p", "bracket", "-g", GRIPPER, "-o", str(out)])
    assert [g["grasp_id"] for g in json.loads(out.read_text())["grasps"]] == [g["grasp_id"] for g in doc["grasps"]]
    # the scene holds the new mesh (in metres) and grasps on it
    glb = tmp_path / "x.glb"
    run(["--db", db_url, "export-scene", "bracket", "-g", GRIPPER, "--top", "5", "-o", str(glb)])
    part = trimesh.load(str(glb)).geometry["part"]
    assert part.extents == pytest.approx(trimesh.load(v2).extents * 1e-3, rel=1e-6)
    # the plot's data: the new version's run
    from gripdb.viz import load_plot_data

    with open_store(db_url) as store:
        data = load_plot_data(store, "bracket", GRIPPER)
        assert sum(p.count for p in data.panels) == 150
        st_ = api.stats(store)["by_part_gripper"]
        assert [(r["part"], r["part_hash"], r["grasps"], r["runs"]) for r in st_] == [
            ("bracket", h2, rep["stored"], 2)]
        # the replaced version answers when asked for by its hash
        old = api.query(store, part=h1[:10], gripper=GRIPPER)
        assert len(old) == 5348 and {g.part_hash for g in old} == {h1}


def test_an_old_file_again_is_refused_and_replace_makes_it_current_without_work(db_url, versions):
    v1, v2 = versions
    run(["--db", db_url, "ingest", v1, "-g", GRIPPER])
    run(["--db", db_url, "ingest", v2, "-g", GRIPPER, "--replace"])
    run(["--db", db_url, "ingest", v1, "-g", GRIPPER], code=6)
    before = rows(db_url)
    rep = json.loads(run(["--db", db_url, "ingest", v1, "-g", GRIPPER, "--replace", "--format", "json"]).stdout)
    assert rep["parts"][0]["status"] == "made current"
    assert {k: v for k, v in rows(db_url).items()} == before  # only the name moved
    with open_store(db_url) as store:
        assert {g.part_hash for g in api.query(store, part="bracket")} == {_hash(v1)}


def test_parts_rm(db_url, versions, tmp_path):
    v1, v2 = versions
    run(["--db", db_url, "ingest", v1, "-g", GRIPPER])
    run(["--db", db_url, "ingest", v2, "-g", GRIPPER, "--replace"])
    box = write_mesh(box_mesh(), tmp_path / "box.stl")
    run(["--db", db_url, "ingest", box, "-g", GRIPPER])
    before = rows(db_url)
    res = run(["--db", db_url, "parts", "rm", "bracket"], code=2)
    assert "--cascade" in errors(res)[0] and rows(db_url) == before
    # one version by its hash
    run(["--db", db_url, "parts", "rm", _hash(v1)[:8], "--cascade"])
    parts = json.loads(run(["--db", db_url, "parts", "--format", "json"]).stdout)["parts"]
    assert sorted((p["name"], p["content_hash"]) for p in parts) == sorted(
        [("bracket", _hash(v2)), ("box", _hash(box))])
    # a name: every version stored under it, with its runs, grasps, analyses
    run(["--db", db_url, "parts", "rm", "bracket", "--cascade"])
    after = rows(db_url)
    assert after["parts"] == 1 and after["part_names"] == 1 and after["runs"] == 1
    with open_store(db_url) as store:
        assert after["grasps"] == sum(r["stored"] for r in api.list_runs(store))
        assert after["analyses"] == 1
    run(["--db", db_url, "parts", "rm", "bracket"], code=4)
    res = run(["--db", db_url, "query", "-p", "bracket"], code=4)
    assert "no part named 'bracket'" in errors(res)[0]


def test_a_name_whose_current_version_was_removed(db_url, versions):
    """The current version deleted by hash: the name answers no more, but says where the
    replaced version is; 'parts rm NAME' then finds the versions stored under it."""
    v1, v2 = versions
    run(["--db", db_url, "ingest", v1, "-g", GRIPPER])
    run(["--db", db_url, "ingest", v2, "-g", GRIPPER, "--replace"])
    run(["--db", db_url, "parts", "rm", _hash(v2), "--cascade"])
    res = run(["--db", db_url, "query", "-p", "bracket"], code=4)
    assert "is current" in errors(res)[0] and _hash(v1)[:12] in errors(res)[0]
    assert len(json.loads(run(["--db", db_url, "runs", "--part", "bracket", "--format", "json"]).stdout)["runs"]) == 1
    run(["--db", db_url, "parts", "rm", "bracket", "--cascade"])
    assert rows(db_url)["parts"] == 0


def test_runs_and_their_selection(db_url, tmp_path):
    box = write_mesh(box_mesh(), tmp_path / "box.stl")
    run(["--db", db_url, "ingest", box, "-g", GRIPPER])
    run(["--db", db_url, "ingest", box, "-g", GRIPPER, "--distance", "2"])
    listed = json.loads(run(["--db", db_url, "runs", "--format", "json"]).stdout)["runs"]
    assert [(r["settings"]["distance"], r["answers"]) for r in listed] == [(5.0, False), (2.0, True)]
    first, second = (r["run"] for r in listed)
    csv_rows = run(["--db", db_url, "runs", "--format", "csv"]).stdout.splitlines()
    assert csv_rows[0].startswith("run,part,part_hash") and len(csv_rows) == 3

    def answer(*args):
        res = run(["--db", db_url, "query", "-p", "box", "--min-overlap", "50", "--format", "json", *args])
        return json.loads(res.stdout)

    assert {g["run_id"] for g in answer()["grasps"]} == {second}  # the newest
    assert {g["run_id"] for g in answer("--distance", "5")["grasps"]} == {first}
    assert {g["run_id"] for g in answer("--run", str(first))["grasps"]} == {first}
    assert answer("--distance", "5")["runs"][0]["settings"]["distance"] == 5.0
    # the table output says which run answered
    res = run(["--db", db_url, "query", "-p", "box", "--distance", "5", "--limit", "1"])
    assert f"from run {first}:" in res.stderr and "distance 5 mm" in res.stderr
    res = run(["--db", db_url, "query", "-p", "box", "--distance", "3"], code=4)
    assert "distance 3" in errors(res)[0] and "distance 5" in errors(res)[0]
    res = run(["--db", db_url, "query", "-p", "nothing", "--run", str(first)], code=4)
    res = run(["--db", db_url, "query", "--run", "999"], code=4)
    assert "no run 999" in errors(res)[0]
    other = write_mesh(box_mesh((30.0, 50.0, 70.0)), tmp_path / "other.stl")
    run(["--db", db_url, "ingest", other, "-g", GRIPPER])
    res = run(["--db", db_url, "query", "-p", "other", "--run", str(first)], code=2)
    assert "--run: run" in errors(res)[0] and "'box'" in errors(res)[0]
    # plot follows the same selection
    from gripdb.viz import load_plot_data

    with open_store(db_url) as store:
        n5 = sum(p.count for p in load_plot_data(store, "box", GRIPPER, 50.0, {"distance": 5.0}).panels)
        n2 = sum(p.count for p in load_plot_data(store, "box", GRIPPER, 50.0).panels)
    assert (n5, n2) == (len(answer("--distance", "5")["grasps"]), len(answer()["grasps"]))


def test_grasp_ids_are_stable_and_units_convert(db_url):
    run(["--db", db_url, "ingest", str(SAMPLES / "object_2.stl"), "-g", GRIPPER])
    with open_store(db_url) as store:
        mm = api.query(store, part="object_2", min_overlap=80)
        m = api.query(store, part="object_2", min_overlap=80, units="m")
        by_width = api.query(store, part="object_2", min_overlap=80, order="width", limit=7)
    assert len(mm) == len(m) > 10 and mm.units == "mm" and m.units == "m"
    assert len({g.grasp_id for g in mm}) == len(mm)
    index = {g.grasp_id: g for g in mm}
    for g in by_width:
        assert index[g.grasp_id].to_dict() == g.to_dict()
    for a, b in zip(mm, m, strict=True):
        assert (a.grasp_id, a.run_id, a.part_hash, b.units) == (b.grasp_id, b.run_id, b.part_hash, "m")
        np.testing.assert_allclose(np.asarray(b.position), np.asarray(a.position) * 1e-3, atol=1e-9)
        np.testing.assert_allclose(np.asarray(b.contact_a), np.asarray(a.contact_a) * 1e-3, atol=1e-9)
        np.testing.assert_allclose(np.asarray(b.contact_b), np.asarray(a.contact_b) * 1e-3, atol=1e-9)
        pa, pb = np.asarray(a.pose), np.asarray(b.pose)
        np.testing.assert_allclose(pb[:3, :3], pa[:3, :3], atol=1e-9)
        np.testing.assert_allclose(pb[:3, 3], pa[:3, 3] * 1e-3, atol=1e-9)
        assert b.width == pytest.approx(a.width * 1e-3, abs=1e-9)
        assert (b.x, b.y) == pytest.approx((a.x * 1e-3, a.y * 1e-3), abs=1e-9)
        assert (b.overlap_a, b.overlap_b, b.angle_deg) == (a.overlap_a, a.overlap_b, a.angle_deg)
        assert a["x"] == a.x and dict(a) == a.to_dict() and "pose_table" not in a
    # the CLI's export in metres: the same ids, CSV and JSON
    res = run(["--db", db_url, "export", "-p", "object_2", "-g", GRIPPER, "--min-overlap", "80",
               "--units", "m", "-o", "-", "--format", "csv"])
    lines = res.stdout.splitlines()
    head = lines[0].split(",")
    got = [dict(zip(head, ln.split(","), strict=True)) for ln in lines[1:]]
    assert [int(r["grasp_id"]) for r in got] == [g.grasp_id for g in m]
    assert {r["units"] for r in got} == {"m"}
    assert [float(r["px"]) for r in got] == pytest.approx([g.position[0] for g in m], abs=1e-9)


def test_bad_selections_and_units_are_one_line(db_url):
    run(["--db", db_url, "ingest", str(SAMPLES / "object_2.stl"), "-g", GRIPPER])
    for args, code in ((["query", "--limit", "-1"], 2), (["query", "--units", "inch"], 2),
                       (["query", "--run", "0"], 2), (["query", "--distance", "-1"], 2),
                       (["export", "-p", "object_2", "-g", GRIPPER, "-o", "x.txt"], 2),
                       (["ingest", str(SAMPLES / "object_1.stl"), str(SAMPLES / "object_2.stl"),
                         "-g", GRIPPER, "--name", "both"], 2)):
        res = CliRunner().invoke(cli, ["--db", db_url, *args])
        assert res.exit_code == code, (args, res.output)
        assert "Traceback" not in res.output
    with open_store(db_url) as store:
        with pytest.raises(Exception, match="units"):
            api.query(store, part="object_2", units="inch")
        with pytest.raises(Exception, match="limit"):
            api.query(store, part="object_2", limit=-1)


def test_scene_with_no_grasp_exits_like_plot(db_url, tmp_path):
    part = write_mesh(box_mesh((250.0, 250.0, 250.0)), tmp_path / "wide.stl")  # wider than any opening
    run(["--db", db_url, "ingest", part, "-g", GRIPPER])
    p = run(["--db", db_url, "plot", "wide", "-g", GRIPPER, "-o", str(tmp_path / "x.png")], code=4)
    s = run(["--db", db_url, "export-scene", "wide", "-g", GRIPPER, "-o", str(tmp_path / "x.glb")], code=4)
    assert len(errors(p)) == len(errors(s)) == 1 and "no grasps" in errors(s)[0]
    assert not (tmp_path / "x.glb").exists()


# --- MoveIt ---------------------------------------------------------------------------

#: ROS 2 message definitions (moveit_msgs, trajectory_msgs, geometry_msgs, std_msgs,
#: builtin_interfaces), field name -> type, as in their .msg files
MSGS = {
    "moveit_msgs/Grasp": {
        "id": "string", "pre_grasp_posture": "trajectory_msgs/JointTrajectory",
        "grasp_posture": "trajectory_msgs/JointTrajectory", "grasp_pose": "geometry_msgs/PoseStamped",
        "grasp_quality": "float64", "pre_grasp_approach": "moveit_msgs/GripperTranslation",
        "post_grasp_retreat": "moveit_msgs/GripperTranslation",
        "post_place_retreat": "moveit_msgs/GripperTranslation", "max_contact_force": "float32",
        "allowed_touch_objects": "string[]"},
    "moveit_msgs/GripperTranslation": {
        "direction": "geometry_msgs/Vector3Stamped", "desired_distance": "float32", "min_distance": "float32"},
    "trajectory_msgs/JointTrajectory": {
        "header": "std_msgs/Header", "joint_names": "string[]", "points": "trajectory_msgs/JointTrajectoryPoint[]"},
    "trajectory_msgs/JointTrajectoryPoint": {
        "positions": "float64[]", "velocities": "float64[]", "accelerations": "float64[]",
        "effort": "float64[]", "time_from_start": "builtin_interfaces/Duration"},
    "geometry_msgs/PoseStamped": {"header": "std_msgs/Header", "pose": "geometry_msgs/Pose"},
    "geometry_msgs/Pose": {"position": "geometry_msgs/Point", "orientation": "geometry_msgs/Quaternion"},
    "geometry_msgs/Point": {"x": "float64", "y": "float64", "z": "float64"},
    "geometry_msgs/Quaternion": {"x": "float64", "y": "float64", "z": "float64", "w": "float64"},
    "geometry_msgs/Vector3Stamped": {"header": "std_msgs/Header", "vector": "geometry_msgs/Vector3"},
    "geometry_msgs/Vector3": {"x": "float64", "y": "float64", "z": "float64"},
    "std_msgs/Header": {"stamp": "builtin_interfaces/Time", "frame_id": "string"},
    "builtin_interfaces/Time": {"sec": "int32", "nanosec": "uint32"},
    "builtin_interfaces/Duration": {"sec": "int32", "nanosec": "uint32"},
}


def check_message(value, kind: str, where: str = "") -> None:
    """``value`` has exactly the fields of message ``kind``, each of its type."""
    if kind.endswith("[]"):
        assert isinstance(value, list), where
        for i, v in enumerate(value):
            check_message(v, kind[:-2], f"{where}[{i}]")
        return
    if kind == "string":
        assert isinstance(value, str), where
    elif kind.startswith("float"):
        assert isinstance(value, float) and math.isfinite(value), where
    elif kind in ("int32", "uint32"):
        assert isinstance(value, int) and not isinstance(value, bool), where
        assert value >= 0 or kind == "int32", where
    else:
        spec = MSGS[kind]
        assert isinstance(value, dict) and list(value) == list(spec), (where, list(value))
        for name, sub in spec.items():
            check_message(value[name], sub, f"{where}.{name}")


def _quat_matrix(q: dict) -> np.ndarray:
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("bodied", [False, True])
def test_moveit_export_has_the_message_layout_and_the_right_poses(db_url, tmp_path, bodied):
    from gripdb.moveit import GRASP_FIELDS

    assert tuple(MSGS["moveit_msgs/Grasp"]) == GRASP_FIELDS
    gripper = GRIPPER
    if bodied:
        gripper = "jaw-body"
        run(["--db", db_url, "gripper", "add", gripper, "--rect", "20x30", "--opening", "0..200",
             "--finger", "10x40", "--palm", "30"])
    run(["--db", db_url, "ingest", str(SAMPLES / "object_1.stl"), "-g", gripper])
    out = tmp_path / "grasps.yaml"
    run(["--db", db_url, "export", "-p", "object_1", "-g", gripper, "--min-overlap", "90", "-o", str(out),
         "--joint", "left", "--joint", "right", "--approach", "80", "--order", "width", "--limit", "300"])
    text = out.read_text()
    assert text.startswith("# moveit_msgs/msg/Grasp")
    msgs = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    with open_store(db_url) as store:
        grasps = api.query(store, part="object_1", gripper=gripper, min_overlap=90, order="width", limit=300)
        grip = api.resolve_gripper(store, gripper)
    assert len(msgs) == len(grasps) == 300
    if grip.body is not None:
        tcp = grip.body.tcp_matrix(grip.jaw_a, grip.jaw_b)
        assert not np.allclose(tcp, np.eye(4))
    else:
        tcp = np.eye(4)
    for msg, g in zip(msgs, grasps, strict=True):
        check_message(msg, "moveit_msgs/Grasp", msg.get("id", "?"))
        assert msg["id"] == f"object_1/run-{g.run_id}/grasp-{g.grasp_id}"
        pose = msg["grasp_pose"]
        assert pose["header"]["frame_id"] == "object_1"
        flange = np.eye(4)
        flange[:3, :3] = _quat_matrix(pose["pose"]["orientation"])
        flange[:3, 3] = [pose["pose"]["position"][k] for k in "xyz"]
        # the flange pose times the TCP (both in metres) is the grasp frame
        tcp_m = tcp.copy()
        tcp_m[:3, 3] *= 1e-3
        want = np.asarray(g.pose)
        want[:3, 3] *= 1e-3
        np.testing.assert_allclose(flange @ tcp_m, want, atol=1e-8)
        # the approach is the grasp's +z, given in the flange frame
        d = msg["pre_grasp_approach"]["direction"]
        assert d["header"]["frame_id"] == "flange"
        np.testing.assert_allclose([d["vector"][k] for k in "xyz"], tcp[:3, 2], atol=1e-12)
        assert (msg["pre_grasp_approach"]["desired_distance"], msg["pre_grasp_approach"]["min_distance"]) == (
            pytest.approx(0.08), pytest.approx(0.04))
        r = msg["post_grasp_retreat"]["direction"]["vector"]
        np.testing.assert_allclose([r[k] for k in "xyz"], -tcp[:3, 2], atol=1e-12)
        # fingers: each joint half the opening, in metres
        closed = msg["grasp_posture"]
        assert closed["joint_names"] == ["left", "right"]
        assert closed["points"][0]["positions"] == pytest.approx([g.width / 2e3] * 2)
        assert msg["pre_grasp_posture"]["points"][0]["positions"] == pytest.approx([grip.opening_max / 2e3] * 2)
        assert msg["grasp_quality"] == pytest.approx(min(g.overlap_a, g.overlap_b) / 100)
        assert msg["allowed_touch_objects"] == ["object_1"]


# --- the rule, against a model ---------------------------------------------------------

ops = st.lists(st.tuples(st.sampled_from(["a", "b"]),          # part name
                         st.sampled_from([0, 1, 2]),            # content version
                         st.sampled_from(["g1", "g2"]),         # gripper
                         st.sampled_from([5.0, 2.0]),           # distance
                         st.booleans()),                        # replace
               min_size=1, max_size=12)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops)
def test_answering_runs_follows_the_rule(tmp_path_factory, ops):
    """Runs written straight into the store (no geometry) by a random sequence of ingests:
    the answering runs are, per name's current version × gripper, the newest (with the
    distance selector: the newest at that distance), as a plain model keeps them."""
    import sqlalchemy as sa

    from gripdb.errors import ConflictError, NotFoundError
    from gripdb.store import reads, repo
    from gripdb.store.models import AnalysisRow, GripperRow, PartRow, RunRow

    url = f"sqlite:///{tmp_path_factory.mktemp('rule') / 'r.sqlite'}"
    names: dict[str, int] = {}      # name -> version
    runs: list[tuple[int, int, str, float]] = []  # (run id, version, gripper, distance)
    with open_store(url) as store:
        with store.write() as s:
            for gname in ("g1", "g2"):
                s.add(GripperRow(name=gname, definition_hash=gname, jaw_a=[[0, 0], [1, 0], [1, 1]],
                                 opening_min=0, opening_max=1, source="test", pads_hash=gname))
        for name, version, gname, distance, replace in ops:
            with store.write() as s:
                prow = s.scalar(sa.select(PartRow).where(PartRow.content_hash == f"{version:064x}"))
                if prow is None:
                    prow = PartRow(content_hash=f"{version:064x}", units="mm", name=name, source_path="-",
                                   triangle_count=0, bounds=[], mesh=b"")
                    s.add(prow)
                    s.flush()
                    s.add(AnalysisRow(part_id=prow.id, settings_hash="x", settings={}, face_count=0, seconds=0))
                    s.flush()
                try:
                    repo.point_name(s, name, prow, replace)
                except ConflictError:
                    assert names[name] != version and not replace
                    continue
                names[name] = version
                aid = s.scalar(sa.select(AnalysisRow.id).where(AnalysisRow.part_id == prow.id))
                gid = s.scalar(sa.select(GripperRow.id).where(GripperRow.name == gname))
                row = RunRow(analysis_id=aid, gripper_id=gid, settings_hash=f"{distance}{len(runs)}",
                             settings={"distance": distance, "rotations": 6, "store_min_overlap": 50.0},
                             backend="fast", code_version="t", store_min_overlap=50, pair_count=0,
                             potential=0, suitable=0, candidate_count=0, seconds=0)
                s.add(row)
                s.flush()
                runs.append((row.id, version, gname, distance))
        for part in (None, "a", "b"):
            for gripper in (None, "g1", "g2"):
                for distance in (None, 5.0):
                    want = {}
                    for rid, version, gname, d in runs:
                        current = {v for n, v in names.items() if part in (None, n)}
                        if version in current and gripper in (None, gname) and distance in (None, d):
                            want[(version, gname)] = rid
                    with store.read() as s:
                        try:
                            got = [a.run.id for a in reads.answering_runs(s, part, gripper, distance=distance)]
                        except NotFoundError:
                            got = []
                    assert got == sorted(want.values()), (part, gripper, distance)


def test_made_current_in_a_batch_side_by_side(db_url, versions, tmp_path):
    """With -j 2 a stored version made current again comes back from its worker and only
    the name moves, as with -j 1."""
    v1, v2 = versions
    box = write_mesh(box_mesh(), tmp_path / "box.stl")
    run(["--db", db_url, "ingest", v1, "-g", GRIPPER])
    run(["--db", db_url, "ingest", v2, "-g", GRIPPER, "--replace"])
    doc = json.loads(run(["--db", db_url, "ingest", v1, box, "-g", GRIPPER, "--replace", "-j", "2",
                          "--format", "json"]).stdout)
    assert [p["status"] for p in doc["parts"]] == ["made current", "computed"]
    with open_store(db_url) as store:
        assert {g.part_hash for g in api.query(store, part="bracket")} == {_hash(v1)}
