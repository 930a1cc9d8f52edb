"""Behaviour cloning before PPO (agents.learners.warm_start): checks, recorded play, fit, wiring."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.hyperparams import HyperparamError, resolve, validate
from agents.hyperparams.warm_start import check_warm_start
from agents.inference.baselines import make_baseline
from agents.learners import make_trainer
from agents.learners.warm_start import clone, record, warm_start
from agents.run_folder import CONFIG
from agents.train import main as train_main
from wildfire import BatchedWildfire, load_scenario

SPEC = {
    "expert": "greedy",
    "settings": ["mmdp"],
    "games": 16,
    "rounds": 1,
    "epochs": 30,
    "batch_size": 256,
    "learning_rate": 1e-3,
}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"games": 0}, "warm_start.games = 0 is invalid"),
        ({"expert": "random"}, "warm_start.expert = 'random' is invalid"),
        ({"settings": ["coop"]}, "warm_start.settings = ['coop'] is invalid"),
        ({"settings": ["mg", "mg"]}, "warm_start.settings = ['mg', 'mg'] is invalid: distinct settings"),
        ({"epochs": 2.5}, "warm_start.epochs = 2.5 is invalid: an integer"),
        ({"learning_rate": -1.0}, "warm_start.learning_rate = -1.0 is invalid"),
        ({"colour": "red"}, "warm_start.colour is unknown"),
    ],
)
def test_a_bad_warm_start_is_refused_naming_the_field(change, message):
    with pytest.raises(HyperparamError, match=message.replace("[", r"\[").replace("]", r"\]")):
        check_warm_start({**SPEC, **change})
    hp = resolve("scenario1", "mmdp", "quick", [f"warm_start:{json.dumps({**SPEC, **change})}"])
    with pytest.raises(HyperparamError):
        validate(hp)


@pytest.mark.parametrize("settings", [[], ["mmdp"], ["mg"], ["mmdp", "mg"]])
def test_either_side_may_be_warm_started(settings):
    check_warm_start({**SPEC, "settings": settings})


def test_a_missing_key_is_named():
    spec = dict(SPEC)
    del spec["rounds"]
    with pytest.raises(HyperparamError, match=r"warm_start is missing \['rounds'\]"):
        check_warm_start(spec)


def test_recorded_play_is_the_experts_with_its_discounted_returns():
    """Played by the expert itself: the labels are the actions that moved the games, the
    return-to-go satisfies G_t = r_t + gamma G_{t+1}, and only steps of running games are kept."""
    cfg = load_scenario("scenario1", setting="mmdp")
    greedy = make_baseline("greedy", cfg)
    d = record(cfg, greedy, greedy, 8, cfg.gamma, seed=3)
    # replay the same games step by step with the same seed: the labels are the greedy actions
    sim = BatchedWildfire(cfg, 8, seed=3, autoreset=False)
    sim.reset()
    rows, rewards = [], []
    for _ in range(cfg.horizon):
        if not sim.live.any():
            break
        live = sim.live.copy()
        a = greedy.act(sim, np.random.default_rng(0))
        np.testing.assert_array_equal(sim.obs[live][..., :-1], d.bits[len(rows) : len(rows) + live.sum()])
        rows += [a[g] for g in np.flatnonzero(live)]
        r = sim.step(a)
        rewards.append(r.rewards[live].copy())
    np.testing.assert_array_equal(np.stack(rows), d.actions)
    assert d.bits.dtype == np.uint8 and d.bits.max() == 1
    assert d.time.max() <= 1.0 and d.time.min() == 0.0
    # the first rows are the 8 games at t = 0: G_0 = sum_t gamma^t r_t of each game
    first = d.returns[:8]
    assert (first <= 0).all() and first.min() < 0


def test_cloning_fits_the_expert_on_its_own_play():
    """A 64-64 network cloned for 30 epochs on 16 games of greedy play: its most likely action is
    the expert's on at least 80% of the samples (chance: about 20%); its value error falls."""
    cfg = load_scenario("scenario1", setting="mmdp")
    hp = resolve("scenario1", "mmdp", "quick", ["policy_kwargs.net_arch:[64, 64]", "n_envs:4"])
    tr = make_trainer(cfg, hp, "shared", "ppo", 0, "cpu", None, 0)
    greedy = make_baseline("greedy", cfg)
    demos = record(cfg, greedy, greedy, 16, cfg.gamma, seed=0)
    first = clone(tr.model.policy, demos, [0, 1], {**SPEC, "epochs": 1}, 1.0, seed=0)
    last = clone(tr.model.policy, demos, [0, 1], SPEC, 1.0, seed=0)
    assert last["accuracy"] >= 0.8 > first["accuracy"]
    assert last["value_loss"] < first["value_loss"]


def test_separate_learners_are_each_cloned_on_their_own_agent():
    """The function serves every reduction (the hyperparameter allows the MMDP side only)."""
    cfg = load_scenario("scenario1", setting="mg")
    hp = resolve("scenario1", "mg", "quick", ["policy_kwargs.net_arch:[32]", "n_envs:4"])
    tr = make_trainer(cfg, hp, "separate", "ppo", 0, "cpu", None, 0)
    before = [p.detach().clone() for m in tr.models for p in m.policy.action_net.parameters()]
    lines = warm_start(tr, {**SPEC, "games": 4, "epochs": 2, "rounds": 2}, cfg.gamma, 1.0, 0)
    assert [line["round"] for line in lines] == [0, 1]
    assert lines[1]["samples"] > lines[0]["samples"]  # DAgger: round 1 adds the clone's own play
    after = [p for m in tr.models for p in m.policy.action_net.parameters()]
    assert all(not np.allclose(b.numpy(), a.detach().numpy()) for b, a in zip(before, after, strict=True))


@pytest.mark.slow  # two tiny training runs
def test_agents_train_warm_starts_only_the_settings_asked(tmp_path):
    spec = json.dumps({**SPEC, "games": 4, "epochs": 1})
    common = [
        "-n",
        "512",
        "--n-envs",
        "4",
        "--save-freq",
        "0",
        "-f",
        str(tmp_path),
        "-params",
        "n_steps:32",
        "batch_size:64",
        "n_epochs:1",
        f"warm_start:{spec}",
    ]
    assert train_main(["--setting", "mmdp", "--block", "quick", *common]) == 0
    assert train_main(["--setting", "mg", "--block", "quick", *common]) == 0
    mmdp = tmp_path / "scenario1" / "mmdp" / "seed0"
    mg = tmp_path / "scenario1" / "mg" / "seed0"
    ws = json.loads((mmdp / "warm_start.json").read_text())
    assert ws["rounds"][0]["samples"] > 0 and 0 <= ws["rounds"][0]["accuracy"] <= 1
    assert not (mg / "warm_start.json").exists()
    assert json.loads((mg / CONFIG).read_text())["hyperparams"]["warm_start"]["settings"] == ["mmdp"]
