"""The hooks a gripdb plugin may implement.

Every hook registers *stages*: it is called once when the plugin manager starts, with a
``register`` callback, and never per face or placement.  Call them with keyword arguments
only; hooks grow only by gaining arguments.  What each registered object must offer is a
protocol in :mod:`gripdb.stages`; ``register`` checks it and raises
:class:`~gripdb.errors.GripdbError` naming the plugin and what is missing.  docs/plugins.md
has a section and an example per hook.
"""

import pluggy

hookspec = pluggy.HookspecMarker("gripdb")


@hookspec
def register_loaders(register):
    """Register mesh loaders: ``register(loader)``, a :class:`gripdb.stages.Loader`
    (built-in: :class:`gripdb.mesh.TrimeshLoader`, ``trimesh``)."""


@hookspec
def register_clusterers(register):
    """Register face-clustering stages: ``register(clusterer)``, a
    :class:`gripdb.stages.Clusterer` (built-in: :class:`gripdb.faces.PlaneClusterer`, ``plane``)."""


@hookspec
def register_contour_extractors(register):
    """Register contour extractors: ``register(extractor)``, a
    :class:`gripdb.stages.ContourExtractor` (built-in:
    :class:`gripdb.contours.BoundaryContours`, ``boundary``)."""


@hookspec
def register_backends(register):
    """Register clipping backends: ``register(backend)``, a
    :class:`gripdb.stages.ClippingBackend` (base class: :class:`gripdb.clipping.ClippingBackend`)."""


@hookspec
def register_filters(register):
    """Register query-time restriction filters: ``register(filter)``, a
    :class:`gripdb.stages.Filter` (base class: :class:`gripdb.filters.Filter`)."""


@hookspec
def register_grippers(register):
    """Register grippers: ``register(gripper)``, a :class:`gripdb.stages.GripperSource`,
    in practice a :class:`gripdb.grippers.Gripper`."""
