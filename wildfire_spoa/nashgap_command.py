"""``wildfire-spoa nashgap``: the Nash gap of an MG run (``evaluation.trust.nashgap``) from the command
line, on this machine's cores or a Ray cluster (``--backend``)."""

from __future__ import annotations

import argparse
import sys

from agents.help_format import DefaultsHelpFormatter
from evaluation.trust import nashgap
from wildfire.checks import seed_arg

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
        "--timesteps", type=int, required=True, help="best-response budget, agent-steps of agent i"
    )
    ap.add_argument(
        "--episodes", type=int, required=True, help="Monte Carlo episodes per initial fire (>= 2)"
    )
    ap.add_argument(
        "--out", default=None, help="output folder (none: <run>/nashgap, where the report reads nashgap.json)"
    )
    ap.add_argument(
        "--from-scratch",
        action="store_true",
        help="train fresh networks, not warm-started from the run's agent{i} state",
    )
    ap.add_argument(
        "--seed", type=seed_arg, default=0, help="evaluation seed; best response of agent i: seed * 1000 + i"
    )
    ap.add_argument("--workers", type=int, default=1, help="processes per Monte Carlo evaluation")
    ap.add_argument(
        "-params",
        "--hyperparams",
        nargs="+",
        action="extend",
        default=[],
        metavar="KEY:VALUE",
        help="overrides of the run's hyperparameters for the best responses (as agents.train -params; "
        "a warm start keeps the run's network)",
    )
    add_backend_args(ap)
    ap.add_argument(
        "--save-freq",
        type=int,
        default=None,
        help="checkpoint every this many agent-steps (none: a tenth of --timesteps)",
    )
    return ap


def plan(args: argparse.Namespace) -> nashgap.Plan:
    """The job the flags ask for, checked before any work (``nashgap.NashGapError``)."""
    return nashgap.plan(
        args.run,
        args.timesteps,
        args.episodes,
        out=args.out,
        seed=args.seed,
        workers=args.workers,
        from_scratch=args.from_scratch,
        save_freq=args.save_freq,
        hyperparams=args.hyperparams,
    )


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status (2 for invalid input)."""
    from agents.kernels.threads import limit_threads

    args = build_parser().parse_args(argv)
    limit_threads(1)
    try:
        p = plan(args)
        check_backend_args(args)
        backend = make_backend(args)
    except (nashgap.NashGapError, JobError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    def work() -> int:
        backend.check_shared(p.out)
        res = nashgap.run(p, backend)
        for a in res["agents"]:
            rel = "" if a["relative_gain"] is None else f" ({100 * a['relative_gain']:.1f}% of |V|)"
            nashgap.say(
                f"agent {a['agent']}: V {a['v_before']:.3f} -> {a['v_after']:.3f}, gain {a['gain']:.3f} "
                f"[{a['ci_low']:.3f}, {a['ci_high']:.3f}]{rel}"
            )
        nc = res["nashconv"]
        nashgap.say(f"NashConv {nc['value']:.3f} [{nc['ci_low']:.3f}, {nc['ci_high']:.3f}]")
        nashgap.say(res["verdict"])
        nashgap.say(f"wrote {p.out / nashgap.TABLE} and {p.out / nashgap.RESULT}")
        return 0

    try:
        return guarded(work)
    finally:
        backend.close()


if __name__ == "__main__":
    sys.exit(main())
