"""The large-part fast paths (issue 19, item 8) give what the plain algorithms give.

Each fast path is checked against a plain reference written here (the code the fast path
replaced, or numpy's own call), on random inputs drawn by hypothesis: the same vertices,
faces, edge pairs, boundary edges and rings, bit for bit.
"""

import copy
import tempfile
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import box_mesh, plate_with_hole, write_mesh
from hypothesis import given, settings
from hypothesis import strategies as st

from gripdb import _meshkernel as _mk
from gripdb import contours, mesh
from gripdb.contours import boundary_edges, string_rings
from gripdb.errors import InputError
from gripdb.faces import PlaneClusterer, edge_adjacency, group_surfaces
from gripdb.tolerances import DEFAULT

SETTINGS = settings(max_examples=60, deadline=None)


@st.composite
def meshes(draw, dtype=np.float64):
    """Triangles over a few distinct points, each point repeated many times (as an STL's
    corners are), with -0.0 beside 0.0, points 1e-9 apart (one after rounding to 8
    decimals), degenerate triangles and unreferenced vertices."""
    n_pts = draw(st.integers(1, 12))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    base = rng.integers(-3, 4, size=(n_pts, 3)).astype(np.float64)
    base[rng.random(n_pts) < 0.3] *= -0.0  # signed zeros where a coordinate is 0
    near = base + rng.choice([0.0, 1e-9, 0.5], size=(n_pts, 1))
    pts = np.concatenate([base, near]).astype(dtype)
    n_v = draw(st.integers(3, 60))
    vertices = pts[rng.integers(0, len(pts), size=n_v)]
    n_f = draw(st.integers(1, 40))
    faces = rng.integers(0, n_v, size=(n_f, 3))
    return vertices, faces


def _merge_reference(vertices, faces, digits, scale):
    """trimesh's merge_vertices, plainly: the referenced vertices (float64, times
    ``scale``) grouped by np.unique of their rounded positions, each group's first
    occurrence kept, the groups numbered in order of first occurrence."""
    used = np.unique(faces)
    v = vertices[used].astype(np.float64)
    if scale != 1.0:
        v = v * scale
    keys = np.round(v * 10.0**digits).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    new_index = np.full(len(vertices), -1, dtype=np.int64)
    new_index[used] = rank[inverse.ravel()]
    return v[np.sort(first)], new_index[faces]


@SETTINGS
@given(meshes(np.float64), st.booleans(), st.sampled_from([1.0, 10.0, 25.4, 1000.0]))
def test_merging_vertices_is_trimeshs_merge(m, as_float32, scale):
    vertices, faces = m
    if as_float32:  # (a binary STL's corners, merged before they are widened)
        vertices = vertices.astype(np.float32)
    got_v, got_f = mesh.merge_vertices(vertices, faces, mesh.MERGE_DIGITS, scale)
    want_v, want_f = _merge_reference(vertices, faces, mesh.MERGE_DIGITS, scale)
    assert got_v.dtype == np.float64
    assert got_v.tobytes() == want_v.tobytes()
    assert np.array_equal(got_f, want_f)


def test_merging_a_large_soup_grows_the_table_and_keeps_every_vertex():
    # (the table starts at a quarter of the rows: distinct rows make it grow many times)
    rng = np.random.default_rng(7)
    vertices = rng.integers(-10**6, 10**6, size=(30_000, 3)).astype(np.float64) * 1e-3
    faces = rng.integers(0, len(vertices), size=(40_000, 3))
    got_v, got_f = mesh.merge_vertices(vertices, faces)
    want_v, want_f = _merge_reference(vertices, faces, mesh.MERGE_DIGITS, 1.0)
    assert got_v.tobytes() == want_v.tobytes() and np.array_equal(got_f, want_f)


def test_the_merge_digits_are_trimeshs():
    from trimesh import tol, util

    assert mesh.MERGE_DIGITS == int(util.decimal_to_digits(tol.merge))


def _edges_reference(faces, n_vertices):
    """The edge facts as the stable-sort code computed them."""
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    tri = np.repeat(np.arange(len(faces)), 3)
    key = directed.min(axis=1) * np.int64(n_vertices) + directed.max(axis=1)
    order = np.argsort(key, kind="stable")
    _, starts, counts = np.unique(key[order], return_index=True, return_counts=True)
    two = starts[counts == 2]
    pairs = np.column_stack([tri[order[two]], tri[order[two + 1]]])
    bad = np.repeat(counts != 2, counts)
    open_tris = np.unique(tri[order[bad]])
    dkey = directed[:, 0] * np.int64(n_vertices) + directed[:, 1]
    return bool((counts == 2).all()), len(np.unique(dkey)) == len(dkey), pairs, open_tris


@SETTINGS
@given(meshes())
def test_edges_are_counted_as_before(m):
    vertices, faces = m
    e = mesh._Edges(faces, len(vertices))
    watertight, wound, pairs, open_tris = _edges_reference(faces, len(vertices))
    assert (e.watertight, e.wound) == (watertight, wound)
    assert np.array_equal(e.pairs.reshape(-1, 2), pairs.reshape(-1, 2))
    assert np.array_equal(e.open_triangles, open_tris)


@SETTINGS
@given(meshes())
def test_boundary_edges_are_the_edges_used_once(m):
    _, faces = m
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, inverse, counts = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True,
                                   return_counts=True)
    want = directed[counts[inverse.reshape(-1)] == 1]
    assert np.array_equal(boundary_edges(faces), want)


@SETTINGS
@given(st.lists(st.integers(3, 9), min_size=1, max_size=5), st.integers(0, 2**32 - 1),
       st.sampled_from(["whole", "cut", "rho"]))
def test_rings_that_touch_nowhere_are_strung_as_in_general(sizes, seed, damage):
    rng = np.random.default_rng(seed)
    ids = rng.permutation(200)[: sum(sizes)]
    edges, k = [], 0
    for n in sizes:  # disjoint rings
        ring = ids[k : k + n]
        k += n
        edges += [(ring[i], ring[(i + 1) % n]) for i in range(n)]
    edges = np.array(edges)[rng.permutation(len(edges))]
    if damage == "cut":  # an open ring
        edges = edges[1:]
    elif damage == "rho":  # an edge into a ring from outside it
        edges = np.concatenate([edges, [[999, edges[0, 1]]]])
    points = {int(v): rng.random(2) for v in np.unique(edges)}
    pairs = edges.tolist()
    try:
        want = contours._string_touching_rings(pairs, points)
    except InputError:
        with pytest.raises(InputError):
            string_rings(edges, points)
        return
    assert string_rings(edges, points) == want


@pytest.mark.parametrize("make", [
    lambda: box_mesh(),
    lambda: plate_with_hole().subdivide(),
    lambda: trimesh.creation.icosphere(subdivisions=2, radius=10),
])
def test_the_cleanings_edge_pairs_are_the_clusterings_adjacency(tmp_path, make):
    part = mesh.load_part(write_mesh(make(), tmp_path / "closed.stl"))
    assert part.edge_pairs is not None
    assert np.array_equal(part.edge_pairs, edge_adjacency(part.faces))


def test_an_open_mesh_has_no_edge_pairs_and_clusters_as_before(tmp_path):
    box = box_mesh()
    box.update_faces(np.arange(len(box.faces)) != 0)  # one triangle missing
    part = mesh.load_part(write_mesh(box, tmp_path / "open.stl"))
    assert part.edge_pairs is None
    assert len(PlaneClusterer().cluster(part)) == 6


@pytest.mark.parametrize("sample", ["object_1.stl", "object_3.stl"])
def test_projections_said_apart_do_not_overlap(registry, sample):
    from pathlib import Path

    from gripdb.clipping.clipper import region_intersection_area
    from gripdb.contours import projections_apart
    from gripdb.geometry import Region
    from gripdb.pipeline import analyse_part
    from gripdb.placement import project_region

    part = mesh.load_part(str(Path(__file__).parent.parent / "samples" / sample))
    geom = analyse_part(part, registry)
    have = [i for i, r in enumerate(geom.regions) if r is not None]
    n = [geom.surfaces[i].normal for i in range(len(geom.surfaces))]
    # facing each other, as a pair's surfaces do (a perpendicular one projects to a line)
    pairs = [(a, b) for a in have for b in have if n[a] @ n[b] < -0.5][:3000]
    apart = projections_apart(pairs, geom.regions, geom.frames)
    assert apart.any() or sample == "object_1.stl"  # (object_1: every box overlaps)
    for (a, b), far in zip(pairs, apart, strict=True):
        area = region_intersection_area(
            geom.regions[a], project_region(Region(rings=geom.regions[b].rings), geom.frames[b], geom.frames[a]))
        if far:
            assert area == 0


@st.composite
def fans(draw):
    """Triangles over a few vertices with one vertex in many of them (a cone's apex: its
    edges' bucket is longer than the counting sort's insertion sort takes)."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n_v = draw(st.integers(3, 80))
    n_f = draw(st.integers(1, 120))
    faces = rng.integers(0, n_v, size=(n_f, 3))
    apex = rng.random(n_f) < draw(st.floats(0, 1))
    faces[apex, rng.integers(0, 3, size=int(apex.sum()))] = 0
    return faces


@SETTINGS
@given(fans())
def test_edge_runs_are_a_stable_sort_by_undirected_edge(faces):
    n_v = int(faces.max()) + 1
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = directed.min(axis=1) * n_v + directed.max(axis=1)
    want = np.argsort(key, kind="stable")
    order, bounds = _mk.edge_runs(np.ascontiguousarray(faces), n_v)
    assert np.array_equal(order, want)
    k = key[want]
    assert np.array_equal(bounds, np.flatnonzero(np.r_[True, k[1:] != k[:-1], True]))
    # and the edge facts from them are the sort's, on meshes with long fans too
    watertight, wound, pairs, open_tris = _edges_reference(faces, n_v)
    e = mesh._Edges(faces, n_v)
    assert (e.watertight, e.wound) == (watertight, wound)
    assert np.array_equal(e.pairs.reshape(-1, 2), pairs.reshape(-1, 2))
    assert np.array_equal(e.open_triangles, open_tris)


@SETTINGS
@given(st.integers(1, 60), st.lists(st.tuples(st.integers(0, 59), st.integers(0, 59)), max_size=120))
def test_components_are_scipys(n, edges):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    e = np.array([(a % n, b % n) for a, b in edges], dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    want_n, want = connected_components(graph, directed=False)
    got_n, got = _mk.components(n, e)
    assert got_n == want_n and np.array_equal(got, want)


@SETTINGS
@given(meshes())
def test_compiled_triangle_normals_and_volumes_are_numpys(m):
    from gripdb.faces import triangle_normals
    from gripdb.geometry import cross3

    vertices, faces = m
    vertices = vertices * np.float64(1.37)  # (not integers: rounding in every product)
    normals, areas = _mk.triangle_normals(vertices, faces)
    want_n, want_a = triangle_normals(vertices[faces])
    assert normals.tobytes() == want_n.tobytes() and areas.tobytes() == want_a.tobytes()
    body = np.arange(len(faces)) % 3
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    bc = cross3(b, c)
    det = a[:, 0] * bc[:, 0] + a[:, 1] * bc[:, 1] + a[:, 2] * bc[:, 2]
    want_v = np.bincount(body, weights=det, minlength=3)
    assert _mk.body_volumes(vertices, faces, body, 3).tobytes() == want_v.tobytes()


@SETTINGS
@given(meshes(), st.floats(0.9, 1.0), st.floats(0, 0.6))
def test_coplanar_pairs_are_the_plane_test_written_out(m, cos_max, ptol):
    vertices, faces = m
    normals, _ = _mk.triangle_normals(vertices, faces)
    rng = np.random.default_rng(len(faces))
    pairs = rng.integers(0, len(faces), size=(3 * len(faces), 2))

    def dot(a, b):
        return (a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]) + a[..., 2] * b[..., 2]

    i, j = pairs[:, 0], pairs[:, 1]
    ok = dot(normals[i], normals[j]) >= cos_max
    d_i, d_j = dot(normals[i], vertices[faces[i, 0]]), dot(normals[j], vertices[faces[j, 0]])
    for c in range(3):
        ok &= np.abs(dot(normals[i], vertices[faces[j, c]]) - d_i) <= ptol
        ok &= np.abs(dot(normals[j], vertices[faces[i, c]]) - d_j) <= ptol
    got = _mk.coplanar_pairs(vertices, faces, normals, pairs, cos_max, ptol)
    assert np.array_equal(got, ok)


@SETTINGS
@given(fans())
def test_first_triangles_are_the_first_of_each_vertex_set(faces):
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    assert np.array_equal(_mk.first_triangles(np.ascontiguousarray(faces)), np.sort(first))


@SETTINGS
@given(meshes(), st.integers(1, 6), st.floats(0, 0.5))
def test_group_fits_are_numpys(m, n_groups, ptol):
    vertices, faces = m
    vertices = vertices * np.float64(1.37)
    normals, areas = _mk.triangle_normals(vertices, faces)
    labels = np.arange(len(faces)) % n_groups
    order, bounds = _mk.group_order(labels, n_groups)
    assert np.array_equal(order, np.argsort(labels, kind="stable"))
    assert np.array_equal(bounds, np.r_[0, np.cumsum(np.bincount(labels, minlength=n_groups))])
    n, d, a, flat = _mk.plane_fits(vertices, faces, normals, areas, order, bounds, ptol)
    heights = _mk.mean_heights(vertices, faces, order, bounds, np.nan_to_num(n))
    means = _mk.corner_means(vertices, faces, order, bounds)
    for g in range(n_groups):
        grp = order[bounds[g]:bounds[g + 1]]
        if not len(grp):
            assert means[g].tolist() == [0.0, 0.0, 0.0]
            continue
        corners = vertices[faces[grp]].reshape(-1, 3)
        assert np.allclose(means[g], corners.mean(axis=0), rtol=1e-12, atol=1e-12)
        want_n = (normals[grp] * areas[grp][:, None]).sum(axis=0)
        if not np.linalg.norm(want_n) > 1e-9:
            continue  # (the normals cancel: no plane)
        want_n /= np.linalg.norm(want_n)
        assert np.allclose(n[g], want_n, rtol=1e-12, atol=1e-12)
        dist = corners @ n[g]
        assert np.isclose(d[g], dist.mean(), rtol=1e-12, atol=1e-12)
        assert np.isclose(heights[g], d[g], rtol=1e-12, atol=1e-12)
        assert np.isclose(a[g], areas[grp].sum(), rtol=1e-12, atol=1e-12)
        dev = np.abs(dist - d[g]).max()
        if abs(dev - ptol) > 1e-9:  # (away from the tolerance: the same answer)
            assert bool(flat[g]) == (len(grp) == 1 or dev <= ptol)


def test_a_regions_triangles_are_projected_when_first_read(registry):
    import pickle
    from pathlib import Path

    from gripdb.contours import project_triangles
    from gripdb.geometry import Later, Region
    from gripdb.pipeline import analyse_part

    calls = []

    def counted(*args):
        calls.append(1)
        return project_triangles(*args)

    part = mesh.load_part(str(Path(__file__).parent.parent / "samples" / "object_1.stl"))
    geom = analyse_part(part, registry)
    i = next(k for k, r in enumerate(geom.regions) if r is not None and len(r.triangles) > 1)
    frame = geom.frames[i]
    want = geom.regions[i].triangles
    tris = next(part.faces[f.triangles] for f in geom.faces if f.surface == i)
    r = Region(rings=geom.regions[i].rings, triangles=Later(counted, frame, part.vertices, tris))
    assert not calls  # (not made until read)
    assert np.array_equal(r.triangles, project_triangles(frame, part.vertices, tris))
    assert r.triangles is r.triangles and len(calls) == 1  # made once
    assert want.shape[1:] == (3, 2)
    lazy = Region(rings=r.rings, triangles=Later(counted, frame, part.vertices, tris))
    again = pickle.loads(pickle.dumps(lazy))  # pickled as the array
    assert np.array_equal(again.triangles, r.triangles) and len(calls) == 2
    assert Region(rings=[]).triangles is None


@SETTINGS
@given(meshes(), st.integers(1, 4))
def test_frame_bounds_are_the_projected_corners_box(m, n_groups):
    from gripdb.contours import Frame

    vertices, faces = m
    vertices = vertices * np.float64(1.37)
    labels = np.arange(len(faces)) % (n_groups + 1)  # (label n_groups: left out)
    order, bounds = _mk.group_order(labels, n_groups + 1)
    rng = np.random.default_rng(len(faces))
    frames = Frame.many(rng.normal(size=(n_groups, 3)), rng.normal(size=n_groups))
    got = _mk.frame_bounds(vertices, faces, order, bounds[:n_groups + 1].copy(),
                                   *(np.array([getattr(f, k) for f in frames]) for k in ("origin", "e1", "e2")))
    for g, f in enumerate(frames):
        grp = order[bounds[g]:bounds[g + 1]]
        if not len(grp):
            assert np.isnan(got[g]).all()
            continue
        uv = f.to_2d(vertices[faces[grp].ravel()])
        np.testing.assert_allclose(got[g], [*uv.min(axis=0), *uv.max(axis=0)], rtol=1e-12, atol=1e-12)


def test_a_group_whose_normals_cancel_is_not_flat():
    """Two coplanar triangles wound opposite ways: their area-weighted normals sum to zero,
    so the group has no plane (the numpy fit gave NaN and went on to split it)."""
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    faces = np.array([[0, 1, 2], [0, 2, 1]])
    normals, areas = _mk.triangle_normals(vertices, faces)
    n, _, _, flat = _mk.plane_fits(vertices, faces, normals, areas, np.arange(2), np.array([0, 2]), 1e-6)
    assert np.isnan(n).all() and not flat[0]


@pytest.mark.parametrize("call", ["mean_heights", "corner_means", "frame_bounds", "edge_runs", "components"])
def test_an_id_out_of_bounds_is_an_index_error(call):
    """(the loops do not check bounds: the ids are checked before them)"""
    vertices = np.zeros((4, 3))
    faces = np.array([[0, 1, 2], [1, 2, 3]])
    bad = np.array([0, 2])  # triangle 2 does not exist
    with pytest.raises(IndexError):
        if call == "edge_runs":
            _mk.edge_runs(np.array([[0, 1, 4]]), 4)
        elif call == "components":
            _mk.components(3, np.array([[0, 3]]))
        elif call == "frame_bounds":
            _mk.frame_bounds(vertices, faces, bad, np.array([0, 2]), np.zeros((1, 3)),
                                     np.zeros((1, 3)), np.zeros((1, 3)))
        else:
            getattr(_mk, call)(vertices, faces, bad, np.array([0, 2]), *([np.zeros((1, 3))] if call == "mean_heights" else []))


def test_a_region_pickled_before_lazy_triangles_keeps_them():
    from gripdb.geometry import Region

    # (the state an older Region pickled: 'triangles' in its dict)

    tris = np.arange(12.0).reshape(2, 3, 2)
    r = Region.__new__(Region)
    r.__setstate__({"rings": [], "triangles": tris, "cache": {}})
    assert r.triangles is tris and r.has_triangles


def test_exactly_opposite_surfaces_are_at_angle_zero():
    from gripdb.faces import Surface
    from gripdb.pairs import find_pairs

    rng = np.random.default_rng(5)
    normals = rng.normal(size=(50, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    surfaces = []
    for k, n in enumerate(normals):
        surfaces += [Surface(2 * k, [2 * k], n, 1.0, 1.0), Surface(2 * k + 1, [2 * k + 1], -n, 1.0, 1.0)]
    centroids = np.array([s.normal * s.offset for s in surfaces])
    pairs = find_pairs(surfaces, centroids)
    assert len(pairs) >= 50 and all(p.angle_deg == 0.0 for p in pairs if p.b == p.a + 1 and p.a % 2 == 0)


def _surfaces_reference(part, faces, tol=DEFAULT):
    """group_surfaces as it was written before faces alone on their plane were made at
    once: the greedy loop over every face, one Surface per group, numpy's sort."""
    from scipy.spatial import cKDTree

    ptol = tol.plane_tol(part.diagonal)
    cos_max = np.cos(np.radians(tol.coplanar_angle_deg))
    chord = 2 * np.sin(np.radians(tol.coplanar_angle_deg) / 2)
    verts, tri_vs = part.vertices, part.faces
    order = sorted(range(len(faces)), key=lambda k: -faces[k].area)
    normals = np.array([faces[k].normal for k in order])
    offsets = np.array([faces[k].offset for k in order])
    pts = np.column_stack([normals, offsets * (chord / max(2 * ptol, 1e-300))])
    nbrs = {}
    for a, b in cKDTree(pts).query_pairs(chord * np.sqrt(2), output_type="ndarray"):
        nbrs.setdefault(int(min(a, b)), []).append(int(max(a, b)))
    assigned = np.full(len(order), -1)
    groups = []
    for i in range(len(order)):
        if assigned[i] >= 0:
            continue
        members = [i]
        for c in sorted(nbrs.get(i, ())):
            if assigned[c] >= 0 or normals[c] @ normals[i] < cos_max:
                continue
            corners = verts[tri_vs[faces[order[c]].triangles]].reshape(-1, 3)
            if np.abs(corners @ normals[i] - offsets[i]).max() <= ptol:
                members.append(c)
        assigned[members] = len(groups)
        groups.append([order[m] for m in members])
    out = []
    for members in groups:
        ar = np.array([faces[m].area for m in members])
        nrm = (np.array([faces[m].normal for m in members]) * ar[:, None]).sum(axis=0)
        nrm /= np.linalg.norm(nrm)
        tris = np.concatenate([faces[m].triangles for m in members])
        off = _mk.mean_heights(np.ascontiguousarray(verts, dtype=np.float64),
                               np.ascontiguousarray(tri_vs, dtype=np.int64), tris.astype(np.int64),
                               np.array([0, len(tris)], dtype=np.int64), nrm.reshape(1, 3))[0]
        out.append((sorted(members), nrm, float(off), float(ar.sum())))
    out.sort(key=lambda s: (-s[3], s[0][0]))
    return out


def _same_surfaces(part, faces=None):
    """group_surfaces of ``faces`` (default: the part's clustering) is the reference's,
    bit for bit (== would take -0.0 for +0.0)."""
    faces = PlaneClusterer().cluster(part) if faces is None else faces
    expected = _surfaces_reference(part, copy.deepcopy(faces))
    got = group_surfaces(part, faces)
    assert len(got) == len(expected)
    for k, (s, (members, nrm, off, area)) in enumerate(zip(got, expected, strict=True)):
        assert (s.index, s.faces, s.area) == (k, members, area)
        assert np.asarray(s.normal).tobytes() == nrm.tobytes()
        assert np.float64(s.offset).tobytes() == np.float64(off).tobytes()
        assert all(faces[m].surface == k for m in members)
    return got


@st.composite
def face_lists(draw):
    """Planar faces of one or two triangles each, on a few planes (some a hair apart, some
    slightly tilted), with areas from a few values (ties), signed zeros in the normals,
    and face numbers shuffled against the area order."""
    from gripdb.faces import PlanarFace

    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(1, 30))
    t = 1e-4
    normals = [np.array(v, dtype=np.float64) for v in
               ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, np.sin(t), np.cos(t)])]
    normals += [-v for v in normals[:1]] + [v * -1.0 for v in normals[2:3]]  # -0.0 components
    verts, faces = [], []
    for k in range(n):
        nrm = normals[rng.integers(len(normals))]
        off = float(rng.choice([0.0, 5.0, 5.0 + 1e-9, 10.0]))
        e1 = np.cross(nrm, [0.0, 1.0, 0.0] if abs(nrm[1]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(nrm, e1)
        size = float(rng.choice([1.0, 2.0]))
        tris = []
        for _ in range(int(rng.integers(1, 3))):
            c = off * nrm + e1 * rng.integers(-20, 20) + e2 * rng.integers(-20, 20)
            verts += [c, c + size * e1, c + size * e2]
            tris.append(len(verts) // 3 - 1)
        faces.append(PlanarFace(k, np.array(tris, dtype=np.int64), nrm.copy(), off, 0.5 * size * size * len(tris)))
    perm = rng.permutation(n)
    faces = [faces[i] for i in perm]
    for k, f in enumerate(faces):
        f.index = k
    v = np.array(verts, dtype=np.float64)
    part = mesh.Part(name="faces", path="faces", content_hash="0", units="mm", vertices=v,
                     faces=np.arange(len(v), dtype=np.int64).reshape(-1, 3))
    return part, faces


@settings(max_examples=300, deadline=None)
@given(face_lists())
def test_surfaces_of_shuffled_tied_signed_faces_are_the_greedy_loop(case):
    _same_surfaces(*case)


@st.composite
def stepped_parts(draw):
    """A bar with teeth of two or three heights (their tops: several faces on one plane,
    some a hair off it), turned by a random rotation, as a binary STL's float32 corners."""
    import manifold3d as m3d

    n = draw(st.integers(1, 7))
    heights = draw(st.lists(st.sampled_from([4.0, 7.0, 7.0 + 1e-7, 9.5]), min_size=n, max_size=n))
    part = m3d.Manifold.cube([4.0 * n + 2.0, 6.0, 2.0])
    for k, h in enumerate(heights):
        part = part + m3d.Manifold.cube([2.0, 6.0, h]).translate([4.0 * k + 1.0, 0.0, 0.0])
    m = part.to_mesh()
    angles = draw(st.tuples(*[st.floats(-np.pi, np.pi)] * 3))
    rot = trimesh.transformations.euler_matrix(*angles)[:3, :3]
    verts = (np.asarray(m.vert_properties)[:, :3] @ rot.T).astype(np.float32)
    return trimesh.Trimesh(vertices=verts, faces=np.asarray(m.tri_verts), process=False)


@settings(max_examples=40, deadline=None)
@given(stepped_parts())
def test_surfaces_are_the_greedy_loop_over_every_face(tm):
    with tempfile.TemporaryDirectory() as tmp:
        part = mesh.load_part(write_mesh(tm, Path(tmp) / "stepped.stl"))
    got = _same_surfaces(part)
    assert any(len(s.faces) > 1 for s in got)  # the teeth's tops: several faces, one surface


@pytest.mark.parametrize("name", ["trimesh_counter.unitsmm.STL", "trimesh_cycloidal.ply", "trimesh_box.STL",
                                  "trimesh_ADIS16480.STL"])
def test_surfaces_of_real_parts_are_the_greedy_loop_over_every_face(name):
    from conftest import need_shared

    _same_surfaces(mesh.load_part(need_shared(name)))
