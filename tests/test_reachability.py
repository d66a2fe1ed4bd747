"""Reachable grasps end to end: a gripper with a body, stored collisions, resting poses and
the query's filters, checked against an independent mesh-box test (python-fcl)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SAMPLES, SHARED_MESHES

import gripdb
from gripdb.body import GripperBody, effective_clearance
from gripdb.cli import cli

fcl = pytest.importorskip("fcl")
from test_collision import winding_inside  # noqa: E402  (needs fcl too)

BODY = ["--finger", "10x40", "--palm", "30", "--clearance", "0", "--opening", "0..200"]
SHRINK = 2e-3  # twice the check's grazing tolerance (1 µm): deeper than that is a collision


def run(args, code=0):
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == code, (res.output, res.stderr)
    return res


def fcl_hits(mesh, grasps, body: GripperBody, jaw, opening_max=200.0, shrink=SHRINK) -> np.ndarray:
    """Independently of gripdb.collision: does any box of the body (fingers' sweeps, palm),
    placed by each record's pose and width and pulled in by ``shrink``, meet the part's
    surface (fcl) or lie inside its material (the winding number of its centre)?"""
    m = fcl.BVHModel()
    m.beginModel(len(mesh.vertices), len(mesh.faces))
    m.addSubModel(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int32))
    m.endModel()
    part = fcl.CollisionObject(m, fcl.Transform())
    hits = np.zeros(len(grasps), dtype=bool)
    centres, owners = [], []
    for k, g in enumerate(grasps):
        pose = np.asarray(g["pose"])
        w = g["width"]
        c = float(effective_clearance(body, w, opening_max))
        for vol in body.volumes(jaw):
            pts = vol.corners(0.5 * w, 0.5 * w, c)
            lo, hi = pts.min(axis=0) + shrink, pts.max(axis=0) - shrink
            centre = pose[:3, :3] @ (0.5 * (lo + hi)) + pose[:3, 3]
            box = fcl.CollisionObject(fcl.Box(*(hi - lo)), fcl.Transform(pose[:3, :3], centre))
            if fcl.collide(part, box, fcl.CollisionRequest(), fcl.CollisionResult()):
                hits[k] = True
            elif mesh.is_watertight:
                centres.append(centre)
                owners.append(k)
    if centres:
        inside = winding_inside(np.asarray(mesh.vertices), np.asarray(mesh.faces), np.array(centres))
        hits[np.array(owners)[inside]] = True
    return hits


@pytest.fixture(scope="module")
def bodied_db(tmp_path_factory):
    db = str(tmp_path_factory.mktemp("reach") / "r.sqlite")
    run(["-q", "--db", db, "gripper", "add", "generic", "--rect", "20x30", *BODY])
    run(["-q", "--db", db, "ingest", *(str(SAMPLES / f"object_{k}.stl") for k in (1, 2, 3)),
         "-g", "generic", "-j", "1"])
    return db


def query(db, *args):
    return json.loads(run(["--db", db, "query", "-g", "generic", "--format", "json", *args]).output)["grasps"]


def mesh_of(name):
    import trimesh

    return trimesh.load(str(SAMPLES / f"{name}.stl"), force="mesh")


@pytest.mark.parametrize("name", ["object_1", "object_2", "object_3"])
def test_every_returned_grasp_is_free_and_the_colliding_ones_collide(bodied_db, name):
    free = query(bodied_db, "-p", name, "--min-overlap", "90")
    everything = query(bodied_db, "-p", name, "--min-overlap", "90", "--include-colliding")
    colliding = [g for g in everything if g["collision_free"] is False]
    assert free and colliding, "the samples have both kinds"
    assert all(g["collision_free"] is True for g in free)
    assert len(free) + len(colliding) == len(everything)
    body = GripperBody(10, 40, 30, 0)
    jaw = gripdb.rectangle(20, 30)
    mesh = mesh_of(name)
    assert not fcl_hits(mesh, free, body, jaw).any()
    # the colliding ones meet the part even with every box pulled in by 0.25 µm
    assert fcl_hits(mesh, colliding, body, jaw, shrink=2.5e-4).all()


def test_a_gripper_with_the_same_pads_reuses_the_overlaps(bodied_db):
    run(["-q", "--db", bodied_db, "gripper", "add", "generic-wide", "--rect", "20x30",
         "--finger", "12x40", "--palm", "40", "--clearance", "5", "--opening", "0..200"])
    out = json.loads(run(["--db", bodied_db, "ingest", str(SAMPLES / "object_1.stl"),
                          "-g", "generic-wide", "--format", "json"]).output)["parts"][0]
    first = query(bodied_db, "-p", "object_1", "--min-overlap", "50", "--include-colliding")
    wide = json.loads(run(["--db", bodied_db, "query", "-g", "generic-wide", "-p", "object_1",
                           "--min-overlap", "50", "--include-colliding", "--format", "json"]).output)["grasps"]
    key = lambda g: (g["pair"], g["x"], g["y"], g["angle_deg"])  # noqa: E731
    assert sorted(map(key, first)) == sorted(map(key, wide))
    # a body holding the other one reaches no more (on object_1 the same: nothing of the
    # block stands outside its gripped faces, so thicker fingers and clearance meet nothing)
    assert out["reachable"] <= sum(g["collision_free"] for g in first)


def test_poses_of_every_sample(bodied_db):
    for k in (1, 2, 3):
        doc = json.loads(run(["--db", bodied_db, "poses", f"object_{k}", "--format", "json"]).output)
        poses = doc["poses"]
        assert poses and abs(sum(p["probability"] for p in poses) - 1) < 1e-9
        assert [p["index"] for p in poses] == list(range(len(poses)))
        assert all(a["probability"] >= b["probability"] for a, b in zip(poses, poses[1:], strict=False))
        for p in poses:
            t = np.asarray(p["transform"])
            assert t.shape == (4, 4) and np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-8)
            assert np.linalg.det(t[:3, :3]) > 0
            v = mesh_of(f"object_{k}").vertices @ t[:3, :3].T + t[:3, 3]
            assert abs(v[:, 2].min()) < 1e-6  # resting on the table


@pytest.mark.parametrize("name", ["object_1", "object_2", "object_3"])
def test_resting_pose_keeps_the_gripper_above_the_table(bodied_db, name):
    poses = json.loads(run(["--db", bodied_db, "poses", name, "--format", "json"]).output)["poses"]
    body, jaw = GripperBody(10, 40, 30, 0), gripdb.rectangle(20, 30)
    everything = query(bodied_db, "-p", name, "--min-overlap", "90")
    for k in range(min(len(poses), 3)):
        t = np.asarray(poses[k]["transform"])
        kept = query(bodied_db, "-p", name, "--min-overlap", "90", "--resting-pose", str(k))
        assert len(kept) <= len(everything)
        kept_keys = {(g["pair"], g["x"], g["y"], g["angle_deg"]) for g in kept}
        for g in everything:
            pose = np.asarray(g["pose"])
            pts = [np.asarray(g["contact_a"]), np.asarray(g["contact_b"])]
            for vol in body.volumes(jaw):
                local = vol.corners(0.5 * g["width"], 0.5 * g["width"], 0.0)
                pts.append(local @ pose[:3, :3].T + pose[:3, 3])
            z = np.concatenate(pts) @ t[2, :3] + t[2, 3]
            above = z.min() >= -1e-4
            assert above == ((g["pair"], g["x"], g["y"], g["angle_deg"]) in kept_keys), (k, g["x"], z.min())
        for g in kept:
            assert np.allclose(np.asarray(g["pose_table"]), t @ np.asarray(g["pose"]), atol=1e-6)
        cone = query(bodied_db, "-p", name, "--min-overlap", "90", "--resting-pose", str(k),
                     "--approach-cone", "5")
        for g in cone:
            z = np.asarray(g["pose_table"])[:3, 2]
            assert np.degrees(np.arccos(np.clip(-z[2], -1, 1))) <= 5 + 1e-6


def test_a_top_down_pick_is_found_wherever_one_fits(bodied_db):
    """object_3's grip pair is tilted 36.87° off the axes: the paper's 60° steps miss
    straight down in some resting pose, the extra per-pose rotation finds it."""
    poses = json.loads(run(["--db", bodied_db, "poses", "object_3", "--format", "json"]).output)["poses"]
    found = 0
    for k in range(len(poses)):
        found += len(query(bodied_db, "-p", "object_3", "--min-overlap", "90", "--resting-pose", str(k),
                           "--approach-cone", "0.01"))
    assert found > 0


def test_body_options_and_errors(tmp_path):
    db = str(tmp_path / "b.sqlite")
    run(["-q", "--db", db, "gripper", "add", "b", "--rect", "20x30", *BODY])
    shown = json.loads(run(["--db", db, "gripper", "show", "b", "--format", "json"]).output)
    assert shown["body"]["finger_thickness"] == 10 and shown["body"]["palm_depth"] == 30
    assert shown["pads_hash"] != shown["definition_hash"]
    for args, words in ((["--palm", "30"], "--palm describes a body"),
                        (["--finger", "10x40"], "a body needs --palm"),
                        (["--finger", "-1x40", "--palm", "30"], "finger thickness must be > 0"),
                        (["--finger", "nanx40", "--palm", "30"], "not a finite number"),
                        (["--finger", "10x40", "--palm", "30", "--clearance", "-2"], "clearance must be >= 0")):
        res = CliRunner().invoke(cli, ["--db", db, "gripper", "add", "bad", "--rect", "20x30", *args])
        assert res.exit_code == 2, res.output
        assert words in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    toml = tmp_path / "g.toml"
    toml.write_text('jaw_a = {rect = [20, 31]}\nopening = [0, 200]\n[body]\nfinger = [10, 40]\npalm = 30\n')
    run(["-q", "--db", db, "gripper", "add", "t", "--from", str(toml)])
    assert json.loads(run(["--db", db, "gripper", "show", "t", "--format", "json"]).output)["body"]["finger_length"] == 40


def test_grippers_without_a_body_say_nothing_of_collisions(tmp_path):
    db = str(tmp_path / "n.sqlite")
    run(["-q", "--db", db, "ingest", str(SAMPLES / "object_1.stl"), "-g", "jaw-20x30"])
    grasps = json.loads(run(["--db", db, "query", "-p", "object_1", "--limit", "3", "--format", "json"]).output)["grasps"]
    assert grasps and all(g["collision_free"] is None for g in grasps)
    res = run(["--db", db, "query", "-p", "object_1", "--resting-pose", "99"], code=4)
    assert "no pose 99" in res.stderr
    res = run(["--db", db, "query", "-p", "object_1", "--approach-cone", "10"], code=2)
    assert "--approach-cone" in res.stderr


@pytest.mark.skipif(not SHARED_MESHES.is_dir(), reason="../shared/meshes is not present")
@pytest.mark.parametrize("name", ["trimesh_1002_tray_bottom.STL", "build123d_cyl_w_rect_hole.stl",
                                  "prusaslicer_sloping_hole.obj"])
def test_shared_meshes_returned_grasps_are_free(tmp_path, name):
    import trimesh

    path = SHARED_MESHES / name
    if not path.exists():
        pytest.skip(f"{name} is not present")
    db = str(tmp_path / "s.sqlite")
    run(["-q", "--db", db, "gripper", "add", "generic", "--rect", "20x30", *BODY])
    run(["-q", "--db", db, "ingest", str(path), "-g", "generic"])
    part = name.rsplit(".", 1)[0]
    free = query(db, "-p", part, "--min-overlap", "50", "--limit", "300")
    if not free:
        pytest.skip(f"{name}: no collision-free grasp at 50 %")
    mesh = trimesh.load(str(path), force="mesh")
    mesh.merge_vertices()
    assert not fcl_hits(mesh, free, GripperBody(10, 40, 30, 0), gripdb.rectangle(20, 30)).any()
