"""Listings for ``gripdb parts``, ``grippers`` and ``plugins``."""

from __future__ import annotations

import sqlalchemy as sa

from .geometry import signed_area
from .plugins import get_registry
from .store.db import Store
from .store.models import AnalysisRow, PartRow, RunRow


def list_parts(store: Store) -> list[dict]:
    with store.read() as s:
        runs = dict(
            s.execute(
                sa.select(AnalysisRow.part_id, sa.func.count(RunRow.id))
                .join(RunRow, RunRow.analysis_id == AnalysisRow.id)
                .group_by(AnalysisRow.part_id)
            ).all()
        )
        return [
            {"name": p.name, "content_hash": p.content_hash, "units": p.units,
             "triangles": p.triangle_count, "runs": int(runs.get(p.id, 0)),
             "source_path": p.source_path}
            for p in s.scalars(sa.select(PartRow).order_by(PartRow.name, PartRow.id))
        ]


def list_grippers() -> list[dict]:
    out = []
    for e in get_registry().all("gripper"):
        g = e.obj
        out.append({
            "name": g.name, "opening_min": g.opening_min, "opening_max": g.opening_max,
            "jaw_a_area": round(signed_area(g.jaw_a), 6), "symmetric": g.symmetric,
            "jaw_a": g.jaw_a.tolist(), "jaw_b": None if g.jaw_b is None else g.jaw_b.tolist(),
            "plugin": e.plugin, "source": g.source, "description": g.description,
            "definition_hash": g.definition_hash,
        })
    return out


def list_stages() -> list[dict]:
    from .plugins import KINDS

    out = []
    reg = get_registry()
    for kind in KINDS:
        for e in reg.all(kind):
            reason = e.obj.unavailable_reason() if hasattr(e.obj, "unavailable_reason") else None
            out.append({"kind": kind, "name": e.name, "plugin": e.plugin,
                        "available": reason is None, "reason": reason,
                        "description": getattr(e.obj, "description", "")})
    return out
