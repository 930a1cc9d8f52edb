"""sPoA at sampled states: exact state restore, sampling, the states CLI (resume, bad flags),
agreement with the initial-state evaluation, descriptors and the critical test."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch

from agents.inference.baselines import make_baseline
from evaluation.montecarlo.folder_names import PARTS_DIR, VALUES_FILE
from evaluation.montecarlo.store import load_evaluation, run_evaluation
from evaluation.report.figure_names import REPORT_DIR, REPORT_MD
from evaluation.states.evaluate import main as states_main
from evaluation.states.features import descriptors, n_planes, state_planes
from evaluation.states.poa import state_spoa
from evaluation.states.sampling import sample_states
from wildfire import BatchedWildfire, GameStates, load_scenario

from helpers import const, fake_run

torch.set_num_threads(1)
CFG = load_scenario("scenario1")


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    root = tmp_path_factory.mktemp("pair")
    mg = fake_run(root / "mg", load_scenario("scenario1", setting="mg"), seed=0)
    mm = fake_run(root / "mmdp", load_scenario("scenario1", setting="mmdp"), seed=1, kind="shared")
    return mg, mm


def test_stepping_from_a_restored_state_equals_stepping_the_original():
    sim = BatchedWildfire(CFG, batch_size=6, seed=4)
    rng = np.random.default_rng(0)
    for _ in range(7):
        sim.step(rng.integers(0, 5, (6, CFG.n_agents)))
    snap = sim.snapshot()
    copy = BatchedWildfire(CFG, batch_size=6, seed=99)
    copy.restore(None, snap)
    copy.rng.bit_generator.state = sim.rng.bit_generator.state
    np.testing.assert_array_equal(copy.obs, sim.obs)
    assert (copy.live == sim.live).all()
    for _ in range(30):
        a = rng.integers(0, 5, (6, CFG.n_agents))
        r1, r2 = sim.step(a), copy.step(a)
        np.testing.assert_array_equal(r1.rewards, r2.rewards)
        np.testing.assert_array_equal(r1.social_reward, r2.social_reward)
        np.testing.assert_array_equal(sim.trees, copy.trees)
        np.testing.assert_array_equal(sim.pos, copy.pos)
        np.testing.assert_array_equal(sim.t, copy.t)
    # a snapshot is a copy, and restoring one state into several games broadcasts it
    assert snap.t.tolist() == [7] * 6 and not np.shares_memory(snap.trees, sim.trees)
    copy.restore([1, 3], snap.take([0]))
    np.testing.assert_array_equal(copy.trees[1], snap.trees[0])
    np.testing.assert_array_equal(copy.trees[3], snap.trees[0])


def test_game_states_check_shapes_and_hash_exactly():
    s = BatchedWildfire(CFG, batch_size=3, seed=1).snapshot()
    assert len(s) == 3 and s.sha256() == GameStates(**s.arrays()).sha256()
    moved = s.take([0, 1, 2])
    moved.positions[0, 0, 0] += 1
    assert moved.sha256() != s.sha256()
    with pytest.raises(ValueError, match="positions"):
        GameStates(s.trees, s.positions[:2], s.t)


def test_values_from_initial_states_equal_the_initial_state_evaluation(tmp_path):
    """Full-state starts that are initial states give the same numbers as fire-center starts:
    the same units, random streams and games, so the returns are equal, not only close."""
    policy = make_baseline("random", CFG)
    centers = [(7, 7), (2, 11), (12, 3)]
    sim = BatchedWildfire(CFG, batch_size=3)
    sim.reset(fire_centers=np.asarray(centers))
    kw = {"episodes": 6, "seed": 5, "batch_size": 4}
    a = run_evaluation(policy, CFG, tmp_path / "centers", centers=centers, **kw)
    b = run_evaluation(policy, CFG, tmp_path / "states", centers=centers, starts=sim.snapshot(), **kw)
    ea, eb = load_evaluation(a), load_evaluation(b)
    np.testing.assert_array_equal(ea.returns, eb.returns)
    np.testing.assert_array_equal(ea.length, eb.length)
    assert (a / VALUES_FILE).read_bytes() == (b / VALUES_FILE).read_bytes()
    assert eb.meta["start"] == "states" and "start" not in ea.meta


def test_length_counts_steps_played_from_a_mid_episode_state(tmp_path):
    policy = make_baseline("still", CFG)
    trees = np.ones((1, 15, 15), np.uint8)  # all on fire: no fire of 225 trees dies out in 3 steps
    start = GameStates(trees, np.array([[[0, 0], [1, 1]]]), np.array([CFG.horizon - 3]))
    sim = BatchedWildfire(CFG, batch_size=1)
    sim.restore(None, start)
    out = run_evaluation(policy, CFG, tmp_path / "e", 4, centers=[(7, 7)], starts=sim.snapshot())
    ev = load_evaluation(out)
    assert (ev.length == 3).all() and not ev.terminated.any()


def test_sampled_states_are_live_at_their_steps_and_reproducible():
    pol = {"mmdp": make_baseline("random", CFG), "mg": make_baseline("still", CFG)}
    a, notes = sample_states(pol, CFG, 30, [0, 4, 9], seed=2, batch_size=8)
    b, _ = sample_states(pol, CFG, 30, [0, 4, 9], seed=2, batch_size=8)
    assert len(a) == 30 and not notes
    assert a.states.sha256() == b.states.sha256()
    assert sorted(set(a.states.t.tolist())) == [0, 4, 9]
    assert ((a.states.trees == 1).any(axis=(1, 2))).all()  # fire still burns in every state
    s0 = set(CFG.initial_fire_centers())
    assert all(tuple(c) in s0 for c in a.origin.tolist())
    first = a.states.t == 0  # a step-0 state is the initial fire of its episode
    c = a.origin[first]
    assert (a.states.trees[first, c[:, 1], c[:, 0]] == 1).all()
    assert (np.bincount(a.source, minlength=2) == 15).all()
    for team in (0, 1):  # one state per episode
        ep = a.episode[a.source == team]
        assert len(set(ep.tolist())) == len(ep)


def test_sampling_fills_rarely_reached_steps_and_stops_at_unreachable_ones():
    # no spread, each burning tree out with probability 0.5 a step: a 9-tree fire still burns at
    # step t with probability 1 - (1 - 0.5**t)**9, 3.5% at step 8 and about 1e-11 at step 40
    cfg = CFG.replace(alpha=0.0, beta=0.5, delta_beta=0.4)
    pol = {"mmdp": make_baseline("random", cfg), "mg": make_baseline("still", cfg)}
    a, notes = sample_states(pol, cfg, 80, [0, 8], seed=1, batch_size=8)  # about 570 episodes a team
    assert len(a) == 80 and not notes
    assert (np.bincount(a.states.t[a.source == 0], minlength=9)[[0, 8]] == 20).all()
    b, notes = sample_states(pol, cfg, 8, [0, 40], seed=1, batch_size=8)
    assert sorted(b.states.t.tolist()) == [0, 0, 0, 0]  # step 40 was never reached with fire left
    assert len(notes) == 2 and all("0 of 2 states" in n and "step 40" in n for n in notes)


def test_descriptors_and_planes_of_a_hand_made_state():
    trees = np.zeros((1, 15, 15), np.uint8)
    trees[0, 5, 6] = 1  # burning at (x 6, y 5); region 0 spans x 10..12, y 4..6
    trees[0, 12, 11] = 2  # a burnt tree inside region 1
    pos = np.array([[[6, 9], [11, 12]]], np.int32)
    st = GameStates(trees, pos, np.array([12]))
    d = descriptors(CFG, st).iloc[0]
    assert (d.t, d.healthy, d.burning, d.burnt, d.boundary) == (12, 223, 1, 1, 1)
    assert d.fire_dist_region0 == 4 and d.fire_dist_region1 == 4 + 6  # to (10, 5) and to (10, 11)
    assert d.lost_region0 == 0 and d.lost_region1 == 1
    assert d.agent0_fire_dist == 4 and d.agent1_fire_dist == 5 + 7
    p = state_planes(CFG, st)
    assert p.shape == (1, n_planes(CFG), 15, 15)
    assert p[0, 1, 5, 6] == 1 and p[0, 2, 12, 11] == 1 and p[0, 3, 9, 6] == 1 and p[0, 4, 12, 11] == 1
    assert p[0, 5].sum() == 9 and p[0, 5, 5, 11] == 1  # region 0's mask
    assert np.allclose(p[0, -1], 12 / CFG.horizon)


def test_state_spoa_flags_a_state_far_above_the_reference():
    """Zero-variance returns: every bootstrap replicate equals the estimate, so a state above the
    reference ePoA has p = 0 and one at or below it p = 1."""
    mg, mm = const([-20.0, -10.0, -10.0]), const([-10.0, -10.0, -20.0])
    ref_mg, ref_mm = const([-12.0, -10.0]), const([-10.0, -10.0])  # ePoA = (1.2 + 1) / 2
    table, summary = state_spoa(mg, mm, ref_mg, ref_mm, n_boot=50)
    np.testing.assert_allclose(table.spoa, [2.0, 1.0, 0.5])
    np.testing.assert_allclose(table.ci_low, table.spoa)
    assert summary["epoa"] == pytest.approx(1.1)
    assert table.critical.tolist() == [True, False, False]
    assert table.p_critical.tolist() == [0.0, 1.0, 1.0]
    t2, s2 = state_spoa(mg, mm, ref_rows=np.array([False, True, True]), n_boot=50)
    assert s2["epoa"] == pytest.approx(0.75) and t2.critical.tolist() == [True, True, False]
    with pytest.raises(ValueError, match="reference"):
        state_spoa(mg, mm, ref_mg, ref_mm, ref_rows=np.array([True, False, False]), n_boot=10)
    t3, s3 = state_spoa(mg, mm, n_boot=10)  # no reference: CIs only
    assert np.isnan(s3["epoa"]) and not t3.critical.any() and t3.p_critical.isna().all()


def _files(out):
    arrays = {}
    for f in ("states.npz", "mg/episodes.npz", "mmdp/episodes.npz"):
        with np.load(out / f) as z:
            arrays |= {f"{f}:{k}": z[k] for k in z.files}
    return (out / "spoa_states.csv").read_bytes(), arrays


def test_states_cli_resumes_to_identical_files(pair, tmp_path):
    mg, mm = pair
    args = [
        "--mg",
        str(mg),
        "--mmdp",
        str(mm),
        "--states",
        "12",
        "--episodes",
        "5",
        "--steps",
        "0,3",
        "--batch-size",
        "10",
        "--bootstrap",
        "50",
        "--quiet",
    ]
    assert states_main([*args, "--out", str(tmp_path / "a")]) == 0
    assert states_main([*args, "--out", str(tmp_path / "b")], stop_after_units=2) == 1
    assert (tmp_path / "b" / "mg" / PARTS_DIR).is_dir() and not (tmp_path / "b" / "spoa_states.csv").exists()
    assert states_main([*args, "--out", str(tmp_path / "b")]) == 0
    csv_a, arr_a = _files(tmp_path / "a")
    csv_b, arr_b = _files(tmp_path / "b")
    assert csv_a == csv_b and arr_a.keys() == arr_b.keys()
    for k in arr_a:
        np.testing.assert_array_equal(arr_a[k], arr_b[k])
    table = pd.read_csv(tmp_path / "a" / "spoa_states.csv")
    assert list(table.columns[:8]) == ["id", "t", "source", "v_mg", "v_mmdp", "spoa", "ci_low", "ci_high"]
    assert len(table) == 12 and set(table.t) == {0, 3} and set(table.source) == {"mg", "mmdp"}
    assert (table.ci_low <= table.spoa + 1e-9).all() and (table.spoa <= table.ci_high + 1e-9).all()
    # other settings in the same folder are refused
    assert states_main([*args[:-1], "--seed", "1", "--quiet", "--out", str(tmp_path / "a")]) == 2


@pytest.mark.parametrize(
    "change, message",
    [
        (["--states", "0"], "--states = 0"),
        (["--episodes", "-1"], "--episodes = -1"),
        (["--steps", "0,0"], "--steps = '0,0'"),
        (["--steps", "0,100"], "--steps = '0,100'"),
        (["--steps", "5"], "no step 0"),
        (["--sources", "mg,nobody"], "--sources"),
        (["--level", "1.5"], "--level"),
        (["--reference", "initial"], "--reference initial"),
        (["swap"], "an MG run is needed"),
    ],
)
def test_states_cli_refuses_bad_flags_before_work(pair, tmp_path, capsys, change, message):
    mg, mm = pair
    base = {"--mg": str(mg), "--mmdp": str(mm), "--states": "4", "--episodes": "2", "--steps": "0,2"}
    if change == ["swap"]:
        base["--mg"], base["--mmdp"] = str(mm), str(mg)
    else:
        base[change[0]] = change[1]
    out = tmp_path / "out"
    argv = [v for kv in base.items() for v in kv] + ["--out", str(out)]
    assert states_main(argv) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_timeline_writes_the_episode_its_sposa_and_figures(pair, tmp_path):
    import imageio.v3 as iio

    from evaluation.states.timeline import main as timeline_main

    mg, mm = pair
    out = tmp_path / "tl"
    argv = [
        "--mg",
        str(mg),
        "--mmdp",
        str(mm),
        "--team",
        "mmdp",
        "--fire",
        "7",
        "7",
        "--every",
        "20",
        "--episodes",
        "4",
        "--bootstrap",
        "20",
        "--quiet",
        "--out",
        str(out),
    ]
    assert timeline_main(argv) == 0
    with np.load(out / "episode.npz") as z:
        t = z["t"]
    assert t.tolist() == list(range(len(t)))  # every step of the episode, from 0
    table = pd.read_csv(out / "timeline.csv")
    assert (table.t % 20 == 0).all() and table.t.iloc[0] == 0 and (table.t < CFG.horizon).all()
    assert (table.ci_low <= table.spoa + 1e-9).all() and (table.burning > 0).all()
    assert iio.improps(out / "timeline.png").shape[-1] in (3, 4)
    assert iio.imread(out / "timeline.gif").shape[0] == len(t)  # one frame per step
    # a rerun resumes the finished evaluations and writes the same numbers
    before = (out / "timeline.csv").read_bytes()
    assert timeline_main(argv) == 0 and (out / "timeline.csv").read_bytes() == before


@pytest.mark.parametrize(
    "change, message", [(["--fire", "0", "0"], "--fire"), (["--every", "0"], "--every = 0")]
)
def test_timeline_refuses_bad_flags_before_work(pair, tmp_path, capsys, change, message):
    from evaluation.states.timeline import main as timeline_main

    mg, mm = pair
    base = {"--mg": str(mg), "--mmdp": str(mm), "--fire": ["7", "7"], "--every": "5", "--episodes": "2"}
    base[change[0]] = change[1:] if len(change) > 2 else change[1]
    argv = []
    for k, v in base.items():
        argv += [k, *(v if isinstance(v, list) else [v])]
    assert timeline_main([*argv, "--out", str(tmp_path / "o")]) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_report_shows_the_mid_fire_section(tmp_path):
    from evaluation.montecarlo.evaluate import main as evaluate_main
    from evaluation.predictor.command import main as predictor_main
    from evaluation.report.build import main as report_main

    runs = tmp_path / "runs"
    for setting in ("mg", "mmdp"):
        run = runs / "scenario1" / setting / "seed0"
        fake_run(
            run,
            load_scenario("scenario1", setting=setting),
            seed=len(setting),
            kind="separate" if setting == "mg" else "shared",
        )
        assert (
            evaluate_main(["--policy", str(run), "--episodes", "6", "--states", "7,7;10,8;3,3", "--quiet"])
            == 0
        )
    sd = runs / "scenario1" / "states"
    mg, mm = runs / "scenario1" / "mg" / "seed0", runs / "scenario1" / "mmdp" / "seed0"
    argv = [
        "--mg",
        str(mg),
        "--mmdp",
        str(mm),
        "--states",
        "40",
        "--episodes",
        "4",
        "--steps",
        "0,4",
        "--bootstrap",
        "50",
        "--quiet",
        "--out",
        str(sd),
    ]
    assert states_main(argv) == 0
    assert "initial-state evaluations" in (sd / "spoa_states.json").read_text()  # <run>/eval found
    assert predictor_main(["fit", "--states", str(sd), "--epochs", "2", "--out", str(sd / "predictor")]) == 0
    assert report_main(["--runs", str(runs), "--bootstrap", "50", "--no-references"]) == 0
    md = (runs / REPORT_DIR / REPORT_MD).read_text()
    assert "### sPoA mid-fire" in md and "| CNN predictor |" in md and "| descriptor linear |" in md
    steps = pd.read_csv(runs / REPORT_DIR / "scenario1" / "spoa_by_step.csv")
    assert steps.t.tolist() == [0, 4] and steps.states.sum() <= 40
    assert (runs / REPORT_DIR / "scenario1" / "spoa_vs_fire.png").stat().st_size > 0
    kept = json.loads((runs / REPORT_DIR / "scenario1" / "predictor_metrics.json").read_text())
    assert kept == json.loads((sd / "predictor" / "metrics.json").read_text())


def test_the_new_commands_are_subcommands_of_wildfire_spoa(capsys):
    from wildfire_spoa.cli import main as job_main

    for sub, flag in (("states", "--steps"), ("timeline", "--every"), ("predictor", "fit")):
        with pytest.raises(SystemExit) as e:
            job_main([sub, "--help"])
        assert e.value.code == 0 and flag in capsys.readouterr().out
