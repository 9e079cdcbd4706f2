"""The kernel's column contract and its compiled dependencies check themselves."""

import importlib

import numpy as np
import pytest

import steer_env as se
from steer_env import kernel_layout as KY
from steer_env.batch import RunSpec, pack_params
from steer_env.jit_sources import JIT_DEPENDENCIES, expected, source_fingerprint


def test_each_layout_is_unique_and_contiguous_up_to_its_size():
    lay = KY.layout()
    for prefix, size in (("S_", KY.NS), ("P_", KY.NP), ("R_", KY.NREC)):
        cols = sorted(v for k, v in lay.items() if k.startswith(prefix))
        assert cols == list(range(size)), prefix


def test_pack_params_writes_every_column():
    """pack_params starts from NaN and refuses to return a column it did not write."""
    overtaking = se.tracks.get_track("overtaking")
    for spec in (RunSpec(duration_s=3.0), RunSpec(track=overtaking, speed_kmh=80.0,
                                                  excitation="torque", psi_max_rad=4.0)):
        row = pack_params(spec)
        assert row.shape == (KY.NP,) and not np.isnan(row).any()


@pytest.mark.parametrize("module", sorted(JIT_DEPENDENCIES))
def test_compiled_modules_name_the_sources_they_were_built_from(module):
    """numba's cache=True keys a module by its own file: an edit to the kernel code it compiles
    in must come with an edit there (its COMPILED_AGAINST), which recompiles it."""
    assert importlib.import_module(module).COMPILED_AGAINST == expected(module), (
        f"{module}.COMPILED_AGAINST is stale: run python -m steer_env.jit_sources")


def test_the_fingerprint_moves_with_the_sources(tmp_path, monkeypatch):
    (tmp_path / "fp_a.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    before = source_fingerprint(("fp_a",))
    (tmp_path / "fp_a.py").write_text("X = 2\n")
    assert source_fingerprint(("fp_a",)) != before


def _kernel_imports(module: str) -> set[str]:
    """The ``steer_env.kernel*`` modules that ``module`` imports (any import form)."""
    import ast

    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin is not None
    tree = ast.parse(open(spec.origin, encoding="utf-8").read())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == "steer_env":
            found |= {f"steer_env.{a.name}" for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return {m for m in found if m.startswith("steer_env.kernel")}


@pytest.mark.parametrize("module", sorted(JIT_DEPENDENCIES))
def test_compiled_modules_list_exactly_the_kernel_modules_they_reach(module):
    """A kernel module imported (directly or through another) but missing from the table
    would let an edit there leave this module's cached build stale; one listed but not reached
    would recompile it for nothing."""
    reached: set[str] = set()
    todo = [module]
    while todo:
        for m in _kernel_imports(todo.pop()) - reached:
            reached.add(m)
            todo.append(m)
    listed = set(JIT_DEPENDENCIES[module])
    assert reached == listed, (sorted(reached - listed), sorted(listed - reached))
