"""The kernel's column contract and its compiled dependencies check themselves."""

import importlib
from pathlib import Path

import numpy as np
import pytest

import steer_env as se
from steer_env.batch import RunSpec, pack_params
from steer_env.physics import layout
from steer_env.physics.jit_sources import (
    compiled_modules,
    expected,
    source_fingerprint,
    sources,
)


def test_each_layout_is_unique_and_contiguous_up_to_its_size():
    lay = layout.columns()
    for prefix, size in (("S_", layout.NS), ("P_", layout.NP), ("R_", layout.NREC)):
        cols = sorted(v for k, v in lay.items() if k.startswith(prefix))
        assert cols == list(range(size)), prefix


def test_pack_params_writes_every_column():
    """pack_params starts from NaN and refuses to return a column it did not write."""
    overtaking = se.tracks.get_track("overtaking")
    for spec in (RunSpec(duration_s=3.0), RunSpec(track=overtaking, speed_kmh=80.0,
                                                  excitation="torque", psi_max_rad=4.0)):
        row = pack_params(spec)
        assert row.shape == (layout.NP,) and not np.isnan(row).any()


@pytest.mark.parametrize("module", compiled_modules())
def test_compiled_modules_name_the_sources_they_were_built_from(module):
    """numba's cache=True keys a module by its own file: an edit to the kernel code it compiles
    in must come with an edit there (its COMPILED_AGAINST), which recompiles it."""
    assert importlib.import_module(module).COMPILED_AGAINST == expected(module), (
        f"{module}.COMPILED_AGAINST is stale: run python -m steer_env.physics.jit_sources")


def test_every_module_that_compiles_in_physics_code_has_a_fingerprint():
    """A jitted module importing a physics module that holds jitted code, without a
    COMPILED_AGAINST line, would keep a stale cached build after an edit there."""
    package = Path(se.__file__).parent
    jitted = {".".join(p.relative_to(package.parent).with_suffix("").parts)
              for p in package.rglob("*.py") if "@njit" in p.read_text(encoding="utf-8")}
    need = {m for m in jitted if set(sources(m)) & jitted}
    assert need == set(compiled_modules())
    assert {"steer_env.physics.kernel", "steer_env.physics.lanes", "steer_env.envs.step"} <= need


def test_the_fingerprint_moves_with_the_sources(tmp_path):
    f = tmp_path / "fp_a.py"
    f.write_text("X = 1\n")
    before = source_fingerprint((f,))
    f.write_text("X = 2\n")
    assert source_fingerprint((f,)) != before


def test_the_sources_are_read_off_the_imports():
    assert sources("steer_env.physics.contact") == ("steer_env.physics.maths",)
    assert "steer_env.physics.contact" in sources("steer_env.physics.lanes")
