"""Shared fixtures: hand-made parts written as STL, a fresh registry, a temporary database."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
SHARED_MESHES = ROOT.parent / "shared" / "meshes"


@pytest.fixture(autouse=True)
def _no_thirdparty_plugins(monkeypatch):
    """Tests see only gripdb's own stages unless a test registers more."""
    from gripdb import plugins

    monkeypatch.setenv("GRIPDB_LOAD_PLUGINS", "")
    plugins.reset_registry()
    yield
    plugins.reset_registry()


@pytest.fixture(autouse=True)
def _no_database_in_the_working_folder(monkeypatch, tmp_path):
    """A command run without --db uses a database of the test's own, never ./gripdb.sqlite
    of wherever pytest runs (tests of the default use ``in_tmp``, which unsets this)."""
    monkeypatch.setenv("GRIPDB_DATABASE", str(tmp_path / "default.sqlite"))


@pytest.fixture
def registry():
    from gripdb.plugins import get_registry

    return get_registry()


@pytest.fixture
def db_url(tmp_path):
    return f"sqlite:///{tmp_path / 'test.sqlite'}"


@pytest.fixture
def store(db_url):
    from gripdb.store import open_store

    s = open_store(db_url)
    yield s
    s.dispose()


def write_mesh(mesh: trimesh.Trimesh, path: Path) -> str:
    mesh.export(path)
    return str(path)


def box_mesh(extents=(40.0, 60.0, 80.0)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents)


def plate_with_hole(size=(100.0, 60.0), thickness=10.0, hole_radius=10.0, segments=32,
                    hole_at=(0.0, 0.0)) -> trimesh.Trimesh:
    """A plate in the xy plane (z from 0 to thickness), centred on the origin, with one
    through hole; built with manifold3d, the same CSG the samples use."""
    import manifold3d as m3d

    plate = m3d.Manifold.cube([size[0], size[1], thickness], center=False).translate(
        [-size[0] / 2, -size[1] / 2, 0.0])
    hole = m3d.Manifold.cylinder(thickness * 3, hole_radius, hole_radius, segments).translate(
        [hole_at[0], hole_at[1], -thickness])
    mesh = (plate - hole).to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))


def regular_polygon_area(r: float, n: int) -> float:
    return 0.5 * n * r * r * np.sin(2 * np.pi / n)


def migrated_to(path, revision: str = "head") -> str:
    """A new SQLite file at ``path`` through the migrations up to ``revision`` (alembic's
    own chain, not the models' schema a new file gets from gripdb): its URL."""
    import sqlalchemy as sa
    from alembic import command

    from gripdb.store.db import alembic_config

    url = f"sqlite:///{path}"
    engine = sa.create_engine(url)
    cfg = alembic_config()
    with engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, revision)
    engine.dispose()
    return url


def modules_of_a_query(db: str, args: list[str], lines: int, watch) -> list[str]:
    """Run ``gripdb --db DB query ARGS`` in a fresh Python process; check that it exits 0
    with ``lines`` lines on stdout, and return which of the top-level modules ``watch`` it
    loaded (sorted)."""
    import subprocess
    import sys

    code = (
        "import sys, io, contextlib\n"
        "from gripdb.cli import main\n"
        f"sys.argv = ['gripdb', '-q', '--db', {db!r}, 'query', *{list(args)!r}]\n"
        "out = io.StringIO()\n"
        "try:\n"
        "    with contextlib.redirect_stdout(out):\n"
        "        main()\n"
        "except SystemExit as exc:\n"
        "    assert exc.code in (0, None), exc.code\n"
        f"assert len(out.getvalue().splitlines()) == {lines}, out.getvalue()\n"
        f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({sorted(watch)!r})))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"GRIPDB_LOAD_PLUGINS": "", "PATH": "/usr/bin:/bin"})
    import ast

    return ast.literal_eval(res.stdout.strip())


def need_shared(name: str) -> str:
    path = SHARED_MESHES / name
    if not path.exists():
        pytest.skip(f"shared mesh {name} is not present")
    return str(path)


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("GRIPDB_DATABASE", raising=False)
    return tmp_path


os.environ.setdefault("MPLBACKEND", "Agg")


#: a PostgreSQL server for the database tests (CI starts one); without it they skip
PG = os.environ.get("GRIPDB_TEST_POSTGRES")


@pytest.fixture(params=["sqlite", "postgresql"])
def any_db(request, tmp_path):
    """A fresh, empty database URL of each kind (PostgreSQL: a database of its own, dropped
    after the test)."""
    import uuid

    import sqlalchemy as sa

    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'db.sqlite'}"
        return
    if not PG:
        pytest.skip("no PostgreSQL server (set GRIPDB_TEST_POSTGRES)")
    admin = sa.create_engine(PG, isolation_level="AUTOCOMMIT")
    name = "t_" + uuid.uuid4().hex[:12]
    with admin.connect() as c:
        c.exec_driver_sql(f'CREATE DATABASE "{name}"')
    try:
        yield sa.engine.make_url(PG).set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as c:
            c.exec_driver_sql(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        admin.dispose()
