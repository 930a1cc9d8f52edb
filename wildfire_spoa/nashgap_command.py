"""``wildfire-spoa nashgap``: the Nash gap of an MG run (``evaluation.trust.nashgap``) from the command
line, on this machine's cores or a Ray cluster (``--backend``)."""

from __future__ import annotations

import argparse
import sys

from agents.help_format import DefaultsHelpFormatter
from evaluation.trust import nashgap
from wildfire.checks import check_int, seed_arg

from .backends import add_backend_args, check_backend_args, make_backend
from .console import guarded
from .jobs import JobError


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="wildfire-spoa nashgap",
        description=nashgap.__doc__.split("\n\n")[0],
        formatter_class=DefaultsHelpFormatter,
    )
    ap.add_argument("--run", required=True, help="an MG run folder, runs/<scenario>/mg/seed<k>")
    ap.add_argument(
        "--share",
        type=float,
        required=True,
        help="each candidate's budget: this share of the agent's own training (the run's agent-steps over its agents)",
    )
    ap.add_argument(
        "--episodes",
        type=int,
        required=True,
        help="Monte Carlo episodes per initial fire of the report stream (>= 2)",
    )
    ap.add_argument(
        "--selection-episodes",
        type=int,
        default=None,
        help="Monte Carlo episodes per initial fire of the selection stream (none: --episodes)",
    )
    ap.add_argument(
        "--kinds",
        nargs="+",
        choices=nashgap.KINDS,
        default=None,
        help="the trained candidates (none: every kind, mmdp only with --mmdp); the unchanged policy always is one",
    )
    ap.add_argument(
        "--agents",
        nargs="+",
        type=int,
        default=None,
        help="the agents to measure (none: every one; fewer: a NashConv over those alone)",
    )
    ap.add_argument(
        "--mmdp",
        default=None,
        help="an MMDP run of the same game, whose shared network starts the mmdp candidates",
    )
    ap.add_argument(
        "--out", default=None, help="output folder (none: <run>/nashgap, where the report reads nashgap.json)"
    )
    ap.add_argument(
        "--seed",
        type=seed_arg,
        default=0,
        help="selection stream: evaluation seed 2 seed, report stream: 2 seed + 1; candidates: seed * 1000 + ...",
    )
    ap.add_argument("--workers", type=int, default=1, help="processes per Monte Carlo evaluation")
    ap.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="with --backend local: best responses trained side by side, one per core",
    )
    ap.add_argument(
        "-params",
        "--hyperparams",
        nargs="+",
        action="extend",
        default=[],
        metavar="KEY:VALUE",
        help="overrides of the best responses' settings, agents/hyperparams/best_response.yml (as agents.train "
        "-params; the run's network and discount are kept)",
    )
    add_backend_args(ap)
    ap.add_argument(
        "--save-freq",
        type=int,
        default=None,
        help="checkpoint every this many agent-steps (none: a tenth of the budget)",
    )
    return ap


def plan(args: argparse.Namespace) -> nashgap.Plan:
    """The job the flags ask for, checked before any work (``nashgap.NashGapError``)."""
    return nashgap.plan(
        args.run,
        args.share,
        args.episodes,
        out=args.out,
        seed=args.seed,
        workers=args.workers,
        kinds=args.kinds,
        mmdp=args.mmdp,
        selection_episodes=args.selection_episodes,
        save_freq=args.save_freq,
        hyperparams=args.hyperparams,
        agents=args.agents,
    )


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status (2 for invalid input)."""
    from agents.kernels.threads import limit_threads

    args = build_parser().parse_args(argv)
    limit_threads(1)
    try:
        p = plan(args)
        check_backend_args(args)
        check_int("--jobs", args.jobs, 1, why="best responses trained at a time", error=JobError)
        backend = make_backend(args, args.jobs)
    except (nashgap.NashGapError, JobError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    def work() -> int:
        backend.check_shared(p.out)
        res = nashgap.run(p, backend)
        for a in res["agents"]:
            rel = "" if a["relative_gain"] is None else f" ({100 * a['relative_gain']:.1f}% of |V|)"
            nashgap.say(
                f"agent {a['agent']}: {a['deviation']}: V {a['v_before']:.3f} -> {a['v_after']:.3f}, gain {a['gain']:.3f} "
                f"[{a['ci_low']:.3f}, {a['ci_high']:.3f}]{rel}"
            )
        nc = res["nashconv"]
        nashgap.say(f"NashConv {nc['value']:.3f} [{nc['ci_low']:.3f}, {nc['ci_high']:.3f}]")
        nashgap.say(res["verdict"])
        nashgap.say(
            f"wrote {p.out / nashgap.TABLE}, {p.out / nashgap.CANDIDATES_CSV} and {p.out / nashgap.RESULT}"
        )
        return 0

    try:
        return guarded(work)
    finally:
        backend.close()


if __name__ == "__main__":
    sys.exit(main())
