"""``wildfire-spoa evaluate``: Monte Carlo evaluation (Algorithm 1) of a joint policy from every state of S0.

Examples::

    wildfire-spoa evaluate --scenario scenario1 --policy runs/scenario1/mg/seed0 --episodes 5000
    wildfire-spoa evaluate --scenario scenario1 --policy still --epsilon 2 --delta 0.05 --out ev/still
    wildfire-spoa evaluate --scenario scenario1 --policy runs/scenario1/mg/seed0 \
        --policy runs/scenario1/mg/seed1 --combine worst --episodes 1000 --out runs/scenario1/mg/worst/eval

Default ``--out``: ``<run folder>/eval`` for a run, ``runs/<scenario>/baselines/<name>/eval`` for a
baseline. Rerunning the same command on a killed run resumes it.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.kernels.threads import limit_threads
from agents.run_folder import EVAL_DIR
from wildfire import GameConfig, load_scenario
from wildfire.checks import check_episodes, check_int, seed_arg
from wildfire.files import check_writable

from .folder_names import EPISODES_FILE, VALUES_FILE
from .hoeffding import DEFAULT_SCOPE, SCOPES, hoeffding_episodes
from .policies import build_policy, check_policy_spec
from .store import baseline_eval_folder, combine_evaluations, run_evaluation


def default_out(spec: str, scenario: str, runs_root: Path = Path("runs")) -> Path:
    """Where an evaluation goes unless ``--out`` says otherwise."""
    p = Path(spec)
    if p.is_dir():
        return p / EVAL_DIR
    return baseline_eval_folder(runs_root, scenario, spec)


def parse_states(text: str | None) -> list[tuple[int, int]] | None:
    """``"7,7;1,1"`` -> [(7, 7), (1, 1)]."""
    if not text:
        return None
    try:
        return [tuple(int(v) for v in item.split(",")) for item in text.split(";") if item.strip()]
    except ValueError as e:
        raise ValueError(f"--states = {text!r} is invalid: 'x,y;x,y;...'") from e


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="wildfire-spoa evaluate", description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", help="scenario name (required for baselines; checked against run folders)")
    ap.add_argument(
        "--policy",
        action="append",
        required=True,
        help="run folder or still|random|greedy; repeat with --combine",
    )
    ap.add_argument(
        "--combine", choices=("best", "worst"), help="per state, keep the best/worst of several policies"
    )
    ap.add_argument("--episodes", type=int, help="M, episodes per state")
    ap.add_argument("--epsilon", type=float, help="Hoeffding error bound (instead of --episodes)")
    ap.add_argument("--delta", type=float, default=0.05, help="Hoeffding failure probability (default 0.05)")
    ap.add_argument(
        "--hoeffding-scope",
        choices=SCOPES,
        default=DEFAULT_SCOPE,
        help="what --epsilon bounds: d0-mean (default, the paper's: the error of the average over d0), "
        "state (each state's value), all-states (every state at once)",
    )
    ap.add_argument("--seed", type=seed_arg, default=0)
    ap.add_argument("--batch-size", type=int, default=4096, help="games stepped together (default 4096)")
    ap.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes running units in parallel (default 1; 2 uses both cores)",
    )
    ap.add_argument("--deterministic", action="store_true", help="argmax actions instead of sampled ones")
    ap.add_argument("--states", help="evaluate only these fire centers, 'x,y;x,y'")
    ap.add_argument("--out", help="evaluation folder (see the module doc for the default)")
    ap.add_argument("--quiet", action="store_true")
    return ap


@dataclass
class _Plan:
    """What ``main`` evaluates, once every flag is checked."""

    checked: list[tuple[GameConfig, dict[str, Any]]]  # (game, policy info) per --policy
    policies: list[Any]
    states: list[tuple[int, int]] | None
    episodes: int
    hoeffding: str | None  # the Hoeffding plan used, described; None for --episodes
    hoeffding_lines: list[str]
    out: Path


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    limit_threads(1)
    try:
        plan = _plan(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    say = (lambda *a: None) if args.quiet else print
    for line in plan.hoeffding_lines:
        say(line)
    say(
        f"M = {plan.episodes} episodes per state, seed {args.seed}, "
        f"{'argmax' if args.deterministic else 'sampled'} actions"
    )
    outs = []
    for k, (cfg, info) in enumerate(plan.checked):
        dest = plan.out if len(args.policy) == 1 else plan.out / "members" / f"{k}"
        say(f"evaluating {info['name']} ({info['setting']}) on {cfg.name} -> {dest}")
        try:
            _evaluate_one(args, plan, k, dest)
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        outs.append(dest)
    if len(outs) > 1:
        combine_evaluations(outs, args.combine, plan.out)
    say(f"wrote {plan.out / VALUES_FILE} and {plan.out / EPISODES_FILE}")
    return 0


def _plan(args: argparse.Namespace) -> _Plan:
    """Check every flag and resolve the evaluation; raises ``ValueError`` on the first invalid one."""
    _check_counts(args)
    checked = _check_policies(args)
    cfg0 = checked[0][0]
    states = _check_states(args.states, cfg0)
    m, hinfo, hlines = _episodes(args, cfg0, states)
    if args.combine and args.out is None:
        raise ValueError("--combine needs --out")
    out = Path(args.out) if args.out else default_out(args.policy[0], cfg0.name)
    check_writable(out, "--out", create=False)  # made by run_evaluation
    policies = [build_policy(spec, cfg) for spec, (cfg, _) in zip(args.policy, checked, strict=True)]
    return _Plan(checked, policies, states, m, hinfo, hlines, out)


def _check_counts(args: argparse.Namespace) -> None:
    """Exactly one of ``--episodes`` and ``--epsilon``, and valid integer flags."""
    if args.episodes is None and args.epsilon is None:
        raise ValueError("give --episodes M or --epsilon (with --delta) for Hoeffding's M")
    if args.episodes is not None and args.epsilon is not None:
        raise ValueError(
            f"--episodes {args.episodes} and --epsilon {args.epsilon} contradict each other: "
            "give M directly or the error bound Hoeffding's M is computed from, not both"
        )
    if args.episodes is not None:
        check_episodes("--episodes", args.episodes)
    check_int("--batch-size", args.batch_size, 1)
    check_int("--workers", args.workers, 1)
    if len(args.policy) > 1 and args.combine is None:
        raise ValueError("several --policy given: say --combine best or --combine worst")


def _check_policies(args: argparse.Namespace) -> list[tuple[GameConfig, dict[str, Any]]]:
    """``(game, info)`` per ``--policy``; they must share one scenario, and one setting to combine."""
    scenario_name = None
    if args.scenario is not None:
        scenario_name = load_scenario(args.scenario).name  # a name or a .yaml file; fails early
    checked = [check_policy_spec(p, args.scenario, scenario_name) for p in args.policy]
    settings = {info["setting"] for _, info in checked}
    if args.combine and len(settings) > 1:
        raise ValueError(
            f"--combine {args.combine} over policies of different settings {sorted(settings)}: the best "
            "or worst per state is taken within one setting (all MG runs, or all MMDP runs)"
        )
    cfgs = {c.name for c, _ in checked}
    if len(cfgs) > 1:
        raise ValueError(f"the policies were trained on different scenarios: {sorted(cfgs)}")
    return checked


def _check_states(text: str | None, cfg: GameConfig) -> list[tuple[int, int]] | None:
    """The fire centers of ``--states`` (None: all of S0); each must be in S0."""
    states = parse_states(text)
    if states is not None:
        bad = [s for s in states if s not in cfg.initial_fire_centers()]
        if bad:
            raise ValueError(f"--states: {bad} are not in S0 of {cfg.name}")
    return states


def _episodes(
    args: argparse.Namespace, cfg: GameConfig, states: list[tuple[int, int]] | None
) -> tuple[int, str | None, list[str]]:
    """M, the Hoeffding plan used (described, or None for ``--episodes``) and the lines that report it."""
    if args.episodes is not None:
        return args.episodes, None, []
    n_states = len(states or cfg.initial_fire_centers())
    plan = hoeffding_episodes(cfg, args.epsilon, args.delta, args.hoeffding_scope, n_states=n_states)
    m = plan.episodes
    check_episodes(f"M (Hoeffding's, from --epsilon {args.epsilon:g})", m)
    hinfo = plan.describe()
    hlines = [f"{hinfo} (used)"]
    for other in ("d0-mean", "state"):  # both M's: the paper's scope and per state
        if other != args.hoeffding_scope:
            alt = hoeffding_episodes(cfg, args.epsilon, args.delta, other, n_states=n_states)
            hlines.append(f"{alt.describe()} (--hoeffding-scope {other})")
    return m, hinfo, hlines


def _evaluate_one(args: argparse.Namespace, plan: _Plan, k: int, dest: Path) -> None:
    """Evaluate policy ``k`` of the plan into ``dest``."""
    cfg, info = plan.checked[k]

    def progress(i: int, n: int) -> None:
        if not args.quiet and (i == n or i % max(1, n // 10) == 0):
            print(f"  unit {i}/{n}", flush=True)

    run_evaluation(
        plan.policies[k],
        cfg,
        dest,
        plan.episodes,
        seed=args.seed,
        policy_info=info,
        batch_size=args.batch_size,
        deterministic=args.deterministic,
        centers=plan.states,
        progress=progress,
        extra_meta={"hoeffding": plan.hoeffding},
        workers=args.workers,
    )


if __name__ == "__main__":
    raise SystemExit(main())
