"""The Nash gap (exploitability) of an MG run, by learned best responses: ``plan`` checks a job,
``run`` does it on a ``scheduling.Scheduler`` (the command: ``wildfire-spoa nashgap``).

For each agent i, freeze the others' exported policies and train candidate deviations of i on its
own MG reward (eq. 23; ``best_responses``): PPO best responses warm-started from its own policy,
from the MMDP team's (when an MMDP run is given) and from scratch, each with settings chosen for
best responses, for ``share`` of the agent's own training (the run's agent-steps over its
agents), kept at a quarter, half and all of it; the agent's unchanged policy is a candidate too.
Each candidate's gain in agent i's own discounted return from S0 is measured by Monte Carlo on a
*selection* stream (paired with the run's joint policy on the same random numbers); the best one
is chosen there, and its gain reported on a fresh *report* stream, so that choosing the largest
of several noisy gains does not bias the reported one. Example::

    wildfire-spoa nashgap --run runs/scenario1/mg/seed0 --share 0.2 --episodes 100 --out out/nashgap

Writes ``nashgap.csv`` (per state and agent, report stream), ``candidates.csv`` (every candidate's
selection gain) and ``nashgap.json`` (per agent the chosen deviation, its gain and CI; NashConv;
the verdict) into ``--out``; statistics in ``evaluation.trust.nashgap_stats``. Rerun the same
command after a kill: training resumes from the last checkpoints, finished evaluations are kept.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.run_folder import CONFIG, GAME
from wildfire import GameConfig
from wildfire.checks import check_episodes, check_int
from wildfire.files import atomic_write_json, atomic_write_text, check_writable, read_json

from ..scheduling import Scheduler, Serial, Work
from .best_responses import KINDS, OWN_START, UNCHANGED, CandidateJob, kind_hyperparams, say, train_candidate
from .nashgap_stats import LOWER_BOUND_NOTE, choose, gap_statistics, paired_gain

NASHGAP_FORMAT = "wildfire-spoa/nashgap-v2"
RESULT, TABLE = "nashgap.json", "nashgap.csv"  # in the Nash gap's folder: the summary and per-fire gains
CANDIDATES_CSV = "candidates.csv"  # every candidate's gain on the selection stream
SETTINGS_FILE = "settings.json"  # the settings it is measured with: what a resume must match
SETTINGS_KEYS = (  # what must match to resume; not "run", the folder, which may have been moved
    "format",
    "weights_sha256",
    "mmdp_weights_sha256",
    "share",
    "agents",
    "kinds",
    "episodes",
    "selection_episodes",
    "seed",
    "hyperparams",
)
SELECTION, REPORT = 0, 1  # the two Monte Carlo streams: evaluation seed 2 * seed + stream


def default_out(run: Path) -> Path:
    """An MG run's Nash-gap folder when ``--out`` is not given: where the report and the campaign read it."""
    return Path(run) / "nashgap"


def result_file(run: Path) -> Path:
    """An MG run's Nash-gap summary at the default place; it exists once the Nash gap is measured."""
    return default_out(run) / RESULT


def candidate_folders(out: Path) -> list[Path]:
    """The trained candidates' folders of a Nash gap in ``out`` (``agent{i}/<kind>``)."""
    return sorted(f for f in Path(out).glob("agent*/*") if f.is_dir() and f.name in KINDS)


def evaluation_files(out: Path) -> list[Path]:
    """Every Monte Carlo evaluation's ``eval.json`` of a Nash gap in ``out`` (both streams)."""
    from ..montecarlo.folder_names import EVAL_FILE

    return sorted(Path(out).glob(f"agent*/**/{EVAL_FILE}"))


class NashGapError(ValueError):
    """An input of the Nash gap is invalid; the one-line message says which and why."""


@dataclass
class Plan:
    """A validated Nash gap job."""

    run: Path
    config: GameConfig
    out: Path
    share: float
    budget: int  # agent-steps of agent i per trained candidate
    agents: tuple[int, ...]  # the agents measured
    kinds: tuple[str, ...]
    mmdp: Path | None
    hp: dict[str, dict[str, Any]]  # per kind
    episodes: int  # per fire, report stream
    selection_episodes: int  # per fire, selection stream
    seed: int
    workers: int
    save_freq: int
    settings: dict[str, Any]
    run_info: dict[str, Any]

    @property
    def n_agents(self) -> int:
        return self.config.n_agents

    def stream_seed(self, stream: int) -> int:
        """The Monte Carlo seed of ``SELECTION`` or ``REPORT``."""
        return 2 * self.seed + stream

    def candidates(self, agent: int) -> list[CandidateJob]:
        """Agent ``agent``'s trained candidates, one per kind."""
        starts = {kind: self.run / f"agent{agent}" for kind in OWN_START}
        starts["mmdp"] = self.mmdp / "model" if self.mmdp else None
        return [
            CandidateJob(
                agent,
                kind,
                self.hp[kind],
                self.budget,
                self.out / f"agent{agent}" / kind,
                starts.get(kind),
                self.seed * 1000 + 10 * agent + KINDS.index(kind),
                self.save_freq,
            )
            for kind in self.kinds
        ]


def _read_run(run: Path, flag: str) -> tuple[dict, GameConfig]:
    """A run folder's ``config.json`` and game; ``NashGapError`` naming ``flag`` otherwise."""
    from wildfire import config_from_dict

    where = f"{flag} = {str(run)!r} is invalid"
    if not run.is_dir():
        raise NashGapError(f"{where}: no such folder")
    for f in (CONFIG, GAME):
        if not (run / f).exists():
            raise NashGapError(f"{where}: not a run folder of agents.train (it has no {f})")
    try:
        return read_json(run / CONFIG), config_from_dict(read_json(run / GAME))
    except (OSError, ValueError) as e:
        raise NashGapError(f"{where}: {e}") from None


def _run_folder(run: Path) -> tuple[GameConfig, dict, dict]:
    """The run's game, resolved config and policy description; ``NashGapError`` if not an MG run."""
    from agents.inference.policy_format import PolicyFileError, load_policy
    from agents.learners.model_state import ModelStateError, check_state

    from ..montecarlo.policies import check_policy_spec

    where = f"--run = {str(run)!r} is invalid"
    conf, cfg = _read_run(run, "--run")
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


NETWORK_KEYS = ("policy", "policy_kwargs.net_arch", "policy_kwargs.activation_fn")


def _mmdp_folder(mmdp: Path, cfg: GameConfig, run_hp: dict) -> dict:
    """The MMDP run whose shared network starts the ``mmdp`` candidates, checked: an MMDP run of
    the same game's layout with the same network; its policy description."""
    from agents.hyperparams import get_dotted
    from agents.learners.model_state import ModelStateError, check_state

    from ..montecarlo.policies import check_policy_spec

    where = f"--mmdp = {str(mmdp)!r} is invalid"
    conf, mcfg = _read_run(mmdp, "--mmdp")
    if conf.get("setting") != "mmdp" or conf.get("sharing") != "shared":
        raise NashGapError(
            f"{where}: setting {conf.get('setting')!r}, sharing {conf.get('sharing')!r}; the mmdp candidates "
            "start from an MMDP run's shared network (setting 'mmdp', sharing 'shared')"
        )
    if (mcfg.n_agents, mcfg.obs_size) != (cfg.n_agents, cfg.obs_size):
        raise NashGapError(
            f"{where}: its game has {mcfg.n_agents} agents and observations of {mcfg.obs_size}; the MG run's "
            f"{cfg.n_agents} and {cfg.obs_size}"
        )
    mhp = conf.get("hyperparams") or {}
    for key in NETWORK_KEYS:
        if get_dotted(mhp, key) != get_dotted(run_hp, key):
            raise NashGapError(
                f"{where}: its {key} is {get_dotted(mhp, key)!r}, the MG run's {get_dotted(run_hp, key)!r}: "
                "a warm start needs the same network"
            )
    try:
        check_state(mmdp / "model")
        _, info = check_policy_spec(str(mmdp), None)
    except (ModelStateError, FileNotFoundError) as e:
        raise NashGapError(f"{where}: {e}") from None
    return info


def best_response_hyperparams(run_hp: dict[str, Any], kind: str, overrides: Sequence[str]) -> dict[str, Any]:
    """``kind``'s best-response settings (``best_responses.kind_hyperparams``) with ``-params``
    overrides, validated; a warm-started kind keeps the run's network."""
    from agents.hyperparams import HyperparamError, check_known_keys, parse_override, set_dotted, validate
    from agents.learners.algos import algo_class

    hp = kind_hyperparams(run_hp, kind)
    try:
        for item in overrides:
            key, value = parse_override(item)
            if key == "n_timesteps":
                raise NashGapError(f"-params {item} is invalid: the budget is --share")
            if key.split(".")[0] in ("policy", "policy_kwargs", "gamma"):
                raise NashGapError(
                    f"-params {item} is invalid: a best response keeps the run's network and discount"
                )
            set_dotted(hp, key, value)
        validate({**hp, "n_timesteps": 1})
        check_known_keys(hp, algo_class("ppo"))
    except HyperparamError as e:
        raise NashGapError(str(e)) from None
    return hp


def _check_share(share: float) -> float:
    if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0 < share <= 1:
        raise NashGapError(
            f"--share = {share!r} is invalid: a number in (0, 1], a share of each agent's own training"
        )
    return float(share)


def _check_kinds(kinds: Sequence[str] | None, mmdp) -> list[str]:
    """The trained kinds (none: every one that the inputs allow), checked against ``--mmdp``."""
    if kinds is None:
        kinds = [k for k in KINDS if k != "mmdp" or mmdp is not None]
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds or len(set(kinds)) != len(kinds):
        raise NashGapError(f"--kinds = {list(kinds)} is invalid: distinct names of {list(KINDS)}")
    if ("mmdp" in kinds) != (mmdp is not None):
        raise NashGapError(
            "--kinds and --mmdp disagree: the mmdp candidates need --mmdp (an MMDP run of the same game), "
            "and --mmdp is only read by them"
        )
    return list(kinds)


def _check_agents(agents: Sequence[int] | None, n_agents: int) -> list[int]:
    """The agents to measure (none: every one)."""
    agents = list(range(n_agents)) if agents is None else [int(a) for a in agents]
    if not agents or len(set(agents)) != len(agents) or not all(0 <= a < n_agents for a in agents):
        raise NashGapError(f"--agents = {agents} is invalid: distinct agent indices 0 to {n_agents - 1}")
    return agents


def _budget(run: Path, run_hp: dict, share: float, n_agents: int, rollout: int) -> int:
    """Agent-steps of agent i per candidate: ``share`` of the run's training over its agents, at
    least one rollout of the best responses."""
    try:
        trained = int(run_hp["n_timesteps"])
    except (KeyError, TypeError, ValueError):
        raise NashGapError(
            f"--run = {str(run)!r} is invalid: config.json lacks hyperparams n_timesteps"
        ) from None
    budget = max(1, round(share * trained / n_agents))
    if budget < rollout:
        raise NashGapError(
            f"--share = {share} is invalid for this run: {budget} agent-steps of agent i ({share} of "
            f"{trained} over {n_agents} agents) are less than one rollout of a best response ({rollout} = "
            f"n_envs x n_steps); give a larger share or smaller -params n_envs / n_steps"
        )
    return budget


def plan(
    run: str | Path,
    share: float,
    episodes: int,
    out: str | Path | None = None,
    seed: int = 0,
    workers: int = 1,
    kinds: Sequence[str] | None = None,
    mmdp: str | Path | None = None,
    selection_episodes: int | None = None,
    save_freq: int | None = None,
    hyperparams: Sequence[str] = (),
    agents: Sequence[int] | None = None,
) -> Plan:
    """The Nash gap of MG run ``run``: candidates of ``kinds`` (none: every kind of ``KINDS``, ``mmdp``
    only when ``mmdp``, an MMDP run of the same game, is given) trained for ``share`` of
    each agent's own training, ``episodes`` per fire on the report stream (``selection_episodes``
    on the selection one; none: as many), for ``agents`` (none: every one; fewer give a NashConv over
    those alone, a lower bound still). Every input and folder is checked before any work
    (``NashGapError`` names what is wrong, as the command's flag)."""
    check_int("--seed", seed, 0, error=NashGapError)
    check_int("--workers", workers, 1, error=NashGapError)
    check_episodes("--episodes", episodes, error=NashGapError)
    selection_episodes = episodes if selection_episodes is None else selection_episodes
    check_episodes("--selection-episodes", selection_episodes, error=NashGapError)
    share = _check_share(share)
    kinds = _check_kinds(kinds, mmdp)
    run = Path(run)
    cfg, conf, info = _run_folder(run)
    agents = _check_agents(agents, cfg.n_agents)
    run_hp = conf.get("hyperparams") or {}
    mmdp_info = None if mmdp is None else _mmdp_folder(Path(mmdp), cfg, run_hp)
    hp = {k: best_response_hyperparams(run_hp, k, hyperparams) for k in kinds}
    rollout = max(int(h["n_envs"]) * int(h["n_steps"]) for h in hp.values())
    budget = _budget(run, run_hp, share, cfg.n_agents, rollout)
    save_freq = save_freq if save_freq is not None else max(rollout, budget // 10)
    check_int("--save-freq", save_freq, 1, error=NashGapError)
    settings = {
        "format": NASHGAP_FORMAT,
        "run": str(run.resolve()),
        "weights_sha256": info["weights_sha256"],
        "mmdp": None if mmdp is None else str(Path(mmdp).resolve()),
        "mmdp_weights_sha256": None if mmdp_info is None else mmdp_info["weights_sha256"],
        "share": share,
        "budget": budget,
        "agents": agents,
        "kinds": list(kinds),
        "episodes": int(episodes),
        "selection_episodes": int(selection_episodes),
        "seed": int(seed),
        "hyperparams": hp,
    }
    out = Path(out) if out else default_out(run)
    _check_resumable(out, settings)
    try:
        check_writable(out, "--out", create=False)  # made by run, once every check has passed
    except ValueError as e:
        raise NashGapError(str(e)) from None
    return Plan(
        run,
        cfg,
        out,
        share,
        budget,
        tuple(agents),
        tuple(kinds),
        None if mmdp is None else Path(mmdp),
        hp,
        int(episodes),
        int(selection_episodes),
        int(seed),
        int(workers),
        int(save_freq),
        settings,
        info,
    )


def recorded_settings(out: Path) -> dict | None:
    """The settings that the Nash-gap folder ``out`` was measured with ({} when unreadable), or
    None when it holds none."""
    sp = Path(out) / SETTINGS_FILE
    if not sp.exists():
        return None
    try:
        return json.loads(sp.read_text())
    except ValueError:
        return {}


def _check_resumable(out: Path, settings: dict) -> None:
    """Refuse an ``out`` that holds a Nash gap of other settings."""
    old = recorded_settings(out)
    if old is not None:
        diff = [k for k in SETTINGS_KEYS if old.get(k) != settings[k]]
        if diff:
            raise NashGapError(
                f"--out = {str(out)!r} holds a Nash gap of other settings ({', '.join(diff)} differ): "
                "choose another --out or delete it"
            )


def evaluate_own(p: Plan, agent: int, spec: Path, dest: Path, stream: int, units=None):
    """Monte Carlo returns ``(S, M)`` of agent ``agent``'s own reward under the joint policy in
    ``spec`` (a policy folder) on ``stream`` (``SELECTION`` or ``REPORT``), resumably into ``dest``;
    the streams' seeds are the same for every policy. ``units``: ``run_evaluation``'s ``workers``."""
    from ..montecarlo.policies import build_policy, check_policy_spec
    from ..montecarlo.store import load_evaluation, run_evaluation

    spec = spec.resolve()  # recorded whole, so a reader finds it however --run was spelt
    _, info = check_policy_spec(str(spec), None)
    run_evaluation(
        build_policy(str(spec), p.config),
        p.config,
        dest,
        p.selection_episodes if stream == SELECTION else p.episodes,
        seed=p.stream_seed(stream),
        policy_info=info,
        workers=p.workers if units is None else units,
        reward_agent=agent,
    )
    ev = load_evaluation(dest)
    return ev.returns, ev.centers


def _candidate_name(kind: str, folder: Path) -> str:
    return f"{kind}@{int(folder.name.removeprefix('at_'))}"


def select_deviation(
    p: Plan, agent: int, deviations: list[tuple[str, Path]], units
) -> tuple[str, Path | None, list[dict]]:
    """Agent ``agent``'s chosen deviation: the candidate of largest mean gain on the selection
    stream, ``UNCHANGED`` (no folder) when none gains; and one row per candidate."""
    base = p.out / f"agent{agent}"
    before, _ = evaluate_own(p, agent, p.run, base / "selection_before", SELECTION, units)
    rows = [{"agent": agent, "candidate": UNCHANGED, "agent_steps": 0, "gain": 0.0, "se": 0.0}]
    for name, folder in deviations:
        after, _ = evaluate_own(p, agent, folder, folder / "selection", SELECTION, units)
        _, _, s = paired_gain(after - before)
        kind, steps = name.split("@")
        rows.append(
            {"agent": agent, "candidate": kind, "agent_steps": int(steps), "gain": s["gain"], "se": s["se"]}
        )
    best = choose([r["gain"] for r in rows])
    if best == 0:
        return UNCHANGED, None, rows
    return deviations[best - 1][0], deviations[best - 1][1], rows


def run(p: Plan, scheduler: Scheduler | None = None) -> dict[str, Any]:
    """Every agent's candidates (pieces of work on ``scheduler``; none: ``Serial``, one after another
    here), the choice on the selection stream and the gain on the report stream (skipping what is
    done), then the files; returns the summary that ``nashgap.json`` holds."""
    import numpy as np
    import pandas as pd

    from agents.inference.policy_format import load_policy

    backend = scheduler or Serial()
    atomic_write_json(p.out / SETTINGS_FILE, p.settings)
    frozen = load_policy(p.run)
    jobs = [j for i in p.agents for j in p.candidates(i)]
    works = [Work(f"best response {j.label}", train_candidate, (j, p.config, frozen)) for j in jobs]
    deviations: dict[int, list[tuple[str, Path]]] = {i: [] for i in p.agents}
    for w, folders in backend.map(works):
        job = w.args[0]
        deviations[job.agent] += [(_candidate_name(job.kind, f), f) for f in folders]
    units = backend.unit_runner(p.workers)
    before, after, chosen, rows, centers = [], [], [], [], None
    for i in p.agents:
        devs = sorted(deviations[i], key=lambda d: (p.kinds.index(d[0].split("@")[0]), d[1].name))
        say(
            f"agent {i}: choosing among {len(devs) + 1} candidates ({p.selection_episodes} episodes per fire)"
        )
        name, folder, mine = select_deviation(p, i, devs, units)
        rows += mine
        b, centers = evaluate_own(p, i, p.run, p.out / f"agent{i}" / "report_before", REPORT, units)
        a = (
            b
            if folder is None
            else evaluate_own(p, i, folder, p.out / f"agent{i}" / "report_after", REPORT, units)[0]
        )
        say(f"agent {i}: chose {name}; its gain on the report stream ({p.episodes} episodes per fire)")
        before.append(b)
        after.append(a)
        chosen.append(name)
    table, summary = gap_statistics(np.stack(before), np.stack(after), centers, chosen, agents=list(p.agents))
    result = {
        "format": NASHGAP_FORMAT,
        "run": str(p.run),
        "scenario": p.config.name,
        **summary,
        "share": p.share,
        "budget": p.budget,
        "kinds": list(p.kinds),
        "agents_measured": list(p.agents),
        "mmdp": None if p.mmdp is None else str(p.mmdp),
        "episodes": p.episodes,
        "selection_episodes": p.selection_episodes,
        "workers": p.workers,
        "seeds": {
            "selection": p.stream_seed(SELECTION),
            "report": p.stream_seed(REPORT),
            "best_responses": {j.label: j.seed for j in jobs},
        },
        "hyperparams": p.hp,
        "gamma": p.config.gamma,
        "confidence": 0.95,
        "lower_bound_note": LOWER_BOUND_NOTE,
    }
    atomic_write_text(p.out / CANDIDATES_CSV, pd.DataFrame(rows).to_csv(index=False, float_format="%.6f"))
    atomic_write_text(p.out / TABLE, table.to_csv(index=False, float_format="%.6f"))
    atomic_write_json(p.out / RESULT, result)
    return result
