"""Short training runs of every reduction: artefacts, loaders, resume, callbacks, truncation."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from agents.hyperparams import resolve
from agents.inference.policy_format import load_policy
from agents.learners.model_state import read_model_state
from agents.run_folder import (
    CHECKPOINT_STATE,
    CHECKPOINTS,
    CONFIG,
    GAME,
    POLICY_META,
    POLICY_WEIGHTS,
    SUMMARY,
    TENSORBOARD,
    checkpoint_dirs,
)
from agents.train import main
from evaluation.report.figure_names import FIG4_STEM
from wildfire import BatchedWildfire, load_scenario

from helpers import train_cli

torch.set_num_threads(1)
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")


def _sb3_logits(policy, obs: np.ndarray) -> torch.Tensor:
    """SB3's normalised action logits (log-probabilities), per agent for MultiDiscrete."""
    with torch.no_grad():
        d = policy.get_distribution(torch.as_tensor(obs)).distribution
    return torch.cat([c.logits for c in d], dim=1) if isinstance(d, list) else d.logits


def _norm(logits: torch.Tensor, n_actions: int = 5) -> torch.Tensor:
    return torch.log_softmax(logits.reshape(logits.shape[0], -1, n_actions), dim=-1).reshape(logits.shape)


@pytest.mark.parametrize(
    "setting,sharing,files,folder",
    [
        ("mmdp", "shared", ["model"], "mmdp"),
        ("mg", "separate", ["agent0", "agent1"], "mg"),
        ("mmdp", "central", ["model"], "mmdp-central-ppo"),
    ],
)
def test_run_artefacts_and_weights_only_loader(tmp_path, setting, sharing, files, folder):
    train_cli(tmp_path, "--setting", setting, "--sharing", sharing, "-n", "512")
    run = tmp_path / "scenario1" / folder / "seed0"
    states = [f"{m}{ext}" for m in files for ext in (".safetensors", ".json", ".zip")]
    for f in [*states, GAME, CONFIG, SUMMARY, POLICY_META, POLICY_WEIGHTS]:
        assert (run / f).exists(), f
    assert list((run / TENSORBOARD).rglob("events.out.tfevents*"))
    assert (run / CHECKPOINTS).exists()
    assert json.loads((run / SUMMARY).read_text())["agent_steps"] >= 512
    cfg = load_scenario("scenario1", setting=setting)
    assert json.loads((run / GAME).read_text()) == json.loads(json.dumps(cfg.to_dict()))
    pol = load_policy(run)
    from agents.learners import load_trained

    models = load_trained(run).models  # rebuilt from config.json, the states loaded: nothing unpickled
    assert len(models) == len(files)
    sim = BatchedWildfire(cfg, 5, seed=3)
    for _ in range(3):
        sim.step(np.random.default_rng(0).integers(0, 5, (5, 2)))
    if sharing == "central":
        mine = pol.actors[0].logits_dense(torch.from_numpy(sim.global_state()))
        torch.testing.assert_close(
            _norm(mine), _sb3_logits(models[0].policy, sim.global_state()), rtol=1e-5, atol=1e-5
        )
    else:
        for i in range(2):
            m = models[i if sharing == "separate" else 0]
            a = pol.actors[i if sharing == "separate" else 0]
            idx = torch.from_numpy(sim.obs_indices()[:, i].astype(np.int64))
            mine = a.logits_sparse(idx, torch.from_numpy(sim.time_feature()))
            torch.testing.assert_close(
                _norm(mine), _sb3_logits(m.policy, sim.obs[:, i]), rtol=1e-5, atol=1e-5
            )
    acts = pol.act(sim, np.random.default_rng(0))
    assert acts.shape == (5, 2) and acts.min() >= 0 and acts.max() <= 4


@pytest.mark.parametrize("setting", ["mmdp", "mg"])
def test_a_checkpoint_holds_weights_updated_on_every_step_it_counts(tmp_path, setting):
    """Checkpoints are taken between PPO updates: a checkpoint's optimiser has made as many steps
    per counted timestep as the final model's (taken mid-rollout, it would lag one update behind,
    and a resume from it would never learn from that rollout)."""
    rollout = 4 * 16 * load_scenario("scenario1").n_agents  # train_cli's 4 games x n_steps 16, in agent-steps
    train_cli(tmp_path / "run", "--setting", setting, "-n", str(3 * rollout), save_freq=rollout)
    run = tmp_path / "run" / "scenario1" / setting / "seed0"
    first = "model" if setting == "mmdp" else "agent0"

    def adam_steps_per_timestep(stem) -> float:
        params, doc = read_model_state(stem)
        return params["policy.optimizer"]["state"][0]["step"].item() / doc["counters"]["num_timesteps"]

    periodic = [
        c for c in checkpoint_dirs(run) if "final" not in json.loads((c / CHECKPOINT_STATE).read_text())
    ]
    assert len(periodic) == 2  # at the second and third rollouts' start
    for c in periodic:
        assert adam_steps_per_timestep(c / first) == pytest.approx(adam_steps_per_timestep(run / first))


@pytest.mark.parametrize("setting", ["mmdp", "mg"])
def test_resume_continues_steps_and_optimiser(tmp_path, setting):
    train_cli(tmp_path, "--setting", setting, "-n", "1024")
    run = tmp_path / "scenario1" / setting / "seed0"
    first = "model" if setting == "mmdp" else "agent0"

    def steps(stem) -> tuple[int, float]:
        params, doc = read_model_state(stem)
        return doc["counters"]["num_timesteps"], params["policy.optimizer"]["state"][0]["step"].item()

    step_before, adam_before = steps(run / first)
    # refuse to overwrite
    assert (
        main(
            [
                "--scenario",
                "scenario1",
                "--setting",
                setting,
                "-f",
                str(tmp_path),
                "--n-envs",
                "4",
                "-n",
                "2048",
            ]
        )
        == 2
    )
    first_summary = json.loads((run / SUMMARY).read_text())
    train_cli(tmp_path, "--setting", setting, "-n", "2048", "--resume")
    step_after, adam_after = steps(run / first)
    # the episode statistics windows continue too (saved with the checkpoint)
    second = json.loads((run / SUMMARY).read_text())
    assert first_summary["episodes"] > 0
    assert second["episodes"] == first_summary["episodes"] + second["episodes_this_session"]
    assert step_after > step_before
    assert adam_after > adam_before
    assert json.loads((run / SUMMARY).read_text())["agent_steps"] >= 2048


def test_a_resumed_run_lists_every_training_session(tmp_path):
    """config.json is rewritten by each session; its ``sessions`` keep who trained the run before.
    A config from before sessions were listed gives its commit, with start and steps unknown."""
    from wildfire.provenance import git_commit

    train_cli(tmp_path, "--setting", "mmdp", "-n", "512")
    conf = tmp_path / "scenario1" / "mmdp" / "seed0" / CONFIG
    (first,) = json.loads(conf.read_text())["sessions"]
    assert first["from_agent_steps"] == 0 and first["git_commit"] == git_commit() and first["machine"]["cpus"]
    train_cli(tmp_path, "--setting", "mmdp", "-n", "1024", "--resume")
    old, new = json.loads(conf.read_text())["sessions"]
    assert old == first and new["from_agent_steps"] >= 512 and new["started"] >= first["started"]
    legacy = {k: v for k, v in json.loads(conf.read_text()).items() if k != "sessions"}
    conf.write_text(json.dumps(legacy | {"provenance": {"git_commit": "before", "machine": None}}))
    train_cli(tmp_path, "--setting", "mmdp", "-n", "1536", "--resume")
    got = json.loads(conf.read_text())["sessions"]
    assert [s["git_commit"] for s in got] == ["before", git_commit()]
    assert got[0]["started"] is got[0]["from_agent_steps"] is None and got[1]["from_agent_steps"] >= 1024


def test_callbacks_write_tags(tmp_path):
    train_cli(tmp_path, "--setting", "mmdp", "-n", "1536", "--eval-freq", "512")
    from tbparse import SummaryReader

    df = SummaryReader(str(tmp_path / "scenario1" / "mmdp" / "seed0" / TENSORBOARD)).scalars
    tags = set(df["tag"])
    for t in [
        "wildfire/healthy_fraction",
        "wildfire/burnt",
        "wildfire/ep_length",
        "wildfire/return_agent0",
        "wildfire/return_agent1",
        "eval/healthy_fraction",
    ]:
        assert t in tags, (t, tags)


def test_separate_learners_diverge_through_training():
    """Both learners start from the same weights (agent 0's copied into agent 1), so whatever
    differs afterwards was learned: each learner trains on its own rows (its own observations,
    actions and rewards) with its own optimiser. One minibatch per epoch (batch 64 = 4 games x
    16 steps), so learners fed the same buffer would end equal up to float rounding of the
    shuffled sum (~1e-7 of the weights), far below the criterion: the learners differ by more
    than a tenth of how far either moved."""
    from agents.learners.separate import SeparateTrainer
    from agents.learners.single import SingleTrainer

    hp = resolve("scenario1", "mg", None, ["n_envs:4", "n_steps:16", "batch_size:64", "n_epochs:1"])
    cfg = load_scenario("scenario1", setting="mg")
    tr = SeparateTrainer(cfg, hp, seed=0)
    p0, p1 = (m.policy for m in tr.models)
    assert any(not torch.equal(a, b) for a, b in zip(p0.parameters(), p1.parameters(), strict=True))
    p1.load_state_dict(p0.state_dict())
    start = [{k: v.detach().clone() for k, v in p.state_dict().items()} for p in (p0, p1)]
    for k in start[0]:
        assert torch.equal(start[0][k], start[1][k]), k
    tr.learn(256)
    assert tr.agent_steps == 256
    after = [{k: v.detach().clone() for k, v in p.state_dict().items()} for p in (p0, p1)]

    def dist(a: dict, b: dict) -> float:
        return max((a[k] - b[k]).abs().max().item() for k in a)

    moved = [dist(after[i], start[i]) for i in range(2)]
    assert min(moved) > 0, moved  # each learner trained
    for i in range(2):  # every weight tensor of each learner changed (policy and value nets, heads)
        unchanged = [k for k in start[i] if torch.equal(after[i][k], start[i][k])]
        assert not unchanged, (i, unchanged)
    apart = dist(after[0], after[1])
    assert apart > 0.1 * min(moved), (apart, moved)
    assert p0.optimizer is not p1.optimizer
    assert tr.models[0].rollout_buffer is not tr.models[1].rollout_buffer
    sh = SingleTrainer(load_scenario("scenario1", setting="mmdp"), hp, sharing="shared", seed=0)
    assert len(sh.models) == 1


@pytest.mark.parametrize("setting", ["mmdp", "mg"])
def test_target_kl_stops_epochs_on_both_paths(setting):
    """The long preset's target_kl reaches SB3's train() of the shared and the separate learners:
    with a bound no update can meet, every rollout stops after its first epoch (SB3 counts the
    epoch that broke), against n_epochs per rollout without it."""
    from agents.learners.separate import SeparateTrainer
    from agents.learners.single import SingleTrainer

    cfg = load_scenario("scenario1", setting=setting)
    base = ["n_envs:4", "n_steps:16", "batch_size:16", "n_epochs:3"]  # >= 4 minibatches per epoch
    counts = {}
    for kl in ("null", "1.0e-12"):
        hp = resolve("scenario1", setting, None, [*base, f"target_kl:{kl}"])
        tr = (
            SeparateTrainer(cfg, hp, seed=0)
            if setting == "mg"
            else SingleTrainer(cfg, hp, sharing="shared", seed=0)
        )
        tr.learn(4 * 16 * 2 * 2)  # two rollouts of 4 games x 16 steps x 2 agents
        counts[kl] = [m._n_updates for m in tr.models]
    assert counts["null"] == [3 * 2] * len(counts["null"])
    assert counts["1.0e-12"] == [1 * 2] * len(counts["1.0e-12"])


def test_sb3_version_pinned():
    from agents.learners.separate import check_sb3_version

    check_sb3_version()
    with pytest.raises(RuntimeError, match="pin stable-baselines3"):
        check_sb3_version("2.10.0")


def test_separate_truncation_is_bootstrapped():
    """At the horizon the buffer reward is r + gamma V(terminal obs); as a termination it would be r."""
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.learners.separate import SeparateTrainer

    horizon = 4
    cfg = load_scenario("scenario1", setting="mg", horizon=horizon)
    hp = resolve(
        "scenario1", "mg", None, [f"n_envs:{6}", f"n_steps:{horizon}", "batch_size:24", "n_epochs:1"]
    )
    tr = SeparateTrainer(cfg, hp, seed=0)
    seen = {}

    class Grab(BaseCallback):
        def _on_step(self):
            seen["infos"], seen["rewards"] = self.locals["infos"], self.locals["rewards"].copy()
            return True

    tr.learn(0)  # nothing
    trained = []
    for m in tr.models:
        m.train = lambda m=m: trained.append(m)  # keep the buffers as collected
    tr.learn(horizon * 6 * 2, [Grab()])
    infos, raw = seen["infos"], seen["rewards"]
    n_trunc = 0
    for i, m in enumerate(tr.models):
        buf_r = m.rollout_buffer.rewards[horizon - 1]
        for g in range(6):
            info = infos[g * 2 + i]
            if info.get("TimeLimit.truncated"):
                n_trunc += 1
                obs = torch.as_tensor(info["terminal_observation"][None])
                with torch.no_grad():
                    v = m.policy.predict_values(obs).item()
                assert abs(v) > 1e-6
                assert buf_r[g] == pytest.approx(raw[g * 2 + i] + m.gamma * v, abs=1e-5)
    assert n_trunc > 0


def test_shared_env_reports_truncation_with_terminal_obs():
    from agents.envs.fast import SharedVecEnv

    cfg = load_scenario("scenario1", setting="mmdp", horizon=3)
    env = SharedVecEnv(cfg, 8, seed=0)
    env.reset()
    for _ in range(3):
        obs, rew, dones, infos = env.step(np.zeros(16, dtype=np.int64))
    assert dones.all()
    trunc = [inf for inf in infos if inf["TimeLimit.truncated"]]
    assert trunc and all(inf["terminal_observation"][-1] == pytest.approx(1.0) for inf in trunc)
    assert obs[:, -1].max() == 0.0  # auto-reset: new episodes start at t = 0
    assert all(
        "episode" in inf and {"r", "l", "healthy_fraction", "burnt"} <= set(inf["episode"]) for inf in infos
    )


def test_fig4_plot_reads_all_seeds(tmp_path):
    from evaluation.report.learning_curves import main as plot_main

    for setting in ("mg", "mmdp"):
        for seed in ("0", "1"):
            train_cli(tmp_path, "--setting", setting, "--seed", seed, "-n", "1024")
    assert plot_main(["-f", str(tmp_path), "--out", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig" / f"{FIG4_STEM}.png").stat().st_size > 0
    import pandas as pd

    df = pd.read_csv(tmp_path / "fig" / f"{FIG4_STEM}.csv")
    assert set(df.setting) == {"mg", "mmdp"} and df.seed.nunique() == 2
    blocks = {
        json.loads((tmp_path / "scenario1" / st / "seed0" / "config.json").read_text())["block"]
        for st in ("mg", "mmdp")
    }
    assert set(df.block) == blocks and "" not in blocks  # each curve names its run's block


def test_curves_are_in_agent_steps(tmp_path):
    """SB3 counts a central learner's and separate learners' steps in game-steps; the curves put
    them on agent-steps like the shared run trained for the same -n."""
    from evaluation.report.learning_curves import read_curves

    train_cli(tmp_path, "--setting", "mmdp", "-n", "1024")
    train_cli(tmp_path, "--setting", "mmdp", "--sharing", "central", "-n", "1024")
    train_cli(tmp_path, "--setting", "mg", "-n", "1024")  # separate learners: logged at learner 0
    shared = read_curves(tmp_path, "scenario1", settings=("mmdp",))
    central = read_curves(tmp_path, "scenario1", settings=("mmdp-central-ppo",))
    separate = read_curves(tmp_path, "scenario1", settings=("mg",))
    assert not central.empty and not separate.empty
    assert central.step.max() == pytest.approx(shared.step.max(), rel=0.3)
    assert separate.step.max() == pytest.approx(shared.step.max(), rel=0.3)
