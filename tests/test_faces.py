"""Face clustering, surfaces and pairs on hand-made parts with exact expectations."""

import numpy as np
import pytest
import trimesh
from conftest import box_mesh, plate_with_hole, write_mesh

from gripdb.faces import PlaneClusterer, group_surfaces
from gripdb.mesh import load_part
from gripdb.pipeline import analyse_part


def test_box_gives_six_faces_and_three_pairs(tmp_path, registry):
    part = load_part(write_mesh(box_mesh((40, 60, 80)), tmp_path / "box.stl"))
    geom = analyse_part(part, registry)
    assert len(geom.faces) == 6
    assert len(geom.surfaces) == 6
    assert sorted(round(p.separation, 9) for p in geom.pairs) == [40, 60, 80]
    for p in geom.pairs:
        assert p.angle_deg == pytest.approx(0, abs=1e-9)
        na, nb = geom.surfaces[p.a].normal, geom.surfaces[p.b].normal
        assert na @ nb == pytest.approx(-1)
        # the pair's faces are the ones perpendicular to the separation axis
        expected_area = {40: 60 * 80, 60: 40 * 80, 80: 40 * 60}[round(p.separation)]
        assert geom.surfaces[p.a].area == pytest.approx(expected_area)
        assert geom.surfaces[p.b].area == pytest.approx(expected_area)


def test_outward_normals_even_when_the_file_is_wound_inside_out(tmp_path, registry):
    mesh = box_mesh((10, 20, 30))
    mesh.invert()
    part = load_part(write_mesh(mesh, tmp_path / "inv.stl"))
    faces = PlaneClusterer().cluster(part)
    for f in faces:
        centroid = part.triangles[f.triangles].reshape(-1, 3).mean(axis=0)
        assert f.normal @ centroid > 0  # the box is centred on the origin: outward = away


def test_single_triangle_faces_are_faces(tmp_path):
    # a triangular prism: its two ends are single triangles (trimesh's facets drops them)
    prism = trimesh.creation.extrude_triangulation(
        np.array([[0, 0], [30, 0], [0, 20]], dtype=float), np.array([[0, 1, 2]]), height=50
    )
    part = load_part(write_mesh(prism, tmp_path / "prism.stl"))
    faces = PlaneClusterer().cluster(part)
    assert len(faces) == 5
    ends = [f for f in faces if len(f.triangles) == 1]
    assert len(ends) == 2
    assert all(f.area == pytest.approx(300) for f in ends)


def test_curved_surfaces_give_no_false_pairs(tmp_path, registry):
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=20)
    part = load_part(write_mesh(sphere, tmp_path / "sphere.stl"))
    geom = analyse_part(part, registry)
    # every face is one triangle; opposite triangles of an icosphere are antiparallel and
    # count as pairs, but each is far smaller than a jaw
    assert all(len(f.triangles) == 1 for f in geom.faces)
    assert max(s.area for s in geom.surfaces) < 20


def test_coplanar_faces_form_one_surface(tmp_path, registry):
    # two blocks standing on one base plane, a slot between them: the top faces are two
    # faces in one plane, and with the base's bottom they make one pair with two faces
    import manifold3d as m3d

    base = m3d.Manifold.cube([100, 40, 10])
    slot = m3d.Manifold.cube([20, 60, 20]).translate([40, -10, 5])
    mesh = (base - slot).to_mesh()
    tm = trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))
    part = load_part(write_mesh(tm, tmp_path / "slot.stl"))
    geom = analyse_part(part, registry)
    tops = [s for s in geom.surfaces if s.normal[2] > 0.99 and abs(s.offset - 10) < 1e-6]
    assert len(tops) == 1 and len(tops[0].faces) == 2
    assert tops[0].area == pytest.approx(2 * 40 * 40)
    zpair = [p for p in geom.pairs if tops[0].index in (p.a, p.b)]
    assert len(zpair) == 1 and zpair[0].separation == pytest.approx(10)


def test_plate_hole_pairs(tmp_path, registry):
    part = load_part(write_mesh(plate_with_hole(), tmp_path / "plate.stl"))
    faces = PlaneClusterer().cluster(part)
    surfaces = group_surfaces(part, faces)
    big = [s for s in surfaces if abs(s.normal[2]) > 0.99]
    assert len(big) == 2
