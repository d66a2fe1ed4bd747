"""The plugin manager and the registry of stages it fills.

Built-in stages are registered by the modules in :data:`DEFAULT_PLUGINS` through the same
hooks a third-party plugin implements; third-party plugins are found through the
``gripdb`` entry-point group.  ``GRIPDB_LOAD_PLUGINS`` (comma-separated distribution
names, or empty for none) limits which installed plugins load.  Each registered object is
checked against its kind's protocol in :mod:`gripdb.stages` (:data:`gripdb.stages.PROTOCOLS`).
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass, field

import pluggy

from . import hookspecs, stages
from .errors import GripdbError, NotFoundError

DEFAULT_PLUGINS = ("gripdb.builtin",)

#: registry kinds, the hook that fills each, and its CLI word
KINDS = {
    "loader": "register_loaders",
    "clusterer": "register_clusterers",
    "contours": "register_contour_extractors",
    "backend": "register_backends",
    "filter": "register_filters",
    "gripper": "register_grippers",
}


@dataclass
class Entry:
    kind: str
    name: str
    obj: object
    plugin: str


@dataclass
class Registry:
    entries: dict[str, dict[str, Entry]] = field(default_factory=lambda: {k: {} for k in KINDS})
    pm: pluggy.PluginManager | None = None

    def get(self, kind: str, name: str):
        try:
            return self.entries[kind][name].obj
        except KeyError:
            known = ", ".join(sorted(self.entries[kind])) or "none"
            raise NotFoundError(f"unknown {kind} {name!r}", hint=f"known: {known}") from None

    def names(self, kind: str) -> list[str]:
        return sorted(self.entries[kind])

    def all(self, kind: str) -> list[Entry]:
        return [self.entries[kind][n] for n in self.names(kind)]


def make_plugin_manager(load_entrypoints: bool = True) -> pluggy.PluginManager:
    pm = pluggy.PluginManager("gripdb")
    pm.add_hookspecs(hookspecs)
    for modname in DEFAULT_PLUGINS:
        pm.register(importlib.import_module(modname), name=modname)
    if load_entrypoints:
        allowed = os.environ.get("GRIPDB_LOAD_PLUGINS")
        if allowed is None:
            pm.load_setuptools_entrypoints("gripdb")
        else:
            for name in filter(None, (s.strip() for s in allowed.split(","))):
                pm.load_setuptools_entrypoints("gripdb", name=name)
    # a misspelled hook name fails here, at start, not silently later
    pm.check_pending()
    return pm


def build_registry(pm: pluggy.PluginManager | None = None) -> Registry:
    pm = pm or make_plugin_manager()
    reg = Registry(pm=pm)
    for kind, hookname in KINDS.items():
        hook = getattr(pm.hook, hookname)
        for impl in hook.get_hookimpls():
            plugin_name = pm.get_name(impl.plugin) or repr(impl.plugin)

            def register(obj, _kind=kind, _plugin=plugin_name):
                name = getattr(obj, "name", None)
                if not name:
                    raise GripdbError(f"plugin {_plugin} registered a {_kind} with no name")
                missing = stages.missing_members(obj, stages.PROTOCOLS[_kind])
                if missing:
                    proto = stages.PROTOCOLS[_kind].__name__
                    raise GripdbError(
                        f"plugin {_plugin} registers {_kind} {name!r} without "
                        + ", ".join(missing),
                        hint=f"a {_kind} has what gripdb.stages.{proto} lists: "
                        + ", ".join(stages.members(stages.PROTOCOLS[_kind])),
                    )
                if name in reg.entries[_kind]:
                    other = reg.entries[_kind][name].plugin
                    raise GripdbError(
                        f"plugin {_plugin} registers {_kind} {name!r}, already registered by {other}"
                    )
                reg.entries[_kind][name] = Entry(_kind, name, obj, _plugin)

            impl.function(register=register)
    return reg


_REGISTRY: Registry | None = None


def get_registry() -> Registry:
    """The process-wide registry, built on first use."""
    global _REGISTRY
    if _REGISTRY is None:
        _REGISTRY = build_registry()
    return _REGISTRY


def reset_registry(registry: Registry | None = None) -> None:
    """Drop (or replace) the cached registry; tests use it after (un)registering plugins."""
    global _REGISTRY
    _REGISTRY = registry
