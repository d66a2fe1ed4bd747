"""The plugin manager and the registry of stages it fills.

Built-in stages are registered by the modules in :data:`DEFAULT_PLUGINS` through the same
hooks a third-party plugin implements; third-party plugins are found through the
``gripdb`` entry-point group.  ``GRIPDB_LOAD_PLUGINS`` (comma-separated distribution
names, or empty for none) limits which installed plugins load.  Each registered object is
checked against its kind's protocol in :mod:`gripdb.stages` (:data:`gripdb.stages.PROTOCOLS`).

A third-party plugin that fails to import, to validate or to register is left out whole and
reported in one line (``gripdb plugins`` lists it and why), as is an unknown name in
``GRIPDB_LOAD_PLUGINS``; everything else runs.  A stage takes the name of a stage already
registered (a built-in's) only when it sets ``replaces = True`` (docs/plugins.md).
"""

from __future__ import annotations

import importlib
import os
import sys
from dataclasses import dataclass, field

import pluggy

from . import hookspecs, stages
from .errors import GripdbError, NotFoundError
from .tables import printable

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
    #: the plugin whose stage of that name this one replaced (``replaces = True``)
    replaced: str | None = None


@dataclass
class Registry:
    entries: dict[str, dict[str, Entry]] = field(default_factory=lambda: {k: {} for k in KINDS})
    pm: pluggy.PluginManager | None = None
    #: ``(plugin, reason)`` for each third-party plugin that did not load or register (its
    #: stages are left out; everything else works), and for each unknown name in
    #: ``GRIPDB_LOAD_PLUGINS``
    problems: list[tuple[str, str]] = field(default_factory=list)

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


def _one_line(exc: BaseException) -> str:
    text = exc.one_line() if isinstance(exc, GripdbError) else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())[:300]


def _load_entrypoints(pm: pluggy.PluginManager, allowed: set[str] | None,
                      problems: list[tuple[str, str]]) -> None:
    """pluggy's ``load_setuptools_entrypoints``, one entry point at a time: a plugin that
    fails to import or to validate is left out and reported, the others load."""
    from importlib import metadata

    seen: set[str] = set()
    for dist in list(metadata.distributions()):
        dist_name = dist.metadata["name"] or "?"
        for ep in dist.entry_points:
            if ep.group != "gripdb" or pm.get_plugin(ep.name) or pm.is_blocked(ep.name):
                continue
            seen.add(dist_name)
            seen.add(ep.name)
            if allowed is not None and dist_name not in allowed and ep.name not in allowed:
                continue
            try:
                plugin = ep.load()
                pm.register(plugin, name=ep.name)
                pm.check_pending()  # a misspelled hook name fails here, at start
            except Exception as exc:  # noqa: BLE001 - any failure of third-party code
                if pm.get_plugin(ep.name) is not None:
                    pm.unregister(name=ep.name)
                problems.append((ep.name, f"failed to load: {_one_line(exc)}"))
                continue
    for name in sorted((allowed or set()) - seen):
        problems.append((name, "named in GRIPDB_LOAD_PLUGINS but no installed plugin has that name"))


def make_plugin_manager(load_entrypoints: bool = True,
                        problems: list[tuple[str, str]] | None = None) -> pluggy.PluginManager:
    """The plugin manager with the built-ins and (``load_entrypoints``) the installed
    plugins ``GRIPDB_LOAD_PLUGINS`` allows; third-party failures go to ``problems``."""
    pm = pluggy.PluginManager("gripdb")
    pm.add_hookspecs(hookspecs)
    for modname in DEFAULT_PLUGINS:
        pm.register(importlib.import_module(modname), name=modname)
    # a misspelled hook name fails here, at start, not silently later
    pm.check_pending()
    if load_entrypoints:
        env = os.environ.get("GRIPDB_LOAD_PLUGINS")
        allowed = None if env is None else {s.strip() for s in env.split(",") if s.strip()}
        _load_entrypoints(pm, allowed, problems if problems is not None else [])
    return pm


def build_registry(pm: pluggy.PluginManager | None = None, strict: bool = True) -> Registry:
    """The registry of every stage ``pm``'s plugins register.

    A stage with no name, without its protocol's members, or with a name another plugin
    registered is an error; a stage may take a built-in's name only when it says so
    (``replaces = True`` on the object).  ``strict`` raises the first error; otherwise
    (the CLI's registry) a third-party plugin with an error is left out whole and
    reported in :attr:`Registry.problems`.  Built-in plugins always raise."""
    problems: list[tuple[str, str]] = []
    pm = pm or make_plugin_manager(problems=problems)
    reg = Registry(pm=pm, problems=problems)
    failed: set[str] = set()
    for kind, hookname in KINDS.items():
        hook = getattr(pm.hook, hookname)
        for impl in hook.get_hookimpls():
            plugin_name = pm.get_name(impl.plugin) or repr(impl.plugin)
            if plugin_name in failed:
                continue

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
                replaced = None
                if name in reg.entries[_kind]:
                    other = reg.entries[_kind][name].plugin
                    if getattr(obj, "replaces", False) is not True or other == _plugin:
                        raise GripdbError(
                            f"plugin {_plugin} registers {_kind} {name!r}, already registered by {other}",
                            hint=f"set replaces = True on the {_kind} to replace it")
                    replaced = other
                reg.entries[_kind][name] = Entry(_kind, name, obj, _plugin, replaced)

            try:
                impl.function(register=register)
            except Exception as exc:  # noqa: BLE001 - any failure of third-party code
                if strict or plugin_name in DEFAULT_PLUGINS:
                    raise
                failed.add(plugin_name)
                reg.problems.append((plugin_name, f"failed to register: {_one_line(exc)}"))
    if failed:
        # a plugin that failed is left out whole (a built-in it replaced comes back)
        return _without(pm, failed, reg.problems)
    return reg


def _without(pm: pluggy.PluginManager, failed: set[str], problems) -> Registry:
    for name in failed:
        pm.unregister(name=name)
    reg = build_registry(pm, strict=False)
    reg.problems[:0] = problems
    return reg


_REGISTRY: Registry | None = None


def get_registry() -> Registry:
    """The process-wide registry, built on first use."""
    global _REGISTRY
    if _REGISTRY is None:
        _REGISTRY = build_registry(strict=False)
        for plugin, reason in _REGISTRY.problems:  # one line each, once per process
            sys.stderr.write(printable(f"warning: plugin {plugin}: {reason}") + "\n")
        if _REGISTRY.problems:
            sys.stderr.flush()  # before the command's own output (and captured by click 8.2.0's runner)
    return _REGISTRY


def reset_registry(registry: Registry | None = None) -> None:
    """Drop (or replace) the cached registry; tests use it after (un)registering plugins."""
    global _REGISTRY
    _REGISTRY = registry
