"""The README's examples are run, so they never rot."""

import re
import shlex
import subprocess
import sys

import pytest
from conftest import ROOT

README = (ROOT / "README.md").read_text()


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def gripdb_commands() -> list[str]:
    cmds = []
    for block in blocks("bash"):
        for line in block.strip().splitlines():
            for part in line.split("&&"):
                part = part.strip()
                if part.startswith("gripdb "):
                    cmds.append(part)
    return cmds


def test_readme_has_the_two_setup_commands():
    bash = [b.strip() for b in blocks("bash")]
    assert bash[0].startswith("pip install -e . && gripdb ingest samples/object_1.stl")
    assert "gripdb query" in bash[0]
    assert bash[1] == "pip install -e '.[dev]' && python -m pytest"


def test_readme_gripdb_commands_run(tmp_path):
    cmds = gripdb_commands()
    assert any(c.startswith("gripdb ingest") for c in cmds) and any(c.startswith("gripdb query") for c in cmds)
    env = {"GRIPDB_DATABASE": str(tmp_path / "readme.sqlite"), "GRIPDB_LOAD_PLUGINS": ""}
    import os

    env = {**os.environ, **env}
    # run where the README's relative paths hold, without writing into the checkout
    import shutil

    shutil.copytree(ROOT / "samples", tmp_path / "samples")
    for cmd in cmds:
        argv = shlex.split(cmd)
        proc = subprocess.run([sys.executable, "-m", "gripdb", *argv[1:]], cwd=tmp_path, env=env,
                              capture_output=True, text=True)
        assert proc.returncode == 0, (cmd, proc.stderr)
        if "--format json" in cmd:
            import json

            doc = json.loads(proc.stdout)
            assert doc["count"] >= 1
        elif argv[1] == "query":
            assert "object_1" in proc.stdout
        if "-o" in argv:
            assert (tmp_path / argv[argv.index("-o") + 1]).stat().st_size > 1000


def test_readme_table2_is_what_the_code_gives():
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import table2
    finally:
        sys.path.pop(0)
    want = table2.markdown(table2.rows())
    got = README.split("<!-- table2 -->\n", 1)[1].split("\n<!-- /table2 -->", 1)[0]
    assert got == want


def test_readme_plugin_example_registers_a_gripper():
    from gripdb.plugins import build_registry, make_plugin_manager

    code = next(b for b in blocks("python") if "register_grippers" in b)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)  # noqa: S102 - our own README
    import types

    mod = types.ModuleType("readme_plugin")
    mod.__dict__.update(ns)
    pm = make_plugin_manager(load_entrypoints=False)
    pm.register(mod, name="readme_plugin")
    reg = build_registry(pm)
    g = reg.get("gripper", "my-gripper")
    assert g.opening_max == 80 and reg.entries["gripper"]["my-gripper"].plugin == "readme_plugin"


@pytest.mark.parametrize("code", [0, 1, 2, 3, 4, 5, 6])
def test_readme_documents_every_exit_code(code):
    from gripdb import errors

    assert f"| {code} |" in README
    assert code in {v for k, v in vars(errors).items() if k.startswith("EXIT_")}


def test_readme_python_api_example_runs(tmp_path, monkeypatch):
    import shutil

    shutil.copytree(ROOT / "samples", tmp_path / "samples")
    monkeypatch.chdir(tmp_path)
    code = next(b for b in blocks("python") if "gripdb.open_store" in b)
    exec(compile(code, "README.md", "exec"), {})  # noqa: S102 - our own README
    assert (tmp_path / "api-example.sqlite").exists()
