"""Clipping backends against hand-computed areas and against an exact oracle (shapely)."""

import numpy as np
import pytest
import shapely
from geometries import L_JAW, RECT_JAW, oracle_areas, placements, region_from_shapely, regions
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gripdb.plugins import get_registry


def exact_backends():
    reg = get_registry()
    return [e.name for e in reg.all("backend") if e.obj.exact and e.obj.unavailable_reason() is None]


BACKENDS = exact_backends()
PLATE = region_from_shapely(shapely.box(0, 0, 100, 60).difference(shapely.box(60, 20, 80, 40)))


@pytest.mark.parametrize("backend", BACKENDS)
def test_fully_inside_half_off_and_half_over_a_hole(backend):
    be = get_registry().get("backend", backend)
    pl = np.array([
        [20, 30, 0],            # fully inside
        [100, 30, 0],           # centre on the right edge: half off
        [60, 30, 0],            # half over the 20 x 20 hole's left part
        [70, 30, np.pi / 2],    # turned 90°: 30 x 20 footprint over the hole
        [300, 300, 0],          # far away
    ])
    areas = be.overlap_areas(PLATE, RECT_JAW, pl) / 600 * 100
    # half over the hole: jaw x 50..70, y 15..45 minus hole x 60..80, y 20..40 → 600 - 10*20
    # turned: footprint x 55..85, y 20..40; the hole takes x 60..80 → 30*20 - 20*20 = 200
    assert areas == pytest.approx([100, 50, 100 * (600 - 200) / 600, 100 * 200 / 600, 0], abs=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("jaw", [RECT_JAW, L_JAW], ids=["rect", "L"])
@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(region=regions(), pl=placements())
def test_backend_matches_the_oracle(backend, jaw, region, pl):
    be = get_registry().get("backend", backend)
    got = be.overlap_areas(region, jaw, pl)
    want = oracle_areas(region, jaw, pl)
    jaw_area = shapely.Polygon(jaw).area
    assert np.abs(got - want).max() <= 1e-6 * jaw_area, (got, want)


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=30, deadline=None, derandomize=True)
@given(offset=st.sampled_from([0.0, 10.0, 15.0, 20.0]), angle=st.sampled_from([0, 90, 180, 270]))
def test_jaw_equal_to_the_outline_or_to_a_hole(backend, offset, angle):
    """A jaw footprint that coincides with the outline (100 %) or with a hole (0 %)."""
    be = get_registry().get("backend", backend)
    a = np.radians(angle)
    # region = 20 x 30 rectangle exactly under a jaw at (offset, 0) turned by the angle
    fp = shapely.Polygon(RECT_JAW @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]]) + (offset, 0))
    exact = region_from_shapely(fp)
    assert be.overlap_areas(exact, RECT_JAW, np.array([[offset, 0, a]]))[0] == pytest.approx(600, abs=1e-9)
    holed = region_from_shapely(fp.buffer(20, join_style="mitre").difference(fp))
    assert be.overlap_areas(holed, RECT_JAW, np.array([[offset, 0, a]]))[0] == pytest.approx(0, abs=1e-9)


@pytest.fixture(scope="module")
def sample_geometries():
    from conftest import SAMPLES

    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part

    reg = get_registry()
    return {p.stem: analyse_part(load_part(str(p)), reg) for p in sorted(SAMPLES.glob("object_*.stl"))}


@pytest.mark.parametrize("backend", [b for b in BACKENDS if b != "vatti"])
def test_exact_backends_give_the_same_grasp_sets_as_vatti(backend, sample_geometries):
    from gripdb.pipeline import compute_grasps

    reg = get_registry()
    grip = reg.get("gripper", "jaw-20x30")
    for name, geom in sample_geometries.items():
        ref = compute_grasps(geom, grip, reg.get("backend", "vatti"))
        got = compute_grasps(geom, grip, reg.get("backend", backend))
        assert (got.potential, got.suitable) == (ref.potential, ref.suitable), name
        for k in ("pair", "x", "y", "angle"):
            assert np.array_equal(got.candidates[k], ref.candidates[k]), (name, k)
        for k in ("overlap_a", "overlap_b"):
            assert np.abs(got.candidates[k] - ref.candidates[k]).max() <= 1e-6, (name, k)
