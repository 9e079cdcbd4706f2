"""``steer-env reproduce-paper``: the paper's Fig. 12 protocol, Fig. 10 and the speed check."""

from __future__ import annotations

import argparse
import shlex
import sys

PARTS = ("fig12", "fig10", "speeds")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce-paper",
        aliases=["reproduce"],
        help="Fig. 12 sensitivity tables (9 optimal signals x 9 models), Fig. 10, speeds",
        description="For avoiding (ISO 3888-2) and overtaking: optimise the two-pulse signal on "
        "each of the 9 models of the grid freeplay {0, 0.05, 0.10} rad x friction {0, 4.05, "
        "8.10} Nm, apply each optimum to all 9 models and write Fig. 12's tables (markdown, "
        "CSV), the nine signals (Fig. 11 style) and paths; Fig. 10 (optimal amplitude and "
        "frequency against corridor length and speed, overtaking); the speed check of the "
        "avoiding manoeuvre; and a README setting the pattern beside the paper's. Resumable: "
        "finished stages are cached under OUT/cache and reused when the settings match.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", default="results/paper", help="output directory")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--parts", nargs="+", default=list(PARTS), choices=PARTS)
    p.add_argument("--manoeuvres", nargs="+", default=["avoiding", "overtaking"],
                   choices=["avoiding", "overtaking"])
    p.add_argument("--force", action="store_true", help="ignore the cache and recompute")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from baselines import paper
    from steer_env.io import atomic_write_text

    command = "steer-env " + shlex.join(sys.argv[1:]) if sys.argv[1:2] == ["reproduce-paper"] \
        else "steer-env reproduce-paper (called from Python)"
    out = Path(args.out)
    progress = not args.no_progress
    walls: dict[str, float] = {}
    fig12 = {}
    t0 = time.perf_counter()
    if "fig12" in args.parts:
        for m in args.manoeuvres:
            res = paper.run_fig12(m, out, seed=args.seed, progress=progress, force=args.force)
            for path in paper.write_fig12(res, out, command):
                print(f"wrote {path}")
            fig12[m] = res
            walls[f"fig12_{m}"] = res.wall_s
        walls["fig12"] = time.perf_counter() - t0
    fig10 = None
    if "fig10" in args.parts:
        fig10, walls["fig10"] = paper.run_fig10(out, seed=args.seed, progress=progress,
                                                force=args.force)
        for path in paper.write_fig10(fig10, out, command, args.seed):
            print(f"wrote {path}")
    speeds = None
    if "speeds" in args.parts:
        speeds, walls["speeds"] = paper.run_speed_check(out, seed=args.seed, progress=progress,
                                                        force=args.force)
        print(f"wrote {paper.write_speed_check(speeds, out, command, args.seed)}")
    if set(fig12) == set(paper.MANOEUVRES) and fig10 is not None and speeds is not None:
        text = paper.readme_text(fig12, fig10, speeds, walls, command, args.seed,
                                 paper.compute_walls(out))
        print(f"wrote {atomic_write_text(out / 'README.md', text)}")
    else:
        print("README.md not written: it needs all parts and both manoeuvres")
    print("wall times [s]: " + ", ".join(f"{k} {v:.1f}" for k, v in walls.items()))
    return 0
