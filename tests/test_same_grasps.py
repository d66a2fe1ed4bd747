"""The grasps stored for the samples and the shared meshes are what they were before the
package was restructured (issue 13): a fingerprint of every query record at the 50 %
storage floor, rounded to 6 decimals (the records carry 9; 6 keeps the fingerprint the same
on the lowest and newest numpy CI installs)."""

import hashlib
import json

import pytest
from conftest import SAMPLES

import gripdb

#: file -> (records, fingerprint), measured with the code before the restructuring
BEFORE = {
    "object_1.stl": (10282, "7a326e27321bb040"),
    "object_2.stl": (2034, "801efb2244982442"),
    # issue 20: 4 more at the storage floor, pair 6 (the tilted one) at 49.998195 %: half
    # the jaw on the face to float32 rounding, within the 1 µm contact tolerance of 50 %
    "object_3.stl": (3682, "ce1f7ec15c6d93b6"),
    "build123d_cyl_w_rect_hole.stl": (142, "3f0d8316062bfd35"),
    # issue 20: 2 more at the floor (49.99806 %, within the 1 µm contact tolerance)
    "trimesh_1002_tray_bottom.STL": (26648, "468e4c648f6569dd"),
    "trimesh_counter.unitsmm.STL": (14790, "94d9944e230d1150"),
}


def _r6(o):
    if isinstance(o, float):
        return round(o, 6) + 0.0
    if isinstance(o, list):
        return [_r6(x) for x in o]
    if isinstance(o, dict):
        return {k: _r6(v) for k, v in o.items()}
    return o


#: record fields added since the fingerprints were taken (none of them changes a grasp)
ADDED = ("collision_free", "grasp_id", "run_id", "part_hash", "units", "brep_faces_a", "brep_faces_b",
         "security", "security_slip", "security_twist", "com_distance", "patch_a", "patch_b")


def fingerprint(grasps: list[dict]) -> str:
    same = [{k: v for k, v in g.items() if k not in ADDED} for g in grasps]
    return hashlib.sha256(json.dumps(_r6(same), sort_keys=True).encode()).hexdigest()[:16]


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_the_same_grasps_as_before(name, tmp_path):
    path = SAMPLES / name
    if not path.exists():
        from conftest import need_shared

        path = need_shared(name)
    store = gripdb.open_store(f"sqlite:///{tmp_path}/same.sqlite")
    try:
        gripdb.ingest(store, str(path), "jaw-20x30")
        grasps = gripdb.query(store, part=name.rsplit(".", 1)[0], min_overlap=50)
    finally:
        store.dispose()
    assert (len(grasps), fingerprint(grasps)) == BEFORE[name]


def test_the_package_root_api():
    """What a notebook uses is at the root, imported on first use."""
    import subprocess
    import sys

    code = ("import sys, gripdb; assert 'gripdb.api' not in sys.modules; "
            "from gripdb import hookimpl, ingest, query, open_store, Gripper, IngestPlan, RunSettings; "
            "assert 'gripdb.api' in sys.modules; print(sorted(gripdb.__all__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "ingest" in out.stdout
    with pytest.raises(AttributeError):
        gripdb.no_such_name  # noqa: B018
