"""Numbers from the command line checked where they come in (issue 19): click callbacks
that refuse NaN, infinities and values out of range with gripdb's own one-line error (a
:class:`~gripdb.errors.SettingsError` naming the flag), not click's usage text.  Settings
an ingest plan or a query checks itself (``--distance``, ``--min-overlap`` ...) are left
to those checks."""

from __future__ import annotations

import math

from ..errors import SettingsError


def _field(param) -> str:
    return param.name


def positive_count(ctx, param, value):
    """An optional count (``--limit``, ``--max-points`` ...): a whole number >= 1."""
    if value is not None and value < 1:
        raise SettingsError(f"must be a whole number >= 1, got {value}", field=_field(param))
    return value


def positive_length(ctx, param, value):
    """An optional length in mm (``--spacing``): finite and > 0."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise SettingsError(f"must be a finite number > 0, got {value}", field=_field(param))
    return value

