"""The Nash gap (exploitability) of an MG run, by learned best responses: ``plan`` checks a job,
``run`` does it on a ``scheduling.Scheduler`` (the command: ``wildfire-spoa nashgap``).

For each agent i: freeze the others' exported policies, train a PPO best response of i on its own
MG reward (eq. 23), warm-started from the run's ``agent{i}`` state (``--from-scratch``: a fresh network),
for ``--timesteps`` agent-steps of agent i; then evaluate i's own discounted return by Monte
Carlo from every state of S0, before (the run's joint policy) and after (i deviating), with the
same random streams. ``--backend ray`` runs the agents' best responses side by side as Ray tasks
and the evaluations' units as tasks too (``wildfire_spoa.backends``). Example::

    wildfire-spoa nashgap --run runs/scenario1/mg/seed0 --timesteps 500000 --episodes 100 --out out/nashgap

Writes ``nashgap.csv`` (per state and agent) and ``nashgap.json`` (per agent gain, CI, relative
gain; NashConv; verdict) into ``--out``; statistics in ``evaluation.trust.nashgap_stats``. Layout of
``--out``: ``settings.json`` (what was asked; a rerun must ask the same), ``agent{i}/``
(``checkpoints/``, ``tb/``, ``best_response.safetensors`` + ``.json``, the deviation's ``policy.json`` +
``policy.safetensors`` + ``game.json``, ``done.json``), ``agent{i}/eval_before`` and
``agent{i}/eval_after`` (evaluation folders). Rerun the same command after a kill: training
resumes from its last checkpoint and finished evaluation units are kept.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.run_folder import CONFIG, GAME, TENSORBOARD
from wildfire import GameConfig
from wildfire.checks import MAX_TIMESTEPS, check_episodes, check_int
from wildfire.files import atomic_write_json, atomic_write_text, check_writable, read_json

from ..scheduling import Scheduler, Serial, Work
from .nashgap_stats import LOWER_BOUND_NOTE, gap_statistics

NASHGAP_FORMAT = "wildfire-spoa/nashgap-v1"
RESULT, TABLE = "nashgap.json", "nashgap.csv"  # in the Nash gap's folder: the summary and per-fire gains
SETTINGS_KEYS = (  # what must match to resume; not "run", the folder, which may have been moved
    "format",
    "weights_sha256",
    "timesteps",
    "episodes",
    "seed",
    "from_scratch",
    "hyperparams",
)


def default_out(run: Path) -> Path:
    """An MG run's Nash-gap folder when ``--out`` is not given: where the report and the campaign read it."""
    return Path(run) / "nashgap"


def result_file(run: Path) -> Path:
    """An MG run's Nash-gap summary at the default place; it exists once the Nash gap is measured."""
    return default_out(run) / RESULT


class NashGapError(ValueError):
    """An input of the Nash gap is invalid; the one-line message says which and why."""


@dataclass
class Plan:
    """A validated Nash gap job."""

    run: Path
    config: GameConfig
    hp: dict[str, Any]
    out: Path
    timesteps: int
    episodes: int
    seed: int
    workers: int
    from_scratch: bool
    save_freq: int
    settings: dict[str, Any]
    run_info: dict[str, Any]

    @property
    def n_agents(self) -> int:
        return self.config.n_agents


def _run_folder(run: Path) -> tuple[GameConfig, dict, dict]:
    """The run's game, resolved config and policy description; ``NashGapError`` if not an MG run."""
    from agents.inference.policy_format import PolicyFileError, load_policy
    from agents.learners.model_state import ModelStateError, check_state
    from wildfire import config_from_dict

    from ..montecarlo.policies import check_policy_spec

    where = f"--run = {str(run)!r} is invalid"
    if not run.is_dir():
        raise NashGapError(f"{where}: no such folder")
    for f in (CONFIG, GAME):
        if not (run / f).exists():
            raise NashGapError(f"{where}: not a run folder of agents.train (it has no {f})")
    try:
        conf = read_json(run / CONFIG)
        cfg = config_from_dict(read_json(run / GAME))
    except (OSError, ValueError) as e:
        raise NashGapError(f"{where}: {e}") from None
    if conf.get("setting") != "mg" or cfg.setting != "mg":
        raise NashGapError(
            f"{where}: its setting is {conf.get('setting')!r}, the Nash gap needs an MG run ('mg')"
        )
    if conf.get("sharing") != "separate" or conf.get("algo") != "ppo":
        raise NashGapError(
            f"{where}: sharing {conf.get('sharing')!r} with algo {conf.get('algo')!r}; the Nash gap needs "
            "separate PPO learners (sharing 'separate', algo 'ppo')"
        )
    for i in range(cfg.n_agents):
        try:
            check_state(run / f"agent{i}")
        except ModelStateError as e:
            raise NashGapError(f"{where}: agent {i}'s model state (was training finished?): {e}") from None
    try:
        pol = load_policy(run)
        _, info = check_policy_spec(str(run), None)
    except (PolicyFileError, FileNotFoundError) as e:
        raise NashGapError(f"{where}: {e}") from None
    if pol.kind != "separate" or pol.n_agents != cfg.n_agents:
        raise NashGapError(
            f"{where}: policy.json is a {pol.kind} policy of {pol.n_agents} agents, "
            f"expected separate with {cfg.n_agents}"
        )
    return cfg, conf, info


def best_response_hyperparams(
    run_hp: dict[str, Any], overrides: list[str], from_scratch: bool
) -> dict[str, Any]:
    """The run's resolved hyperparameters with ``-params`` overrides, validated."""
    from agents.hyperparams import HyperparamError, check_known_keys, parse_override, set_dotted, validate
    from agents.learners.algos import algo_class

    hp = copy.deepcopy(run_hp)
    try:
        for item in overrides:
            key, value = parse_override(item)
            if key == "n_timesteps":
                raise NashGapError(f"-params {item} is invalid: the budget is --timesteps")
            if key.split(".")[0] in ("policy", "policy_kwargs") and not from_scratch:
                raise NashGapError(
                    f"-params {item} is invalid with a warm start, which keeps the run's network: "
                    "add --from-scratch"
                )
            set_dotted(hp, key, value)
        if hp:
            validate(hp)
        check_known_keys(hp, algo_class("ppo"))  # the best responses are PPO learners, as the run's
    except HyperparamError as e:
        raise NashGapError(str(e)) from None
    return hp


def plan(
    run: str | Path,
    timesteps: int,
    episodes: int,
    out: str | Path | None = None,
    seed: int = 0,
    workers: int = 1,
    from_scratch: bool = False,
    save_freq: int | None = None,
    hyperparams: Sequence[str] = (),
) -> Plan:
    """The Nash gap of MG run ``run`` with best responses of ``timesteps`` agent-steps and
    ``episodes`` per fire, every input and the run folder checked before any work
    (``NashGapError`` names what is wrong, as the command's flag)."""
    check_int("--seed", seed, 0, error=NashGapError)
    check_int("--workers", workers, 1, error=NashGapError)
    check_episodes("--episodes", episodes, error=NashGapError)
    check_int("--timesteps", timesteps, 1, MAX_TIMESTEPS, error=NashGapError)
    run = Path(run)
    cfg, conf, info = _run_folder(run)
    hp = best_response_hyperparams(conf.get("hyperparams") or {}, list(hyperparams), from_scratch)
    try:
        rollout = int(hp["n_envs"]) * int(hp["n_steps"])
    except (KeyError, TypeError, ValueError):
        raise NashGapError(
            f"--run = {str(run)!r} is invalid: config.json lacks hyperparams n_envs / n_steps"
        ) from None
    if timesteps < rollout:
        raise NashGapError(
            f"--timesteps = {timesteps} is invalid: less than one rollout of the best response ({rollout} "
            f"agent-steps of agent i = n_envs {hp['n_envs']} x n_steps {hp['n_steps']}); give at least {rollout}"
        )
    hp["n_timesteps"] = int(timesteps)  # the best response's length, not the run's
    save_freq = save_freq if save_freq is not None else max(rollout, timesteps // 10)
    check_int("--save-freq", save_freq, 1, error=NashGapError)
    settings = {
        "format": NASHGAP_FORMAT,
        "run": str(run.resolve()),
        "weights_sha256": info["weights_sha256"],
        "timesteps": int(timesteps),
        "episodes": int(episodes),
        "seed": int(seed),
        "from_scratch": bool(from_scratch),
        "hyperparams": hp,
    }
    out = Path(out) if out else default_out(run)
    sp = out / "settings.json"
    if sp.exists():
        try:
            old = json.loads(sp.read_text())
        except ValueError:
            old = {}
        diff = [k for k in SETTINGS_KEYS if old.get(k) != settings[k]]
        if diff:
            raise NashGapError(
                f"--out = {str(out)!r} holds a Nash gap of other settings ({', '.join(diff)} differ): "
                "choose another --out or delete it"
            )
    try:
        check_writable(out, "--out", create=False)  # made by run, once every check has passed
    except ValueError as e:
        raise NashGapError(str(e)) from None
    return Plan(
        run,
        cfg,
        hp,
        out,
        int(timesteps),
        int(episodes),
        int(seed),
        int(workers),
        bool(from_scratch),
        int(save_freq),
        settings,
        info,
    )


def say(msg: str) -> None:
    print(f"[nashgap] {msg}", flush=True)


def train_best_response(p: Plan, agent: int, frozen) -> Path:
    """Agent ``agent``'s best response, resumably: the folder holding the deviation's policy files."""
    from agents.learners.best_response import BestResponseTrainer
    from agents.learners.callbacks import PeriodicCallback
    from agents.run_folder import last_checkpoint, save_checkpoint

    folder = p.out / f"agent{agent}"
    if (folder / "done.json").exists():
        say(f"agent {agent}: best response done, skipped ({folder})")
        return folder
    ck = last_checkpoint(folder)
    warm = None if (p.from_scratch or ck is not None) else p.run / f"agent{agent}"
    trainer = BestResponseTrainer(
        p.config,
        p.hp,
        frozen,
        agent,
        seed=p.seed * 1000 + agent,
        warm_start=warm,
        tensorboard_log=str(folder / TENSORBOARD),
    )
    if ck is not None:
        trainer.resume(ck)
        say(f"agent {agent}: resuming the best response from {ck.name} ({trainer.agent_steps} agent-steps)")
    else:
        start = "a fresh network" if p.from_scratch else f"{warm.name}"
        say(f"agent {agent}: best response from {start}, {p.timesteps} agent-steps")

    def checkpoint(_steps: int = 0, final: bool = False) -> None:
        save_checkpoint(
            folder, trainer, {"stats": trainer.stats.state_dict(), **({"final": True} if final else {})}
        )

    t0 = time.time()
    trainer.learn(p.timesteps, [PeriodicCallback(p.save_freq, lambda: trainer.agent_steps, checkpoint, True)])
    checkpoint(final=True)
    trainer.save(folder)
    trainer.export(folder)
    atomic_write_json(folder / GAME, p.config.to_dict())
    s = trainer.stats
    atomic_write_json(
        folder / "done.json",
        {
            "agent": agent,
            "agent_steps": trainer.agent_steps,
            "minutes_this_session": round((time.time() - t0) / 60, 3),
            "return_last100": float(sum(s.returns[0]) / len(s.returns[0])) if s.returns[0] else None,
        },
    )
    return folder


def evaluate_own(p: Plan, agent: int, spec: Path, dest: Path, units=None):
    """Monte Carlo returns ``(S, M)`` of agent ``agent``'s own reward under the joint policy in
    ``spec`` (a policy folder), resumably into ``dest``; the seed is the same for every policy.
    ``units``: ``run_evaluation``'s ``workers`` (none: ``p.workers`` processes)."""
    from ..montecarlo.policies import build_policy, check_policy_spec
    from ..montecarlo.store import load_evaluation, run_evaluation

    spec = spec.resolve()  # recorded whole, so a reader finds it however --run was spelt
    _, info = check_policy_spec(str(spec), None)
    run_evaluation(
        build_policy(str(spec), p.config),
        p.config,
        dest,
        p.episodes,
        seed=p.seed,
        policy_info=info,
        workers=p.workers if units is None else units,
        reward_agent=agent,
    )
    ev = load_evaluation(dest)
    return ev.returns, ev.centers


def run(p: Plan, scheduler: Scheduler | None = None) -> dict[str, Any]:
    """Every agent's best response (pieces of work on ``scheduler``; none: ``Serial``, one after
    another here) and evaluations (skipping what is done), then the files; returns the summary
    that ``nashgap.json`` holds."""
    import numpy as np

    from agents.inference.policy_format import load_policy

    backend = scheduler or Serial()
    atomic_write_json(p.out / "settings.json", p.settings)
    frozen = load_policy(p.run)
    works = [
        Work(f"best response of agent {i}", train_best_response, (p, i, frozen)) for i in range(p.n_agents)
    ]
    folders = {w.args[1]: folder for w, folder in backend.map(works)}
    units = backend.unit_runner(p.workers)
    before, after, centers, steps = [], [], None, []
    for i in range(p.n_agents):
        folder = folders[i]
        steps.append(int(json.loads((folder / "done.json").read_text())["agent_steps"]))
        say(f"agent {i}: evaluating its own return before and after ({p.episodes} episodes per fire)")
        b, centers = evaluate_own(p, i, p.run, folder / "eval_before", units)
        a, _ = evaluate_own(p, i, folder, folder / "eval_after", units)
        before.append(b)
        after.append(a)
    table, summary = gap_statistics(np.stack(before), np.stack(after), centers)
    result = {
        "format": NASHGAP_FORMAT,
        "run": str(p.run),
        "scenario": p.config.name,
        **summary,
        "budget": p.timesteps,
        "agent_steps_trained": steps,
        "episodes": p.episodes,
        "workers": p.workers,
        "seeds": {"evaluation": p.seed, "best_response": [p.seed * 1000 + i for i in range(p.n_agents)]},
        "from_scratch": p.from_scratch,
        "hyperparams": p.hp,
        "gamma": p.config.gamma,
        "confidence": 0.95,
        "lower_bound_note": LOWER_BOUND_NOTE,
    }
    atomic_write_text(p.out / TABLE, table.to_csv(index=False, float_format="%.6f"))
    atomic_write_json(p.out / RESULT, result)
    return result
