"""The parts of ``steer-env reproduce-paper`` beside the reproduction itself (issue 25), each
run only when named in ``--parts`` and each resumable (its variants' stages are cached in their
folders):

- ``ablations``: the Fig. 12 protocol of every ablation of ``experiments.paper.variants``
  (``OUT/ablations/<name>/``) and their comparison with the paper and the default
  (``OUT/ablations.md`` / ``.json``);
- ``torque``: the protocol under torque excitation on both cars (``OUT/torque/<name>/``) and
  the answer to the paper's conjecture (``OUT/torque.md`` / ``.json``);
- ``preset``: the protocol on the preset of ``experiments.paper.preset`` (``OUT/preset/<name>/``,
  with figures) beside the default (``OUT/preset.md`` / ``.json``);
- ``recommendation``: the paper's advice tested on the default car and the preset
  (``experiments.paper.recommendation``, ``OUT/recommendation.md`` / ``.json``; after
  ``preset``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from experiments.paper.ablations import run_variants, variant_dir, write_comparison
from experiments.paper.cells import MANOEUVRES
from experiments.paper.preset import PRESETS
from experiments.paper.protocol import run_fig12
from experiments.paper.recommendation import write_recommendation
from experiments.paper.report import write_fig12
from experiments.paper.torque import write_torque
from experiments.paper.variants import ABLATIONS, DEFAULT, TORQUE_VARIANTS

PARTS = ("ablations", "torque", "preset", "recommendation")


def _preset(out: Path, seed: int, progress: bool, force: bool, command: str,
            log: Callable[[str], None]) -> list[Path]:
    paths: list[Path] = []
    for v in PRESETS:
        folder = variant_dir(out, "preset", v)
        for m in MANOEUVRES:
            res = run_fig12(m, folder, seed=seed, progress=progress, force=force,
                            log=lambda s, name=v.name: log(f"{name}: {s}"), variant=v)
            paths += write_fig12(res, folder, command)
    return paths + write_comparison(out, "preset", PRESETS,
                                    "The preset beside the default reproduction", command)


def run_part(part: str, out: str | Path, *, seed: int = 0, progress: bool = False,
             force: bool = False, command: str,
             log: Callable[[str], None] = print) -> list[Path]:
    """Run one part into ``out`` (the reproduction's folder); returns the files it wrote."""
    out = Path(out)
    if part == "ablations":
        run_variants(ABLATIONS, out, "ablations", seed=seed, progress=progress, force=force,
                     command=command, log=log)
        return write_comparison(out, "ablations", ABLATIONS,
                                "Ablations: the Fig. 12 protocol, one hypothesis each",
                                command)
    if part == "torque":
        run_variants(TORQUE_VARIANTS, out, "torque", seed=seed, progress=progress, force=force,
                     command=command, log=log)
        return write_torque(out, command)
    if part == "preset":
        return _preset(out, seed, progress, force, command, log)
    if part == "recommendation":
        cars = {"default": (DEFAULT, out)}
        cars |= {v.name: (v, variant_dir(out, "preset", v)) for v in PRESETS}
        return write_recommendation(out, cars, command, log, force)
    raise ValueError(f"part = {part!r} is unknown: allowed {PARTS}")


__all__ = ["PARTS", "run_part"]
