"""The batched ``fast`` backend: exact against shapely, and the same grasps as ``vatti``."""

import numpy as np
import pytest
import shapely
from geometries import L_JAW, RECT_JAW, oracle_areas, placements, region_from_shapely, regions
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import trapezoid  # numpy >= 2 only has np.trapezoid

from gripdb.clipping.fast import FastBackend, area_below, edge_integrals, jaw_trapezoids
from gripdb.geometry import Region, signed_area

PROPERTY = settings(max_examples=150, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
JAWS = {"rect": RECT_JAW, "L": L_JAW}
#: grid cell sizes (× jaw box) and small-ring limits that must not change any area: the
#: default, finer cells (pieces spanning many cells), coarser than the jaw (few cells),
#: cells so fine that the cell cap coarsens them again, no ring kept whole, every ring
#: kept whole (outlines too)
VARIANTS = [FastBackend(), FastBackend(cell=0.25), FastBackend(cell=3.0), FastBackend(cell=0.003),
            FastBackend(ring=0.0), FastBackend(cell=0.5, ring=100.0)]
PLATE = region_from_shapely(shapely.box(0, 0, 100, 60).difference(shapely.box(60, 20, 80, 40)))


def check(region, jaw, pl, backend=None):
    got = (backend or FastBackend()).overlap_areas(region, jaw, pl)
    want = oracle_areas(region, jaw, pl)
    tol = 1e-6 * abs(signed_area(jaw))
    assert got.shape == (len(pl),)
    if len(pl) == 0:
        return
    assert np.abs(got - want).max() <= tol, (np.abs(got - want).max(), pl[np.argmax(np.abs(got - want))])


def grid_placements(region, step, angles):
    x0, y0, x1, y1 = region.bounds
    xs, ys = np.arange(x0 - 15, x1 + 15, step), np.arange(y0 - 15, y1 + 15, step)
    gx, gy, ga = np.meshgrid(xs, ys, angles, indexing="ij")
    return np.column_stack([gx.ravel(), gy.ravel(), ga.ravel()])


# --- properties against the oracle -------------------------------------------------------


@pytest.mark.parametrize("jaw", JAWS.values(), ids=JAWS.keys())
@PROPERTY
@given(region=regions(), pl=placements(), variant=st.sampled_from(range(len(VARIANTS))))
def test_matches_the_oracle_at_snapped_and_random_placements(jaw, region, pl, variant):
    check(region, jaw, pl, VARIANTS[variant])


@pytest.mark.parametrize("jaw", JAWS.values(), ids=JAWS.keys())
@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(region=regions(), step=st.sampled_from([5.0, 7.5]),
       quarter=st.booleans(), variant=st.sampled_from(range(len(VARIANTS))))
def test_matches_the_oracle_on_a_whole_grid(jaw, region, step, quarter, variant):
    """Many placements per angle: the per-angle grids, count tables and jump terms all
    work; snapped steps put jaw edges on region edges and vertices on grid lines."""
    angles = np.arange(4) * np.pi / 2 if quarter else np.arange(6) * np.pi / 3
    check(region, jaw, grid_placements(region, step, angles), VARIANTS[variant])


@settings(max_examples=40, deadline=None, derandomize=True)
@given(region=regions(snap=1.0), pl=placements(snap=1.0),
       jaw=st.sampled_from([np.array([[0, 0], [7, 0], [7, 3], [0, 3]], float),
                            np.array([[0, 0], [6, -2], [8, 4], [2, 6], [-1, 3]], float),
                            np.array([[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]], float)]))
def test_other_jaws_small_regions(region, pl, jaw):
    """Convex pentagon (sloped trapezoid sides) and a notched, non-convex jaw."""
    check(region, jaw, pl)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(n=st.integers(3, 200), r=st.floats(1, 80), angle=st.floats(0, 7),
       dx=st.floats(-100, 100), dy=st.floats(-100, 100))
def test_tessellated_discs_at_any_angle(n, r, angle, dx, dy):
    t = 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([r * np.cos(t), r * np.sin(t)])
    region = Region(rings=[ring])
    pl = np.array([[dx, dy, angle], [dx * 0.1, dy * 0.1, angle], [0, 0, angle]])
    check(region, RECT_JAW, pl)


# --- hand cases --------------------------------------------------------------------------


@pytest.mark.parametrize("backend", VARIANTS)
def test_fully_inside_outside_half_off_and_over_a_hole(backend):
    pl = np.array([
        [20, 30, 0],            # fully inside
        [100, 30, 0],           # centre on the right edge: half off
        [0, 30, np.pi],         # centre on the left edge, turned: half off
        [50, 0, np.pi / 2],     # centre on the bottom edge, turned 90°: half off
        [60, 30, 0],            # half over the hole
        [70, 30, np.pi / 2],    # turned 90°: footprint 30 x 20 over the hole
        [70, 30, 0],            # jaw 20 x 30 over the 20 x 20 hole: 200 left
        [300, 300, 0],          # far away
        [-10, 30, 0],           # touching the outline from outside
        [110, 30, 0],           # touching from outside on the right
    ])
    want = [600, 300, 300, 300, 400, 200, 200, 0, 0, 0]
    assert backend.overlap_areas(PLATE, RECT_JAW, pl) == pytest.approx(want, abs=1e-9)


@pytest.mark.parametrize("angle", [0, 90, 180, 270, 33.7])
@pytest.mark.parametrize("offset", [0.0, 10.0, 15.0, 20.0])
@pytest.mark.parametrize("jaw", JAWS.values(), ids=JAWS.keys())
def test_jaw_equal_to_the_outline_or_to_a_hole(jaw, offset, angle):
    a = np.radians(angle)
    rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    fp = shapely.Polygon(jaw @ rot + (offset, 0))
    area = fp.area
    pl = np.array([[offset, 0, a]])
    be = FastBackend()
    assert be.overlap_areas(region_from_shapely(fp), jaw, pl)[0] == pytest.approx(area, abs=1e-9)
    holed = region_from_shapely(fp.buffer(20, join_style="mitre").difference(fp))
    assert be.overlap_areas(holed, jaw, pl)[0] == pytest.approx(0, abs=1e-9)
    # the same, with the outline's vertices doubled and an extra collinear vertex per edge
    ring = np.asarray(fp.exterior.coords)[:-1]
    mids = 0.5 * (ring + np.roll(ring, -1, axis=0))
    dense = np.stack([ring, ring, mids], axis=1).reshape(-1, 2)
    assert be.overlap_areas(Region(rings=[dense]), jaw, pl)[0] == pytest.approx(area, abs=1e-9)


def test_edges_along_jaw_edges_and_vertices_on_them():
    # plate whose edges run along the jaw's edges at x = ±10, y = ±15 for a jaw at 0
    rings = [np.array([[-10, -40], [10, -40], [10, 15], [30, 15], [30, 40], [-10, 40]], float),
             np.array([[-10, 0], [0, 0], [0, 15], [-10, 15]], float)[::-1]]  # hole on the edge
    region = Region(rings=rings)
    pl = np.array([[0, 0, 0], [0, 0, np.pi], [0, 0, np.pi / 2], [20, 0, 0], [-20, 0, 0],
                   [0, 25, 0], [10, 15, np.pi / 2], [5, 7.5, 0]])
    check(region, RECT_JAW, pl)
    check(region, L_JAW, pl)


def test_empty_inputs_and_the_helpers():
    be = FastBackend()
    assert be.overlap_areas(PLATE, RECT_JAW, np.zeros((0, 3))).shape == (0,)
    assert be.overlap_areas(Region(rings=[]), RECT_JAW, np.zeros((2, 3))).tolist() == [0, 0]
    traps = jaw_trapezoids(L_JAW)
    assert len(traps) == 2
    assert area_below(np.array([-100.0, 100.0, -5.0]), traps) == pytest.approx([0, 400, 200])
    # a unit-slope segment crossing the whole jaw: ∫ (clamp(x) + 10) dy over y -15..15
    v = edge_integrals(np.array([-30.0]), np.array([-30.0]), np.array([30.0]), np.array([1.0]),
                       jaw_trapezoids(RECT_JAW))
    assert v[0] == pytest.approx(trapezoid(np.clip(np.linspace(-15, 15, 30001), -10, 10) + 10,
                                              np.linspace(-15, 15, 30001)), rel=1e-8)


def test_cell_sizes_and_input_order_give_the_same_areas():
    pl = grid_placements(PLATE, 2.5, np.arange(6) * np.pi / 3)
    ref = FastBackend().overlap_areas(PLATE, RECT_JAW, pl)
    for be in (FastBackend(cell=0.1), FastBackend(cell=0.5), FastBackend(cell=0.001),
               FastBackend(ring=0.0), FastBackend(ring=50.0)):
        assert np.abs(be.overlap_areas(PLATE, RECT_JAW, pl) - ref).max() <= 1e-9
    # placements of all angles interleaved and shuffled: each area stays with its row
    perm = np.random.default_rng(1).permutation(len(pl))
    assert np.abs(FastBackend().overlap_areas(PLATE, RECT_JAW, pl[perm]) - ref[perm]).max() <= 1e-9
    # Fortran-ordered and non-float input are converted, not misread
    assert np.array_equal(FastBackend().overlap_areas(PLATE, RECT_JAW, np.asfortranarray(pl)), ref)


# --- through the registry, on the samples --------------------------------------------------


@pytest.fixture(scope="module")
def sample_geometries():
    from conftest import SAMPLES

    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part
    from gripdb.plugins import get_registry

    reg = get_registry()
    return {p.stem: analyse_part(load_part(str(p)), reg) for p in sorted(SAMPLES.glob("object_*.stl"))}


def test_fast_is_built_in_and_the_default():
    """Identical grasp sets to vatti on the samples are checked for every exact backend in
    tests/test_clipping.py; here: fast is registered by gripdb itself and ingest's default."""
    from gripdb.plugins import get_registry
    from gripdb.settings import IngestPlan

    reg = get_registry()
    assert reg.entries["backend"]["fast"].plugin == "gripdb.builtin"
    assert reg.get("backend", "fast").exact
    assert IngestPlan(gripper="jaw-20x30").backend == "fast"


def test_every_sample_face_pair_against_the_oracle(sample_geometries):
    """Beyond the stored candidates: every potential placement of every pair."""
    from gripdb.placement import grid, orientations, project_region
    from gripdb.plugins import get_registry

    grip = get_registry().get("gripper", "jaw-20x30")
    be = FastBackend()
    for geom in sample_geometries.values():
        for pair, _ in orientations(geom, grip):
            ra = geom.regions[pair.a]
            rb = project_region(geom.regions[pair.b], geom.frames[pair.b], geom.frames[pair.a])
            pl = grid(ra.bounds, 5.0, 6)
            pl = pl[ra.contains(pl[:, :2])]
            for region in (ra, rb):
                check(region, grip.jaw_a, pl, be)


@pytest.mark.parametrize("jaw", JAWS.values(), ids=JAWS.keys())
def test_small_rings_kept_whole_inside_across_and_beside_the_jaw(jaw):
    """Holes and islands smaller than the jaw are kept whole: under the jaw they count as
    their area, across its edge edge by edge, beside it (right of it too) as nothing."""
    plate = shapely.box(0, 0, 120, 80)
    for i in range(5):
        for j in range(3):
            c = (12 + 24 * i, 14 + 26 * j)
            hole = shapely.Point(c).buffer(3 + i, quad_segs=8) if (i + j) % 2 else shapely.box(
                c[0] - 4, c[1] - 3, c[0] + 4, c[1] + 3)
            plate = plate.difference(hole)
    islands = shapely.union_all([shapely.box(140 + 9 * k, 10, 145 + 9 * k, 16) for k in range(4)])
    region = region_from_shapely(plate.union(islands))
    pl = grid_placements(region, 2.5, np.arange(6) * np.pi / 3)
    for be in (FastBackend(), FastBackend(ring=0.0)):
        check(region, jaw, pl, be)


# --- grid points in a face (the "centre in face A" test before clipping) -----------------


@settings(max_examples=150, deadline=None, derandomize=True)
@given(region=regions(), step=st.sampled_from([1.0, 2.5, 5.0, 7.0, 0.9]),
       angle=st.sampled_from([0.0, 0.3, np.pi / 4]), disc=st.integers(0, 40))
def test_grid_inside_answers_as_region_contains(region, step, angle, disc):
    """The compiled row-by-row test gives exactly ``Region.contains`` on every grid point:
    snapped regions put grid points on edges and vertices (the closed test), turned ones
    put edges at every slope, and tessellated discs add many short edges."""
    from gripdb.placement import grid, grid_inside

    c, s = np.cos(angle), np.sin(angle)
    rings = [r @ np.array([[c, s], [-s, c]]) for r in region.rings]
    if disc:
        t = 2 * np.pi * np.arange(disc + 3) / (disc + 3)
        rings.append(np.column_stack([100 + 9 * np.cos(t), 9 * np.sin(t)]))
    reg = Region(rings=rings)
    want = reg.contains(grid(reg.bounds, step, 1)[:, :2])
    got = grid_inside(reg, step)
    assert got.shape == want.shape
    assert np.array_equal(got, want), np.flatnonzero(got != want)[:5]
