"""``wildfire-spoa``: the main job, from a scenario name to an sPoA report, and the toolkit's commands.

A dispatch table: ``run`` is the main job (``main_job``), ``reproduce`` the paper's campaign, and
each other command the ``main`` of the module that ``SUBCOMMANDS`` names."""

from __future__ import annotations

import argparse
import os
import sys

# One thread per process for torch, OpenMP and BLAS (set before numpy and torch load): these
# networks are small and the job already runs one process per core; two threads per process are
# many times slower on two cores.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from agents.help_format import DefaultsHelpFormatter  # noqa: E402

from .main_job import add_run_parser, cmd_run  # noqa: E402
from .settings import load_presets  # noqa: E402

SUBCOMMANDS = {  # name: (the module whose main runs it, its help)
    "train": ("agents.train", "train learners (also python -m agents.train)"),
    "export": ("agents.checkpoint_export", "a training checkpoint's weights-only policy, to evaluate it"),
    "evaluate": ("evaluation.montecarlo.evaluate", "Monte Carlo evaluation of a policy (Algorithm 1)"),
    "spoa": ("evaluation.poa.spoa", "sPoA/ePoA/dPoA of an MG and an MMDP evaluation"),
    "epoa-by-step": ("evaluation.poa.by_step", "ePoA of an MG run at its training checkpoints"),
    "report": ("evaluation.report.build", "the report over a runs/ folder"),
    "nashgap": ("wildfire_spoa.nashgap_command", "Nash gap of an MG run, by learned best responses"),
    "states": ("evaluation.states.evaluate", "sPoA at states sampled mid-fire"),
    "timeline": ("evaluation.states.timeline", "sPoA along one episode: timeline.png and .gif"),
    "predictor": ("evaluation.predictor.command", "learned sPoA predictor: fit | predict"),
    "explore": ("evaluation.report.explorer", "the report's explorer.html page"),
    "curves": ("evaluation.report.learning_curves", "Fig. 4 learning curves from TensorBoard logs"),
}


def build_parser(presets: dict[str, dict]) -> argparse.ArgumentParser:
    """The top-level parser: ``run``, ``reproduce``, ``scenarios`` and the dispatched commands."""
    ap = argparse.ArgumentParser(
        prog="wildfire-spoa",
        description=__doc__.split("\n\n")[0],
        formatter_class=DefaultsHelpFormatter,
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_run_parser(sub, presets)
    from .campaign.reproduce import add_parser as add_reproduce

    add_reproduce(sub, presets)
    sub.add_parser("scenarios", help="list the shipped scenarios")
    for name, (_, helptext) in SUBCOMMANDS.items():
        sub.add_parser(name, help=helptext, add_help=False)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Console entry point of ``wildfire-spoa``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    presets = load_presets()
    if argv and argv[0] in SUBCOMMANDS:
        import importlib

        module = importlib.import_module(SUBCOMMANDS[argv[0]][0])
        return int(module.main(argv[1:]) or 0)
    args = build_parser(presets).parse_args(argv)
    if args.command == "scenarios":
        from wildfire import scenario_names

        print("\n".join(scenario_names()))
        return 0
    if args.command == "reproduce":
        from .campaign.reproduce import cmd_reproduce

        return cmd_reproduce(args, presets)
    return cmd_run(args, presets)


if __name__ == "__main__":
    raise SystemExit(main())
