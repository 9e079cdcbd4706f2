"""Corrupt ``reproduce-paper`` cache files: named in one warning line and recomputed, never a
traceback (binary garbage, a JSON value that is not an object, a stage without its fields, a
NaN in a cached stage)."""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from baselines.optimise import OptimiseConfig
from experiments.paper import points, protocol

TINY = OptimiseConfig(popsize=4, n_starts=1, max_generations=2, n_screen=4, patience=2,
                      min_restart_generations=1)
TINY_POLISH = OptimiseConfig(popsize=4, n_starts=1, max_generations=1, n_screen=0,
                             sigma0=0.05, min_restart_generations=10)


def _fig12(out: Path, log: Callable[[str], None]) -> Any:
    res = protocol.run_fig12("avoiding", out, config=TINY, polish=TINY_POLISH,
                             polish_rounds=1, log=log)
    return [p.tolist() for p in res.params], res.table.jw.tolist()


def _fig10(out: Path, log: Callable[[str], None]) -> Any:
    pts, _ = points.run_fig10(out, corridors_m=(100.0,), speeds_kmh=(60.0, 80.0),
                                config=TINY, log=log)
    return [(p.params.tolist(), p.jw, p.a_y_max) for p in pts]


def _speeds(out: Path, log: Callable[[str], None]) -> Any:
    recs, _ = points.run_speed_check(out, speeds_kmh=(35.0, 40.0), config=TINY, log=log)
    return recs


PARTS = {"fig12_avoiding": _fig12, "fig10": _fig10, "speeds": _speeds}


def _garbage(_data: Any) -> bytes:
    return b"\x89PNG\r\n\x1a\n\xff\xfe\x00\x01 not json"


def _not_an_object(_data: Any) -> bytes:
    return b"[1, 2]"


def _missing_fields(data: dict[str, Any]) -> bytes:
    if "stages" in data:
        del data["stages"][-1]["cells"]  # the last polish round lost its cells
    else:
        del data["points"][next(iter(data["points"]))]["params"]
    return json.dumps(data).encode()


def _nan(data: dict[str, Any]) -> bytes:
    if "stages" in data:
        data["stages"][0]["cells"][3]["params"][1] = math.nan
    else:
        data["points"][next(iter(data["points"]))]["a_y_max"] = math.nan
    return json.dumps(data).encode()  # json writes NaN, which it reads back as a float


CASES = {"garbage": _garbage, "not-an-object": _not_an_object,
         "missing-fields": _missing_fields, "nan": _nan}


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """A cache of every part, computed once, and each part's result from it."""
    out = tmp_path_factory.mktemp("paper_cache")
    return out, {name: run(out, lambda _s: None) for name, run in PARTS.items()}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("part", sorted(PARTS))
def test_corrupt_cache_is_named_and_recomputed(clean: tuple[Path, dict[str, Any]],
                                               tmp_path: Path, part: str, case: str) -> None:
    src, expected = clean
    shutil.copytree(src / "cache", tmp_path / "cache")
    path = tmp_path / "cache" / f"{part}.json"
    path.write_bytes(CASES[case](json.loads(path.read_text(encoding="utf-8"))))
    lines: list[str] = []
    got = PARTS[part](tmp_path, lines.append)
    warnings = [line for line in lines if line.startswith("warning")]
    assert len(warnings) == 1 and str(path) in warnings[0] and "corrupt" in warnings[0]
    assert "\n" not in warnings[0]
    if part == "fig12_avoiding":
        np.testing.assert_array_equal(np.array(got[0]), np.array(expected[part][0]))
        np.testing.assert_array_equal(np.array(got[1]), np.array(expected[part][1]))
    else:
        assert got == expected[part]
    # the recomputed stage is back in the file: a rerun reads it without a word
    again: list[str] = []
    assert PARTS[part](tmp_path, again.append) == got
    assert not [line for line in again if line.startswith("warning")]
