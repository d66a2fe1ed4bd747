"""The large-part fast paths (issue 19, item 8) give what the plain algorithms give.

Each fast path is checked against a plain reference written here (the code the fast path
replaced, or numpy's own call), on random inputs drawn by hypothesis: the same vertices,
faces, edge pairs, boundary edges and rings, bit for bit.
"""

import numpy as np
import pytest
import trimesh
from conftest import box_mesh, plate_with_hole, write_mesh
from hypothesis import given, settings
from hypothesis import strategies as st

from gripdb import contours, mesh
from gripdb.contours import boundary_edges, string_rings
from gripdb.errors import InputError
from gripdb.faces import PlaneClusterer, edge_adjacency
from gripdb.geometry import sort_keys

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


@SETTINGS
@given(meshes(np.float64), st.booleans())
def test_exact_merge_first_gives_the_same_vertices_and_faces(m, as_float32):
    vertices, faces = m
    if as_float32:
        vertices = vertices.astype(np.float32)
    digits = mesh.tol_merge_digits()
    want_v, want_f = mesh._merge_vertices(vertices.astype(np.float64), faces, digits)
    u_v, u_f = mesh._unique_vertices(vertices, faces)
    assert u_v.dtype == vertices.dtype
    got_v, got_f = mesh._merge_vertices(u_v.astype(np.float64), u_f, digits)
    assert got_v.tobytes() == want_v.tobytes()
    assert np.array_equal(got_f, want_f)


@SETTINGS
@given(meshes(np.float64))
def test_exact_merge_with_every_row_hashed_alike_sorts_the_rows(m):
    vertices, faces = m
    with pytest.MonkeyPatch.context() as mp:  # every pair of different rows collides
        mp.setattr(mesh, "_row_hash", lambda cols: np.zeros(len(cols[0]), dtype=np.uint64))
        got_v, got_f = mesh._unique_vertices(vertices, faces)
    want_v, want_f = mesh._unique_vertices(vertices, faces)
    assert got_v.tobytes() == want_v.tobytes()
    assert np.array_equal(got_f, want_f)
    # and the rows are exactly the distinct referenced ones, in order of first use
    used = np.unique(faces)
    rows = {vertices[i].tobytes(): None for i in used}
    assert [r.tobytes() for r in want_v] == list(rows)
    assert np.array_equal(want_v[want_f], vertices[faces])


@SETTINGS
@given(st.lists(st.integers(0, 50), max_size=300), st.booleans())
def test_sort_keys_is_a_stable_argsort(keys, packed):
    keys = np.array(keys, dtype=np.int64)
    bound = 51 if packed else 1 << 62  # a bound too large to pack: np.argsort
    k, order = sort_keys(keys, bound)
    want = np.argsort(keys, kind="stable")
    assert np.array_equal(order, want)
    assert np.array_equal(k, keys[want])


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
