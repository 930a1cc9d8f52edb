"""The SuperSuit path and the fast path pose the same learning problem; other algorithms run."""

from __future__ import annotations

import json

import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecMonitor
from supersuit.vector.concat_vec_env import ConcatVecEnv
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

import agents.learners
from agents.envs.fast import SharedVecEnv
from agents.envs.supersuit import TimeLimitWildfireEnv, make_supersuit_vec_env
from agents.hyperparams import resolve
from agents.inference.baselines import make_baseline
from agents.inference.policy_format import load_policy
from agents.learners import make_trainer
from agents.learners.callbacks import evaluate_healthy
from agents.run_folder import CONFIG, POLICY_META, SUMMARY, run_dir
from wildfire import BatchedWildfire, GameConfig, Region, load_scenario

from helpers import TINY_HP, train_cli

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")
PARAMS = ["n_steps:16", "batch_size:64", "n_epochs:1"]


def assert_supersuit_env(env, n_games: int, n_agents: int) -> None:
    """``env`` is the SuperSuit path: VecMonitor over SuperSuit's SB3 wrapper over its
    ConcatVecEnv of ``n_games`` copies of the PettingZoo env (not the fast SharedVecEnv)."""
    assert type(env) is VecMonitor
    assert isinstance(env.venv, SB3VecEnvWrapper)
    assert isinstance(env.venv.venv, ConcatVecEnv)
    copies = env.venv.venv.vec_envs
    assert len(copies) == n_games and all(type(c.par_env) is TimeLimitWildfireEnv for c in copies)
    assert env.num_envs == n_games * n_agents


def check_run(run, algo: str, agent_steps: int) -> None:
    """A finished CLI run trained exactly ``agent_steps`` (every rollout here fits -n exactly),
    and its exported policy loads and plays the game with valid actions."""
    summary = json.loads((run / SUMMARY).read_text())
    assert summary["agent_steps"] == agent_steps
    conf = json.loads((run / CONFIG).read_text())
    assert conf["algo"] == algo and conf["hyperparams"]["n_timesteps"] == agent_steps
    assert conf["hidden_dtype"] in ("float32", "bfloat16")
    if algo == "recurrent_ppo":  # the weights-only format holds no recurrent policy: not exported
        assert not (run / POLICY_META).exists() and "eval_64_games" not in summary
        return
    assert 0.0 <= summary["eval_64_games"]["healthy_fraction"] <= 1.0
    cfg = load_scenario(conf["scenario"], setting=conf["setting"])
    pol = load_policy(run)
    assert pol.meta["algo"] == algo and pol.meta["kind"] == conf["sharing"]
    sim = BatchedWildfire(cfg, 16, seed=0)
    sim.reset()
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = pol.act(sim, rng)
        assert a.shape == (16, cfg.n_agents) and a.dtype.kind == "i" and 0 <= a.min() and a.max() <= 4
        sim.step(a)
    assert (sim.t == 5).all()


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


def test_make_trainer_builds_the_asked_vec_env():
    """``vec_env="supersuit"`` trains on the SuperSuit chain, the default on the fast VecEnv, and
    SB3 wraps neither further; the combinations SuperSuit does not serve are refused."""
    cfg = load_scenario("scenario1", setting="mmdp")
    hp = resolve("scenario1", "mmdp", "quick", TINY_HP)
    ss = make_trainer(cfg, hp, "shared", vec_env="supersuit")
    assert_supersuit_env(ss.env, hp["n_envs"], cfg.n_agents)
    fast = make_trainer(cfg, hp, "shared")
    assert type(fast.env) is SharedVecEnv
    for tr in (ss, fast):
        assert tr.model.env is tr.env
    with pytest.raises(ValueError, match="vec_env = 'supersuit' is invalid"):
        make_trainer(cfg, hp, "central", vec_env="supersuit")
    mg = load_scenario("scenario1", setting="mg")
    with pytest.raises(ValueError, match="vec_env = 'supersuit' is invalid"):
        make_trainer(mg, resolve("scenario1", "mg", "quick", TINY_HP), "separate", vec_env="supersuit")


def test_cli_vec_env_supersuit_trains_on_supersuit(tmp_path, monkeypatch):
    """``--vec-env supersuit`` reaches the trainer (it is not dropped on the way): the trainer the CLI
    built holds the SuperSuit chain, the run lands in ``mmdp-supersuit`` and records the flag."""
    built = []
    real = agents.learners.make_trainer

    def spy(*args, **kwargs):
        built.append(real(*args, **kwargs))
        return built[-1]

    monkeypatch.setattr(agents.learners, "make_trainer", spy)
    train_cli(
        tmp_path, "-n", "256", "--setting", "mmdp", "--vec-env", "supersuit", save_freq=0, params=PARAMS
    )
    (tr,) = built
    assert_supersuit_env(tr.env, 4, 2)
    run = tmp_path / "scenario1" / "mmdp-supersuit" / "seed0"
    assert {p.parent for p in tmp_path.rglob(CONFIG)} == {run}
    conf = json.loads((run / CONFIG).read_text())
    assert (conf["vec_env"], conf["sharing"], conf["setting"]) == ("supersuit", "shared", "mmdp")
    check_run(run, "ppo", 256)


# A 5 x 5 forest, one burning tree, 20 steps: PPO learns it in seconds (0.57 healthy at the end
# for random play, about 0.8 after 32k agent-steps, 0.85 for the greedy baseline).
SMALL_GAME = GameConfig(
    n=5,
    regions=(Region((3, 1), 1, 1), Region((3, 3), 1, 1)),
    agent_starts=((3, 1), (3, 3)),
    fire_size=1,
    horizon=20,
    setting="mmdp",
    name="small5",
)


@pytest.mark.slow
def test_supersuit_path_learns_like_the_fast_path():
    """Same hyperparameters and seeds on both paths; each path trains K = 4 runs (seeds 0..3).

    Not bit-identical: the paths draw the game's randomness differently (SuperSuit seeds one
    PettingZoo env per copy, the fast path one batched simulator), so already the first
    observations of training differ; the comparison is statistical. Training noise (which games
    a run happened to see) dominates a run's score here (run-to-run sd about 0.015 to 0.025,
    against about 0.005 of evaluation noise over G = 2048 games), so the samples are the runs:
    a run's score is its mean final healthy fraction over G games (``evaluate_healthy``, its own
    evaluation seed); m_p, s_p the mean and sd of the K scores of path p.

    Same problem: |m_fast - m_ss| <= t6 * sqrt(s_fast^2 / K + s_ss^2 / K). With equal K this is
    the pooled two-sample t statistic, 2K - 2 = 6 degrees of freedom under the null (same
    learning problem, so the same distribution of scores); t6 = 5.96 is Student's 0.9995
    quantile, a two-sided false alarm rate of 0.001.
    Learns: m_p - m_rand > t3 * sqrt(s_p^2 / K + s_rand^2 / R) for each path, against R = 32
    batches of 64 random-play games; Welch's degrees of freedom are at least K - 1 = 3 here, and
    t3 = 12.92 is Student's 0.9995 quantile with 3 (one-sided 0.0005). The three checks
    together: family-wise false alarm rate at most 0.003 (Bonferroni).
    """
    cfg, k_runs, games, steps = SMALL_GAME, 4, 2048, 32768
    hp = resolve(
        "scenario1",
        "mmdp",
        "quick",
        ["n_envs:16", "n_steps:32", "batch_size:256", "n_epochs:4", "learning_rate:1.0e-3"],
    )
    first = [make_trainer(cfg, hp, "shared", seed=0, vec_env=v).env.reset() for v in ("fast", "supersuit")]
    assert first[0].shape == first[1].shape and not np.array_equal(*first)  # so: no bit-identity test
    scores = {}
    for p, vec in enumerate(("fast", "supersuit")):
        runs = []
        for seed in range(k_runs):
            tr = make_trainer(cfg, hp, "shared", seed=seed, vec_env=vec)
            tr.learn(steps)
            assert tr.agent_steps == steps
            res = evaluate_healthy(tr.joint_policy(), cfg, games, seed=10_000 * (p + 1) + seed)
            runs.append(res["healthy_fraction"])
        scores[vec] = np.array(runs)
    random_play = make_baseline("random", cfg)
    rand = np.array([evaluate_healthy(random_play, cfg, 64, seed=s)["healthy_fraction"] for s in range(32)])
    m = {k: v.mean() for k, v in scores.items()}
    var = {k: v.var(ddof=1) / k_runs for k, v in scores.items()}
    report = (scores, rand.mean())
    assert abs(m["fast"] - m["supersuit"]) <= 5.96 * np.sqrt(var["fast"] + var["supersuit"]), report
    for vec in scores:
        assert m[vec] - rand.mean() > 12.92 * np.sqrt(var[vec] + rand.var(ddof=1) / rand.size), (vec, report)


@pytest.mark.parametrize(
    ("setting", "sharing", "algo"),
    [
        ("mmdp", "shared", "trpo"),
        ("mg", "separate", "trpo"),
        ("mmdp", "shared", "maskable_ppo"),
        ("mmdp", "central", "maskable_ppo"),
        ("mmdp", "shared", "recurrent_ppo"),
    ],
)
def test_other_paths_train(tmp_path, setting, sharing, algo):
    """Each algorithm and reduction trains through the CLI into its own run folder, for exactly
    the asked agent-steps, and (but the recurrent one) exports a policy that plays the game."""
    train_cli(
        tmp_path,
        "-n",
        "256",
        "--setting",
        setting,
        "--sharing",
        sharing,
        "--algo",
        algo,
        save_freq=0,
        params=PARAMS,
    )
    run = run_dir(tmp_path, "scenario1", setting, sharing, algo, 0)
    assert {p.parent for p in tmp_path.rglob(CONFIG)} == {run}
    conf = json.loads((run / CONFIG).read_text())
    assert (conf["setting"], conf["sharing"], conf["vec_env"]) == (setting, sharing, "fast")
    check_run(run, algo, 256)


def test_maskable_export_keeps_the_wall_mask(tmp_path):
    """A MaskablePPO run's exported policy never walks into the wall ring (it was trained with
    that mask); the same weights without the mask do, so the check can fail."""
    from wildfire.layout import wall_action_masks

    train_cli(
        tmp_path, "-n", "128", "--setting", "mmdp", "--algo", "maskable_ppo", save_freq=0, params=PARAMS
    )
    (folder,) = {p.parent for p in tmp_path.rglob(POLICY_META)}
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
