"""User grippers kept in the database, and finding a gripper by name wherever it comes
from: the registry (built-in and plugin grippers) first, then the database."""

from __future__ import annotations

import json

import numpy as np

from ..body import GripperBody
from ..errors import NotFoundError, SettingsError
from ..grippers import USER_SOURCE, Gripper, describe, is_user_source, user_source
from ..plugins import get_registry
from . import repo


def gripper_from_row(row) -> Gripper:
    """A :class:`Gripper` back from a ``grippers`` row."""
    extra = {}
    if row.source and row.source.startswith(USER_SOURCE + " {"):
        try:
            extra = json.loads(row.source[len(USER_SOURCE) + 1:])
        except ValueError:
            extra = {}
    g = Gripper(name=row.name, jaw_a=np.asarray(row.jaw_a, dtype=np.float64),
                jaw_b=None if row.jaw_b is None else np.asarray(row.jaw_b, dtype=np.float64),
                opening_min=row.opening_min, opening_max=row.opening_max,
                source=USER_SOURCE if is_user_source(row.source) else row.source,
                description=extra.get("description", ""), finger_mesh=extra.get("finger_mesh"),
                body=None if row.body is None else GripperBody.from_definition(row.body),
                grip_force=row.grip_force, friction=row.friction)
    return g


def resolve(store, name: str, registry=None) -> Gripper:
    """The gripper called ``name``: from the registry (built-in and plugins), else from the
    database's user-added grippers; :class:`NotFoundError` (exit 4) naming both."""
    reg = registry or get_registry()
    if name in reg.entries["gripper"]:
        return reg.get("gripper", name)
    rows = []
    if store is not None:
        with store.read() as s:
            row = repo.find_user_gripper(s, name)
            if row is not None:
                try:
                    return gripper_from_row(row)
                except SettingsError as exc:  # a row stored before its values were checked
                    raise SettingsError(f"stored gripper {name!r} is unusable: {exc.message}",
                                        hint=f"remove it: 'gripdb gripper remove {name}'") from None
            rows = repo.user_gripper_rows(s)
    known = sorted(set(reg.names("gripper")) | {r.name for r in rows})
    raise NotFoundError(f"unknown gripper {name!r}", hint="known: " + (", ".join(known) or "none"))


def add_user_gripper(store, g: Gripper, replace: bool = False, cascade: bool = False,
                     registry=None) -> str:
    """Store user gripper ``g``; returns ``added``, ``unchanged``, ``updated`` (the same
    definition with a new grip force or friction) or ``replaced``.

    Refused: a name a built-in or plugin gripper has; a name a non-user row has (a
    plugin's gripper that was used in a run); a definition another gripper already has
    (runs are found by definition); a different definition under an existing user name
    without ``replace``; replacing a definition that stored runs use without ``cascade``
    (those runs and their grasps are then deleted with it, in the same transaction)."""
    reg = registry or get_registry()
    if g.name in reg.entries["gripper"]:
        plugin = reg.entries["gripper"][g.name].plugin
        raise SettingsError(f"gripper {g.name!r} is already defined by {plugin}",
                            hint="pick another name")
    for e in reg.all("gripper"):
        if e.obj.definition_hash == g.definition_hash:
            raise SettingsError(f"gripper {g.name!r} has the same definition as {e.name!r} ({e.plugin})",
                                hint=f"use {e.name!r}")
    with store.write() as s:
        same = repo.find_gripper_by_hash(s, g.definition_hash)
        if same is not None and same.name != g.name:
            raise SettingsError(f"gripper {g.name!r} has the same definition as the stored gripper {same.name!r}",
                                hint=f"use {same.name!r}")
        others = repo.gripper_rows_named(s, g.name)
        foreign = [r for r in others if not is_user_source(r.source)]
        if foreign:
            raise SettingsError(f"a gripper named {g.name!r} from {foreign[0].source!r} is stored with runs",
                                hint="pick another name")
        if same is not None:  # the very definition under this name: at most new grip values
            if (same.grip_force, same.friction) == (g.grip_force, g.friction):
                return "unchanged"
            same.grip_force, same.friction = g.grip_force, g.friction
            return "updated"
        if others and not replace:
            raise SettingsError(f"user gripper {g.name!r} exists with a different definition",
                                hint="ask to replace it", field="replace")
        for old in others:
            repo.delete_gripper(s, old, cascade=cascade)
        repo.add_user_gripper(s, g, user_source(g))
        return "replaced" if others else "added"


def remove_user_gripper(store, name: str, cascade: bool = False, registry=None) -> dict:
    """Delete user gripper ``name``; with ``cascade`` also the runs (and grasps) that use
    it, all in one transaction.  Returns ``{"name", "runs", "grasps"}`` deleted."""
    reg = registry or get_registry()
    with store.write() as s:
        rows = repo.gripper_rows_named(s, name)
        mine = [r for r in rows if is_user_source(r.source)]
        if not mine:
            if name in reg.entries["gripper"]:
                raise SettingsError(f"gripper {name!r} comes from {reg.entries['gripper'][name].plugin}, "
                                    "not from the database", hint="only grippers added with 'gripdb gripper add' can be removed")
            raise NotFoundError(f"no user gripper {name!r} in the database",
                                hint="'gripdb gripper list' shows the grippers known")
        runs = grasps = 0
        for row in mine:
            r, g = repo.delete_gripper(s, row, cascade=cascade)
            runs, grasps = runs + r, grasps + g
        return {"name": name, "runs": runs, "grasps": grasps}


def list_all_grippers(store, registry=None) -> list[dict]:
    """Every gripper known: the registry's (built-in and plugins) and the database's
    user-added ones (``plugin`` is ``database`` for those), sorted by name."""
    reg = registry or get_registry()
    out = [describe(e.obj, e.plugin) for e in reg.all("gripper")]
    if store is not None:
        with store.read() as s:
            for row in repo.user_gripper_rows(s):
                if row.name not in reg.entries["gripper"]:
                    out.append(_describe_row(row))
    return sorted(out, key=lambda r: r["name"])


def _describe_row(row) -> dict:
    """:func:`describe` of a stored user gripper; a row stored before its values were
    checked (an infinite jaw, too many vertices) is listed as unusable, not fatal to the
    listing of every other gripper."""
    try:
        return describe(gripper_from_row(row), "database")
    except (SettingsError, ValueError, TypeError, OverflowError) as exc:
        why = exc.message if isinstance(exc, SettingsError) else f"{type(exc).__name__}: {exc}"
        return {"name": row.name, "opening_min": None, "opening_max": None, "jaw_a": None,
                "jaw_b": None, "jaw_a_area": None, "jaw_b_area": None, "symmetric": None,
                "plugin": "database", "source": USER_SOURCE, "finger_mesh": None, "body": None,
                "grip_force": None, "friction": None, "defaults": [],
                "description": f"unusable: {why} (remove it: 'gripdb gripper remove {row.name}')",
                "definition_hash": row.definition_hash, "pads_hash": None}


def show(store, name: str, registry=None) -> dict:
    """One gripper, as :func:`describe`, plus the number of stored runs that use it."""
    reg = registry or get_registry()
    g = resolve(store, name, reg)
    origin = reg.entries["gripper"][name].plugin if name in reg.entries["gripper"] else "database"
    d = describe(g, origin)
    d["runs"] = 0
    if store is not None:
        with store.read() as s:
            row = repo.find_gripper_by_hash(s, g.definition_hash)
            d["runs"] = 0 if row is None else repo.run_count(s, row.id)
    return d
