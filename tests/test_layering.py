"""Floors point down (DESIGN.md 1, issue 20): ``steer_env`` (the library) <- ``baselines``
(controllers that do not learn) <- ``agents`` (RL) <- ``experiments`` (the benchmark protocol
and the command line). No import runs back up a floor, and none runs in a circle, between
modules or between subpackages, counting every form an import takes: module-level, inside
functions, under ``TYPE_CHECKING``, ``importlib.import_module`` / ``lazy_module`` calls and
strings that name a module (entry points, lazy tables, the command table); ``import steer_env``
stays light.

A hand-written walk rather than import-linter: that tool reads import statements only, and
several of our imports are strings.
"""

import ast
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FLOORS = ("steer_env", "baselines", "agents", "experiments")  # bottom first


@cache
def modules() -> dict[str, Path]:
    """Every module of the four packages: dotted name -> file."""
    out = {}
    for pkg in FLOORS:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def _resolve(name: str) -> str | None:
    """The module a dotted name refers to: itself, else its longest module prefix (a name
    imported from a module)."""
    mods = modules()
    while name and name not in mods:
        name = name.rpartition(".")[0]
    return name or None


def _target(text: str) -> str | None:
    """The module a string names, if it is one of ours (``pkg.mod`` or ``pkg:attr`` /
    ``pkg.mod:attr``); a bare package name is a folder or a logger's name, and ``pkg: text``
    a message."""
    head, colon, attr = text.partition(":")
    if head.split(".")[0] not in FLOORS or not all(p.isidentifier() for p in head.split(".")):
        return None
    if colon:
        return _resolve(head) if attr and not attr[0].isspace() else None
    return _resolve(head) if "." in head and head in modules() else None


@cache
def imports(module: str) -> frozenset[tuple[str, int]]:
    """(imported module, line) of every import of ``module``, in any form."""
    path = modules()[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[tuple[str, int]] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        targets: list[str | None] = []
        if isinstance(node, ast.Import):
            targets = [_resolve(a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, *([base] if base else [])])
            targets = [_resolve(f"{base}.{a.name}") for a in node.names]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            targets = [_target(node.value)]
        found |= {(t, node.lineno) for t in targets if t is not None and t != module}
    return frozenset(found)


def _floor(module: str) -> int:
    return FLOORS.index(module.split(".")[0])


def test_the_walk_sees_every_form_of_import():
    """The checker finds what it must: function-level imports, TYPE_CHECKING imports, lazy
    tables and entry-point strings."""
    seen = {m for m, _ in imports("steer_env.envs")}
    assert {"steer_env.envs.registry", "steer_env.envs.core", "steer_env.envs.config"} <= seen
    seen = {m for m, _ in imports("steer_env.envs.registry")}
    assert {"steer_env.envs.lane_change", "steer_env.envs.vector"} <= seen  # entry points
    seen = {m for m, _ in imports("experiments.cli")}
    assert "experiments.cli.grid" in seen  # the command table's strings
    seen = {m for m, _ in imports("steer_env.render.frames")}
    assert "steer_env.simulate" in seen  # under TYPE_CHECKING
    seen = {m for m, _ in imports("experiments.controllers")}
    assert "agents.controller" in seen  # inside a function
    # strings that name no import: a logger's (package) name, a message after "pkg:"
    assert _target("steer_env") is None and _target("steer_env: compiling") is None
    assert _target("steer_env:Overtaking-v2") == "steer_env"  # Gymnasium's module:EnvId


def test_floors_point_down():
    up = [f"{m}:{line} -> {t}" for m in modules() for t, line in imports(m)
          if _floor(t) > _floor(m)]
    assert up == []


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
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
                out.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_circle_between_modules():
    graph = {m: {t for t, _ in imports(m)} for m in modules()}
    assert _cycles(graph) == []


def _unit(module: str) -> str:
    """A subpackage's modules count as one unit (its ``__init__`` included); a top-level module
    of a package, and a package's own ``__init__``, are units of their own."""
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) >= 3 or (
        len(parts) == 2 and modules()[module].name == "__init__.py") else module


def test_no_circle_between_subpackages():
    graph: dict[str, set[str]] = {}
    for m in modules():
        graph.setdefault(_unit(m), set()).update(
            _unit(t) for t, _ in imports(m) if _unit(t) != _unit(m))
    assert _cycles(graph) == []


@pytest.mark.parametrize("graph", [
    {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}},
    {"x": {"y"}, "y": {"x"}},
])
def test_the_cycle_check_finds_a_circle(graph):
    assert _cycles(graph)


def test_import_is_light():
    code = ("import sys, steer_env; heavy = [m for m in ('torch', 'stable_baselines3', 'pygame', "
            "'matplotlib', 'highway_env', 'cma', 'ray', 'numba', 'baselines', 'agents', "
            "'experiments') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_kernel_loads_when_a_batch_first_runs():
    """``import steer_env`` leaves numba out (about half a second of import) and still
    registers the ids; the first simulation loads the kernel."""
    code = ("import sys, steer_env, gymnasium as gym; "
            "assert 'steer_env/ISO3888-2-v1' in gym.registry; print('numba' in sys.modules); "
            "steer_env.simulate(lambda t: 0 * t, track='iso3888-2'); "
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "True"]
