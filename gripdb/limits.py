"""Resource limits: how big an input gripdb takes on before it refuses with a clear error.

The defaults keep a 24 GB machine safe (a 20 M-triangle mesh needs a few GB once merged
and clustered; 200 M placements are a few GB of overlaps).  Each can be set from the
environment:

========================  ============================  ===========
variable                  limit                         default
========================  ============================  ===========
``GRIPDB_MAX_FILE_MB``    size of one mesh file (MB)    2048
``GRIPDB_MAX_TRIANGLES``  triangles in one part         20 000 000
``GRIPDB_MAX_PLACEMENTS`` jaw placements in one run     200 000 000
========================  ============================  ===========
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, fields

from .errors import SettingsError

ENV = {
    "max_file_mb": "GRIPDB_MAX_FILE_MB",
    "max_triangles": "GRIPDB_MAX_TRIANGLES",
    "max_placements": "GRIPDB_MAX_PLACEMENTS",
}


_INT = re.compile(r"-?[0-9](_?[0-9])*")
_FLOAT = re.compile(r"-?(?=\.?[0-9])([0-9](_?[0-9])*)?(\.[0-9]+)?([eE][+-]?[0-9]+)?")


@dataclass(frozen=True)
class Limits:
    #: largest mesh file read, in MB (2**20 bytes)
    max_file_mb: float = 2048.0
    #: most triangles in one part (checked before the mesh is merged and cleaned)
    max_triangles: int = 20_000_000
    #: most jaw placements (grid points × rotations, over all pairs) in one run
    max_placements: int = 200_000_000

    @property
    def max_file_bytes(self) -> int:
        return int(self.max_file_mb * 2**20)

    @classmethod
    def from_env(cls, environ=None) -> Limits:
        """The defaults, overridden by ``GRIPDB_MAX_*`` variables that are set and not empty."""
        environ = os.environ if environ is None else environ
        values = {}
        for f in fields(cls):
            var = ENV[f.name]
            raw = environ.get(var, "").strip()
            if not raw:
                continue
            kind = float if f.type in ("float", float) else int
            # strictly a plain decimal number (no inf, nan, hex or spaces inside), then > 0
            pattern = _FLOAT if kind is float else _INT
            default = f"unset it for the default {getattr(cls, f.name):_}"
            if not pattern.fullmatch(raw):
                raise SettingsError(f"{var}={raw!r} is not a {'number' if kind is float else 'whole number'}",
                                    hint=default)
            value = kind(raw.replace("_", ""))
            if not (math.isfinite(value) and value > 0):
                raise SettingsError(f"{var} must be > 0 and finite, got {raw!r}", hint=default)
            values[f.name] = value
        return cls(**values)


DEFAULT_LIMITS = Limits()


def current() -> Limits:
    """The limits in force now (read from the environment on every call, so tests and
    long-lived processes see a changed variable)."""
    return Limits.from_env()
