"""The package's layers: README.md's "Layout" lists the modules bullet by bullet in the order data
flows; every import of a module under dlcc_pin/ (at any depth: module level, inside functions,
under ``TYPE_CHECKING``) goes to its own bullet or an earlier one, and no imports form a cycle.

The package ``__init__`` sits above every bullet (it re-exports the public names), so no module
may import it. Imports are read with ``ast`` (nothing is imported); names handed to
``Registry.register(lazy="module:Class")`` or ``importlib.import_module`` are plugins looked up at
run time, not imports, and are not counted.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "dlcc_pin"
TOP = "dlcc_pin"  # the package __init__: above every README bullet

#: Known violations, each with its reason: (importer, imported) -> why it stays for now. Every
#: entry must still be a violation (the test fails on a stale entry: remove it once fixed).
ALLOWED_UPWARD: dict[tuple[str, str], str] = {
    # actuators (robot layer) reads two classes of the closed loop: SimulationResult (module
    # level: the base class of DriveCheckedRun, and its dataclass fields) and Violation (lazily,
    # in check_run). actuators.py is being reworked by another engineer and may not be edited
    # here. The fix: check_run's run-dependent part (the position limits and the redundant
    # joints' torques of a SimulationResult) moves into simulate.py or dlcc.py (the closed-loop
    # layer, which already imports actuators), or takes the Violation class as an argument;
    # DriveCheckedRun / with_base_drive move to simulate.py next to SimulationResult.
    ("dlcc_pin.actuators", "dlcc_pin.simulate"): "actuators.py may not be edited in this change",
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(name: str, path: Path) -> list[tuple[str, int]]:
    """(imported dlcc_pin module, line) for every import statement of the module, at any
    depth. ``from X import a`` counts as importing ``X.a`` when that is a module, else ``X``."""
    tree = ast.parse(path.read_text(), str(path))
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names if a.name.split(".")[0] == TOP]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.split(".")[0] != TOP:
                continue
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                found.append((sub if sub in MODULES else module, node.lineno))
    out = []
    for target, line in found:
        # importing a.b.c runs a.b's __init__ too (the root package's is already loaded)
        parts = target.split(".")
        for k in range(2, len(parts)):
            parent = ".".join(parts[:k])
            if parent in MODULES and not name.startswith(parent):
                out.append((parent, line))
        out.append((target, line))
    return [(t, line) for t, line in out if t != name]


def _readme_layers() -> list[list[str]]:
    """The module names of each bullet of README.md's "Layout", in order."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    section = section.split("\n`robots/`", 1)[0]
    bullets = re.split(r"\n- ", section)[1:]
    assert len(bullets) >= 5, "README.md's Layout lists its layers as '- ' bullets"
    layers = []
    for bullet in bullets:
        names = []
        for word in re.findall(r"`([A-Za-z_][\w]*)/?`", bullet):
            if f"{TOP}.{word}" in MODULES:
                names.append(f"{TOP}.{word}")
        layers.append(names)
    return layers


def _layer_of() -> dict[str, int]:
    layers = _readme_layers()
    index: dict[str, int] = {}
    for i, names in enumerate(layers):
        for n in names:
            assert n not in index, f"{n} is listed twice in README.md's Layout"
            index[n] = i
    out = {}
    for name in MODULES:
        if name == TOP:
            out[name] = len(layers)
            continue
        listed = next(
            (index[m] for m in index if name == m or name.startswith(m + ".")), None
        )
        assert listed is not None, f"{name} is not listed in README.md's Layout"
        out[name] = listed
    return out


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def test_every_module_is_in_a_layer():
    layer = _layer_of()
    assert set(layer) == set(MODULES)
    # the README's order: the robot before the controllers, the outputs last
    assert layer["dlcc_pin.errors"] < layer["dlcc_pin.robot"] < layer["dlcc_pin.motion"]
    assert layer["dlcc_pin.motion"] < layer["dlcc_pin.ghjb"] < layer["dlcc_pin.simulate"]
    assert layer["dlcc_pin.simulate"] < layer["dlcc_pin.scenario"] < layer["dlcc_pin.cli"]


def test_no_import_goes_up_a_layer():
    layer = _layer_of()
    upward = {}
    for name, targets in GRAPH.items():
        for target, line in targets:
            if layer[target] > layer[name]:
                upward.setdefault((name, target), []).append(line)
    unexpected = {
        f"{a} (layer {layer[a]}) imports {b} (layer {layer[b]}) at line(s) {lines}"
        for (a, b), lines in upward.items()
        if (a, b) not in ALLOWED_UPWARD
    }
    assert not unexpected, sorted(unexpected)
    stale = set(ALLOWED_UPWARD) - set(upward)
    assert not stale, f"allowed violations that are gone (remove them): {sorted(stale)}"


def _cycles(graph: dict[str, list[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    graph = {name: sorted({t for t, _ in targets}) for name, targets in GRAPH.items()}
    assert not _cycles(graph), _cycles(graph)


def test_the_cycle_finder_finds_cycles():
    assert _cycles({"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}) == [["a", "b", "c"]]
    assert _cycles({"a": ["b"], "b": []}) == []


def test_lazy_and_relative_imports_are_read():
    """The parser sees imports inside functions and resolves relative ones."""
    targets = {t for t, _ in GRAPH["dlcc_pin.lqr"]}
    assert "dlcc_pin.cache" in targets  # `from . import cache` inside a function
    shapes = {t for t, _ in GRAPH["dlcc_pin.replay.shapes"]}
    assert "dlcc_pin.text" in shapes  # `from ..text import first_few`
    assert "dlcc_pin.simulate" in {t for t, _ in GRAPH["dlcc_pin.actuators"]}


def test_the_simulate_submodule_is_not_shadowed():
    """``dlcc_pin.simulate`` is the module, however it is reached (a fresh interpreter: the
    package's lazy names must not replace it by the function ``simulate.simulate``)."""
    code = (
        "import types\n"
        "import dlcc_pin\n"
        "assert isinstance(dlcc_pin.simulate, types.ModuleType), dlcc_pin.simulate\n"
        "import dlcc_pin.simulate as m\n"
        "assert type(m) is types.ModuleType, type(m)\n"
        "from dlcc_pin import simulate\n"
        "assert simulate is m and callable(m.simulate)\n"
        "import sys\n"
        "assert dlcc_pin.simulate is sys.modules['dlcc_pin.simulate']\n"
        "assert 'simulate' in dir(dlcc_pin) and 'simulate' not in dlcc_pin.__all__\n"
        "assert dlcc_pin.SimulationResult is m.SimulationResult\n"
        "print('ok')\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=False
    )
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
