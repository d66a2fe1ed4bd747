"""The plugin registry: built-ins through the hooks, third-party stages, loud mistakes."""

import types
from pathlib import Path

import numpy as np
import pluggy
import pytest

from gripdb import hookimpl, hookspecs
from gripdb.errors import GripdbError, NotFoundError
from gripdb.plugins import KINDS, build_registry, make_plugin_manager


def plugin_module(name: str, **hooks) -> types.ModuleType:
    mod = types.ModuleType(name)
    for k, fn in hooks.items():
        setattr(mod, k, hookimpl(fn))
    return mod


def registry_with(*mods):
    pm = make_plugin_manager(load_entrypoints=False)
    for m in mods:
        pm.register(m, name=m.__name__)
    pm.check_pending()
    return build_registry(pm)


def test_builtins_come_through_the_hooks():
    reg = registry_with()
    for kind in KINDS:
        assert reg.names(kind), kind
        assert {e.plugin for e in reg.all(kind)} == {"gripdb.builtin"}


def test_a_misspelled_hookimpl_fails_at_start():
    pm = make_plugin_manager(load_entrypoints=False)

    @hookimpl
    def register_gripers(register):  # one "p" short
        pass

    mod = types.ModuleType("typo")
    mod.register_gripers = register_gripers
    pm.register(mod, name="typo")
    with pytest.raises(pluggy.PluginValidationError):
        pm.check_pending()


def test_every_hook_has_a_test_here():
    src = Path(__file__).read_text()
    for name in dir(hookspecs):
        if name.startswith("register_"):
            assert f"def test_hook_{name}" in src, name


def test_duplicate_names_fail_loudly():
    from gripdb.clipping.vatti import VattiBackend

    dup = plugin_module("dup", register_backends=lambda register: register(VattiBackend()))
    with pytest.raises(GripdbError, match="already registered by gripdb.builtin"):
        registry_with(dup)


def test_unknown_names_list_the_known_ones():
    with pytest.raises(NotFoundError) as info:
        registry_with().get("gripper", "nope")
    assert info.value.one_line() == "unknown gripper 'nope' (known: jaw-20x30)"


def test_hook_register_grippers():
    from gripdb.grippers import Gripper

    g = Gripper(name="l-jaw", jaw_a=[[0, 0], [20, 0], [20, 10], [10, 10], [10, 30], [0, 30]])
    reg = registry_with(plugin_module("grips", register_grippers=lambda register: register(g)))
    assert reg.get("gripper", "l-jaw") is g
    assert reg.entries["gripper"]["l-jaw"].plugin == "grips"


def test_hook_register_backends():
    from gripdb.clipping.base import ClippingBackend

    class Half(ClippingBackend):
        name = "half"
        exact = False

        def overlap_areas(self, region, jaw, placements):
            return np.full(len(placements), 0.5)

    reg = registry_with(plugin_module("halfmod", register_backends=lambda register: register(Half())))
    assert reg.get("backend", "half").overlap_areas(None, None, np.zeros((3, 3))).tolist() == [0.5] * 3


def test_hook_register_filters():
    from gripdb.filters import Filter

    class EvenOnly(Filter):
        name = "even"

        def apply(self, grasps, value):
            return grasps["id"] % 2 == 0

    reg = registry_with(plugin_module("f", register_filters=lambda register: register(EvenOnly())))
    assert reg.get("filter", "even").apply({"id": np.arange(4)}, None).tolist() == [True, False, True, False]


def test_hook_register_loaders(tmp_path):
    from gripdb.mesh import MeshLoader, load_part

    class Tetra(MeshLoader):
        name = "tetra"
        extensions = (".tet",)

        def load(self, path):
            v = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]], float)
            return v, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])

    reg = registry_with(plugin_module("t", register_loaders=lambda register: register(Tetra())))
    f = tmp_path / "x.tet"
    f.write_text("anything")
    from gripdb.api import _loader_for

    part = load_part(str(f), loader=_loader_for(reg, str(f)))
    assert len(part.faces) == 4


def test_hook_register_clusterers(tmp_path):
    from conftest import box_mesh, write_mesh

    from gripdb.faces import Clusterer
    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part
    from gripdb.settings import AnalysisSettings

    class EveryTriangle(Clusterer):
        name = "triangles"

        def cluster(self, part, tol):
            from gripdb.faces import PlanarFace, triangle_normals

            n, a = triangle_normals(part.triangles)
            return [PlanarFace(i, np.array([i]), n[i], float(n[i] @ part.triangles[i, 0]), float(a[i]))
                    for i in range(len(a))]

    reg = registry_with(plugin_module("c", register_clusterers=lambda register: register(EveryTriangle())))
    part = load_part(write_mesh(box_mesh(), tmp_path / "b.stl"))
    geom = analyse_part(part, reg, AnalysisSettings(clusterer="triangles"))
    assert len(geom.faces) == 12 and len(geom.surfaces) == 6  # coplanar triangles meet again


def test_hook_register_contour_extractors(tmp_path):
    from conftest import box_mesh, write_mesh

    from gripdb.contours import ContourExtractor
    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part
    from gripdb.settings import AnalysisSettings

    calls = []

    class Counting(ContourExtractor):
        name = "counting"

        def rings(self, vertices, faces, frame, eps):
            calls.append(len(faces))
            return super().rings(vertices, faces, frame, eps)

    reg = registry_with(plugin_module("x", register_contour_extractors=lambda register: register(Counting())))
    analyse_part(load_part(write_mesh(box_mesh(), tmp_path / "b.stl")), reg, AnalysisSettings(contours="counting"))
    assert calls == [2] * 6
