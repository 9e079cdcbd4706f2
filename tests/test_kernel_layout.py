"""The kernel's column contract and its compiled dependencies check themselves."""

import importlib

import numpy as np
import pytest

import steer_env as se
from steer_env import kernel as K
from steer_env.batch import RunSpec, pack_params
from steer_env.jit_sources import JIT_DEPENDENCIES, expected, source_fingerprint


def test_each_layout_is_unique_and_contiguous_up_to_its_size():
    lay = K.layout()
    for prefix, size in (("S_", K.NS), ("P_", K.NP), ("R_", K.NREC)):
        cols = sorted(v for k, v in lay.items() if k.startswith(prefix))
        assert cols == list(range(size)), prefix


def test_pack_params_writes_every_column():
    """pack_params starts from NaN and refuses to return a column it did not write."""
    overtaking = se.tracks.get_track("overtaking")
    for spec in (RunSpec(duration_s=3.0), RunSpec(track=overtaking, speed_kmh=80.0,
                                                  excitation="torque", psi_max_rad=4.0)):
        row = pack_params(spec)
        assert row.shape == (K.NP,) and not np.isnan(row).any()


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
