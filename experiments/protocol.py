"""The benchmark protocol, stated once: the splits every method is scored on, the outcome of an
episode, and the metrics every page (the scorecard, the leaderboard, ``results/README.md``)
uses. ``docs()`` writes this as the page ``results/PROTOCOL.md``.

Splits, per track, each a fixed list of cells (``steer_env.quantities.Cell``) played at the
track's default speed with static = kinetic friction:

- ``train``: ``TRAIN_DRAWS`` cells drawn uniformly from the training box of the ids (freeplay
  and friction over their default ranges, ``steer_env.quantities``) with the seed
  ``TRAIN_SEED`` (published: ``split_cells``);
- ``grid``: the paper's 3x3 freeplay x friction grid;
- ``held_out``: ``HELD_OUT`` cells inside the training box and off the grid;
- ``out_of_range``: the frontier grid (freeplay to 0.3 rad x friction to 30 Nm,
  ``FRONTIER_FREEPLAY`` x ``FRONTIER_FRICTION``) less its cells inside the training box.

Tasks (``TASKS``): a leaderboard section is a task, a track played through one env id:
each track's -v2 id, and ``iso3888-2-torque``, ISO 3888-2 steered by the driver's torque
(``steer_env/ISO3888-2-Torque-v2``). A task's scores use its track's splits and references,
so the torque task's score also measures what steering by torque costs against the best
open-loop steering-wheel angle.

Outcome of an episode: the paper's feasibility (no gate, cone or road edge touched, a_ymax <=
4 m/s^2: ``success``), Jw and its three terms, the clearance ``d_min_m`` (the smallest distance
of the body to a gate's edges or cones, the d of kappa_max = 1/d) and ``a_y_max_mps2``.

Metrics (``CellScore``, ``aggregate``):

- **success** rate: the fraction of a split's episodes that are feasible;
- **margin success**: feasible with a clearance of at least ``MARGIN_M`` (5 cm);
- **score** of an episode: ``Jw_ref / Jw`` (0 when infeasible), ``Jw_ref`` the best Jw any
  open-loop two-pulse signal reached on that cell (the reference table,
  ``experiments.reference``); a method may score above 1;
- aggregates over a split's cells and a method's training seeds: the interquartile mean of
  the scores with a 95 % stratified bootstrap interval (``rliable``, strata = cells; resampled
  from a fixed seed, so the same scores give the same interval), the median clearance, and
  the score's performance profile (the fraction of cell x seed runs scoring at least tau).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from steer_env.envs.registry import TORQUE_ID, env_id
from steer_env.quantities import FREEPLAY, FRICTION, Cell
from steer_env.tracks import DEFAULT_SPEED_KMH, TRACK_NAMES

SPLITS = ("train", "grid", "held_out", "out_of_range")
TRAIN_DRAWS = 16
TRAIN_SEED = 2026_12_18
# inside the training box, off the paper's grid (freeplay [rad], friction [Nm])
HELD_OUT: tuple[tuple[float, float], ...] = (
    (0.025, 2.025), (0.025, 6.075), (0.075, 2.025), (0.075, 6.075),
    (0.025, 4.05), (0.075, 4.05), (0.05, 2.025), (0.05, 6.075),
)
# the frontier of ``steer-env grid --frontier``: numbers of points from 0 to the maximum
FRONTIER_FREEPLAY = (0.3, 13)
FRONTIER_FRICTION = (30.0, 11)
MARGIN_M = 0.05
BOOTSTRAP_REPS = 2000
CONFIDENCE = 0.95
SPLIT_TEXT = {
    "train": f"{TRAIN_DRAWS} cells drawn from the training box",
    "grid": "the paper's 3x3 grid",
    "held_out": f"{len(HELD_OUT)} cells inside the box, off the grid",
    "out_of_range": "the frontier (freeplay to 0.3 rad, friction to 30 Nm) outside the box",
}


class Task(NamedTuple):
    """A leaderboard section: ``track`` played through ``env_id``."""

    name: str
    track: str
    env_id: str
    # whether the named controllers (steering-wheel angle signals, the driver) belong here
    angle_controllers: bool


TASKS: dict[str, Task] = {
    **{t: Task(t, t, env_id(t, "v2"), True) for t in TRACK_NAMES},
    "iso3888-2-torque": Task("iso3888-2-torque", "iso3888-2", TORQUE_ID, False),
}


def task(name: str) -> Task:
    if name not in TASKS:
        raise ValueError(f"task = {name!r} is unknown: allowed {list(TASKS)}")
    return TASKS[name]


def _in_box(fp: float, fr: float) -> bool:
    (f0, f1), (r0, r1) = FREEPLAY.default_range, FRICTION.default_range
    return f0 <= fp <= f1 and r0 <= fr <= r1


def split_cells(track: str, split: str) -> tuple[Cell, ...]:
    """The cells of one split on one track (see the module docstring)."""
    if track not in TRACK_NAMES:
        raise ValueError(f"track = {track!r} is unknown: allowed {list(TRACK_NAMES)}")
    speed = DEFAULT_SPEED_KMH[track]
    if split == "train":
        rng = np.random.default_rng([TRAIN_SEED, TRACK_NAMES.index(track)])
        (f0, f1), (r0, r1) = FREEPLAY.default_range, FRICTION.default_range
        u = rng.random((TRAIN_DRAWS, 2))
        pairs = [(round(f0 + (f1 - f0) * a, 4), round(r0 + (r1 - r0) * b, 3)) for a, b in u]
    elif split == "grid":
        pairs = list(itertools.product(FREEPLAY.paper_grid, FRICTION.paper_grid))
    elif split == "held_out":
        pairs = list(HELD_OUT)
    elif split == "out_of_range":
        fps = np.linspace(0.0, *FRONTIER_FREEPLAY).round(12)
        frs = np.linspace(0.0, *FRONTIER_FRICTION).round(12)
        pairs = [(float(a), float(b)) for a, b in itertools.product(fps, frs)
                 if not _in_box(a, b)]
    else:
        raise ValueError(f"split = {split!r} is unknown: allowed {list(SPLITS)}")
    return tuple(Cell(speed, 1.0, float(fp), float(fr)) for fp, fr in pairs)


def all_cells(track: str) -> tuple[Cell, ...]:
    """Every cell of every split of a track, each once (splits may share none)."""
    seen: dict[Cell, None] = {}
    for split in SPLITS:
        seen.update(dict.fromkeys(split_cells(track, split)))
    return tuple(seen)


# --- metrics -------------------------------------------------------------------------------------
def score(jw: float, success: bool, jw_ref: float) -> float:
    """The normalised score of one episode: ``jw_ref / jw``, 0 when infeasible (or when no
    open-loop signal is feasible on the cell: then nothing is scored against it)."""
    if not success or not np.isfinite(jw) or not np.isfinite(jw_ref):
        return 0.0
    return float(jw_ref / jw)


def margin_success(success: bool, d_min_m: float | None) -> bool:
    """Feasible with at least ``MARGIN_M`` of clearance."""
    return bool(success) and d_min_m is not None and d_min_m >= MARGIN_M


@dataclass(frozen=True)
class Aggregate:
    """A split's figures for one method: over its cells x training seeds (runs)."""

    split: str
    n_cells: int
    n_seeds: int
    success: float
    margin_success: float
    iqm: float
    ci_low: float
    ci_high: float
    median_d_min_m: float | None
    median_jw: float | None
    median_a_y_max_mps2: float | None

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def aggregate(split: str, scores: NDArray[np.float64], success: NDArray[np.bool_],
              margin: NDArray[np.bool_], d_min_m: Sequence[float | None],
              jw: Sequence[float], a_y_max: Sequence[float | None], seed: int = 0) -> Aggregate:
    """The aggregate of one split: ``scores`` etc. are (seeds, cells) arrays (one entry per
    training seed and cell; a seed's episodes on a cell averaged before). The interquartile
    mean of the scores and its 95 % stratified bootstrap interval come from rliable
    (``get_interval_estimates``, strata = cells); the medians of the clearance, Jw and a_ymax
    are over the feasible runs."""
    import warnings

    from rliable import library, metrics

    scores = np.asarray(scores, dtype=np.float64)
    if scores.ndim != 2 or scores.size == 0:
        raise ValueError(f"scores must be a non-empty (seeds, cells) array, got {scores.shape}")
    iqm = float(metrics.aggregate_iqm(scores))
    if scores.shape[0] > 1:
        # rliable's StratifiedBootstrap draws its resamples from NumPy's global generator
        # (np.random.choice), not from the random_state it passes on to arch: seed the global
        # one for the call, and give the caller's state back
        outer = np.random.get_state()  # noqa: NPY002 (the global one is rliable's)
        np.random.seed(seed)  # noqa: NPY002
        try:
            with warnings.catch_warnings():  # arch's notice that it prefers a Generator
                warnings.simplefilter("ignore", FutureWarning)
                _, ci = library.get_interval_estimates(
                    {"m": scores}, lambda s: np.array([metrics.aggregate_iqm(s)]),
                    reps=BOOTSTRAP_REPS, confidence_interval_size=CONFIDENCE,
                    random_state=np.random.RandomState(seed))
        finally:
            np.random.set_state(outer)  # noqa: NPY002
        lo, hi = (float(v) for v in ci["m"][:, 0])
    else:
        lo = hi = iqm  # one seed: no interval over seeds
    ok = np.asarray(success, dtype=bool).ravel()
    flat_d = [d for d, s in zip(np.ravel(np.asarray(d_min_m, dtype=object)), ok, strict=True)
              if s and d is not None]
    flat_jw = [j for j, s in zip(np.ravel(jw), ok, strict=True) if s]
    flat_ay = [a for a, s in zip(np.ravel(np.asarray(a_y_max, dtype=object)), ok, strict=True)
               if s and a is not None]
    return Aggregate(
        split=split, n_cells=scores.shape[1], n_seeds=scores.shape[0],
        success=float(ok.mean()), margin_success=float(np.asarray(margin).mean()),
        iqm=iqm, ci_low=lo, ci_high=hi,
        median_d_min_m=float(np.median(flat_d)) if flat_d else None,
        median_jw=float(np.median(flat_jw)) if flat_jw else None,
        median_a_y_max_mps2=float(np.median(flat_ay)) if flat_ay else None,
    )


def iqm_text(a: Mapping[str, Any]) -> str:
    """How every page shows an aggregate's IQM score: with its interval over seeds, or, for a
    single run (a named controller, one seed), saying there is none."""
    if a["n_seeds"] < 2:
        return f"{a['iqm']:.3f} (1 run: no interval)"
    return f"{a['iqm']:.3f} [{a['ci_low']:.3f}, {a['ci_high']:.3f}]"


def performance_profile(scores: NDArray[np.float64], taus: NDArray[np.float64]
                        ) -> NDArray[np.float64]:
    """The fraction of runs (cells x seeds) whose score is at least each tau."""
    s = np.asarray(scores, dtype=np.float64).ravel()
    return np.array([(s >= t).mean() for t in np.asarray(taus)])


def docs(tracks: Sequence[str] = TRACK_NAMES) -> str:
    """The protocol as a page (``results/PROTOCOL.md``): this module's docstring and, per
    track, how many cells each split holds."""
    head = (__doc__ or "").strip()
    lines = ["# The benchmark protocol", "", "Written by `steer-env leaderboard` from "
             "`experiments/protocol.py`, the one module every scoring command uses.", "",
             head.split("\n\n", 1)[1], "", "| track | " + " | ".join(SPLITS) + " |",
             "|---|" + "---:|" * len(SPLITS)]
    for t in tracks:
        lines.append(f"| {t} | " + " | ".join(str(len(split_cells(t, s))) for s in SPLITS)
                     + " |")
    lines += ["", f"Train draws: seed {TRAIN_SEED}; margin {100 * MARGIN_M:g} cm; bootstrap "
              f"{BOOTSTRAP_REPS} resamples for {CONFIDENCE:.0%} intervals.", "",
              "The cells of each split (freeplay [rad], friction [Nm]) at the track's "
              "default speed:", ""]
    for s in SPLITS:
        cells = split_cells(tracks[0], s) if s != "train" else None
        if cells is not None:
            lines.append(f"- {s}: " + ", ".join(f"({c.freeplay_rad:g}, {c.friction_nm:g})"
                                                 for c in cells))
    for t in tracks:
        lines.append(f"- train, {t}: " + ", ".join(
            f"({c.freeplay_rad:g}, {c.friction_nm:g})" for c in split_cells(t, "train")))
    return "\n".join(lines) + "\n"


def by_split(track: str) -> Mapping[str, tuple[Cell, ...]]:
    """{split: its cells} of a track."""
    return {s: split_cells(track, s) for s in SPLITS}


__all__ = ["BOOTSTRAP_REPS", "CONFIDENCE", "HELD_OUT", "MARGIN_M", "SPLITS", "SPLIT_TEXT",
           "TASKS", "TRAIN_DRAWS", "TRAIN_SEED", "Aggregate", "Task", "aggregate", "all_cells",
           "by_split", "docs", "iqm_text", "margin_success", "performance_profile", "score",
           "split_cells", "task"]
