"""``steer-env score``: methods on every split of the protocol (``experiments.protocol``), the
same table for a shipped agent, a new algorithm or a baseline.

A *method* is one or more *members* (its training seeds), each a controller source:

- a ``steer-env train`` run directory (weights only, the run's env id and normalisation);
- ``zip:PATH`` an SB3 ``.zip`` from elsewhere (SB3's loader unpickles it: ``trust_pickle``);
- ``module:function``, a Python policy ``obs -> action`` in [-1, 1] (imported from the current
  directory or the path), played on ``env_id`` (default: the task's id);
- a named controller of ``experiments.controllers`` (the open-loop optima, the robust signals,
  the driver).

Every (member, cell) is one unit (``baselines.rollout.run_cell``, the one cell evaluator),
run on a grid backend (``local`` or ``ray``) and cached in ``OUT/units`` under a key of
everything its value depends on (the member's fingerprint: a run's weights, normalisation
and keywords, a file's hash, a named controller's signal or configuration; the cell; the
seeds; the code version): a rerun resumes, a changed input recomputes. ``score.json`` holds
every unit's outcome and each method's aggregates per split (``protocol.aggregate``);
``score.md`` the tables.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import math
import re
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.controller import CellContext, ControllerFactory, PolicyController
from baselines.rollout import controller_meta
from experiments import protocol
from experiments.controllers import controller_slug, resolve_controller
from experiments.grid.cache import check_result, code_version, file_hash, from_json, json_safe
from experiments.reference import REFERENCE_DIR, Reference
from experiments.tables import fmt_cm, fmt_value
from steer_env import records as rec
from steer_env.envs.registry import ENV_IDS
from steer_env.io import atomic_write_json, atomic_write_text
from steer_env.provenance import provenance
from steer_env.quantities import Cell

UNIT_VERSION = 1
ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Member:
    """One training seed of a method: its label, the source as given and how to build it."""

    label: str
    source: str
    kind: str  # "run", "zip", "callable" or "named"
    fingerprint: str
    factory: ControllerFactory = field(compare=False, repr=False)
    training: dict[str, Any] = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class Method:
    name: str
    members: tuple[Member, ...]


def _run_member(path: Path) -> Member:
    from agents.controller import controller_factory
    from agents.policy_io import NORM, PARAMS, read_meta

    meta = read_meta(path)
    keys = {k: meta[k] for k in ("algo", "env_id", "env_kwargs", "config")}
    fp = file_hash(path / PARAMS, path / NORM) + hashlib.sha256(
        json.dumps(keys, sort_keys=True, default=str).encode()).hexdigest()[:8]
    prov = meta.get("provenance") or {}
    steps, wall = int(meta.get("timesteps_done", 0)), meta.get("wall_time_s")
    training = {"algo": meta["algo"], "env_id": meta["env_id"], "env_kwargs": meta["env_kwargs"],
                "timesteps": steps, "complete": bool(meta.get("complete", False)),
                "wall_s": wall, "steps_per_s": steps / wall if wall else None,
                "commit": prov.get("commit"), "machine": prov.get("machine")}
    return Member(path.name, str(path), "run", fp, controller_factory(path), training)


class _Callable:
    """A factory of a ``module:function`` policy (or a loaded SB3 model) on an env id."""

    ship_controller = True

    def __init__(self, name: str, policy: Callable[[Any], Any], env_id: str) -> None:
        self.name, self.policy, self.env_id = name, policy, env_id

    def __call__(self, ctx: CellContext) -> PolicyController:
        return PolicyController(self.policy, name=self.name, env_id=self.env_id)


def _callable_member(spec: str, env_id: str) -> Member:
    module, _, func = spec.partition(":")
    try:
        if "." not in sys.path and "" not in sys.path:
            sys.path.insert(0, ".")
        mod = importlib.import_module(module)
        policy = getattr(mod, func)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"policy {spec!r} cannot be loaded: {exc}") from None
    if not callable(policy):
        raise ValueError(f"policy {spec!r} is not callable")
    src = Path(getattr(mod, "__file__", "") or "")
    return Member(spec, spec, "callable", file_hash(src) + env_id,
                  _Callable(spec, policy, env_id), {})


def _zip_member(path: Path, env_id: str, algo: str | None) -> Member:
    from agents.policy_io import load_foreign_zip

    model = load_foreign_zip(path, algo)

    def policy(obs: Any) -> Any:
        return model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)[0]

    return Member(path.name, f"zip:{path}", "zip", file_hash(path) + env_id,
                  _Callable(path.name, policy, env_id), {})


def parse_methods(specs: Sequence[str], task: str, env_id: str | None = None,
                  trust_pickle: bool = False, algo: str | None = None) -> list[Method]:
    """Methods from command-line specs ``[NAME=]SOURCE[,SOURCE...]`` (see the module
    docstring) for ``task`` (``protocol.TASKS``). Without NAME, run directories are grouped by
    their name less ``_s<seed>``, and any other source is a method of its own. A run trained
    on another track is refused."""
    the_task = protocol.task(task)
    env_id = env_id or the_task.env_id
    if ENV_IDS.get(env_id) != the_task.track:
        raise ValueError(f"--env-id = {env_id!r} is not an id of track {the_task.track!r}: "
                         f"allowed {sorted(i for i, t in ENV_IDS.items() if t == the_task.track)}")
    groups: dict[str, list[Member]] = {}
    for spec in specs:
        name, sep, rest = spec.partition("=")
        sources = (rest if sep else spec).split(",")
        for src in sources:
            src = src.strip()
            if not src:
                raise ValueError(f"method {spec!r}: an empty source")
            if src.startswith("zip:"):
                if not trust_pickle:
                    raise ValueError(f"{src}: an SB3 .zip is unpickled by SB3's loader, which "
                                     "runs any code a crafted file holds; pass --trust-pickle "
                                     "for files you trust")
                m = _zip_member(Path(src[4:]), env_id, algo)
            elif Path(src).is_dir():
                m = _run_member(Path(src))
                if ENV_IDS.get(m.training["env_id"]) != the_task.track:
                    raise ValueError(f"{src}: trained on {m.training['env_id']!r}, not an id of "
                                     f"task {task!r}'s track {the_task.track!r}")
            elif re.fullmatch(r"[A-Za-z_][\w.]*:[A-Za-z_]\w*", src):
                m = _callable_member(src, env_id)
            else:
                key, factory = resolve_controller(src)
                m = Member(key, src, "named", key, factory, {})
            group = name if sep else (re.sub(r"_s\d+$", "", m.label) if m.kind == "run"
                                      else m.label)
            groups.setdefault(group, []).append(m)
    out = []
    for name, members in groups.items():
        labels = [m.label for m in members]
        if len(set(labels)) != len(labels):
            raise ValueError(f"method {name!r}: a member is given twice ({labels})")
        out.append(Method(name, tuple(members)))
    return out


# --- units ---------------------------------------------------------------------------------------
def _unit_path(out: Path, method: str, member: Member, cell: Cell) -> Path:
    return (out / "units" / controller_slug(method) / controller_slug(member.label)
            / f"fp{cell.freeplay_rad:.6g}_fr{cell.friction_nm:.6g}_ratio{cell.static_ratio:.6g}"
              f"_{cell.speed_kmh:g}kmh.json")


def _unit_key(track: str, member: Member, cell: Cell, seeds: Sequence[int], code: str,
              meta: Mapping[str, Any]) -> dict[str, Any]:
    return {"version": UNIT_VERSION, "track": track, "member": member.fingerprint,
            "controller_meta": json.loads(json.dumps(meta, sort_keys=True, default=str)),
            "cell": list(cell), "seeds": list(seeds), "code": code}


def _read_unit(path: Path, key: Mapping[str, Any], warn: Callable[[str], None]
               ) -> dict[str, Any] | None:
    """A cached unit if its key matches and it is a sound unit (the grid's validated reader,
    ``experiments.grid.cache.check_result``); a bad file is a warning naming it, and the unit
    is recomputed."""
    def validate(data: Any) -> dict[str, Any]:
        if isinstance(data, dict) and data.get("key") != dict(key):
            return {}  # another key: recomputed without a word
        rec.check(data, {"result": check_result})
        return data

    data = rec.read_checked(path, validate, "score unit", warn)
    return data or None




@dataclass
class ScoreResult:
    task: str
    track: str
    methods: list[Method]
    units: dict[tuple[str, str, Cell], dict[str, Any]]
    aggregates: dict[str, dict[str, protocol.Aggregate]]
    computed: int
    cached: int
    wall_s: float


def run_score(task: str, methods: Sequence[Method], out_dir: str | Path, *,
              splits: Sequence[str] = protocol.SPLITS, seeds: Sequence[int] = (0,),
              backend: str = "local", backend_options: Mapping[str, Any] | None = None,
              ref_dir: Path = REFERENCE_DIR, signals_dir: Path | None = None,
              log: Callable[[str], None] = print, progress: bool = False) -> ScoreResult:
    """Score ``methods`` on ``splits`` of ``task``'s track (``protocol.TASKS``) into
    ``out_dir`` (see the module docstring); resumes from the units cached there."""
    from experiments.grid.runner import BACKENDS
    from experiments.grid.spec import GridSpec

    t0 = time.perf_counter()
    track = protocol.task(task).track
    if backend not in BACKENDS:
        raise ValueError(f"--backend = {backend!r} is not available: allowed {sorted(BACKENDS)}")
    bad = [s for s in splits if s not in protocol.SPLITS]
    if bad or not splits:
        raise ValueError(f"--splits {list(splits)}: allowed {list(protocol.SPLITS)}")
    reference = Reference.load(track, ref_dir)
    out = Path(out_dir)
    code = code_version()
    cells = list(dict.fromkeys(c for s in splits for c in protocol.split_cells(track, s)))
    sig_dir = ROOT / "results" / "grid" / track / "signals" if signals_dir is None \
        else Path(signals_dir)

    def context(cell: Cell) -> CellContext:
        return CellContext(track, cell.speed_kmh, cell.freeplay_rad, cell.friction_nm,
                           cell.static_ratio, sig_dir)

    units: dict[tuple[str, str, Cell], dict[str, Any]] = {}
    todo = []
    keys: dict[tuple[str, str, Cell], dict[str, Any]] = {}
    for method in methods:
        for member in method.members:
            for cell in cells:
                meta = {} if member.kind != "named" else controller_meta(member.factory(
                    context(cell)))
                key = _unit_key(track, member, cell, seeds, code, meta)
                uid = (method.name, member.label, cell)
                keys[uid] = key
                data = _read_unit(_unit_path(out, method.name, member, cell), key, log)
                if data is None:
                    todo.append((f"{method.name}\0{member.label}", member.factory, cell))
                else:
                    units[uid] = data["result"]
    cached = len(units)
    by_id = {f"{m.name}\0{b.label}": (m, b) for m in methods for b in m.members}

    def done(name: str, cell: Any, result: dict[str, Any], meta: dict[str, Any]) -> None:
        method, member = by_id[name]
        cell = Cell(*cell)
        uid = (method.name, member.label, cell)
        atomic_write_json(_unit_path(out, method.name, member, cell),
                          {"key": keys[uid], "result": json_safe(result)})
        units[uid] = json.loads(json.dumps(json_safe(result)))

    if todo:
        log(f"score {task}: {len(todo)} units to run, {cached} from the cache")
        spec = GridSpec(track=track, freeplay_rad=(0.0,), friction_nm=(0.0,),
                        seeds=tuple(seeds))
        BACKENDS[backend](todo, spec, out, context, done, **dict(backend_options or {}))
    aggregates = {m.name: {s: _aggregate(track, m, s, units, reference) for s in splits}
                  for m in methods}
    return ScoreResult(task, track, list(methods), units, aggregates, len(todo), cached,
                       time.perf_counter() - t0)


def _outcome(unit: Mapping[str, Any], jw_ref: float | None) -> dict[str, Any]:
    """A unit's numbers (means over its episodes where it has several)."""
    eps = unit["episodes"]
    ok = [e["success"] for e in eps]
    jws = [from_json(e["jw"]) for e in eps]
    ref = from_json(jw_ref)
    sc = [protocol.score(j, s, ref) for j, s in zip(jws, ok, strict=True)]
    mg = [protocol.margin_success(s, e["d_min_m"]) for s, e in zip(ok, eps, strict=True)]
    feas = [e for e in eps if e["success"]]

    def term(k: str) -> float | None:  # Jw's three terms, means over the feasible episodes
        return float(np.mean([e[k] for e in feas])) if feas and k in feas[0] else None

    return {"success": float(np.mean(ok)), "margin": float(np.mean(mg)),
            "score": float(np.mean(sc)),
            "jw": float(np.mean(jws)) if all(ok) else math.inf,
            "jw_steering": term("steering"), "jw_precision": term("precision"),
            "jw_comfort": term("comfort"),
            "d_min_m": float(np.mean([e["d_min_m"] for e in feas])) if feas else None,
            "a_y_max_mps2": float(np.mean([e["a_y_max_mps2"] for e in feas])) if feas else None}


def _aggregate(track: str, method: Method, split: str,
               units: Mapping[tuple[str, str, Cell], Mapping[str, Any]],
               reference: Reference) -> protocol.Aggregate:
    cells = protocol.split_cells(track, split)
    rows = [[_outcome(units[(method.name, b.label, c)], reference.jw_ref(c)) for c in cells]
            for b in method.members]
    arr = {k: [[r[k] for r in row] for row in rows]
           for k in ("score", "success", "margin", "jw", "d_min_m", "a_y_max_mps2")}
    return protocol.aggregate(split, np.array(arr["score"]), np.array(arr["success"]) == 1.0,
                              np.array(arr["margin"]) == 1.0, arr["d_min_m"], arr["jw"],
                              arr["a_y_max_mps2"])


# --- files ---------------------------------------------------------------------------------------
def write_outputs(res: ScoreResult, out_dir: str | Path, command: str,
                  reference: Reference | None = None) -> dict[str, Path]:
    """``score.json`` (every unit's outcome, the aggregates, provenance) and ``score.md``."""
    out = Path(out_dir)
    reference = reference or Reference.load(res.track)
    methods = []
    for m in res.methods:
        cells = []
        for (name, label, cell), unit in sorted(res.units.items(), key=lambda kv: kv[0][1]):
            if name != m.name:
                continue
            cells.append({"member": label, **dict(zip(Cell._fields, cell, strict=True)),
                          **json_safe(_outcome(unit, reference.jw_ref(cell)))})
        methods.append({
            "name": m.name,
            "members": [{"label": b.label, "source": b.source, "kind": b.kind,
                         "fingerprint": b.fingerprint, "training": b.training}
                        for b in m.members],
            "splits": {s: a.as_dict() for s, a in res.aggregates[m.name].items()},
            "cells": cells,
        })
    data = {"provenance": provenance(command, 0), "task": res.task, "track": res.track,
            "env_id": protocol.task(res.task).env_id,
            "protocol": {"splits": {s: protocol.SPLIT_TEXT[s] for s in
                                    next(iter(res.aggregates.values()))},
                         "margin_m": protocol.MARGIN_M,
                         "bootstrap_reps": protocol.BOOTSTRAP_REPS,
                         "confidence": protocol.CONFIDENCE,
                         "reference": str(Path("results") / "reference" / f"{res.track}.json"),
                         "code": code_version()},
            "methods": methods, "units_computed": res.computed, "units_cached": res.cached,
            "wall_s": res.wall_s}
    paths = {"json": atomic_write_json(out / "score.json", data),
             "md": atomic_write_text(out / "score.md", markdown(data, command))}
    return paths


def markdown(data: Mapping[str, Any], command: str) -> str:
    """The scorecard of one task: per split, one row per method."""
    lines = [f"# Scorecard: {data['task']} (`{data['env_id']}`)", "",
             f"Written by `{command}` (provenance in `score.json`). The protocol: "
             "`results/PROTOCOL.md`. Score = Jw_ref / Jw per cell (0 when infeasible; Jw_ref "
             "the best open-loop two-pulse signal found on the cell, "
             f"`{data['protocol']['reference']}`); IQM over cells x seeds with a "
             f"{data['protocol']['confidence']:.0%} stratified bootstrap interval; margin "
             f"success = feasible with a clearance >= {100 * data['protocol']['margin_m']:g} "
             "cm; clearance (d_min) and a_ymax are medians over the feasible runs.", ""]
    for split in data["protocol"]["splits"]:
        lines += [f"## {split}: {data['protocol']['splits'][split]}", "",
                  "| method | seeds | success | margin success | IQM score [95 % CI] | "
                  "median Jw | median d_min [cm] | median a_ymax [m/s^2] |",
                  "|---|---:|---:|---:|---|---:|---:|---:|"]
        for m in data["methods"]:
            a = m["splits"][split]
            lines.append(f"| {m['name']} | {a['n_seeds']} | {a['success']:.1%} | "
                         f"{a['margin_success']:.1%} | {protocol.iqm_text(a)} | "
                         f"{fmt_value(a['median_jw'])} | "
                         f"{fmt_cm(a['median_d_min_m'])} | {fmt_value(a['median_a_y_max_mps2'])} |")
        lines.append("")
    return "\n".join(lines)


def load_score(path: str | Path) -> dict[str, Any]:
    """A ``score.json``, checked for what the leaderboard reads."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        for m in data["methods"]:
            for s, a in m["splits"].items():
                if s not in protocol.SPLITS or not 0.0 <= a["success"] <= 1.0:
                    raise ValueError(f"split {s!r}")
    except (OSError, KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise ValueError(f"{p}: not a score.json ({exc})") from None
    return data


def methods_of(names: Iterable[str]) -> list[str]:
    return list(dict.fromkeys(names))


__all__ = ["Member", "Method", "ScoreResult", "code_version", "load_score", "markdown",
           "parse_methods", "run_score", "write_outputs"]
