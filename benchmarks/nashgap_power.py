"""The Nash gap's power: the share of a planted gain it recovers, and no gain invented.

A team of separate networks (``--run``, an MG run; none: a team cloned from the greedy firefighter,
``evaluation.trust.planted.cloned_team``) has agent ``--agent`` degraded to ``--temperature``s;
its original policy is then a deviation of gain G, measured on the Nash gap's report stream. The
Nash gap of each planted team, with the default candidates at ``--budget`` agent-steps of agent
i, reports a gain g: recovered = g / G (``evaluation.trust.power.planted_recovery``). Then
``--copies`` perturbed copies of the agent's own policy are chosen among on the selection stream
and the chosen one's gain reported on the report stream: its 95% CI should cover 0
(``copies_gain``). Usage::

    python benchmarks/nashgap_power.py [--temperatures 4] [--budget 600000] [--episodes 32]

Prints one JSON line per planted team and one for the copies; appends them to
``benchmarks/results.jsonl`` as one record (``--no-record``: not).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.results import add_record_options, record_lines  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", help="an MG run to plant into (none: a team cloned from the greedy firefighter)")
    ap.add_argument("--scenario", default="scenario1", help="the cloned team's scenario (without --run)")
    ap.add_argument("--agent", type=int, default=0)
    ap.add_argument("--temperatures", type=float, nargs="+", default=[4.0])
    ap.add_argument("--budget", type=int, default=600_000, help="agent-steps of agent i per candidate")
    ap.add_argument("--episodes", type=int, default=32, help="per fire, on each stream")
    ap.add_argument("--kinds", nargs="+", default=None, help="the trained candidates (none: the default)")
    ap.add_argument("--copies", type=int, default=8)
    ap.add_argument("--scale", type=float, default=0.05, help="relative weight noise of the copies")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", help="working folder (none: a temporary one)")
    add_record_options(ap, "nashgap power")
    args = ap.parse_args(argv)

    from agents.kernels.threads import limit_threads
    from evaluation.trust.planted import cloned_team
    from evaluation.trust.power import copies_gain, planted_recovery
    from wildfire import config_from_dict
    from wildfire.files import read_json

    limit_threads(1)
    out = Path(args.out or tempfile.mkdtemp(prefix="nashgap_power_"))
    if args.run:
        run = Path(args.run)
    else:
        # the recorded training length is what --share refers to: the budget is then share 1
        run = cloned_team(args.scenario, out / "team", nominal_steps=args.budget * 2)
    n_agents = config_from_dict(read_json(run / "game.json")).n_agents
    share = args.budget * n_agents / int(read_json(run / "config.json")["hyperparams"]["n_timesteps"])
    lines = []
    for t in args.temperatures:
        r = planted_recovery(
            run, out / f"t{t:g}", args.agent, t, share, args.episodes, workers=args.workers, kinds=args.kinds
        )
        lines.append({"what": f"planted temperature {t:g}, agent {args.agent}", **r.as_dict()})
        print(json.dumps(lines[-1]), flush=True)
    c = copies_gain(
        run, out / "copies", args.agent, args.copies, args.scale, args.episodes, workers=args.workers
    )
    lines.append({"what": f"{args.copies} perturbed copies (scale {args.scale:g})", **c.as_dict()})
    print(json.dumps(lines[-1]), flush=True)
    record_lines(args, lines)
    return 0


if __name__ == "__main__":
    sys.exit(main())
