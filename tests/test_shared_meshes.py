"""Real CAD meshes from public repositories (../shared/meshes; skipped when absent).

Expectations follow the files' descriptions in ../shared/meshes/SOURCES.md.
"""

import numpy as np
import pytest
from conftest import need_shared

from gripdb.geometry import signed_area
from gripdb.mesh import load_part
from gripdb.pipeline import analyse_part, compute_grasps
from gripdb.settings import RunSettings


def run(registry, name, units="mm", distance=5.0):
    part = load_part(need_shared(name), units=units)
    geom = analyse_part(part, registry)
    res = compute_grasps(geom, registry.get("gripper", "jaw-20x30"), registry.get("backend", "vatti"),
                         RunSettings(distance=distance))
    return part, geom, res


def test_cylinder_end_discs_have_a_rectangular_hole(registry):
    part, geom, res = run(registry, "build123d_cyl_w_rect_hole.stl")
    ends = [s for s in geom.surfaces if abs(s.normal[2]) > 0.999 or abs(s.normal[0]) > 0.999 or abs(s.normal[1]) > 0.999]
    big = sorted(ends, key=lambda s: -s.area)[:2]
    for s in big:
        rings = geom.regions[s.index].rings
        assert sum(signed_area(r) > 0 for r in rings) == 1
        holes = [r for r in rings if signed_area(r) < 0]
        assert len(holes) == 1 and len(holes[0]) == 4  # the rectangular hole
    pair = [p for p in geom.pairs if {p.a, p.b} == {big[0].index, big[1].index}]
    assert len(pair) == 1 and pair[0].separation == pytest.approx(40, abs=1e-4)
    assert res.suitable == 0  # r_in 8.2 mm: a 20 x 30 jaw never fits around the hole


def test_imu_in_metres_is_grippable_once_converted(registry):
    _, _, in_file_units = run(registry, "trimesh_ADIS16480.STL", units="mm")
    assert in_file_units.potential == 0
    part, geom, res = run(registry, "trimesh_ADIS16480.STL", units="m")
    assert np.ptp(part.vertices, axis=0).max() == pytest.approx(47, abs=1)
    assert res.suitable > 0
    assert any(abs(p.separation - 14) < 0.1 for p in geom.pairs)


def test_featuretype_stl_and_split_ply_agree(registry):
    _, g_stl, r_stl = run(registry, "trimesh_featuretype.STL", units="in")
    _, g_ply, r_ply = run(registry, "trimesh_featuretype.ply", units="in")
    seps = lambda g: sorted(round(p.separation, 3) for p in g.pairs)  # noqa: E731
    assert seps(g_stl) == seps(g_ply)
    assert r_stl.potential == r_ply.potential
    assert any(abs(p.separation - 63.5) < 1e-3 for p in g_stl.pairs)


def test_block_beyond_every_opening_has_no_pairs_in_range(registry):
    _, geom, res = run(registry, "trimesh_large_block.STL")
    # one side is slanted (x runs 0..185 mm across it): two true pairs, both too wide
    assert len(geom.pairs) == 2 and min(p.separation for p in geom.pairs) > 200
    assert res.potential == 0 and res.pairs_used == []


@pytest.mark.parametrize("name", ["trimesh_unit_sphere.STL", "assimp_sphereWithHole.stl", "trimesh_teapot.stl"])
def test_curved_parts_give_nothing(registry, name):
    _, _, res = run(registry, name)
    assert res.suitable == 0 and len(res.candidates["x"]) == 0


def test_box_assembly_in_inches_grips_across_bodies(registry):
    _, geom, res = run(registry, "trimesh_box.STL", units="in", distance=15.0)
    assert res.suitable > 0
    seps = {round(p.separation, 1) for p in geom.pairs}
    assert {95.2, 114.3} <= seps


def test_sloping_hole_projected_overlap(registry):
    """The hole's openings are offset, so the pair's common area is smaller than a face."""
    from gripdb.clipping.clipper import region_intersection_area
    from gripdb.placement import project_region

    _, geom, _ = run(registry, "prusaslicer_sloping_hole.obj")
    p = max(geom.pairs, key=lambda q: geom.surfaces[q.a].area)
    a = geom.regions[p.a]
    b = project_region(geom.regions[p.b], geom.frames[p.b], geom.frames[p.a])
    assert a.area == pytest.approx(1159, abs=1)
    assert region_intersection_area(a, b) == pytest.approx(963.9, abs=1)
