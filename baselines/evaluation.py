"""Scoring steering signals: batches of them simulated at once, their outcomes ranked.

What the optimisers (``baselines.optimise``, ``baselines.robust``) and the paper's protocol
score candidates by.

- ``evaluate``: signals sampled every ``signal_dt`` [s] on many runs in one kernel call, each
  row's Jw, terms, feasibility, failure, miss and a_ymax (``Evaluation``);
- ``rank_value``: Jw when feasible, else ``MISS_OFFSET * (1 + miss)`` with ``miss`` the
  kernel's continuous violation (integral of boundary penetration [m s] + integral of the a_y
  excess [m/s], the run simulated on after a breach) plus ``1 - progress`` for a run that ended
  early, so every infeasible candidate ranks behind every feasible one;
- ``simulate_signal``: one signal through ``steer_env.simulate_batch``, recorded, which
  reproduces the batch's Jw exactly (``same_jw``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from baselines.sinusoid import SignalBounds, TwoPulseFamily
from steer_env.batch import KernelBatch, RunSpec, control_segments
from steer_env.params import CriterionParams, SteeringParams, VehicleParams
from steer_env.simulate import SimResult, make_run_spec, simulate_batch
from steer_env.tracks import Track

# Infeasible candidates rank as MISS_OFFSET * (1 + miss): behind any feasible Jw below this.
MISS_OFFSET = 1e6


def rank_value(jw: Any, feasible: Any, miss: Any) -> NDArray[np.float64]:
    """The ranking value of results (what CMA-ES minimises): Jw if feasible (capped at half
    ``MISS_OFFSET``, so that it stays ahead), else ``MISS_OFFSET * (1 + miss)``."""
    return np.where(feasible, np.minimum(jw, 0.5 * MISS_OFFSET), MISS_OFFSET * (1.0 + miss))


def same_jw(a: float, b: float) -> bool:
    """Two Jw values agree: equal, or both infinite (infeasible)."""
    return a == b or (math.isinf(a) and math.isinf(b))


class SignalFamily(Protocol):
    """What the optimiser needs of a signal family (see ``baselines.sinusoid``)."""

    dim: int
    names: tuple[str, ...]

    def decode(self, u: Any) -> NDArray[np.float64]: ...

    def samples(self, x: Any, t: Any) -> NDArray[np.float64]: ...

    def signal(self, x: Any) -> Callable[[Any], Any]: ...

    def describe(self, x: Any) -> dict[str, float]: ...



# the steering fields that the paper's grid varies (always in ``model_dict``)
_GRID_STEERING = ("freeplay_rad", "friction_nm", "friction_static_nm")


def model_dict(spec: RunSpec) -> dict[str, Any]:
    """The parts of a run that the paper's grid varies, plus the track and speed; and every
    vehicle field when the car is not the default one, each other steering or criterion field
    that differs from its default, the excitation and the steering lock when not the
    default angle excitation (so checkpoints keyed by this tell the models apart while the
    default model's keys stay as they were)."""
    out: dict[str, Any] = {
        "track": None if spec.track is None else spec.track.name,
        "speed_kmh": spec.speed_kmh,
        "freeplay_rad": spec.steering.freeplay_rad,
        "friction_nm": spec.steering.friction_nm,
        "friction_static_nm": spec.steering.friction_static_nm,
        "a_y_limit_mps2": spec.criterion.a_y_limit_mps2,
    }
    if spec.vehicle != VehicleParams():
        out["vehicle"] = dataclasses.asdict(spec.vehicle)
    default_steering = SteeringParams()
    for f in dataclasses.fields(SteeringParams):
        value = getattr(spec.steering, f.name)
        if f.name not in _GRID_STEERING and value != getattr(default_steering, f.name):
            out[f"steering.{f.name}"] = value
    default_criterion = CriterionParams()
    for f in dataclasses.fields(CriterionParams):
        value = getattr(spec.criterion, f.name)
        if f.name != "a_y_limit_mps2" and value != getattr(default_criterion, f.name):
            out[f"criterion.{f.name}"] = value
    if spec.excitation != "angle":
        out["excitation"] = spec.excitation
        out["psi_max_rad"] = spec.psi_max_rad
    return out


def make_spec(
    track: str | Track = "iso3888-2",
    speed_kmh: float | None = None,
    steering: SteeringParams | None = None,
    vehicle: VehicleParams | None = None,
    criterion: CriterionParams | None = None,
) -> RunSpec:
    """A RunSpec on a track (``speed_kmh=None``: the track's default speed)."""
    return make_run_spec(track, speed_kmh, steering, vehicle, criterion)


def default_family(spec: RunSpec) -> TwoPulseFamily:
    """The two-pulse family with bounds from the run (``SignalBounds.for_spec``)."""
    return TwoPulseFamily(SignalBounds.for_spec(spec))



def sample_rows(family: SignalFamily, x: NDArray[np.float64], n_seg: int,
                signal_dt: float) -> NDArray[np.float64]:
    """Samples (B, n_seg + 1) of parameter rows x (B, dim) at t = k * signal_dt."""
    return family.samples(x, np.arange(n_seg + 1) * signal_dt)


@dataclass(frozen=True)
class Evaluation:
    """Per-row outcome of a batch: arrays of shape (B,)."""

    jw: NDArray[np.float64]
    terms: NDArray[np.float64]  # (B, 3): steering, precision, comfort
    feasible: NDArray[np.bool_]
    failure: list[str | None]
    miss: NDArray[np.float64]
    a_y_max: NDArray[np.float64]

    @property
    def rank_value(self) -> NDArray[np.float64]:
        """What CMA-ES minimises (``rank_value``), per row."""
        return rank_value(self.jw, self.feasible, self.miss)


def batch_evaluation(batch: KernelBatch, rows: NDArray[np.int64] | slice) -> Evaluation:
    feasible = batch.feasible[rows]
    miss = (batch.penetration_ms[rows] + batch.a_y_excess_mps[rows]
            + (1.0 - batch.progress[rows]))
    miss = np.where(feasible, 0.0, np.maximum(miss, 1e-12))
    return Evaluation(
        jw=batch.jw()[rows],
        terms=batch.terms()[rows],
        feasible=feasible,
        failure=list(np.array(batch.failures(), dtype=object)[rows]),
        miss=miss,
        a_y_max=batch.a_y_max[rows],
    )


def evaluate(
    signals: NDArray[np.float64],
    specs: Sequence[RunSpec],
    signal_dt: float = 0.01,
    dt: float = 1e-3,
) -> Evaluation:
    """Run sampled signals (B, N) (every ``signal_dt``, from t = 0) on specs (B runs) at once."""
    specs = list(specs)
    sig = np.atleast_2d(np.asarray(signals, dtype=np.float64))
    if sig.shape[0] != len(specs):
        raise ValueError(f"{sig.shape[0]} signals for {len(specs)} specs")
    n_seg = control_segments(specs, signal_dt)
    if sig.shape[1] < n_seg + 1:  # hold the last value, as simulate does
        pad = np.repeat(sig[:, -1:], n_seg + 1 - sig.shape[1], axis=1)
        sig = np.concatenate([sig, pad], axis=1)
    psi0, u = control_inputs(sig, specs, n_seg)
    batch = KernelBatch(specs, dt=dt)
    batch.reset(psi0_rad=psi0)
    batch.step(u, round(signal_dt / dt))
    return batch_evaluation(batch, slice(None))


def control_inputs(samples: NDArray[np.float64], specs: Sequence[RunSpec], n_seg: int
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The kernel's inputs of signals sampled at t = k * signal_dt, k = 0..n_seg (B, n_seg + 1),
    as ``steer_env.simulate_batch`` makes them: in angle excitation the initial psi and the
    angle at each control segment's end, in torque excitation psi0 = 0 and the torque at each
    segment's start (held over it). Returns (psi0 (B,), u (B, n_seg))."""
    torque = np.array([s.excitation == "torque" for s in specs])
    psi0 = np.where(torque, 0.0, samples[:, 0])
    u = np.where(torque[:, None], samples[:, :n_seg], samples[:, 1:n_seg + 1])
    return psi0, u



def simulate_signal(signal: Callable[[Any], Any], spec: RunSpec, signal_dt: float = 0.01,
                    dt: float = 1e-3) -> SimResult:
    """``steer_env.simulate_batch`` of one signal on a RunSpec (its track, speed, car,
    criterion, excitation and steering lock), recorded."""
    assert spec.track is not None
    return simulate_batch([signal], [spec], dt=dt, signal_dt=signal_dt, record=True).run(0)



__all__ = [
    "MISS_OFFSET",
    "Evaluation",
    "SignalFamily",
    "batch_evaluation",
    "control_inputs",
    "default_family",
    "evaluate",
    "make_spec",
    "model_dict",
    "rank_value",
    "same_jw",
    "sample_rows",
    "simulate_signal",
]
