"""Fig. 12 of another car: the protocol takes the car, and the comparison reads two folders."""

import json

import numpy as np

from experiments.paper.cells import grid_cells
from experiments.paper.protocol import manoeuvre_spec
from experiments.paper.variants import Variant
from experiments.paper.vehicles import comparison_lines, write_vehicle_comparison
from steer_env.params import VEHICLES, VehicleParams


def test_the_protocol_runs_the_car_it_is_given():
    twin = VehicleParams.preset("twin_track")
    assert manoeuvre_spec("avoiding").vehicle == VEHICLES["single_track"]
    assert manoeuvre_spec("avoiding", None, None, twin).vehicle is twin
    v = Variant("twin_track", "the twin-track car", vehicle="twin_track")
    assert v.spec("overtaking", grid_cells()[0]).vehicle == twin
    assert v.family("overtaking").bounds is not None


def _folder(tmp_path, name, jw):
    d = tmp_path / name
    d.mkdir()
    rows = [["∞" if not np.isfinite(v) else f"{v:.9f}" for v in row] for row in jw]
    cells = [{"params": {"a1_rad": 1.0}, "own_a_y_max_mps2": 3.9}] * 9
    (d / "fig12_avoiding.json").write_text(json.dumps({
        "jw_signal_by_model": rows, "cells": cells, "speed_kmh": 40.0,
        "stages": [{"stage": "optimised", "wall_s": 1.0}], "provenance": {"command": "t"}}))
    return d


def test_the_comparison_names_the_cells_that_flip(tmp_path):
    base = np.full((9, 9), np.inf)
    np.fill_diagonal(base, 100.0)
    base[0, 1] = base[3, 6] = 150.0
    other = base.copy()
    other[0, 1] = np.inf  # lost
    other[2, 5] = 120.0  # won
    np.fill_diagonal(other, 130.0)
    a, b = _folder(tmp_path, "twin", other), _folder(tmp_path, "single", base)
    text = "\n".join(comparison_lines("twin_track", a, b, ["avoiding", "overtaking"]))
    assert "twin_track 2 of 72, single_track 2 of 72" in text
    assert "Feasible for single_track only: No 1 on No 2." in text
    assert "Feasible for twin_track only: No 3 on No 6." in text
    assert "(ratio 1.30-1.30)" in text and "## overtaking" not in text
    path = write_vehicle_comparison("twin_track", a, b, ["avoiding"], "cmd")
    assert path is not None and "Written by `cmd`" in path.read_text()
