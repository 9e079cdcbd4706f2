"""``steer-env reproduce``, the main job: the paper reproduction, the robustness benchmark on
every track and ``results/README.md``.

Stages (each cached, so a rerun is fast and a killed run continues):

1. the paper reproduction (``reproduce_paper``: Fig. 12, Fig. 10, the speed check) into
   ``OUT/paper`` (stages cached in ``OUT/paper/cache``);
2. per track, ``steer-env grid`` on the paper's 3x3 freeplay x friction grid with the named
   controllers (``DEFAULT_CONTROLLERS``) plus the shipped agents that fit the track
   (``REPRESENTATIVE_AGENTS``, one per track and mode, those whose ``train.json`` exists; they
   need the ``rl`` extra, without it they are skipped with a note) into ``OUT/grid/<track>``
   (optimised signals cached in ``OUT/grid/<track>/signals``, cells in ``.../cells``);
3. ``OUT/README.md`` and ``OUT/headline.png``: the headline (``experiments.headline`` computes,
   ``experiments.results_readme`` writes) and links to ``OUT/paper``, the agents, ``OUT/grid``.

Every file is written atomically. ``force`` recomputes the paper's stages and every grid cell;
``force_signals`` also re-optimises the robust and per-cell signals (minutes per track).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from baselines.controller import CellContext
from baselines.named import DEFAULT_CONTROLLERS, PAPER_DIR
from experiments.controllers import register_controller, resolve_controller
from experiments.paper.parts import PARTS, run_part
from steer_env.envs.registry import ENV_IDS
from steer_env.params import VehicleParams
from steer_env.quantities import FREEPLAY, FRICTION
from steer_env.tracks import TRACK_NAMES

# seed 0 of the shipped v2 methods per track and mode (results/agents, agents/shipped.py; every
# seed is on the leaderboard); the torque agent plays its own id on ISO 3888-2's grid
REPRESENTATIVE_AGENTS = (
    "ppo_overtaking_v2_s0", "ppo_residual_overtaking_v2_s0", "rppo_overtaking_v2_s0",
    "sac_overtaking_v2_s0", "td3_overtaking_v2_s0", "ppo_curriculum_iso3888-1_v2_s0",
    "ppo_residual_iso3888-1_v2_s0", "ppo_curriculum_iso3888-2_v2_s0",
    "ppo_residual_iso3888-2_v2_s0", "ppo_curriculum_iso3888-2-torque_v2_s0",
)
AGENTS_DIR = Path(__file__).resolve().parents[1] / "results" / "agents"
PAPER_PARTS = ("fig12", "fig10", "speeds")
# parts beside the reproduction (issue 25), run only when named: the ablations, the torque
# excitation, the preset and the paper's recommendation tested
EXTRA_PARTS = PARTS
VEHICLES_DEFAULT = "single_track"
ALGO_NAMES = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "recurrent_ppo": "recurrent PPO"}
_RL_MODULES = {"ppo": ("torch", "stable_baselines3"), "sac": ("torch", "stable_baselines3"),
               "td3": ("torch", "stable_baselines3"),
               "recurrent_ppo": ("torch", "stable_baselines3", "sb3_contrib")}


# --- stage 1: the paper ---------------------------------------------------------------------------
def reproduce_paper(out: str | Path, *, seed: int = 0, parts: Sequence[str] = PAPER_PARTS,
                    manoeuvres: Sequence[str] = ("avoiding", "overtaking"),
                    force: bool = False, progress: bool = True, command: str,
                    log: Callable[[str], None] = print,
                    vehicle: str = "single_track") -> dict[str, float]:
    """``steer-env reproduce-paper``: Fig. 12 per manoeuvre, Fig. 10, the speed check and the
    paper README (when every part ran) into ``out``, with the car ``vehicle`` (a name of
    ``steer_env.params.VEHICLES``); returns the wall times [s] by part."""
    from experiments import paper
    from experiments.paper.variants import DEFAULT, Variant
    from steer_env.io import atomic_write_text

    out = Path(out)
    walls: dict[str, float] = {}
    fig12 = {}
    default_car = vehicle == VEHICLES_DEFAULT
    variant = DEFAULT if default_car else Variant(vehicle, f"the {vehicle} car", vehicle=vehicle)
    car = None if default_car else VehicleParams.preset(vehicle)
    t0 = time.perf_counter()
    if "fig12" in parts:
        for m in manoeuvres:
            res = paper.run_fig12(m, out, seed=seed, progress=progress, force=force,
                                  variant=variant)
            for path in paper.write_fig12(res, out, command):
                log(f"wrote {path}")
            fig12[m] = res
            walls[f"fig12_{m}"] = res.wall_s
        walls["fig12"] = time.perf_counter() - t0
        if default_car and set(fig12) == set(paper.MANOEUVRES):
            from experiments.paper.sidebyside import write_side_by_side

            path = write_side_by_side(out, {m: r.table.jw for m, r in fig12.items()}, command)
            log(f"wrote {path}")
    fig10 = None
    if "fig10" in parts:
        fig10, walls["fig10"] = paper.run_fig10(out, seed=seed, progress=progress, force=force,
                                                vehicle=car)
        for path in paper.write_fig10(fig10, out, command, seed):
            log(f"wrote {path}")
    speeds = None
    if "speeds" in parts:
        speeds, walls["speeds"] = paper.run_speed_check(out, seed=seed, progress=progress,
                                                        force=force, vehicle=car)
        log(f"wrote {paper.write_speed_check(speeds, out, command, seed)}")
    for part in EXTRA_PARTS:
        if part in parts:
            t1 = time.perf_counter()
            for path in run_part(part, out, seed=seed, progress=progress, force=force,
                                 command=command, log=log):
                log(f"wrote {path}")
            walls[part] = time.perf_counter() - t1
    if set(fig12) == set(paper.MANOEUVRES) and fig10 is not None and speeds is not None:
        text = paper.readme_text(out, fig12, fig10, speeds, walls, command, seed)
        log(f"wrote {atomic_write_text(out / 'README.md', text)}")
    else:
        log("README.md not written: it needs all parts and both manoeuvres")
    return walls


# --- the shipped agents ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Agent:
    """A shipped run directory usable as a grid controller: its name, path, track, algorithm
    and a short description (algorithm, training regime, mode)."""

    name: str
    path: Path
    track: str
    algo: str
    label: str


def find_agents(names: Sequence[str], agents_dir: str | Path) -> tuple[list[Agent], list[str]]:
    """The agents of ``names`` in ``agents_dir`` that can run here, and one note per skip
    (no ``train.json`` or weights, or the ``rl`` extra missing)."""

    from steer_env import records as rec

    found: list[Agent] = []
    notes: list[str] = []
    missing_rl: list[str] = []
    for name in names:
        run = Path(agents_dir) / name
        meta_path = run / "train.json"
        if not meta_path.is_file() or not (run / "params.pt").is_file():
            notes.append(f"{name}: no trained run in {run} (train.json / params.pt), skipped")
            continue
        meta = rec.read_checked(meta_path, lambda d: rec.check(d, {
            "algo": rec.text, "env_id": rec.text, "env_kwargs": rec.mapping_of(rec.anything),
            "config": rec.mapping_of(rec.anything)}), "train.json", warn=None)
        if meta is None or meta["env_id"] not in ENV_IDS:
            notes.append(f"{name}: {meta_path} is not a sound train.json, skipped")
            continue
        algo = meta["algo"]
        need = _RL_MODULES.get(algo, ("torch", "stable_baselines3"))
        if any(importlib.util.find_spec(m) is None for m in need):
            missing_rl.append(name)
            continue
        kw = meta.get("env_kwargs") or {}
        regime = "nominal" if "freeplay_rad" in kw or "friction_nm" in kw else "randomised"
        mode = "residual" if kw.get("residual_signal") else (
            "curriculum" if (meta.get("config") or {}).get("curriculum") else "from scratch")
        found.append(Agent(name=name, path=run, track=ENV_IDS[meta["env_id"]], algo=algo,
                           label=f"{ALGO_NAMES.get(algo, algo)}, {regime}, {mode}"))
    if missing_rl:
        notes.append(f"agents skipped ({', '.join(missing_rl)}): the rl extra is not installed "
                     "(pip install 'steer-env[rl]')")
    return found, notes


def register_agents(agents: Sequence[Agent]) -> None:
    """Each agent as a named grid controller (``experiments.controllers.register_controller``)."""
    from agents.controller import controller_factory

    for a in agents:
        register_controller(a.name, controller_factory(a.path))


# --- stage 2: the grids ---------------------------------------------------------------------------
@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    with warnings.catch_warnings():
        # SB3 warns at every load of a PPO run whose batch exceeds one env's rollout
        warnings.filterwarnings("ignore", message=".*mini-batch size.*", category=UserWarning)
        yield


def _forget_signals(spec: Any, signals_dir: Path, controllers: Sequence[str]) -> None:
    """Delete the cached optimised signals this sweep uses (``force_signals``): the files each
    controller's factory names (``cache_paths``)."""
    contexts = [CellContext(spec.track, c.speed_kmh, c.freeplay_rad, c.friction_nm,
                            c.static_ratio, signals_dir) for c in spec.cells]
    for name in controllers:
        cache_paths = getattr(resolve_controller(name)[1], "cache_paths", None)
        for p in cache_paths(contexts) if cache_paths is not None else ():
            if p.is_file():
                p.unlink()


def run_track(track: str, controllers: Sequence[str], out_dir: Path, paper_dir: Path, *,
              freeplay_rad: Sequence[float], friction_nm: Sequence[float], force: bool,
              force_signals: bool, progress: bool, backend: str,
              backend_options: Mapping[str, Any] | None, command: str) -> Any:
    """``steer-env grid`` on one track into ``out_dir`` (outputs and figures written);
    returns the ``GridResult``."""
    from experiments.grid import GridSpec, run_grid, write_outputs
    from steer_env.io import dir_lock

    spec = GridSpec(track=track, freeplay_rad=tuple(freeplay_rad),
                    friction_nm=tuple(friction_nm))
    signals = out_dir / "signals"
    with dir_lock(out_dir, "--out-dir", "another sweep"):  # the sweep and its files
        if force_signals:
            _forget_signals(spec, signals, controllers)
        with _quiet():
            result = run_grid(spec, controllers, out_dir, backend=backend, progress=progress,
                              force=force, paper_dir=paper_dir, signals_dir=signals,
                              backend_options=backend_options)
        write_outputs(result, out_dir, command=command)
    return result


def _grids(out: Path, pdir: Path, tracks: Sequence[str], controllers: Sequence[str],
           agents: Sequence[str], adir: Path, freeplay_rad: Sequence[float],
           friction_nm: Sequence[float], force: bool, force_signals: bool, progress: bool,
           backend: str, backend_options: Mapping[str, Any] | None, command: str,
           begin: Callable[[str], float], walls: dict[str, float],
           log: Callable[[str], None]) -> tuple[list[Any], dict[str, Path], list[str],
                                                dict[str, str]]:
    """Stage 2 of ``run_reproduce``: (summaries, grid folders, notes, agent labels)."""
    from experiments import headline
    from experiments.grid.runner import summary

    found, notes = find_agents(list(agents), adir) if agents else ([], [])
    for n in notes:
        log(f"note: {n}")
    if found:
        register_agents(found)
    labels = {a.name: a.label for a in found}
    summaries = []
    grid_dirs: dict[str, Path] = {}
    for track in tracks:
        names = [*controllers, *(a.name for a in found if a.track == track)]
        gdir = out / "grid" / track
        t0 = begin(f"grid {track}: {len(names)} controllers x {len(freeplay_rad)} x "
                   f"{len(friction_nm)} cells -> {gdir}")
        res = run_track(track, names, gdir, pdir, freeplay_rad=freeplay_rad,
                        friction_nm=friction_nm, force=force, force_signals=force_signals,
                        progress=progress, backend=backend, backend_options=backend_options,
                        command=f"{command} (stage: steer-env grid --track {track} "
                                f"--out-dir {gdir})")
        walls[f"grid {track}"] = time.perf_counter() - t0
        log(f"  {track}: {summary(res)}")
        if res.removed_stale:
            log(f"  {track}: removed {len(res.removed_stale)} figures of controllers no longer "
                f"in the sweep: {', '.join(res.removed_stale)}")
        summaries.append(headline.summarise_track(res.rows, res.spec.as_dict()))
        grid_dirs[track] = gdir
    return summaries, grid_dirs, notes, labels


@contextlib.contextmanager
def _ray_session(options: Mapping[str, Any] | None) -> Iterator[None]:
    """Ray connected once for the whole job (``experiments.grid.ray.connect``)."""
    from experiments.grid.ray import connect

    ray, started = connect((options or {}).get("address"))
    try:
        yield
    finally:
        if started:
            ray.shutdown()


def _leaderboard(out: Path, command: str, log: Callable[[str], None]) -> list[str]:
    """``leaderboard.md`` and ``PROTOCOL.md`` from the committed scorecards of every task
    (``steer-env leaderboard`` scores them), and the leaderboard's sentences for the README;
    nothing when a task has no scorecard."""
    from experiments.leaderboard import headline_sentences, write_leaderboard
    from experiments.protocol import TASKS
    from experiments.score import load_score

    tasks = list(TASKS)
    paths = [out / "scores" / t / "score.json" for t in tasks]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        log(f"note: no leaderboard: {', '.join(missing)} missing (steer-env leaderboard)")
        return []
    write_leaderboard(out, tasks, score=False,
                      command=f"{command} (stage: steer-env leaderboard --no-score)", log=log)
    return headline_sentences([load_score(p) for p in paths])


def _frontier_spec(fdir: Path, log: Callable[[str], None]) -> dict[str, Any] | None:
    """The spec of a frontier sweep's ``grid.json`` (for the README's link), read through the
    validated reader: None when there is none, or, after a warning naming the file, when it is
    not a sound grid.json (the link is then left out; nothing else depends on it)."""
    from steer_env import records as rec

    if not (fdir / "grid.md").is_file():
        return None
    axis = rec.list_of(rec.number(0.0), min_len=1)
    data = rec.read_checked(fdir / "grid.json", lambda d: rec.check(d, {"spec": rec.record(
        {"freeplay_rad": axis, "friction_nm": axis})}), "grid.json", log,
        then="the README does not link that sweep")
    return None if data is None else data["spec"]


# --- the whole job --------------------------------------------------------------------------------
@dataclass
class ReproduceResult:
    """What ``run_reproduce`` wrote: the README and figure paths, the per-track summaries,
    the finding, notes (skipped agents) and the wall times [s] by stage."""

    readme: Path
    figure: Path
    tracks: list[Any]
    finding: Any
    notes: list[str] = field(default_factory=list)
    walls: dict[str, float] = field(default_factory=dict)


def run_reproduce(
    out: str | Path = "results",
    *,
    tracks: Sequence[str] = TRACK_NAMES,
    controllers: Sequence[str] = DEFAULT_CONTROLLERS,
    agents: Sequence[str] = REPRESENTATIVE_AGENTS,
    agents_dir: str | Path | None = None,
    freeplay_rad: Sequence[float] = FREEPLAY.paper_grid,
    friction_nm: Sequence[float] = FRICTION.paper_grid,
    paper: bool = True,
    paper_dir: str | Path | None = None,
    force: bool = False,
    force_signals: bool = False,
    progress: bool = True,
    backend: str = "local",
    backend_options: Mapping[str, Any] | None = None,
    command: str = "steer-env reproduce",
    log: Callable[[str], None] = print,
) -> ReproduceResult:
    """The main job (see the module docstring). ``out``: the results folder (``paper/``,
    ``grid/<track>/``, ``README.md``, ``headline.png``); ``agents_dir``: where the shipped run
    directories are (default ``out/agents`` if it exists, else this checkout's
    ``results/agents``); ``paper=False`` skips stage 1 and reads ``paper_dir`` (default
    ``out/paper`` if it exists, else this checkout's ``results/paper``). The results folder
    is locked for the job (a second ``reproduce`` on it is refused); SIGINT in any stage
    raises ``SweepInterrupted`` saying what is kept."""
    from steer_env.io import dir_lock, output_dir

    t_start = time.perf_counter()
    out = output_dir("--out", out)
    if not tracks:
        raise ValueError("--tracks: no tracks given")
    twice = sorted({t for t in tracks if list(tracks).count(t) > 1})
    if twice:
        raise ValueError(f"--tracks: {twice} given twice")
    if agents_dir is not None and str(agents_dir).strip() == "":
        raise ValueError("--agents-dir: the path is empty; give the folder of the run "
                         "directories")
    adir = Path(agents_dir) if agents_dir is not None else (
        out / "agents" if (out / "agents").is_dir() else AGENTS_DIR)
    with dir_lock(out, "--out", "another reproduce"):  # one job per results folder
        return _reproduce(out, adir, tracks, controllers, agents, freeplay_rad, friction_nm,
                          paper, paper_dir, force, force_signals, progress, backend,
                          backend_options, command, log, t_start)


def _reproduce(out: Path, adir: Path, tracks: Sequence[str], controllers: Sequence[str],
               agents: Sequence[str], freeplay_rad: Sequence[float],
               friction_nm: Sequence[float], paper: bool, paper_dir: str | Path | None,
               force: bool, force_signals: bool, progress: bool, backend: str,
               backend_options: Mapping[str, Any] | None, command: str,
               log: Callable[[str], None], t_start: float) -> ReproduceResult:
    """``run_reproduce``'s stages, with the results folder locked."""
    from experiments import headline, results_readme
    from experiments.errors import SweepInterrupted
    from steer_env.io import atomic_write_text
    from steer_env.provenance import current_command, provenance

    n_stages = len(tracks) + 1 + int(paper)
    stage = 0
    walls: dict[str, float] = {}

    def begin(what: str) -> float:
        nonlocal stage
        stage += 1
        log(f"[reproduce {stage}/{n_stages}] {what}")
        return time.perf_counter()

    if paper:
        t0 = begin(f"paper reproduction -> {out / 'paper'} (cached in {out / 'paper' / 'cache'})")
        pdir = out / "paper"
        try:
            reproduce_paper(pdir, force=force, progress=progress,
                            command=f"{command} (stage: steer-env reproduce-paper --out {pdir})",
                            log=lambda s: None)
        except KeyboardInterrupt:
            raise SweepInterrupted(
                f"interrupted in the paper stage: its finished parts are cached in "
                f"{pdir / 'cache'}; rerun the same command to resume ({current_command()})"
            ) from None
        walls["paper"] = time.perf_counter() - t0
    else:
        pdir = Path(paper_dir) if paper_dir is not None else (
            out / "paper" if (out / "paper" / "fig12_overtaking.json").is_file() else PAPER_DIR)
    with contextlib.ExitStack() as stack:
        if backend == "ray":  # one Ray for every track's sweep
            stack.enter_context(_ray_session(backend_options))
        summaries, grid_dirs, notes, labels = _grids(
            out, pdir, tracks, controllers, agents, adir, freeplay_rad, friction_nm, force,
            force_signals, progress, backend, backend_options, command, begin, walls, log)
    t0 = begin(f"headline -> {out / 'README.md'}")
    board = _leaderboard(out, command, log)
    fnd = headline.finding(summaries)
    short = command.split(" (")[0].split(" --")[0]
    frontiers = {t: _frontier_spec(out / "grid" / f"{t}_frontier", log) for t in grid_dirs}

    def rel(p: Path) -> str:
        return Path(os.path.relpath(p, out)).as_posix()

    links: dict[str, str] = {}
    if board:
        links["The leaderboard (every shipped method on the four splits of the protocol)"] = \
            "leaderboard.md"
        links["The benchmark protocol (splits, metrics)"] = "PROTOCOL.md"
    if (pdir / "README.md").is_file():
        links["The paper reproduction (Fig. 12, Fig. 10, speeds)"] = rel(pdir / "README.md")
    if (adir / "README.md").is_file():
        links["The shipped RL agents (training curves, 200-draw evaluations)"] = \
            rel(adir / "README.md")
    if (out / "speed" / "README.md").is_file():
        links["Speed benchmarks (kernel, envs, commands, training; python benchmarks/run_all.py)"] \
            = rel(out / "speed" / "README.md")
    for track, gdir in grid_dirs.items():
        links[f"Grid {track}: tables per controller"] = rel(gdir / "grid.md")
        links[f"Grid {track}: overview figure"] = rel(gdir / "grid_overview.png")
        fspec = frontiers[track]
        if fspec is not None:
            links[f"Grid {track}: robustness frontier (freeplay to "
                  f"{max(fspec['freeplay_rad']):g} rad, friction to "
                  f"{max(fspec['friction_nm']):g} Nm)"] = \
                rel(gdir.parent / f"{track}_frontier" / "grid.md")
    figure = results_readme.headline_figure(summaries, out / "headline.png",
                                            note=f"{short}: see README.md")
    walls["headline"] = time.perf_counter() - t0
    walls["total"] = time.perf_counter() - t_start
    text = results_readme.readme_text(summaries, fnd, links=links, figure=rel(figure),
                                      command=command, provenance=provenance(command, 0),
                                      walls=walls, labels=labels, notes=notes,
                                      leaderboard=board)
    readme = atomic_write_text(out / "README.md", text)
    log(f"wrote {readme} and {figure}")
    return ReproduceResult(readme=readme, figure=figure, tracks=summaries, finding=fnd,
                           notes=notes, walls=walls)


__all__ = [
    "REPRESENTATIVE_AGENTS",
    "Agent",
    "ReproduceResult",
    "find_agents",
    "reproduce_paper",
    "run_reproduce",
]
