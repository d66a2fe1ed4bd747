"""gripdb: area-contact grasps for parallel-jaw grippers, by polygon clipping."""

from importlib.metadata import PackageNotFoundError, version

import pluggy

hookimpl = pluggy.HookimplMarker("gripdb")

try:
    __version__ = version("gripdb")
except PackageNotFoundError:  # running from a checkout that was not installed
    __version__ = "0.0.0+unknown"

__all__ = ["hookimpl", "__version__"]
