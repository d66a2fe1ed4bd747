"""SQLAlchemy 2 models: what the database keeps (DESIGN.md, "Database")."""

from __future__ import annotations

import datetime as dt

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    MetaData,
    String,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

#: the alembic revision these models are (kept in .probe, which reads it without SQLAlchemy)
from .probe import SCHEMA_REVISION as SCHEMA_REVISION

# named constraints, so alembic's batch mode can alter them on SQLite
NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def _now() -> dt.datetime:
    return dt.datetime.now(dt.timezone.utc).replace(tzinfo=None)




class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)


class PartRow(Base):
    """A part, identified by its file content and the units it was read in."""

    __tablename__ = "parts"
    __table_args__ = (UniqueConstraint("content_hash", "units"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    content_hash: Mapped[str] = mapped_column(String(64))
    units: Mapped[str] = mapped_column(String(8))
    name: Mapped[str] = mapped_column(String(255), index=True)
    source_path: Mapped[str] = mapped_column(String(1024))
    triangle_count: Mapped[int] = mapped_column(Integer)
    bounds: Mapped[list] = mapped_column(JSON)
    #: the cleaned mesh in mm (numpy .npz: vertices, faces), so stored faces can be reused
    mesh: Mapped[bytes] = mapped_column(LargeBinary)
    #: volume, centre of mass and inertia per unit density (gripdb.security.MassProperties
    #: .as_dict); ``{"closed": false}`` for an open mesh; NULL: not computed yet
    mass: Mapped[dict | None] = mapped_column(JSON(none_as_null=True), nullable=True)
    #: g/cm³ and the material named at ingest; NULL: the default material
    density: Mapped[float | None] = mapped_column(Float, nullable=True)
    material: Mapped[str | None] = mapped_column(String(32), nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=_now)


class PartNameRow(Base):
    """A part name and the part version (content + units) it points at: the current one.

    A version may have several names; a replaced version keeps its rows but no name, so it
    answers only when asked for by its hash."""

    __tablename__ = "part_names"
    name: Mapped[str] = mapped_column(String(255), primary_key=True)
    part_id: Mapped[int] = mapped_column(ForeignKey("parts.id", ondelete="CASCADE"), index=True)
    updated_at: Mapped[dt.datetime] = mapped_column(DateTime, default=_now, onupdate=_now)


class AnalysisRow(Base):
    """Faces, surfaces and pairs of one part under one set of analysis settings."""

    __tablename__ = "analyses"
    __table_args__ = (UniqueConstraint("part_id", "settings_hash"), Index("ix_analyses_part", "part_id"))
    id: Mapped[int] = mapped_column(primary_key=True)
    part_id: Mapped[int] = mapped_column(ForeignKey("parts.id", ondelete="CASCADE"))
    settings_hash: Mapped[str] = mapped_column(String(16))
    settings: Mapped[dict] = mapped_column(JSON)
    face_count: Mapped[int] = mapped_column(Integer)
    seconds: Mapped[float] = mapped_column(Float)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=_now)


class FaceRow(Base):
    """A planar face: connected coplanar triangles."""

    __tablename__ = "faces"
    __table_args__ = (UniqueConstraint("analysis_id", "idx"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    analysis_id: Mapped[int] = mapped_column(ForeignKey("analyses.id", ondelete="CASCADE"))
    idx: Mapped[int] = mapped_column(Integer)
    surface_idx: Mapped[int] = mapped_column(Integer)
    normal: Mapped[list] = mapped_column(JSON)
    offset: Mapped[float] = mapped_column(Float)
    area: Mapped[float] = mapped_column(Float)
    triangles: Mapped[list] = mapped_column(JSON)


class SurfaceRow(Base):
    """A gripping surface: the faces sharing one plane and outward normal, as rings in its
    own 2-D frame (outer rings counter-clockwise, holes clockwise)."""

    __tablename__ = "surfaces"
    __table_args__ = (UniqueConstraint("analysis_id", "idx"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    analysis_id: Mapped[int] = mapped_column(ForeignKey("analyses.id", ondelete="CASCADE"))
    idx: Mapped[int] = mapped_column(Integer)
    faces: Mapped[list] = mapped_column(JSON)
    frame: Mapped[dict] = mapped_column(JSON)
    offset: Mapped[float] = mapped_column(Float)
    area: Mapped[float] = mapped_column(Float)
    #: NULL for a surface in no pair: it cannot hold a grasp, so it is never contoured
    rings: Mapped[list | None] = mapped_column(JSON(none_as_null=True), nullable=True)
    #: a STEP part's B-rep face numbers (1-based) the surface is made of; NULL for a mesh
    brep_faces: Mapped[list | None] = mapped_column(JSON(none_as_null=True), nullable=True)


class PairRow(Base):
    """Two antiparallel surfaces whose outward normals point apart."""

    __tablename__ = "pairs"
    __table_args__ = (UniqueConstraint("analysis_id", "idx"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    analysis_id: Mapped[int] = mapped_column(ForeignKey("analyses.id", ondelete="CASCADE"))
    idx: Mapped[int] = mapped_column(Integer)
    surface_a: Mapped[int] = mapped_column(Integer)
    surface_b: Mapped[int] = mapped_column(Integer)
    separation: Mapped[float] = mapped_column(Float)
    angle_deg: Mapped[float] = mapped_column(Float)


class GripperRow(Base):
    __tablename__ = "grippers"
    __table_args__ = (UniqueConstraint("definition_hash"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(255), index=True)
    definition_hash: Mapped[str] = mapped_column(String(64))
    jaw_a: Mapped[list] = mapped_column(JSON)
    jaw_b: Mapped[list | None] = mapped_column(JSON, nullable=True)
    opening_min: Mapped[float] = mapped_column(Float)
    opening_max: Mapped[float] = mapped_column(Float)
    source: Mapped[str] = mapped_column(String(1024))
    #: the body (fingers, palm, clearance, TCP) as GripperBody.definition(); NULL: pads only
    body: Mapped[dict | None] = mapped_column(JSON(none_as_null=True), nullable=True)
    #: the hash of the pads and openings alone: grippers that share it share overlaps
    pads_hash: Mapped[str | None] = mapped_column(String(64), nullable=True, index=True)
    #: grip force (N) and pad friction coefficient, as the gripper's definition states
    #: them now (not part of its hash: they change no stored value); NULL: the defaults
    grip_force: Mapped[float | None] = mapped_column(Float, nullable=True)
    friction: Mapped[float | None] = mapped_column(Float, nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=_now)


class PoseRow(Base):
    """A resting pose of an analysed part on a table (z = 0, up +z)."""

    __tablename__ = "poses"
    __table_args__ = (UniqueConstraint("analysis_id", "idx"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    analysis_id: Mapped[int] = mapped_column(ForeignKey("analyses.id", ondelete="CASCADE"))
    idx: Mapped[int] = mapped_column(Integer)
    probability: Mapped[float] = mapped_column(Float)
    #: the 4 × 4 transform from the part's frame to the table's
    transform: Mapped[list] = mapped_column(JSON)
    #: where the centre of mass came from: mesh, hull (open mesh) or given
    com_source: Mapped[str] = mapped_column(String(16))


class RunRow(Base):
    """One part × gripper × settings × backend computation; its grasps are stored whole."""

    __tablename__ = "runs"
    __table_args__ = (
        UniqueConstraint("analysis_id", "gripper_id", "settings_hash", "backend"),
        Index("ix_runs_gripper_analysis", "gripper_id", "analysis_id"),
    )
    id: Mapped[int] = mapped_column(primary_key=True)
    analysis_id: Mapped[int] = mapped_column(ForeignKey("analyses.id", ondelete="CASCADE"))
    gripper_id: Mapped[int] = mapped_column(ForeignKey("grippers.id"))
    settings_hash: Mapped[str] = mapped_column(String(16))
    settings: Mapped[dict] = mapped_column(JSON)
    backend: Mapped[str] = mapped_column(String(64))
    code_version: Mapped[str] = mapped_column(String(64))
    store_min_overlap: Mapped[float] = mapped_column(Float)
    pair_count: Mapped[int] = mapped_column(Integer)
    potential: Mapped[int] = mapped_column(Integer)
    suitable: Mapped[int] = mapped_column(Integer)
    candidate_count: Mapped[int] = mapped_column(Integer)
    seconds: Mapped[float] = mapped_column(Float)
    #: the contact tolerance (mm) its overlaps were judged with: an overlap within
    #: 100 × tol × the jaw's perimeter / its area of a threshold reaches it.  NULL: a run
    #: stored before migration 0006, judged with the fixed Tolerances.overlap_eps
    contact_tol: Mapped[float | None] = mapped_column(Float, nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=_now)


class GraspRow(Base):
    """A stored candidate grasp: placement in finger A's face frame and both overlaps."""

    __tablename__ = "grasps"
    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    pair_idx: Mapped[int] = mapped_column(Integer)
    #: True when finger A sits on the pair's surface b (different fingers only)
    reversed: Mapped[bool] = mapped_column(Boolean)
    x: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    angle_deg: Mapped[float] = mapped_column(Float)
    overlap_a: Mapped[float] = mapped_column(Float)
    overlap_b: Mapped[float] = mapped_column(Float)
    min_overlap: Mapped[float] = mapped_column(Float)
    width: Mapped[float] = mapped_column(Float)
    #: for a gripper with a body: 0 when the body meets nothing, else which volumes meet
    #: the part (1 finger A, 2 finger B, 4 palm); NULL for a gripper without a body
    collision: Mapped[int | None] = mapped_column(Integer, nullable=True)
    #: the contact patch on finger A's face and on finger B's (gripdb.security): centroid
    #: (u, v) in the jaw frame (mm), polar second moment about the closing axis (mm⁴) and
    #: mean distance to it (mm); NULL for grasps stored before migration 0009
    patch_cu_a: Mapped[float | None] = mapped_column(Float, nullable=True)
    patch_cv_a: Mapped[float | None] = mapped_column(Float, nullable=True)
    patch_j_a: Mapped[float | None] = mapped_column(Float, nullable=True)
    patch_r_a: Mapped[float | None] = mapped_column(Float, nullable=True)
    patch_cu_b: Mapped[float | None] = mapped_column(Float, nullable=True)
    patch_cv_b: Mapped[float | None] = mapped_column(Float, nullable=True)
    patch_j_b: Mapped[float | None] = mapped_column(Float, nullable=True)
    patch_r_b: Mapped[float | None] = mapped_column(Float, nullable=True)
    #: (r̄_A + r̄_B) / (distance from the centre of mass to the closing axis): security is
    #: μF/(m·a) × min(2, twist_lever); NULL for an open part (no centre of mass)
    twist_lever: Mapped[float | None] = mapped_column(Float, nullable=True)


#: a query's best-first order as it is (ORDER BY ... LIMIT reads only the rows it returns)
Index("ix_grasps_run_best", GraspRow.run_id, GraspRow.min_overlap.desc(), GraspRow.pair_idx, GraspRow.id)
#: a run's grasps by twist lever, which is their order by security (walked backwards: the
#: largest first, NULL last; gripdb.grasp_sql.order_by): ORDER BY ... LIMIT reads only the
#: rows it returns (migration 0010)
Index("ix_grasps_run_lever", GraspRow.run_id, GraspRow.twist_lever)
