"""Writing parts, analyses, grippers, runs and grasps, and the reads an ingest makes to find
what is stored already (the reads that answer requests are :mod:`.reads`)."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import orjson
import sqlalchemy as sa
from sqlalchemy.orm import Session

from ..contours import Frame, project_triangles
from ..errors import ConflictError, SettingsError
from ..faces import PlanarFace, Surface
from ..geometry import Later, Region
from ..grippers import USER_SOURCE, Gripper, is_user_source
from ..mesh import Part
from ..pairs import FacePair
from ..records import PATCH_FIELDS
from ..results import PartGeometry, RunResult
from ..settings import AnalysisSettings, RunSettings
from .models import (
    AnalysisRow,
    FaceRow,
    GraspRow,
    GripperRow,
    PairRow,
    PartNameRow,
    PartRow,
    PoseRow,
    RunRow,
    SurfaceRow,
)


def mesh_blob(part: Part) -> bytes:
    """The cleaned mesh as an ``.npz`` (what :func:`mesh_from_blob` and ``np.load`` read).
    Written by hand rather than with ``np.savez_compressed``, which offers no compression
    level: its default level took 2 s for a 2M-triangle part, level 1 takes 0.4 s for a
    blob 8 % larger.  The faces are kept as int32 (0.5 s of compressing instead of 0.7 s,
    6.9 MB instead of 8.3 MB for that part)."""
    faces = part.faces
    if len(part.vertices) < 2**31:  # int32 ids: a third less to compress (and store)
        faces = faces.astype(np.int32)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for name, arr in (("vertices", part.vertices), ("faces", faces)):
            with z.open(name + ".npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, np.ascontiguousarray(arr), allow_pickle=False)
    return buf.getvalue()


def mesh_from_blob(blob: bytes) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (float64), faces (int64))`` of a stored mesh (faces stored as int32 or,
    before 0.2, as int64)."""
    with np.load(io.BytesIO(blob)) as z:
        return z["vertices"], z["faces"].astype(np.int64, copy=False)


def find_part(s: Session, content_hash: str, units: str) -> PartRow | None:
    return s.scalar(sa.select(PartRow).where(PartRow.content_hash == content_hash, PartRow.units == units))


def add_part(s: Session, part: Part, mass: dict | None = None, blob: bytes | None = None) -> PartRow:
    """A new part version; ``mass`` its mass properties' stored form
    (:meth:`gripdb.security.MassProperties.as_dict`, ``{"closed": False}`` when open);
    ``blob`` its :func:`mesh_blob`, if made already."""
    row = PartRow(
        content_hash=part.content_hash,
        units=part.units,
        name=part.name,
        source_path=part.path,
        triangle_count=len(part.faces),
        bounds=part.bounds.tolist(),
        mesh=mesh_blob(part) if blob is None else blob,
        mass=mass,
    )
    s.add(row)
    s.flush()
    return row


def material_changes(prow: PartRow | None, plan) -> bool:
    """Whether an ingest plan's density or material differs from the part version's."""
    if prow is None or (plan.density is None and plan.material is None):
        return False
    from ..security import density_of

    density, material = density_of(plan.material, plan.density)
    return (prow.density, prow.material) != (density, material)


def name_target(s: Session, name: str) -> PartRow | None:
    """The part version ``name`` points at, or None."""
    return s.scalar(sa.select(PartRow).join(PartNameRow, PartNameRow.part_id == PartRow.id)
                    .where(PartNameRow.name == name))


def check_name(target: PartRow | None, name: str, content_hash: str, units: str, replace: bool) -> bool:
    """Whether ``name`` must be pointed at the version ``content_hash`` × ``units``:
    False when it points there already; :class:`~gripdb.errors.ConflictError` when it
    points at another version and ``replace`` is off."""
    if target is None:
        return True
    if (target.content_hash, target.units) == (content_hash, units):
        return False
    if not replace:
        raise ConflictError(
            f"part {name!r} is stored with other content ({target.content_hash[:12]}, {target.units}); "
            f"this file is {content_hash[:12]} ({units})",
            hint="--replace makes this version current, --name stores it under another name")
    return True


def point_name(s: Session, name: str, prow: PartRow, replace: bool) -> bool:
    """Point ``name`` at the version ``prow`` (in the caller's transaction), checked as
    :func:`check_name`; True when the name was new or moved."""
    target = name_target(s, name)
    if not check_name(target, name, prow.content_hash, prow.units, replace):
        return False
    row = s.get(PartNameRow, name)
    if row is None:
        s.add(PartNameRow(name=name, part_id=prow.id))
    else:
        row.part_id = prow.id
    s.flush()
    return True


def delete_parts(s: Session, rows: list[PartRow], cascade: bool, label: str) -> tuple[int, int]:
    """Delete part versions and every name pointing at them; with ``cascade`` their runs
    and grasps too (analyses, faces, pairs and poses always go with the part).  Without it,
    a part with stored runs is refused.  Returns the numbers of runs and grasps deleted."""
    ids = [r.id for r in rows]
    run_ids = list(s.scalars(sa.select(RunRow.id).join(AnalysisRow, RunRow.analysis_id == AnalysisRow.id)
                             .where(AnalysisRow.part_id.in_(ids))))
    grasps = 0
    if run_ids:
        grasps = int(s.scalar(sa.select(sa.func.count()).select_from(GraspRow)
                              .where(GraspRow.run_id.in_(run_ids))))
        if not cascade:
            raise SettingsError(
                f"part {label!r} has {len(run_ids)} stored run{'s' if len(run_ids) > 1 else ''} "
                f"({grasps} grasps)", hint="--cascade deletes them with it", field="cascade")
        s.execute(sa.delete(GraspRow).where(GraspRow.run_id.in_(run_ids)))
        s.execute(sa.delete(RunRow).where(RunRow.id.in_(run_ids)))
    analyses = sa.select(AnalysisRow.id).where(AnalysisRow.part_id.in_(ids))
    for table in (FaceRow, SurfaceRow, PairRow, PoseRow):
        s.execute(sa.delete(table).where(table.analysis_id.in_(analyses)))
    s.execute(sa.delete(AnalysisRow).where(AnalysisRow.part_id.in_(ids)))
    s.execute(sa.delete(PartNameRow).where(PartNameRow.part_id.in_(ids)))
    s.execute(sa.delete(PartRow).where(PartRow.id.in_(ids)))
    s.flush()
    return len(run_ids), grasps


def find_analysis(s: Session, part_id: int, settings: AnalysisSettings) -> AnalysisRow | None:
    return s.scalar(
        sa.select(AnalysisRow).where(
            AnalysisRow.part_id == part_id, AnalysisRow.settings_hash == settings.hash
        )
    )


def _bulk_insert(s: Session, table: str, columns: list[str], rows: list[tuple], step: int = 20000) -> None:
    """Many rows in one driver-level executemany with a positional statement.

    Why not ``conn.execute(table.insert(), dicts)``: SQLAlchemy builds and type-processes a
    parameter dict per row (about 7 µs each), which was most of a small part's ingest and
    3.7 s of storing the 84k-triangle plate's 110k face and surface rows.  JSON columns
    are passed here already serialized (``json.dumps``), as SQLAlchemy's JSON type would.
    """
    if not rows:
        return
    conn = s.connection()
    quote = conn.dialect.identifier_preparer.quote
    mark = "?" if conn.dialect.paramstyle == "qmark" else "%s"  # sqlite3 / psycopg
    sql = (f"INSERT INTO {quote(table)} ({', '.join(map(quote, columns))}) "
           f"VALUES ({', '.join([mark] * len(columns))})")
    for k in range(0, len(rows), step):
        conn.exec_driver_sql(sql, rows[k : k + step])


def _int_list_json(ids: np.ndarray) -> str:
    """``json.dumps(ids.tolist())`` of a 1-D integer array, the same text, by orjson's numpy
    serializer (whose only difference for integers is no space after a comma): a large
    part's millions of triangle ids took 0.5 s through Python lists."""
    a = np.ascontiguousarray(ids, dtype=np.int64).reshape(-1)
    return orjson.dumps(a, option=orjson.OPT_SERIALIZE_NUMPY).decode().replace(",", ", ")


def add_analysis(s: Session, part_id: int, settings: AnalysisSettings, geom: PartGeometry) -> AnalysisRow:
    dumps = json.dumps
    row = AnalysisRow(
        part_id=part_id,
        settings_hash=settings.hash,
        settings=settings.as_dict(),
        face_count=len(geom.faces),
        seconds=geom.seconds,
    )
    s.add(row)
    s.flush()
    aid = row.id
    _bulk_insert(s, FaceRow.__tablename__,
                 ["analysis_id", "idx", "surface_idx", "normal", "offset", "area", "triangles"],
                 [(aid, f.index, f.surface, dumps(f.normal.tolist()), float(f.offset), float(f.area),
                   _int_list_json(f.triangles)) for f in geom.faces])
    if geom.surfaces:
        # the frames' four vectors as lists, all at once (Frame.as_dict per row was slow)
        vecs = {k: np.array([getattr(fr, k) for fr in geom.frames]).tolist()
                for k in ("origin", "e1", "e2", "normal")}
        _bulk_insert(s, SurfaceRow.__tablename__,
                     ["analysis_id", "idx", "faces", "frame", "offset", "area", "rings",
                      "brep_faces"],
                     [(aid, sf.index, dumps(list(sf.faces)),
                       dumps({k: vecs[k][sf.index] for k in ("origin", "e1", "e2", "normal")}),
                       float(sf.offset), float(sf.area),
                       None if geom.regions[sf.index] is None
                       else dumps([r.tolist() for r in geom.regions[sf.index].rings]),
                       None if sf.brep_faces is None else dumps(list(sf.brep_faces)))
                      for sf in geom.surfaces])
    _bulk_insert(s, PairRow.__tablename__,
                 ["analysis_id", "idx", "surface_a", "surface_b", "separation", "angle_deg"],
                 [(aid, p.index, p.a, p.b, float(p.separation), float(p.angle_deg)) for p in geom.pairs])
    return row


def load_geometry(s: Session, analysis: AnalysisRow, part_row: PartRow) -> PartGeometry:
    """Rebuild a part's geometry from the database, with no clustering or contouring."""
    vertices, tri = mesh_from_blob(part_row.mesh)
    # Core selects of the columns (rows, not ORM objects: the plate's 110k rows cost 1.4 s
    # of instance bookkeeping that way)
    f_t, s_t = FaceRow.__table__.c, SurfaceRow.__table__.c
    faces = [
        PlanarFace(idx, np.asarray(t, dtype=np.int64), np.asarray(n), off, area, surf)
        for idx, t, n, off, area, surf in s.execute(
            sa.select(f_t.idx, f_t.triangles, f_t.normal, f_t.offset, f_t.area, f_t.surface_idx)
            .where(f_t.analysis_id == analysis.id).order_by(f_t.idx))
    ]
    surfaces, frames, regions = [], [], []
    for idx, face_ids, frame, off, area, rings, brep in s.execute(
            sa.select(s_t.idx, s_t.faces, s_t.frame, s_t.offset, s_t.area, s_t.rings, s_t.brep_faces)
            .where(s_t.analysis_id == analysis.id).order_by(s_t.idx)):
        fr = Frame.from_dict(frame)
        surfaces.append(Surface(idx, list(face_ids), fr.normal, off, area, brep))
        frames.append(fr)
        if rings is None:  # in no pair: never contoured
            regions.append(None)
            continue
        tri_ids = np.concatenate([faces[f].triangles for f in face_ids])
        regions.append(
            Region(rings=[np.asarray(x, dtype=np.float64) for x in rings],
                   triangles=Later(project_triangles, fr, vertices, tri[tri_ids]))
        )
    pairs = [
        FacePair(r.idx, r.surface_a, r.surface_b, r.separation, r.angle_deg)
        for r in s.scalars(sa.select(PairRow).where(PairRow.analysis_id == analysis.id).order_by(PairRow.idx))
    ]
    return PartGeometry(faces, surfaces, frames, regions, pairs, seconds=0.0)


def gripper_row(s: Session, g: Gripper) -> GripperRow:
    """The gripper's row (added when new); its grip force and friction are brought to what
    the definition states now (they are not part of its hash)."""
    row = s.scalar(sa.select(GripperRow).where(GripperRow.definition_hash == g.definition_hash))
    if row is None:
        row = _gripper_row(g, g.source)
        s.add(row)
        s.flush()
    elif (row.grip_force, row.friction) != (g.grip_force, g.friction):
        row.grip_force, row.friction = g.grip_force, g.friction
        s.flush()
    return row


def _gripper_row(g: Gripper, source: str) -> GripperRow:
    d = g.definition()
    return GripperRow(
        name=g.name, definition_hash=g.definition_hash, jaw_a=d["jaw_a"], jaw_b=d["jaw_b"],
        opening_min=g.opening_min, opening_max=g.opening_max, source=source,
        body=d.get("body"), pads_hash=g.pads_hash, grip_force=g.grip_force, friction=g.friction,
    )


def find_run(s: Session, analysis_id: int, gripper_id: int, settings: RunSettings, backend: str) -> RunRow | None:
    return s.scalar(
        sa.select(RunRow).where(
            RunRow.analysis_id == analysis_id, RunRow.gripper_id == gripper_id,
            RunRow.settings_hash == settings.hash, RunRow.backend == backend,
        )
    )


def add_run(
    s: Session, analysis_id: int, gripper_id: int, settings: RunSettings, backend: str,
    version: str, result: RunResult,
) -> RunRow:
    c = result.candidates
    row = RunRow(
        analysis_id=analysis_id, gripper_id=gripper_id, settings_hash=settings.hash,
        settings=settings.as_dict(), backend=backend, code_version=version,
        store_min_overlap=settings.store_min_overlap, pair_count=len(result.pairs_used),
        potential=result.potential, suitable=result.suitable, candidate_count=len(c["x"]),
        seconds=result.seconds, contact_tol=result.contact_tol,
    )
    s.add(row)
    s.flush()
    n = len(c["x"])
    if n:
        ov_min = np.minimum(c["overlap_a"], c["overlap_b"])
        cols = {
            "run_id": [row.id] * n,
            "pair_idx": c["pair"].astype(int).tolist(),
            "reversed": c["reversed"].astype(bool).tolist(),
            "x": c["x"].tolist(), "y": c["y"].tolist(),
            "angle_deg": np.round(np.degrees(c["angle"]), 9).tolist(),
            "overlap_a": c["overlap_a"].tolist(), "overlap_b": c["overlap_b"].tolist(),
            "min_overlap": ov_min.tolist(), "width": c["width"].tolist(),
            "collision": ([None] * n if "collision" not in c
                          else c["collision"].astype(int).tolist()),
        }
        for k in PATCH_FIELDS:  # NaN (not known) is stored as NULL
            v = np.asarray(c.get(k, np.full(n, np.nan)), dtype=np.float64)
            cols[k] = np.where(np.isfinite(v), v, None).tolist()
        _bulk_insert(s, GraspRow.__tablename__, list(cols), list(zip(*cols.values(), strict=True)))
    return row


def find_gripper_by_hash(s: Session, definition_hash: str) -> GripperRow | None:
    return s.scalar(sa.select(GripperRow).where(GripperRow.definition_hash == definition_hash))


def gripper_rows_named(s: Session, name: str) -> list[GripperRow]:
    return list(s.scalars(sa.select(GripperRow).where(GripperRow.name == name).order_by(GripperRow.id)))


def user_gripper_rows(s: Session) -> list[GripperRow]:
    """The grippers a user added (``source`` ``user``), by name."""
    return list(s.scalars(
        sa.select(GripperRow)
        .where(sa.or_(GripperRow.source == USER_SOURCE, GripperRow.source.like(USER_SOURCE + " {%")))
        .order_by(GripperRow.name, GripperRow.id)
    ))


def find_user_gripper(s: Session, name: str) -> GripperRow | None:
    rows = [r for r in gripper_rows_named(s, name) if is_user_source(r.source)]
    return rows[-1] if rows else None


def add_user_gripper(s: Session, g: Gripper, source: str) -> GripperRow:
    row = _gripper_row(g, source)
    s.add(row)
    s.flush()
    return row


def run_count(s: Session, gripper_id: int) -> int:
    return int(s.scalar(sa.select(sa.func.count()).select_from(RunRow).where(RunRow.gripper_id == gripper_id)))


def delete_gripper(s: Session, row: GripperRow, cascade: bool = False) -> tuple[int, int]:
    """Delete a gripper row; with ``cascade`` first the runs that use it and their grasps
    (in the caller's transaction).  Without it, a gripper that runs use is refused.
    Returns the numbers of runs and grasps deleted."""
    run_ids = list(s.scalars(sa.select(RunRow.id).where(RunRow.gripper_id == row.id)))
    grasps = 0
    if run_ids:
        if not cascade:
            raise SettingsError(
                f"gripper {row.name!r} is used by {len(run_ids)} stored run{'s' if len(run_ids) > 1 else ''}",
                hint="delete with cascade to remove those runs and their grasps too", field="cascade")
        grasps = int(s.scalar(sa.select(sa.func.count()).select_from(GraspRow).where(GraspRow.run_id.in_(run_ids))))
        s.execute(sa.delete(GraspRow).where(GraspRow.run_id.in_(run_ids)))
        s.execute(sa.delete(RunRow).where(RunRow.id.in_(run_ids)))
    s.delete(row)
    s.flush()
    return len(run_ids), grasps


def surface_count(s: Session, analysis_id: int) -> int:
    return int(s.scalar(sa.select(sa.func.count()).select_from(SurfaceRow)
                        .where(SurfaceRow.analysis_id == analysis_id)))


def shared_overlaps(s: Session, analysis_id: int, g: Gripper, settings: RunSettings,
                    backend: str) -> RunRow | None:
    """A stored run of another gripper with the same pads and openings on this analysis,
    settings and backend: its overlaps are this gripper's (only the body differs).  For a
    gripper with a body, only runs of bodied grippers share: theirs hold the top-down
    placements of the resting poses too.  A run without contact patches does not share."""
    q = (sa.select(RunRow).join(GripperRow, RunRow.gripper_id == GripperRow.id)
         .where(RunRow.analysis_id == analysis_id, GripperRow.pads_hash == g.pads_hash,
                RunRow.settings_hash == settings.hash, RunRow.backend == backend))
    if g.body is not None:
        q = q.where(GripperRow.body.is_not(None))
    # only a run whose grasps have their contact patches (one stored before migration 0009
    # has none: sharing it would store none again, also under --force)
    q = q.where(sa.or_(RunRow.candidate_count == 0, has_patches(RunRow.id)))
    return s.scalar(q.order_by(RunRow.id.desc()).limit(1))


def has_patches(run_id):
    """SQL: whether a run's grasps have their contact patches (one grasp tells: a run
    stores them for all its grasps or for none)."""
    return sa.exists().where(GraspRow.run_id == run_id, GraspRow.patch_j_a.is_not(None))


def run_candidates(s: Session, run: RunRow) -> RunResult:
    """A stored run's candidates and counts, as :func:`gripdb.pipeline.compute_grasps`
    gave them (the columns of :data:`gripdb.results.CANDIDATE_FIELDS`)."""
    g = GraspRow.__table__.c
    rows = s.execute(
        sa.select(g.pair_idx, g.reversed, g.x, g.y, g.angle_deg, g.overlap_a, g.overlap_b, g.width,
                  *(g[k] for k in PATCH_FIELDS))
        .where(g.run_id == run.id).order_by(g.id)).all()
    # NULL (a patch not known) reads as NaN
    arr = np.array(rows, dtype=np.float64).reshape(-1, 8 + len(PATCH_FIELDS))
    cand = {"pair": arr[:, 0].astype(np.int64), "reversed": arr[:, 1].astype(bool),
            "x": arr[:, 2], "y": arr[:, 3], "angle": np.radians(arr[:, 4]),
            "overlap_a": arr[:, 5], "overlap_b": arr[:, 6], "width": arr[:, 7],
            **{k: arr[:, 8 + i] for i, k in enumerate(PATCH_FIELDS)}}
    used = sorted({int(p) for p in cand["pair"].tolist()})
    return RunResult(candidates=cand, pairs_used=used, potential=run.potential,
                     suitable=run.suitable, contact_tol=run.contact_tol)


def add_poses(s: Session, analysis_id: int, poses) -> None:
    """Store resting poses (:class:`gripdb.poses.RestingPose`) of an analysis."""
    _bulk_insert(s, PoseRow.__tablename__,
                 ["analysis_id", "idx", "probability", "transform", "com_source"],
                 [(analysis_id, p.index, float(p.probability), json.dumps(np.asarray(p.transform).tolist()),
                   p.com_source) for p in poses])
