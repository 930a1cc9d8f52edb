"""The SuperSuit path and the fast path pose the same learning problem; other algorithms run."""

from __future__ import annotations

import numpy as np
import pytest

from agents.envs.fast import SharedVecEnv
from agents.envs.supersuit import TimeLimitWildfireEnv, make_supersuit_vec_env
from agents.train import main
from wildfire import load_scenario


def test_same_initial_observation_for_same_fire():
    cfg = load_scenario("scenario1", setting="mmdp")
    fast = SharedVecEnv(cfg, 1, seed=0)
    fast.reset()
    fast.sim.reset(fire_centers=(4, 7))
    pz = TimeLimitWildfireEnv(cfg)
    obs, _ = pz.reset(options={"fire_center": (4, 7)})
    np.testing.assert_array_equal(fast.sim.obs.reshape(2, -1), np.stack([obs["uav_0"], obs["uav_1"]]))


def _still_stats(env, steps: int, n_slots: int):
    env.reset()
    hf, lengths, rewards, trunc_ok = [], [], [], []
    for _ in range(steps):
        _, r, d, infos = env.step(np.zeros(n_slots, dtype=np.int64))
        rewards.append(r.mean())
        for k in np.flatnonzero(d):
            if k % 2 == 0:
                hf.append(infos[k]["episode"]["healthy_fraction"])
                lengths.append(infos[k]["episode"]["l"])
            if infos[k].get("TimeLimit.truncated"):
                trunc_ok.append(infos[k]["terminal_observation"][-1] == 1.0)
    return np.mean(hf), np.mean(lengths), np.mean(rewards), trunc_ok


def test_supersuit_and_fast_paths_agree_in_distribution():
    cfg = load_scenario("scenario1", setting="mmdp", horizon=40)
    fast = _still_stats(SharedVecEnv(cfg, 32, seed=1), 200, 64)
    ss = _still_stats(make_supersuit_vec_env(cfg, 32, seed=2), 200, 64)
    assert fast[0] == pytest.approx(ss[0], abs=0.06)
    assert fast[1] == pytest.approx(ss[1], abs=4)
    assert fast[2] == pytest.approx(ss[2], rel=0.12)
    assert fast[3] and ss[3] and all(fast[3]) and all(ss[3])


def test_supersuit_copies_differ_unseeded():
    cfg = load_scenario("scenario1", setting="mmdp")
    env = make_supersuit_vec_env(cfg, 6)
    obs = env.reset()
    assert len({obs[k].tobytes() for k in range(0, 12, 2)}) > 1


@pytest.mark.parametrize(
    "extra",
    [
        ["--setting", "mmdp", "--vec-env", "supersuit"],
        ["--setting", "mmdp", "--algo", "trpo"],
        ["--setting", "mg", "--algo", "trpo"],
        ["--setting", "mmdp", "--algo", "maskable_ppo"],
        ["--setting", "mmdp", "--sharing", "central", "--algo", "maskable_ppo"],
        ["--setting", "mmdp", "--algo", "recurrent_ppo"],
    ],
)
def test_other_paths_train(tmp_path, extra):
    args = [
        "-f",
        str(tmp_path),
        "--n-envs",
        "4",
        "-n",
        "256",
        "-params",
        "n_steps:16",
        "batch_size:64",
        "n_epochs:1",
    ]
    assert main(args + extra) == 0
    assert list(tmp_path.rglob("summary.json"))


def test_maskable_export_keeps_the_wall_mask(tmp_path):
    """A MaskablePPO run's exported policy never walks into the wall ring (it was trained with
    that mask); the same weights without the mask do, so the check can fail."""
    from agents.inference.policy_format import load_policy
    from wildfire import BatchedWildfire
    from wildfire.layout import wall_action_masks

    args = ["-f", str(tmp_path), "--n-envs", "4", "-n", "128", "--setting", "mmdp", "--algo", "maskable_ppo",
            "-params", "n_steps:16", "batch_size:64", "n_epochs:1"]  # fmt: skip
    assert main(args) == 0
    (folder,) = {p.parent for p in tmp_path.rglob("policy.json")}
    pol = load_policy(folder)
    assert pol.meta["action_mask"] == "walls"
    cfg = load_scenario("scenario1", setting="mmdp")
    sim = BatchedWildfire(cfg, 512, seed=0, dense_obs=False)
    sim.reset()
    sim.pos[:, 0] = (0, 0)  # corner: north and west lead into the wall
    sim.pos[:, 1] = (cfg.n - 1, cfg.n - 1)  # corner: east and south
    rng = np.random.default_rng(0)
    allowed = wall_action_masks(sim.pos, sim.n)
    acts = pol.act(sim, rng)
    assert np.take_along_axis(allowed, acts[..., None], axis=-1).all()
    pol.meta["action_mask"] = None
    acts = pol.act(sim, rng)
    assert not np.take_along_axis(allowed, acts[..., None], axis=-1).all()
