"""Exposure (issue 5): a scenario file is data, never code; network endpoints default to loopback."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import tlsmc
from tlsmc import ScenarioError
from tlsmc.rt.bridge import UdpLink

PACKAGE = Path(tlsmc.__file__).resolve().parent


def test_a_scenario_file_with_code_in_it_is_refused_and_nothing_runs(tmp_path: Path) -> None:
    sentinel = tmp_path / "pwned"
    payload = f"__import__('os').system('touch {sentinel}')"
    base = tlsmc.builtin("sim1").to_toml()
    for text in (
        base.replace("ts = 0.001", f'ts = "{payload}"'),
        base.replace('name = "sim1"', f'name = "sim1"\nhook = "{payload}"'),
        base.replace('model = "two-link"', f'model = "{payload}"'),
    ):
        path = tmp_path / "hostile.toml"
        path.write_text(text)
        with pytest.raises(ScenarioError, match=r"hostile\.toml"):
            tlsmc.load(path)
    assert not sentinel.exists()


def test_the_package_never_evaluates_or_unpickles() -> None:
    """No eval/exec/compile and no pickle-like loaders anywhere in the package's Python."""
    banned_calls = {"eval", "exec", "compile", "__import__"}
    banned_modules = {"pickle", "marshal", "shelve", "dill", "yaml"}
    for source in PACKAGE.rglob("*.py"):
        tree = ast.parse(source.read_text(), filename=str(source))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                assert node.func.id not in banned_calls, f"{source.name}:{node.lineno} calls {node.func.id}"
            if isinstance(node, ast.Import):
                names = {a.name.split(".")[0] for a in node.names}
                assert not names & banned_modules, f"{source.name}:{node.lineno} imports {names & banned_modules}"
            if isinstance(node, ast.ImportFrom) and node.module:
                assert node.module.split(".")[0] not in banned_modules, f"{source.name}:{node.lineno}"


def test_the_bridge_binds_to_loopback_unless_told_otherwise() -> None:
    link = UdpLink(("127.0.0.1", 9))
    try:
        assert link.sock.getsockname()[0] == "127.0.0.1"
    finally:
        link.close()
