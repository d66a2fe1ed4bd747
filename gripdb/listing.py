"""Listings for ``gripdb parts``, ``grippers`` and ``plugins``."""

from __future__ import annotations

import sqlalchemy as sa

from .plugins import get_registry
from .store.db import Store
from .store.models import AnalysisRow, PartRow, RunRow


def list_parts(store: Store) -> list[dict]:
    """Each stored part once, with its runs (gripper, settings, backend, counts) under it."""
    from .store.models import GripperRow

    with store.read() as s:
        runs: dict[int, list[dict]] = {}
        q = (
            sa.select(AnalysisRow.part_id, RunRow, GripperRow.name)
            .join(RunRow, RunRow.analysis_id == AnalysisRow.id)
            .join(GripperRow, RunRow.gripper_id == GripperRow.id)
            .order_by(RunRow.id)
        )
        for part_id, run, gname in s.execute(q).all():
            runs.setdefault(part_id, []).append({
                "run": run.id, "gripper": gname, "backend": run.backend,
                "settings": run.settings, "pairs": run.pair_count, "potential": run.potential,
                "suitable": run.suitable, "stored": run.candidate_count,
                "seconds": round(run.seconds, 3), "created_at": run.created_at.isoformat(),
            })
        return [
            {"name": p.name, "content_hash": p.content_hash, "units": p.units,
             "triangles": p.triangle_count, "source_path": p.source_path,
             "runs": runs.get(p.id, [])}
            for p in s.scalars(sa.select(PartRow).order_by(PartRow.name, PartRow.id))
        ]


def stats(store: Store) -> dict:
    """Counts per part and gripper, and the storage size."""
    import os

    from sqlalchemy.engine import make_url

    from .store.models import GraspRow, GripperRow

    with store.read() as s:
        q = (
            sa.select(PartRow.name, GripperRow.name, sa.func.count(sa.distinct(RunRow.id)),
                      sa.func.count(GraspRow.id))
            .select_from(RunRow)
            .join(AnalysisRow, RunRow.analysis_id == AnalysisRow.id)
            .join(PartRow, AnalysisRow.part_id == PartRow.id)
            .join(GripperRow, RunRow.gripper_id == GripperRow.id)
            .outerjoin(GraspRow, GraspRow.run_id == RunRow.id)
            .group_by(PartRow.name, GripperRow.name)
            .order_by(PartRow.name, GripperRow.name)
        )
        rows = [{"part": p, "gripper": g, "runs": int(r), "grasps": int(n)} for p, g, r, n in s.execute(q).all()]
        totals = {
            "parts": int(s.scalar(sa.select(sa.func.count()).select_from(PartRow))),
            "grippers": int(s.scalar(sa.select(sa.func.count()).select_from(GripperRow))),
            "runs": int(s.scalar(sa.select(sa.func.count()).select_from(RunRow))),
            "grasps": int(s.scalar(sa.select(sa.func.count()).select_from(GraspRow))),
        }
    url = make_url(store.url)
    size = None
    if url.get_backend_name() == "sqlite" and url.database and os.path.exists(url.database):
        size = sum(os.path.getsize(url.database + ext) for ext in ("", "-wal", "-shm")
                   if os.path.exists(url.database + ext))
    elif url.get_backend_name() == "postgresql":
        with store.engine.connect() as conn:
            size = int(conn.exec_driver_sql("SELECT pg_database_size(current_database())").scalar())
    return {"by_part_gripper": rows, "totals": totals, "storage_bytes": size}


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
