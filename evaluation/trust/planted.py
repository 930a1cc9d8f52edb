"""Deviations of known gain, to measure the Nash gap's power: a trained MG team with one agent
degraded, whose original policy is then a deviation with a gain Monte Carlo can measure; and
copies of an agent's own policy, deviations whose true gain is about 0.

``plant_temperature`` divides agent i's action logits (its actor's last layer) by a temperature,
in its model state (what a fine-tuning best response starts from) and its exported policy. The
original team is the planted one with agent i restored, so ``planted_gain`` is V_i(original) -
V_i(planted), both of agent i's own return on the same random streams.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from agents.inference.policy_format import POLICY_META, POLICY_WEIGHTS
from agents.run_folder import CONFIG, GAME
from wildfire.files import atomic_write_json

PLANTED = "planted.json"  # in a planted run: what was changed


def _copy_run(run: Path, out: Path, n_agents: int) -> None:
    """The files of ``run`` that a Nash gap reads: its settings, game, model states and policy."""
    out.mkdir(parents=True, exist_ok=True)
    names = [CONFIG, GAME, POLICY_META, POLICY_WEIGHTS]
    names += [f"agent{i}.{ext}" for i in range(n_agents) for ext in ("safetensors", "json")]
    for name in names:
        shutil.copy2(run / name, out / name)


def plant_temperature(run: Path, agent: int, temperature: float, out: Path) -> Path:
    """A copy of MG run ``run`` in ``out`` with agent ``agent`` acting at ``temperature`` (> 1: closer
    to uniform); ``out`` is a run folder that ``nashgap.plan`` accepts."""
    import torch

    from agents.learners import load_trained

    if not temperature > 0:
        raise ValueError(f"temperature = {temperature!r} is invalid: a number > 0")
    run, out = Path(run), Path(out)
    trainer = load_trained(run)
    n = trainer.config.n_agents
    if not 0 <= agent < n:
        raise ValueError(f"agent = {agent!r} is invalid: 0 to {n - 1}")
    _copy_run(run, out, n)
    net = trainer.models[agent].policy.action_net
    with torch.no_grad():
        net.weight.div_(temperature)
        net.bias.div_(temperature)
    trainer.save(out)
    trainer.export(out)
    atomic_write_json(out / PLANTED, {"from": str(run.resolve()), "agent": agent, "temperature": temperature})
    return out


def perturbed_copies(run: Path, agent: int, k: int, scale: float, out: Path, seed: int = 0) -> list[Path]:
    """``k`` deviations of agent ``agent`` that are its own policy with every actor weight w
    replaced by ``w (1 + scale e)``, ``e`` standard normal: policies of about its own value, as a
    check that choosing among candidates invents no gain. Their policy folders under ``out``."""
    import torch

    from agents.inference.export import save_joint_policy
    from agents.inference.mlp import MLPActor, MLPJointPolicy
    from agents.inference.policy_format import load_policy
    from wildfire import config_from_dict
    from wildfire.files import read_json

    run, out = Path(run), Path(out)
    cfg = config_from_dict(read_json(run / GAME))
    joint = load_policy(run)
    rng = np.random.default_rng(seed)
    folders = []
    for c in range(k):
        own = joint.actors[agent]
        layers = [
            (w * (1 + scale * torch.from_numpy(rng.standard_normal(w.shape)).float()), b)
            for w, b in own.layers
        ]
        actors = list(joint.actors)
        actors[agent] = MLPActor(layers, joint.meta["activation"], own.extractor)
        dest = out / f"copy{c}"
        save_joint_policy(dest, MLPJointPolicy(dict(joint.meta), actors), cfg)
        atomic_write_json(dest / GAME, cfg.to_dict())
        folders.append(dest)
    return folders


def cloned_team(
    scenario: str, runs: Path, nominal_steps: int, games: int = 256, epochs: int = 20, seed: int = 0
) -> Path:
    """An MG run folder of ``scenario`` whose separate networks are each a behaviour clone of the
    greedy firefighter (``agents.learners.warm_start``): a team with skill to lose, in seconds,
    for power checks. ``nominal_steps``: the training length recorded, which ``--share`` refers to."""
    from agents import train as agents_train
    from agents.learners import load_trained
    from agents.learners.warm_start import warm_start

    folder = Path(runs) / scenario / "mg" / f"seed{seed}"
    argv = ["--scenario", scenario, "--setting", "mg", "--block", "quick", "--seed", str(seed)]
    argv += [
        "-n",
        "256",
        "--n-envs",
        "2",
        "--save-freq",
        "0",
        "-f",
        str(runs),
        "-params",
        "n_steps:64",
        "batch_size:128",
    ]
    if agents_train.main(argv) != 0:
        raise RuntimeError(f"agents.train {' '.join(argv)} failed")
    trainer = load_trained(folder)
    spec = {
        "expert": "greedy",
        "games": games,
        "rounds": 1,
        "epochs": epochs,
        "batch_size": 1024,
        "learning_rate": 1e-3,
    }
    lines = warm_start(trainer, spec, float(trainer.hp["gamma"]), float(trainer.hp.get("vf_coef", 0.5)), seed)
    trainer.save(folder)
    trainer.export(folder)
    conf = json.loads((folder / CONFIG).read_text())
    conf["hyperparams"]["n_timesteps"] = int(nominal_steps)
    conf["cloned"] = {"expert": "greedy", **spec, "rounds_stats": lines}
    atomic_write_json(folder / CONFIG, conf)
    return folder
