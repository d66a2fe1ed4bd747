"""docs/plugins.md keeps up with the code: a section per hook, every protocol and its
members described, every example run; and every hook is exercised by some test."""

import os
import re
import sys
import typing

import pytest
from conftest import ROOT

from gripdb import hookspecs, plugins, stages

DOC_PATH = ROOT / "docs" / "plugins.md"
DOC = DOC_PATH.read_text()
TESTS = ROOT / "tests"


def hook_names() -> list[str]:
    return sorted(n for n, f in vars(hookspecs).items() if hasattr(f, "gripdb_spec"))


def protocol_classes() -> list[type]:
    return [c for c in vars(stages).values()
            if isinstance(c, type) and c is not typing.Protocol and getattr(c, "_is_protocol", False)]


def sections() -> dict[str, str]:
    """``## heading`` -> the text up to the next ``## ``."""
    parts = re.split(r"^## +(.+?)\s*$", DOC, flags=re.M)
    return {parts[i]: parts[i + 1] for i in range(1, len(parts), 2)}


def python_blocks() -> list[tuple[str, str]]:
    """(section heading, code) of every ```python block."""
    out = []
    heading = "(top)"
    for m in re.finditer(r"^## +(.+?)\s*$|^```python\n(.*?)^```", DOC, flags=re.M | re.S):
        if m.group(1):
            heading = m.group(1)
        else:
            out.append((heading, m.group(2)))
    return out


def test_there_are_hooks_and_protocols_to_check():
    assert len(hook_names()) == len(plugins.KINDS) == len(stages.PROTOCOLS) == 6
    assert set(protocol_classes()) == set(stages.PROTOCOLS.values())


@pytest.mark.parametrize("hook", hook_names())
def test_every_hook_has_a_section(hook):
    assert hook in sections(), f"docs/plugins.md has no '## {hook}' section"


@pytest.mark.parametrize("protocol", protocol_classes(), ids=lambda c: c.__name__)
def test_every_protocol_is_described_in_its_hooks_section(protocol):
    assert f"`{protocol.__name__}`" in DOC, f"docs/plugins.md does not mention {protocol.__name__}"
    kind = next(k for k, p in stages.PROTOCOLS.items() if p is protocol)
    text = sections()[plugins.KINDS[kind]]
    assert f"gripdb.stages.{protocol.__name__}" in text
    for member in stages.members(protocol):
        assert f"`{member}" in text, f"## {plugins.KINDS[kind]} does not describe {protocol.__name__}.{member}"


def test_the_call_conventions_are_documented():
    text = " ".join(sections()["How hooks are called"].split())
    for words in ("`register` callback", "Keyword-only", "Once, at start", "never called per",
                  "check_pending()", "GRIPDB_LOAD_PLUGINS", "entry-point group `gripdb`"):
        assert words in text, words


def test_every_hook_section_has_a_runnable_example_that_uses_the_hook():
    by_section: dict[str, list[str]] = {}
    for heading, code in python_blocks():
        by_section.setdefault(heading, []).append(code)
    for hook in hook_names():
        assert any(f"def {hook}(register)" in c for c in by_section.get(hook, ())), hook


@pytest.mark.parametrize(("heading", "code"), python_blocks(),
                         ids=[f"{h}-{i}" for i, (h, _) in enumerate(python_blocks())])
def test_docs_python_blocks_run(heading, code, monkeypatch, tmp_path):
    """Each block runs on its own, in a fresh namespace, and leaves gripdb as it found it."""
    monkeypatch.chdir(tmp_path)
    before = (plugins._REGISTRY, dict(os.environ))
    ns: dict = {"__name__": "docs_plugins_example"}
    exec(compile(code, f"{DOC_PATH}:{heading}", "exec"), ns)  # noqa: S102 - our own docs
    assert plugins._REGISTRY is before[0], "the example changed the process-wide registry"
    assert dict(os.environ) == before[1], "the example changed the environment"
    assert not list(tmp_path.iterdir()), "the example left files behind"


def test_the_example_plugin_package_registers_through_its_hook():
    pkg = ROOT / "plugins" / "gripdb-grippers-catalog"
    assert "[project.entry-points.gripdb]" in (pkg / "pyproject.toml").read_text()
    sys.path.insert(0, str(pkg / "src"))
    try:
        import gripdb_grippers_catalog as mod
    finally:
        sys.path.pop(0)
    pm = plugins.make_plugin_manager(load_entrypoints=False)
    pm.register(mod, name="gripdb-grippers-catalog")
    reg = plugins.build_registry(pm)
    got = {e.name for e in reg.all("gripper") if e.plugin == "gripdb-grippers-catalog"}
    assert got == {row[0] for row in mod.CATALOG}
    for e in reg.all("gripper"):
        assert isinstance(e.obj, stages.GripperSource)


@pytest.mark.parametrize("hook", hook_names())
def test_plugin_hooks_have_tests(hook):
    """Every hook is used by at least one test besides this file (as datasette checks)."""
    used = [p.name for p in TESTS.glob("test_*.py")
            if p.name != "test_docs.py" and re.search(rf"\b{hook}\b", p.read_text())]
    assert used, f"no test uses the hook {hook}"


def test_the_design_page_lists_every_table_and_column():
    """docs/design.md's "Tables" names each model table and every one of its columns."""
    from gripdb.store.models import Base

    text = (ROOT / "docs" / "design.md").read_text()
    listed = {}
    for line in text.splitlines():
        m = re.match(r"^\| `(\w+)` \|[^|]*\| (.*) \|$", line)
        if m:
            listed[m.group(1)] = set(re.findall(r"`(\w+)`", m.group(2)))
    for name, table in Base.metadata.tables.items():
        assert name in listed, f"docs/design.md lists no table {name}"
        missing = {c.name for c in table.columns} - listed[name]
        assert not missing, f"docs/design.md: table {name} lacks columns {sorted(missing)}"
    assert set(listed) == set(Base.metadata.tables)


def test_the_api_page_example_runs(tmp_path, monkeypatch):
    """docs/api.md's example runs (from a folder holding the samples)."""
    import shutil

    text = (ROOT / "docs" / "api.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    shutil.copytree(ROOT / "samples", tmp_path / "samples")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/api.md", "exec"), {})  # noqa: S102 - our own docs
    assert (tmp_path / "api-doc.sqlite").exists()


def test_the_api_page_names_every_root_export():
    import gripdb

    text = (ROOT / "docs" / "api.md").read_text()
    missing = [n for n in gripdb.__all__ if n not in ("hookimpl", "__version__") and f"{n}" not in text]
    assert not missing, f"docs/api.md does not mention {missing}"
