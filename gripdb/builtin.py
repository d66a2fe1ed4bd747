"""gripdb's built-in stages, registered through the same hooks as any plugin."""

from __future__ import annotations

from . import hookimpl


@hookimpl
def register_loaders(register):
    from .mesh import TrimeshLoader
    from .step import StepLoader

    register(TrimeshLoader())
    register(StepLoader())


@hookimpl
def register_clusterers(register):
    from .faces import PlaneClusterer

    register(PlaneClusterer())


@hookimpl
def register_contour_extractors(register):
    from .contours import BoundaryContours

    register(BoundaryContours())


@hookimpl
def register_backends(register):
    from .clipping.fast import FastBackend
    from .clipping.manifold import ManifoldBackend
    from .clipping.obbtree import ObbTreeBackend
    from .clipping.triangles import TrianglesBackend
    from .clipping.vatti import VattiBackend
    from .clipping.weiler_atherton import WeilerAthertonBackend

    register(FastBackend())
    register(VattiBackend())
    register(ManifoldBackend())
    register(TrianglesBackend())
    register(WeilerAthertonBackend())
    register(ObbTreeBackend())


@hookimpl
def register_filters(register):
    from .filters import BUILTIN_FILTERS

    for f in BUILTIN_FILTERS:
        register(f)


@hookimpl
def register_grippers(register):
    from .grippers import builtin_grippers

    for g in builtin_grippers():
        register(g)
