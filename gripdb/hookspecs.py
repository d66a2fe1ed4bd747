"""The hooks a gripdb plugin may implement.

Every hook registers *stages*: it is called once when the plugin manager starts, with a
``register`` callback, and never per face or placement.  Call them with keyword arguments
only; hooks grow only by gaining arguments.
"""

import pluggy

hookspec = pluggy.HookspecMarker("gripdb")


@hookspec
def register_loaders(register):
    """Register mesh loaders: ``register(loader)``, a :class:`gripdb.mesh.MeshLoader`."""


@hookspec
def register_clusterers(register):
    """Register face-clustering stages: ``register(clusterer)``, a :class:`gripdb.faces.Clusterer`."""


@hookspec
def register_contour_extractors(register):
    """Register contour extractors: ``register(extractor)``, a :class:`gripdb.contours.ContourExtractor`."""


@hookspec
def register_backends(register):
    """Register clipping backends: ``register(backend)``, a :class:`gripdb.clipping.ClippingBackend`."""


@hookspec
def register_filters(register):
    """Register query-time restriction filters: ``register(filter)``, a :class:`gripdb.filters.Filter`."""


@hookspec
def register_grippers(register):
    """Register grippers: ``register(gripper)``, a :class:`gripdb.grippers.Gripper`."""
