"""The layout's rules, checked on the sources: no two modules import each other, in the Python
package (module level and inside functions) or in any crate (``use crate::…``/``super::`` per
file). A shared part lives below both of its users (docs/glossary.md, README "What is where")."""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator, Mapping
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "python" / "tlsmc"
CRATES = ROOT / "crates"

#: Uses that close a circle in a crate the real-time rework (issues 16, 22) is changing now, each
#: with its reason: the circle test leaves them out, and fails when one is gone (its entry must
#: then go) as well as when a new circle appears. The lead removes each as it is mended.
KNOWN_BACK_EDGES: dict[tuple[str, str, str], str] = {}

#: Edges the rules allow: plotting names ``Result`` in annotations only (under ``TYPE_CHECKING``,
#: the python-control pattern); result.py calls plotting for ``Result.plot``.
ANNOTATION_ONLY = "TYPE_CHECKING"


def _python_modules(package: Path) -> dict[str, Path]:
    mods = {}
    for p in package.rglob("*.py"):
        parts = p.relative_to(package.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = p
    return mods


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ANNOTATION_ONLY in ast.unparse(node.test):
            skip.update(id(n) for n in ast.walk(node))
    return skip


def python_edges(package: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the package modules it imports anywhere in it (not under ``TYPE_CHECKING``).
    ``from tlsmc import x`` is an edge to ``tlsmc.x`` when that is a module (or the extension),
    else to the package ``tlsmc`` itself."""
    mods = _python_modules(package)
    known = {*mods, f"{package.name}._tlsmc"}
    edges: dict[str, set[str]] = {}
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        skip = _type_checking_nodes(tree)
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        out: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    mod = ".".join([*base, *([node.module] if node.module else [])])
                else:
                    mod = node.module or ""
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            out.update(t for t in targets if t in known and t != name)
        edges[name] = out
    return edges


def _crate_modules(src: Path) -> dict[str, Path]:
    mods = {}
    for p in src.rglob("*.rs"):
        rel = p.relative_to(src)
        if rel.parts[0] == "bin":  # each binary is a crate of its own
            continue
        parts = list(rel.with_suffix("").parts)
        if parts[-1] in ("lib", "mod", "main"):
            parts = parts[:-1]
        mods["::".join(parts)] = p
    return mods


_USE_GROUP = re.compile(r"\bcrate::\{([^;]*?)\};", re.S)
_PATH = re.compile(r"\b(crate|super)((?:::[A-Za-z_][A-Za-z0-9_]*)+)")


_TESTS = re.compile(r"#\[cfg\(test\)\]\s*mod\s")


def _strip_comments(text: str) -> str:
    """The code of a module: no comments, and no ``#[cfg(test)] mod tests`` (a child module of its
    own, at the end of the file by this project's habit)."""
    m = _TESTS.search(text)
    if m is not None:
        text = text[: m.start()]
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return re.sub(r"//[^\n]*", "", text)


def _split_top(text: str) -> list[str]:
    items, depth, item = [], 0, ""
    for ch in text + ",":
        depth += {"{": 1, "}": -1}.get(ch, 0)
        if ch == "," and depth == 0:
            items.append(item.strip())
            item = ""
        else:
            item += ch
    return [i for i in items if i]


def _expand(tree: str) -> list[str]:
    """``a::{b::c, d::{e, f}}`` -> ``a::b::c``, ``a::d::e``, ``a::d::f``."""
    head, brace, rest = tree.partition("{")
    if not brace:
        return [tree]
    return [head + leaf for inner in _split_top(rest[: rest.rindex("}")]) for leaf in _expand(inner)]


def _paths(text: str) -> Iterator[tuple[str, list[str]]]:
    for m in _USE_GROUP.finditer(text):
        for item in _split_top(m.group(1)):
            for path in _expand(item):
                yield "crate", [s for s in path.split("::") if s and s != "self"]
    for m in _PATH.finditer(text):
        yield m.group(1), [s for s in m.group(2).split("::") if s]


def crate_edges(crate: str, crates: Path = CRATES) -> dict[str, set[str]]:
    """Module -> the modules of the same crate whose items it names (``crate::m::…``, ``super::…``,
    ``$crate::m::…`` in macros). A module's own children are not edges: declaring and re-exporting
    them is structure, not a use."""
    mods = _crate_modules(crates / crate / "src")
    edges: dict[str, set[str]] = {}
    for name, path in mods.items():
        here = name.split("::") if name else []
        out: set[str] = set()
        for root, segs in _paths(_strip_comments(path.read_text(encoding="utf-8"))):
            base = [] if root == "crate" else here[:-1]
            while root == "super" and segs and segs[0] == "super":
                base, segs = base[:-1], segs[1:]
            full = [*base, *segs]
            # The longest prefix that is a module is what the path uses.
            target = next(("::".join(full[:k]) for k in range(len(full), 0, -1) if "::".join(full[:k]) in mods), None)
            if target is None or target == name or target.startswith(f"{name}::" if name else ""):
                continue
            out.add(target)
        edges[name] = out
    return edges


def circles(edges: Mapping[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def _explain(edges: Mapping[str, set[str]], comp: list[str]) -> str:
    return "; ".join(f"{a} -> {b}" for a in comp for b in sorted(edges[a]) if b in comp)


def test_the_python_package_has_no_import_circle() -> None:
    edges = python_edges()
    assert "tlsmc.study.batch" in edges  # the walk sees the subpackages
    assert "tlsmc.scenario_file.read" in edges
    assert "tlsmc.rt.bridge" in edges
    found = circles(edges)
    assert not found, "import circles: " + " | ".join(_explain(edges, c) for c in found)


def test_only_the_command_reaches_into_the_real_time_side() -> None:
    # tlsmc.rt sits above the simulation and study side: of the modules outside it, only the
    # `tlsmc` command (cli.py, which registers `tlsmc bridge` and `tlsmc target`) imports it.
    def rt(m: str) -> bool:
        return m == "tlsmc.rt" or m.startswith("tlsmc.rt.")

    users = {a for a, out in python_edges().items() if not rt(a) and any(rt(b) for b in out)}
    assert users == {"tlsmc.cli"}


CRATE_NAMES = sorted(p.name for p in CRATES.iterdir() if (p / "src").is_dir())


@pytest.mark.parametrize("crate", CRATE_NAMES)
def test_no_crate_has_a_module_circle(crate: str) -> None:
    edges = crate_edges(crate)
    for c, a, b in KNOWN_BACK_EDGES:
        if c == crate:
            edges[a].discard(b)
    found = circles(edges)
    assert not found, f"{crate}: module circles: " + " | ".join(_explain(edges, c) for c in found)


def test_each_known_back_edge_still_closes_a_circle() -> None:
    # A known exception that was mended must leave the list (the lead removes it on merge).
    for (crate, a, b), reason in KNOWN_BACK_EDGES.items():
        edges = crate_edges(crate)
        assert b in edges[a], f"{crate}: {a} no longer uses {b} ({reason}): remove it from KNOWN_BACK_EDGES"
        assert any({a, b} <= set(c) for c in circles(edges)), (
            f"{crate}: {a} -> {b} closes no circle any more: remove it from KNOWN_BACK_EDGES"
        )


def test_the_walks_find_a_circle_when_there_is_one(tmp_path: Path) -> None:
    # Positive control: the same walk over a made-up graph and a made-up crate finds the circles.
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    src = tmp_path / "src"
    (src / "x").mkdir(parents=True)
    (src / "lib.rs").write_text("mod p; mod q; mod x;\n")
    (src / "p.rs").write_text("use crate::{q::Thing, x::{y::Y}};\n")
    (src / "q.rs").write_text("fn f() { super::p::g() }\n")
    (src / "x" / "mod.rs").write_text("pub mod y;\n")
    (src / "x" / "y.rs").write_text("// crate::p::commented_out\n")
    mods = _crate_modules(src)
    assert set(mods) == {"", "p", "q", "x", "x::y"}
    edges = crate_edges(tmp_path.name, tmp_path.parent)
    assert edges["p"] == {"q", "x::y"}
    assert edges["q"] == {"p"}
    assert edges["x::y"] == set()
    assert circles(edges) == [["p", "q"]]
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from pkg.sub import b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("def f():\n    from pkg import c\n")
    (pkg / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.sub import b\n")
    (pkg / "d.py").write_text("from .sub import b\nfrom . import _tlsmc\n")
    edges = python_edges(pkg)
    assert edges["pkg"] == {"pkg.sub.b"}
    assert edges["pkg.sub.b"] == {"pkg.c"}
    assert edges["pkg.c"] == set()  # an annotation-only import is not an edge
    assert edges["pkg.d"] == {"pkg.sub.b", "pkg._tlsmc"}
    assert circles(edges) == []
    (pkg / "c.py").write_text("import pkg.sub.b\n")
    assert circles(python_edges(pkg)) == [["pkg.c", "pkg.sub.b"]]


def _what_is_where() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("## What is where")
    return text[start : text.index("\n## ", start + 1)]


def test_the_readme_names_every_module_and_crate_module() -> None:
    # README "What is where": each subpackage by its row, each Python module once by its file name
    # and each crate module by its name in its crate's row, so a new module must say where it sits.
    section = _what_is_where()
    table = section[: section.index("### Where to change what")]
    missing = [
        f"{p.parent.name}/"
        for p in PACKAGE.rglob("__init__.py")
        if p.parent != PACKAGE and not table.count(f"| `python/tlsmc/{p.parent.relative_to(PACKAGE)}/` |")
    ]
    named = [p.name for p in PACKAGE.rglob("*.py") if p.name != "__init__.py"]
    missing += [n for n in named if f"`{n}`" not in table]
    twice = sorted({n for n in named if table.count(f"`{n}`") > 1})
    for crate in CRATE_NAMES:
        row = next(line for line in section.splitlines() if line.startswith(f"| `crates/{crate}/`"))
        for name in _crate_modules(CRATES / crate / "src"):
            leaf = name.split("::")[-1] if name else ""
            if leaf and f"`{leaf}`" not in row and f"`{leaf}/`" not in row:
                missing.append(f"{crate}::{name}")
            elif leaf and row.count(f"`{leaf}`") + row.count(f"`{leaf}/`") > 1:
                twice.append(f"{crate}::{name}")
    assert not missing, f"README's What is where does not name: {', '.join(missing)}"
    assert not twice, f"README's What is where names more than once: {', '.join(twice)}"
