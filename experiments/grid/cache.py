"""The content-addressed unit cache of the sweeps (``steer-env grid`` and ``steer-env score``
share it): one JSON file per finished (controller, cell) unit, reused only while its key holds
everything the unit's numbers depend on.

The key (``unit_key``): the controller's name and *identity* (``controller_identity``: for a
run directory a hash of its weights and normalisation with its algorithm, env id and keywords;
for a signal its parameters; for the driver its configuration), the track, the cell, the seeds
and the code version (``code_version``: a hash of every source file of the parts that compute a
unit: ``steer_env``, ``baselines``, ``agents``). A file whose key differs is recomputed, and
``mismatch_reason`` says why (the summary line counts the reasons). A file is read through the
one validated reader (``steer_env.records``): a file that is not a sound unit (not JSON, a
field missing, a NaN, a success rate of 5, a negative Jw, episodes that disagree with the
summary) is a warning naming it, and the unit is recomputed.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from baselines.controller import CellContext, ControllerFactory
from baselines.rollout import controller_meta
from experiments.controllers import controller_slug
from experiments.grid.spec import GridSpec
from steer_env import records as rec
from steer_env.quantities import Cell

CACHE_VERSION = 3  # 3: content-addressed (the controller's identity and the code in the key)
ROOT = Path(__file__).resolve().parents[2]
# the sources a unit's numbers depend on: a change in any recomputes every unit
CODE_PACKAGES = ("steer_env", "baselines", "agents")


def code_version() -> str:
    """A short hash of every source file of the library, the baselines and the agents."""
    h = hashlib.sha256()
    for pkg in CODE_PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            h.update(str(path.relative_to(ROOT)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


def file_hash(*paths: Path) -> str:
    """A short hash of the files' names and bytes (a missing file counts as absent)."""
    h = hashlib.sha256()
    for p in paths:
        if p.is_file():
            h.update(p.name.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:16]


def canonical(v: Any) -> Any:
    """``v`` as it reads back from our JSON (sorted keys, tuples as lists, inf as null), so a
    key computed now compares equal to one read from a file."""
    return json.loads(json.dumps(json_safe(v), sort_keys=True, default=str))


def controller_identity(factory: ControllerFactory, ctx: CellContext) -> dict[str, Any]:
    """What a unit's numbers depend on of its controller on this cell: the factory's own
    ``identity(ctx)`` where it has one (the named controllers, run directories), else what a
    built controller says of itself (its class, meta, env id and keywords)."""
    own = getattr(factory, "identity", None)
    if own is not None:
        return canonical(own(ctx))
    ctrl = factory(ctx)
    return canonical({"class": f"{type(ctrl).__module__}.{type(ctrl).__qualname__}",
                      "name": getattr(ctrl, "name", None), "meta": controller_meta(ctrl),
                      "env_id": getattr(ctrl, "env_id", None),
                      "env_kwargs": dict(getattr(ctrl, "env_kwargs", {}) or {})})


def unit_key(controller: str, identity: Mapping[str, Any], spec: GridSpec, cell: Cell,
             code: str) -> dict[str, Any]:
    """What a cached unit must match to be reused (see the module docstring)."""
    speed, ratio, fp, fr = cell
    return {"version": CACHE_VERSION, "controller": controller, "identity": dict(identity),
            "code": code, "track": spec.track, "speed_kmh": speed, "static_ratio": ratio,
            "freeplay_rad": fp, "friction_nm": fr, "seeds": list(spec.seeds)}


# why a cached unit was recomputed, by the first key field that differs
REASONS = {"version": "an older cache format", "code": "the code changed",
           "identity": "the controller changed", "seeds": "other seeds"}
NEW, BAD, FORCED = "not cached yet", "a bad cache file", "--force"


def mismatch_reason(old: Any, new: Mapping[str, Any]) -> str:
    """Why a cached key ``old`` does not serve ``new``."""
    if not isinstance(old, dict):
        return REASONS["version"]
    for field, why in REASONS.items():
        if old.get(field) != new.get(field):
            return why
    return "other settings"


def cell_path(out_dir: Path, controller: str, spec: GridSpec, cell: Cell) -> Path:
    """Where a unit is cached."""
    speed, ratio, fp, fr = cell
    return (Path(out_dir) / "cells" / controller_slug(controller)
            / f"{spec.track}_{speed:g}kmh_ratio{ratio:.6g}_fp{fp:.6g}_fr{fr:.6g}.json")


# --- the validated reader ------------------------------------------------------------------------
_NONNEG = rec.number(0.0)
_OPT = rec.nullable(_NONNEG)  # null: infinite (infeasible) or absent (no feasible episode)
EPISODE = {"seed": rec.integer(), "success": rec.flag, "jw": _OPT, "steering": _OPT,
           "precision": _OPT, "comfort": _OPT, "d_min_m": rec.nullable(rec.number()),
           "a_y_max_mps2": _OPT, "failure": rec.nullable(rec.text),
           "progress": rec.number(0.0, 1.5), "t_s": _NONNEG,
           "ret": rec.nullable(rec.number()), "steps": rec.integer(1)}
RESULT = {"n_episodes": rec.integer(1), "success_rate": rec.number(0.0, 1.0), "jw": _OPT,
          "jw_feasible_mean": _OPT, "jw_worst": _OPT, "jw_steering": _OPT,
          "jw_precision": _OPT, "jw_comfort": _OPT, "d_min_m": rec.nullable(rec.number()),
          "a_y_max_mps2": _OPT, "failures": rec.mapping_of(rec.integer(1)),
          "mean_progress": rec.number(0.0, 1.5), "wall_s": _NONNEG,
          "episodes": rec.list_of(rec.record(EPISODE), min_len=1)}


def check_result(result: Any) -> dict[str, Any]:
    """A unit's ``result`` (``run_cell``'s, JSON form), checked: every field of its kind and
    range, and the summary consistent with its episodes."""
    r = rec.check(result, RESULT, "result")
    eps = r["episodes"]
    ok = [e["success"] for e in eps]
    if r["n_episodes"] != len(eps):
        raise rec.BadRecord(f"result.n_episodes = {r['n_episodes']} but {len(eps)} episodes")
    if not math.isclose(r["success_rate"], sum(ok) / len(ok), abs_tol=1e-12):
        raise rec.BadRecord(f"result.success_rate = {r['success_rate']} but {sum(ok)} of "
                            f"{len(ok)} episodes succeeded")
    if (r["jw"] is None) != (not all(ok)):
        raise rec.BadRecord(f"result.jw = {r['jw']} disagrees with the episodes' success")
    for e in eps:
        if e["success"] and e["jw"] is None:
            raise rec.BadRecord(f"episode seed {e['seed']}: a success without a finite Jw")
    return result


def load_unit(path: Path, key: Mapping[str, Any], warn: Callable[[str], None] | None
              ) -> tuple[dict[str, Any] | None, str | None]:
    """(the cached unit, None) when ``path`` holds a sound unit of ``key``; else (None, why it
    must be computed: ``NEW``, ``BAD`` (after a warning naming the file) or the key's
    ``mismatch_reason``)."""
    if not path.exists():
        return None, NEW

    def validate(data: Any) -> dict[str, Any]:
        rec.check(data, {"key": rec.anything, "result": check_result,
                         "controller_meta": rec.mapping_of(rec.anything)})
        return data

    data = rec.read_checked(path, validate, "grid unit", warn)
    if data is None:
        return None, BAD
    if data["key"] != dict(key):
        return None, mismatch_reason(data["key"], key)
    return data, None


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


__all__ = ["BAD", "CACHE_VERSION", "CODE_PACKAGES", "FORCED", "NEW", "REASONS", "canonical",
           "cell_path", "check_result", "code_version", "controller_identity", "file_hash",
           "from_json", "json_safe", "load_unit", "mismatch_reason", "unit_key"]
