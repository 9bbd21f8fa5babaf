"""The import graph of the tree: no circle anywhere, no import from a lower package to a higher one.

The packages stand on floors, lowest first: obm_msgs_py, obm_plant, obm_estimation, obm_control,
then the thin commands in scripts/. Every ``import`` statement counts, also one inside a function:
a lazy import hides a circle from the interpreter, not from a reader.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLOORS = ("obm_msgs_py", "obm_plant", "obm_estimation", "obm_control", "scripts")


def module_files(root: Path) -> dict[str, Path]:
    """Module name -> file for the four packages under ros2_ws/src and the scripts/ directory."""
    mods: dict[str, Path] = {}
    for pkg in FLOORS[:-1]:
        base = root / "ros2_ws" / "src" / pkg
        for f in sorted((base / pkg).rglob("*.py")):
            parts = list(f.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = f
    for f in sorted((root / "scripts").glob("*.py")):
        mods[f"scripts.{f.stem}"] = f
    return mods


def imports_of(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """The project modules that ``name`` (at ``path``) imports, relative imports resolved."""
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    out: set[str] = set()

    def add(target: str) -> None:
        if name.startswith("scripts.") and f"scripts.{target}" in mods:      # scripts import siblings
            target = f"scripts.{target}"
        while target and target not in mods:          # `import a.b.c` of a name inside a module
            target = target.rpartition(".")[0]
        if target and target != name:
            out.add(target)

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            base = here[: len(here) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:                    # `from . import hinf` names a submodule
                sub = f"{mod}.{alias.name}" if mod else alias.name
                add(sub if sub in mods else mod)
    return out


def import_graph(root: Path) -> dict[str, set[str]]:
    mods = module_files(root)
    return {m: imports_of(m, f, mods) for m, f in mods.items()}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:            # iterative enough for a tree of a few hundred modules
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def floor(module: str) -> int:
    return FLOORS.index(module.split(".")[0])


def upward_imports(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    return sorted((a, b) for a, bs in graph.items() for b in bs if floor(b) > floor(a))


def test_the_tree_has_no_import_circle():
    graph = import_graph(ROOT)
    assert len(graph) > 100                      # the walk found the tree
    assert circles(graph) == []


def test_no_package_imports_a_higher_one():
    assert upward_imports(import_graph(ROOT)) == []


def test_no_script_imports_another_script():
    """scripts/ are shims of library modules: none imports a sibling."""
    graph = import_graph(ROOT)
    assert sorted((a, b) for a, bs in graph.items() if a.startswith("scripts.") for b in bs
                  if b.startswith("scripts.")) == []


def test_the_checks_find_a_circle_and_an_upward_import(tmp_path):
    """The same checks on a small tree that has both defects."""
    def write(rel: str, text: str) -> None:
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)

    (tmp_path / "scripts").mkdir()
    for pkg in FLOORS[:-1]:
        write(f"ros2_ws/src/{pkg}/{pkg}/__init__.py", "")
    write("ros2_ws/src/obm_control/obm_control/a.py", "from .b import x\n")
    write("ros2_ws/src/obm_control/obm_control/b.py", "def f():\n    from . import a\n")
    write("ros2_ws/src/obm_plant/obm_plant/p.py", "from obm_control.a import y\n")
    write("scripts/s.py", "import t\n")
    write("scripts/t.py", "")
    graph = import_graph(tmp_path)
    assert circles(graph) == [["obm_control.a", "obm_control.b"]]
    assert upward_imports(graph) == [("obm_plant.p", "obm_control.a")]
    assert graph["scripts.s"] == {"scripts.t"}                   # a script importing a sibling is seen
