"""``python -m agents.train``: train wildfire learners with SB3 (rl-zoo-like flags), write a run folder.

Example: ``python -m agents.train --scenario scenario1 --setting mmdp --preset quick -P``.
``-n`` counts agent-steps (games x agents x steps), for every reduction.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from .hyperparams import DEFAULT_FILE, HyperparamError, resolve, validate
from .learners.algos import ALGOS, DEFAULT_SHARING, VEC_ENVS, AlgoError, check_combination, check_policy
from .run_folder import (
    RunFolderError,
    last_checkpoint,
    prepare,
    run_dir,
    save_checkpoint,
    write_json,
)


class CLIError(ValueError):
    """A command-line value is invalid."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="agents.train", description=__doc__.splitlines()[0])
    p.add_argument(
        "--scenario", default="scenario1", help="shipped scenario name (wildfire.scenario_names())"
    )
    p.add_argument("--setting", default="mmdp", help="mg | mmdp")
    p.add_argument(
        "--sharing",
        default=None,
        help="shared | separate | central (default: separate for mg, shared for mmdp)",
    )
    p.add_argument("--algo", default="ppo", help=f"one of {', '.join(ALGOS)}")
    p.add_argument(
        "--vec-env", default="fast", help="fast | supersuit (the SuperSuit path, --sharing shared only)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "-n", "--n-timesteps", type=int, default=None, help="agent-steps to train (default: from the YAML)"
    )
    p.add_argument("--conf-file", default=str(DEFAULT_FILE), help="YAML hyperparameter file")
    p.add_argument("--preset", default=None, help="named YAML block on top of default (authors, quick)")
    p.add_argument(
        "-params",
        "--hyperparams",
        nargs="+",
        default=[],
        metavar="KEY:VALUE",
        help="overrides, value as YAML",
    )
    p.add_argument("--n-envs", type=int, default=None, help="parallel games (default: from the YAML)")
    p.add_argument(
        "--save-freq",
        type=int,
        default=100_000,
        help="checkpoint every this many agent-steps (0: only at the end)",
    )
    p.add_argument(
        "--eval-freq",
        type=int,
        default=0,
        help="evaluate over 64 games every this many agent-steps (0: never)",
    )
    p.add_argument("-tb", "--tensorboard-log", default=None, help="TensorBoard folder (default: <run>/tb)")
    p.add_argument("-f", "--log-folder", default="runs", help="root of the run folders")
    p.add_argument("--device", default="cpu", help="cpu | cuda | auto")
    p.add_argument("--threads", type=int, default=1, help="torch and BLAS threads (1 is fastest on 2 cores)")
    p.add_argument("-P", "--progress", action="store_true", help="show a progress bar")
    p.add_argument("--resume", action="store_true", help="continue the run from its last checkpoint")
    p.add_argument("--force", action="store_true", help="delete an existing run folder first")
    p.add_argument("-v", "--verbose", type=int, default=0)
    return p


def plan(args: argparse.Namespace) -> dict[str, Any]:
    """Validate every flag and resolve the run; raises with a clear message before any training."""
    from wildfire import ConfigError, load_scenario, scenario_names

    if args.scenario not in scenario_names():
        raise CLIError(f"--scenario = {args.scenario!r} is invalid: one of {sorted(scenario_names())}")
    if args.setting not in DEFAULT_SHARING:
        raise CLIError(f"--setting = {args.setting!r} is invalid: 'mg' or 'mmdp'")
    sharing = args.sharing or DEFAULT_SHARING[args.setting]
    check_combination(args.algo, sharing, args.setting)
    if args.vec_env not in VEC_ENVS:
        raise CLIError(f"--vec-env = {args.vec_env!r} is invalid: one of {list(VEC_ENVS)}")
    if args.vec_env == "supersuit" and (sharing != "shared" or args.algo == "maskable_ppo"):
        raise CLIError(
            "--vec-env supersuit is invalid here: it serves --sharing shared with ppo, trpo or recurrent_ppo"
        )
    for flag, v, lo in (("--seed", args.seed, 0), ("--save-freq", args.save_freq, 0), ("--eval-freq", args.eval_freq, 0),
                        ("--threads", args.threads, 1)):  # fmt: skip
        if v < lo:
            raise CLIError(f"{flag} = {v} is invalid: an integer >= {lo}")
    for flag, v in (("--n-timesteps", args.n_timesteps), ("--n-envs", args.n_envs)):
        if v is not None and v < 1:
            raise CLIError(f"{flag} = {v} is invalid: an integer >= 1")
    if args.device not in ("cpu", "cuda", "auto"):
        raise CLIError(f"--device = {args.device!r} is invalid: 'cpu', 'cuda' or 'auto'")
    if args.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise CLIError("--device = 'cuda' is invalid here: no CUDA device is available")
    try:
        cfg = load_scenario(args.scenario, setting=args.setting)
    except ConfigError as e:
        raise CLIError(str(e)) from None
    hp = resolve(args.scenario, args.setting, args.preset, args.hyperparams, args.conf_file)
    folder = run_dir(args.log_folder, args.scenario, args.setting, sharing, args.algo, args.seed,
                     vec_env=args.vec_env, policy=hp["policy"])  # fmt: skip
    if args.resume and (folder / "config.json").exists():
        hp = json.loads((folder / "config.json").read_text())["hyperparams"]
    if args.n_timesteps is not None:
        hp["n_timesteps"] = args.n_timesteps
    if args.n_envs is not None and not args.resume:
        hp["n_envs"] = args.n_envs
    validate(hp)
    check_policy(args.algo, sharing, hp["policy"])
    return {"config": cfg, "hp": hp, "sharing": sharing, "folder": folder}


def run(args: argparse.Namespace) -> Path:
    """Validate, prepare the folder, train (resuming if asked), save and export; returns the run folder."""
    import numpy as np
    import stable_baselines3
    import torch

    from .kernels.threads import limit_threads
    from .learners import make_trainer

    limit_threads(args.threads)
    p = plan(args)
    cfg, hp, sharing, folder = p["config"], p["hp"], p["sharing"], p["folder"]
    prepare(folder, args.resume, args.force)
    tb = args.tensorboard_log or str(folder / "tb")
    resolved = {
        "scenario": args.scenario, "setting": args.setting, "sharing": sharing, "algo": args.algo,
        "vec_env": args.vec_env, "seed": args.seed, "device": args.device, "threads": args.threads, "hyperparams": hp,
        "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__, "numpy": np.__version__},
    }  # fmt: skip
    write_json(folder / "game.json", cfg.to_dict())
    write_json(folder / "config.json", resolved)
    trainer = make_trainer(
        cfg, hp, sharing, args.algo, args.seed, args.device, tb, args.verbose, vec_env=args.vec_env
    )
    if args.resume:
        ck = last_checkpoint(folder)
        trainer.resume(ck, device=args.device)
        print(f"resuming {folder} from {ck.name} ({trainer.agent_steps} agent-steps)", file=sys.stderr)
    callbacks = _callbacks(args, trainer, folder, cfg)
    t0, episodes0 = time.time(), trainer.stats.n_episodes
    trainer.learn(hp["n_timesteps"], callbacks, progress=args.progress)
    minutes = (time.time() - t0) / 60
    save_checkpoint(folder, trainer, {"final": True, "stats": trainer.stats.state_dict()})
    trainer.save(folder)
    trainer.export(folder)
    s = trainer.stats
    summary = {
        "agent_steps": trainer.agent_steps, "train_minutes_this_session": round(minutes, 3),
        "episodes_this_session": s.n_episodes - episodes0, "episodes": s.n_episodes,
        "healthy_fraction_last100": float(np.mean(s.healthy)) if s.healthy else None,
        "return_last100": [float(np.mean(q)) if q else None for q in s.returns],
        "burnt_last100": float(np.mean(s.burnt)) if s.burnt else None,
    }  # fmt: skip
    pol = trainer.joint_policy()
    if pol is not None:
        from .learners.callbacks import evaluate_healthy

        summary["eval_64_games"] = evaluate_healthy(pol, cfg, 64, seed=12345)
    write_json(folder / "summary.json", summary)
    write_json(
        folder / "progress.json", {"agent_steps": int(trainer.agent_steps), "total": int(hp["n_timesteps"])}
    )
    return folder


def trainer_total(args, folder: Path) -> int:
    """The run's target agent-steps, from its resolved config."""
    return int(json.loads((folder / "config.json").read_text())["hyperparams"]["n_timesteps"])


def _callbacks(args, trainer, folder: Path, cfg) -> list:
    from .learners.callbacks import PeriodicCallback, evaluate_healthy

    cbs = []
    total = int(trainer_total(args, folder))

    def _progress(steps: int) -> None:
        write_json(folder / "progress.json", {"agent_steps": int(trainer.agent_steps), "total": total})

    # a small progress file for whoever watches the run from outside (the main job's progress bars)
    cbs.append(PeriodicCallback(max(1, total // 200), lambda: trainer.agent_steps, _progress))
    if args.save_freq:
        cbs.append(
            PeriodicCallback(
                args.save_freq,
                lambda: trainer.agent_steps,
                lambda s: save_checkpoint(folder, trainer, {"stats": trainer.stats.state_dict()}),
            )
        )
    if args.eval_freq:

        def _eval(steps: int) -> None:
            pol = trainer.joint_policy()
            if pol is None:
                return
            res = evaluate_healthy(pol, cfg, 64, seed=steps)
            for k, v in res.items():
                trainer.models[0].logger.record(f"eval/{k}", v)

        cbs.append(PeriodicCallback(args.eval_freq, lambda: trainer.agent_steps, _eval))
    return cbs


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status (2 for invalid input)."""
    args = build_parser().parse_args(argv)
    try:
        folder = run(args)
    except (CLIError, HyperparamError, AlgoError, RunFolderError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(folder)
    return 0


if __name__ == "__main__":
    sys.exit(main())
