"""The per-unit cache of a sweep: one JSON file per finished (controller, cell) unit.

``DIR/cells/<controller>/<cell>.json``, reused while its key (controller, track, cell, seeds)
matches; and the JSON form of a unit's numbers (inf and NaN as null).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from experiments.controllers import controller_slug
from experiments.grid.spec import GridSpec
from steer_env.quantities import Cell

CACHE_VERSION = 2  # 2: episodes carry their clearance d_min_m and a_y_max_mps2


def cell_key(controller: str, spec: GridSpec, cell: Cell) -> dict[str, Any]:
    """What a cached unit must match to be reused."""
    speed, ratio, fp, fr = cell
    return {"version": CACHE_VERSION, "controller": controller, "track": spec.track,
            "speed_kmh": speed, "static_ratio": ratio, "freeplay_rad": fp, "friction_nm": fr,
            "seeds": list(spec.seeds)}


def cell_path(out_dir: Path, controller: str, spec: GridSpec,
              cell: Cell) -> Path:
    """Where a unit is cached."""
    speed, ratio, fp, fr = cell
    return (Path(out_dir) / "cells" / controller_slug(controller)
            / f"{spec.track}_{speed:g}kmh_ratio{ratio:.6g}_fp{fp:.6g}_fr{fr:.6g}.json")


def load_cell(path: Path, key: Mapping[str, Any]) -> dict[str, Any] | None:
    """A cached unit if it exists, parses and has this key; else None."""
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return data if data.get("key") == dict(key) else None


def json_safe(v: Any) -> Any:
    """inf / nan -> None, recursively."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    return v


def from_json(v: Any) -> float:
    """A cached number (null: inf)."""
    return math.inf if v is None else float(v)



__all__ = ["CACHE_VERSION", "cell_key", "cell_path", "from_json", "json_safe", "load_cell"]
