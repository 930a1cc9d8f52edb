"""The Nash gap of an MG run: its statistics by hand, the best-response env, resumption and bad
input (its power: test_nashgap_power.py)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pandas as pd
import pytest
import torch

from agents.envs.best_response import BestResponseVecEnv
from agents.hyperparams import resolve
from agents.inference.baselines import make_baseline
from agents.inference.mlp import MLPActor, MLPJointPolicy
from agents.learners.model_state import FORMAT as MODEL_STATE_FORMAT
from agents.run_folder import CHECKPOINTS, CONFIG, POLICY_WEIGHTS
from evaluation.montecarlo.episodes import evaluate_states
from evaluation.montecarlo.folder_names import EVAL_FILE
from evaluation.trust.nashgap_stats import Z95, gap_statistics, nash_conv, verdict
from wildfire import load_scenario
from wildfire_spoa.cli import main as cli_main
from wildfire_spoa.nashgap_command import main as nashgap_main

from helpers import fake_run

torch.set_num_threads(1)
MG = load_scenario("scenario1", setting="mg")


# ---- (a) the statistics, by hand ----------------------------------------------------------------
def test_gap_statistics_by_hand():
    # 2 agents, 2 states, 2 episodes per state
    before = np.array([[[-10, -12], [-20, -20]], [[-5, -5], [-6, -6]]], float)
    after = np.array([[[-8, -8], [-16, -18]], [[-4, -6], [-6, -6]]], float)
    centers = np.array([[7, 7], [2, 3]])
    table, s = gap_statistics(before, after, centers)
    # agent 0: d = [[2, 4], [4, 2]]: per-state gains 3, 3; sd sqrt(2) each, se sqrt(2)/sqrt(2) = 1;
    # d0 gain 3 with se sqrt(1 + 1) / 2 = 0.7071; V_before = (-11 - 20) / 2 = -15.5, V_after = -12.5
    a0 = s["agents"][0]
    assert a0["gain"] == pytest.approx(3.0)
    assert a0["se"] == pytest.approx(math.sqrt(2) / 2)
    assert (a0["ci_low"], a0["ci_high"]) == pytest.approx((3 - Z95 * 0.70711, 3 + Z95 * 0.70711), abs=1e-4)
    assert (a0["v_before"], a0["v_after"]) == pytest.approx((-15.5, -12.5))
    assert a0["relative_gain"] == pytest.approx(3 / 15.5)
    # agent 1: d = [[1, -1], [0, 0]]: gains 0, 0; se 1 and 0; d0 se 1 / 2; V_before = V_after = -5.5
    a1 = s["agents"][1]
    assert (a1["gain"], a1["se"], a1["relative_gain"]) == pytest.approx((0.0, 0.5, 0.0))
    assert (a1["ci_low"], a1["ci_high"]) == pytest.approx((-Z95 / 2, Z95 / 2))
    # NashConv = max(0, 3) + max(0, 0); its interval from each agent's at 1 - 0.05 / 2 (z 2.2414):
    # agent 0 [3 - 1.585, 3 + 1.585], agent 1 [-1.121, 1.121] -> [0, 1.121]
    nc = s["nashconv"]
    zb = NormalDist().inv_cdf(1 - 0.05 / 4)
    assert nc["value"] == pytest.approx(3.0) and nc["z_per_agent"] == pytest.approx(2.2414, abs=1e-4)
    assert (nc["ci_low"], nc["ci_high"]) == pytest.approx(
        (3 - zb * 0.70711, 3 + zb * 0.70711 + zb * 0.5), abs=1e-4
    )
    # the table: one row per (agent, state), per-state CI gain_s +- z se_s
    assert list(table.columns) == ["x", "y", "agent", "v_before", "v_after", "gain", "ci_low", "ci_high"]
    row = table[(table.agent == 0) & (table.x == 2)].iloc[0]
    assert (row.y, row.v_before, row.v_after, row.gain) == (3, -20.0, -17.0, 3.0)
    assert (row.ci_low, row.ci_high) == pytest.approx((3 - Z95, 3 + Z95))
    assert table[table.agent == 1].ci_low.tolist() == pytest.approx([-Z95, 0.0])
    # agent 0's CI lies above 0: not at equilibrium, its numbers named
    assert s["verdict"].startswith(
        "agent 0: the best deviation found gains 3.000 [95% CI 1.614, 4.386], 19.4% of |V_0|"
    )
    assert s["verdict"].endswith(
        "agent 0 gains significantly by deviating: the MG side is not at equilibrium"
    )


def test_nashconv_is_never_negative_and_the_verdict_claims_no_equilibrium():
    a = [
        {"agent": 0, "gain": -0.2, "se": 0.15, "ci_low": -0.5, "ci_high": 0.1, "relative_gain": None},
        {"agent": 1, "gain": 0.0, "se": 0.13, "ci_low": -0.25, "ci_high": 0.25, "relative_gain": 0.0},
    ]
    text = verdict(a)
    assert "no deviation found gains significantly" in text and "equilibrium with" not in text
    assert "epsilon" not in text and "cannot show that the MG side is at equilibrium" in text
    worse = [dict(x, gain=-1.0, ci_low=-1.3, ci_high=-0.7) for x in a]  # every deviation found is worse
    nc = nash_conv(worse)
    assert (nc["value"], nc["ci_low"], nc["ci_high"]) == (0.0, 0.0, 0.0)
    assert nash_conv(a)["value"] == 0.0 and nash_conv(a)["ci_high"] > 0  # agent 1's upper bound
    both = [dict(x, ci_low=0.1) for x in a]  # each gainer is named, whatever their number
    assert "agent 0 gains significantly by deviating; agent 1 gains significantly by deviating" in verdict(
        both
    )
    _, s = gap_statistics(np.zeros((1, 1, 3)), np.ones((1, 1, 3)), np.array([[7, 7]]))
    assert s["agents"][0]["relative_gain"] is None  # V_i = 0: no relative gain, and no NaN in the JSON
    json.dumps(s, allow_nan=False)


# ---- the evaluation of an agent's own return ---------------------------------------------------
def test_own_return_option_of_the_monte_carlo_evaluation():
    """``reward_agent=i`` sums agent i's own reward: in the MMDP every agent's reward is the social
    one (eq. 17), so the numbers equal the default path's; in the MG (eq. 23) a new fire costs agent
    i 0.5 inside its region and 0.5 w outside, never more than the social 0.5."""
    pol = make_baseline("random", MG)
    kw = {"centers": [(7, 7), (11, 5)], "seed": 2, "batch_size": 64}
    mmdp = MG.replace(setting="mmdp")
    social = evaluate_states(pol, mmdp, 16, **kw).returns
    np.testing.assert_array_equal(evaluate_states(pol, mmdp, 16, reward_agent=1, **kw).returns, social)
    own = evaluate_states(pol, MG, 16, reward_agent=0, **kw).returns
    assert (own >= social - 1e-9).all() and (own > social + 1e-6).any()


# ---- (b) the best-response env ---------------------------------------------------------------
def still_policy(cfg, bias_still: float = 30.0) -> MLPJointPolicy:
    """A separate joint policy whose every actor plays 'still' (logits: bias only)."""
    layers = [
        (torch.zeros(8, cfg.obs_size), torch.zeros(8)),
        (torch.zeros(5, 8), torch.tensor([bias_still, 0.0, 0.0, 0.0, 0.0])),
    ]
    names = [f"agent{i}" for i in range(cfg.n_agents)]
    meta = {"kind": "separate", "n_agents": cfg.n_agents, "nets": names, "activation": "tanh"}
    return MLPJointPolicy(meta, [MLPActor(layers) for _ in names])


@pytest.mark.parametrize(("scenario", "agent"), [("scenario1", 1), ("agents4", 2)])
def test_best_response_env_others_frozen_rewards_own(scenario, agent):
    cfg = load_scenario(scenario, setting="mg")
    env = BestResponseVecEnv(cfg, 6, still_policy(cfg), agent, seed=3)
    env.seed(3)
    steps = []
    step = env.sim.step

    def recording(actions):
        r = step(actions)
        steps.append(
            (actions.copy(), r.rewards.copy(), r.final_obs.copy(), r.terminated.copy(), r.truncated.copy())
        )
        return r

    env.sim.step = recording
    obs = env.reset()
    assert obs.shape == (6, cfg.obs_size) and env.num_envs == 6
    np.testing.assert_array_equal(obs, env.sim.obs[:, agent])
    others = [j for j in range(cfg.n_agents) if j != agent]
    starts = np.asarray(cfg.agent_starts)[others]
    rng = np.random.default_rng(0)
    ret, finished, differs = np.zeros(6), 0, False
    for _ in range(130):  # past the horizon (100): every game ends at least once
        a = rng.integers(0, 5, 6)
        obs, rew, dones, infos = env.step(a)
        acts, rewards, final_obs, term, trunc = steps[-1]
        np.testing.assert_array_equal(acts[:, agent], a)
        assert (acts[:, others] == 0).all()  # the frozen agents play 'still', so they never move
        np.testing.assert_array_equal(env.sim.pos[:, others], np.broadcast_to(starts, (6, len(others), 2)))
        np.testing.assert_array_equal(rew, rewards[:, agent])  # its own MG reward (eq. 23)
        differs |= bool((rewards[:, agent] != rewards[:, others[0]]).any())
        ret += rew
        for g in np.flatnonzero(dones):
            info = infos[g]
            assert info["episode"]["r"] == pytest.approx(ret[g], abs=1e-4)
            np.testing.assert_array_equal(info["terminal_observation"], final_obs[g, agent])
            assert info["TimeLimit.truncated"] == bool(trunc[g] and not term[g])
            ret[g], finished = 0.0, finished + 1
        np.testing.assert_array_equal(obs, env.sim.obs[:, agent])
    assert finished >= 6 and differs  # rewards are agent-specific, not the social reward


# ---- a tiny MG run, and the Nash gap on it ------------------------------------------------------
@pytest.fixture
def tiny_run(tiny_runs) -> Path:
    """The session's tiny MG run of scenario1 (1024 agent-steps, the tiny preset's learners)."""
    return tiny_runs / "scenario1" / "mg" / "seed0"


def read_result(out: Path) -> tuple[dict, pd.DataFrame]:
    return json.loads((out / "nashgap.json").read_text()), pd.read_csv(out / "nashgap.csv")


TINY_BR = ["-params", "n_envs:4", "n_steps:32", "batch_size:64"]  # a rollout of 128 agent-steps of agent i


def test_both_fine_tunes_start_from_the_agents_own_policy_at_their_own_rates(tiny_run, tmp_path):
    from evaluation.trust import nashgap
    from evaluation.trust.best_responses import KINDS

    p = nashgap.plan(tiny_run, 0.5, 2, out=tmp_path / "ng", hyperparams=TINY_BR[1:])
    assert list(p.kinds) == [k for k in KINDS if k != "mmdp"]  # every kind by default, mmdp only with --mmdp
    for agent in (0, 1):
        jobs = {j.kind: j for j in p.candidates(agent)}
        fast, slow = jobs["finetune"], jobs["finetune_slow"]
        assert fast.start == slow.start == tiny_run / f"agent{agent}" and jobs["scratch"].start is None
        assert slow.hp["learning_rate"] < fast.hp["learning_rate"]
        assert {k: v for k, v in slow.hp.items() if k != "learning_rate"} == {
            k: v for k, v in fast.hp.items() if k != "learning_rate"
        }
        # a kind's seed is its index in KINDS: the older kinds keep the seeds they had
        assert [jobs[k].seed for k in ("finetune", "scratch", "finetune_slow")] == [
            10 * agent,
            10 * agent + 2,
            10 * agent + 3,
        ]


@pytest.mark.slow  # the tiny run (20 s), four short best responses and their evaluations
def test_resume_reuses_what_is_done(tiny_run, tmp_path, capsys):
    out = tmp_path / "ng"
    # the tiny run trained 1024 agent-steps, 512 per agent: a share of 0.5 is 256, milestones 128 and 256
    args = [
        "--run",
        str(tiny_run),
        "--share",
        "0.5",
        "--episodes",
        "2",
        "--out",
        str(out),
        "--save-freq",
        "128",
    ]
    args += ["--kinds", "finetune", "scratch", *TINY_BR]
    assert nashgap_main(args) == 0
    first, table = read_result(out)
    assert table.shape == (2 * len(MG.initial_fire_centers()), 8)
    assert first["budget"] == 256 and first["share"] == 0.5 and first["episodes"] == 2
    assert first["seeds"]["selection"] != first["seeds"]["report"]  # choosing and reporting on other streams
    cands = pd.read_csv(out / "candidates.csv")
    # per agent: the unchanged policy and each kind at 128 and 256 agent-steps
    assert sorted(cands.groupby("agent").size()) == [5, 5]
    assert (cands[cands.candidate == "unchanged"].gain == 0).all()
    for i in range(2):
        a = first["agents"][i]
        assert a["v_before"] == pytest.approx(table[table.agent == i].v_before.mean())
        mine = cands[cands.agent == i]
        best = mine.loc[mine.gain.idxmax()]
        expect = "unchanged" if best.candidate == "unchanged" else f"{best.candidate}@{best.agent_steps}"
        assert a["deviation"] == expect  # the largest selection gain, the unchanged policy first among ties
        if expect == "unchanged":
            assert a["gain"] == 0 and a["ci_low"] == a["ci_high"] == 0
    before0 = (out / "agent0" / "report_before" / EVAL_FILE).read_text()
    # a kill during agent 1's scratch candidate: its later checkpoints, last export and results gone
    a1 = out / "agent1" / "scratch"
    for p in [*sorted((a1 / CHECKPOINTS).iterdir())[1:], a1 / "at_000000000256"]:
        shutil.rmtree(p)
    (a1 / "done.json").unlink()
    for p in [out / "agent1" / "report_before", out / "agent1" / "report_after"]:
        shutil.rmtree(p, ignore_errors=True)
    (out / "nashgap.json").unlink()
    capsys.readouterr()
    assert nashgap_main(args) == 0
    said = capsys.readouterr().out
    assert "agent 0 finetune: done, skipped" in said
    assert "agent 1 scratch: resuming from step_000000000128 (128 agent-steps)" in said
    second, _ = read_result(out)
    assert (out / "agent0" / "report_before" / EVAL_FILE).read_text() == before0  # kept, not redone
    assert second["agents"][0] == first["agents"][0]  # agent 0's numbers come from the same files
    # a rerun of a finished job redoes nothing and gives the same files
    assert nashgap_main(args) == 0
    assert read_result(out)[0] == second
    # so does one of the same run moved elsewhere (its weights, not its folder, name it)
    moved = shutil.copytree(tiny_run, tmp_path / "elsewhere" / "seed0")
    capsys.readouterr()
    assert nashgap_main(["--run", str(moved), *args[2:]]) == 0
    assert "agent 1 scratch: done, skipped" in capsys.readouterr().out
    assert read_result(out)[0]["agents"] == second["agents"]


# ---- (e) bad input, refused before any work ------------------------------------------------------
def fake_mg_run(folder: Path, setting: str = "mg") -> Path:
    """An MG run folder that passes every check (policy files, config, agent states) without training."""
    fake_run(folder, MG)
    hp = resolve("scenario1", "mg", "quick", ["n_envs:4", "n_steps:32"])
    conf = {"setting": setting, "sharing": "separate", "algo": "ppo", "hyperparams": hp}
    (folder / CONFIG).write_text(json.dumps(conf))
    for i in range(2):
        (folder / f"agent{i}.safetensors").write_bytes(b"")  # the input check reads the JSON half only
        (folder / f"agent{i}.json").write_text(json.dumps({"format": MODEL_STATE_FORMAT}))
    return folder


def test_jobs_sets_how_many_best_responses_the_local_backend_trains_at_once(tmp_path, monkeypatch, capsys):
    import wildfire_spoa.nashgap_command as command
    from wildfire_spoa.jobs import JobError

    def stop(args, parallel=1):  # the backend's build is the last step before any work
        raise JobError(f"parallel {parallel}")

    monkeypatch.setattr(command, "make_backend", stop)
    run = fake_mg_run(tmp_path / "run")
    ok = ["--run", str(run), "--share", "0.5", "--episodes", "2", "--out", str(tmp_path / "out")]
    for extra, parallel in (([], 1), (["--jobs", "2"], 2)):
        assert nashgap_main([*ok, *extra]) == 2
        assert f"parallel {parallel}" in capsys.readouterr().err


def test_bad_input_is_refused_with_one_line(tmp_path, capsys):
    run = fake_mg_run(tmp_path / "run")
    out = tmp_path / "out"
    ok = ["--run", str(run), "--share", "0.5", "--episodes", "2", "--out", str(out)]

    def refused(argv: list[str], expect: str) -> None:
        assert nashgap_main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: ") and expect in err, err
        assert not out.exists()  # nothing done

    def variant(name: str, change) -> Path:
        f = shutil.copytree(run, tmp_path / name)
        change(f)
        return f

    refused([*ok[:1], str(tmp_path / "nope"), *ok[2:]], "no such folder")
    refused([*ok[:1], str(variant("noconf", lambda f: (f / CONFIG).unlink())), *ok[2:]], "no config.json")
    mmdp = variant("mmdp", lambda f: fake_mg_run(f, setting="mmdp"))
    refused([*ok[:1], str(mmdp), *ok[2:]], "needs an MG run")
    nostate = variant("nostate", lambda f: (f / "agent1.json").unlink())
    refused([*ok[:1], str(nostate), *ok[2:]], "agent 1's model state")
    nopol = variant("nopol", lambda f: (f / POLICY_WEIGHTS).unlink())
    refused([*ok[:1], str(nopol), *ok[2:]], "policy.json and policy.safetensors")
    # quick's 3.5M agent-steps over 2 agents: a share of 0.001 is 1750, less than a rollout of 128 x 100
    refused([*ok[:3], "0.001", *ok[4:]], "less than one rollout of a best response (12800 = n_envs x n_steps")
    refused([*ok[:3], "0", *ok[4:]], "--share = 0.0 is invalid: a number in (0, 1]")
    refused([*ok[:3], "1.5", *ok[4:]], "--share = 1.5 is invalid")
    refused([*ok, "--kinds", "mmdp"], "the mmdp candidates need --mmdp")
    refused([*ok, "--mmdp", str(run)], "--mmdp = ")
    refused([*ok, "-params", "policy_kwargs.net_arch:[8]"], "keeps the run's network and discount")
    refused([*ok, "--agents", "2"], "--agents = [2] is invalid: distinct agent indices 0 to 1")
    refused([*ok[:5], "1", *ok[6:]], "--episodes = 1 is invalid")
    refused([*ok, "--workers", "0"], "--workers = 0 is invalid")
    refused([*ok, "--jobs", "0"], "--jobs = 0 is invalid")
    (tmp_path / "file").write_text("x")
    assert nashgap_main([*ok[:7], str(tmp_path / "file" / "out")]) == 2
    assert "--out" in capsys.readouterr().err
    # an --out that holds a Nash gap of other settings
    out.mkdir()
    (out / "settings.json").write_text(json.dumps({"format": "wildfire-spoa/nashgap-v2", "share": 0.1}))
    assert cli_main(["nashgap", *ok]) == 2
    assert "holds a Nash gap of other settings" in capsys.readouterr().err
