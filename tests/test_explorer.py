"""The sPoA explorer page: its data equal the report's files, it stays small and offline, and it
works in a real browser (headless Chromium driven by Selenium: click, replay, keyboard, numbers).

The browser test skips, saying why, when Selenium or Chromium cannot be started; with
``WILDFIRE_REQUIRE_BROWSER=1`` (set by ``.ci/run``) it fails instead.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from agents.run_folder import EVAL_DIR, seed_folder
from evaluation.montecarlo.evaluate import main as evaluate_main
from evaluation.montecarlo.folder_names import EPISODES_FILE, REPLAYS_FILE
from evaluation.montecarlo.replays import episode_summary, load_replays
from evaluation.montecarlo.sources import find_evaluation
from evaluation.montecarlo.store import load_evaluation
from evaluation.report.build import main as report_main
from evaluation.report.explorer import EXPLORER_FILE
from evaluation.report.figure_names import REPORT_DIR, REPORT_MD, SPOA_CSV, SPOA_JSON, TABLE3_CSV
from wildfire import load_scenario
from wildfire_spoa.cli import main as job_main
from wildfire_spoa.jobs import EvalJob, TrainJob
from wildfire_spoa.phases import run_evaluations

from helpers import fake_run

torch.set_num_threads(1)
MAX_PAGE_BYTES = 5 * 1024 * 1024  # the cap on a one-scenario report's page
CHROMIUM = os.environ.get("WILDFIRE_CHROMIUM", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("WILDFIRE_CHROMEDRIVER", "/usr/bin/chromedriver")


def page_data(path: Path) -> dict:
    """The JSON the page embeds."""
    m = re.search(r'<script id="data" type="application/json">(.*?)</script>', path.read_text(), re.S)
    assert m, "no embedded data"
    return json.loads(m.group(1).replace("<\\/", "</"))


def check_against_files(report: Path, runs: Path) -> None:
    """Every state's numbers equal spoa.csv; every replay's numbers equal episode_summary of the
    replays.npz of the evaluation behind that state."""
    data = page_data(report / EXPLORER_FILE)
    for sc in data["scenarios"]:
        table = pd.read_csv(report / sc["name"] / SPOA_CSV)
        st = sc["states"]
        assert st["x"] == table.x.tolist() and st["y"] == table.y.tolist()
        for col in ("spoa", "v_mg", "v_mmdp", "ci_low", "ci_high"):
            np.testing.assert_allclose(np.array(st[col], float), table[col].to_numpy(), rtol=0, atol=1e-6)
        assert st["critical"] == table.critical.astype(bool).tolist()
        info = json.loads((report / sc["name"] / SPOA_JSON).read_text())
        mg = load_evaluation(find_evaluation(info["mg"]["folder"], [runs, report]))
        cfg = mg.config
        reps = {}
        for i, pair in enumerate(sc["replays"]):
            for side in ("mg", "mmdp"):
                folder = runs / sc["name"] / pair[side]["run"] / EVAL_DIR
                if folder not in reps:
                    reps[folder] = load_replays(folder)
                rep = reps[folder]
                k = int(
                    np.flatnonzero((rep.centers[:, 0] == st["x"][i]) & (rep.centers[:, 1] == st["y"][i]))[0]
                )
                want = episode_summary(rep, cfg, k)
                got = pair[side]["episodes"][0]
                assert got["L"] == want["length"] and got["burnt"] == want["burnt"]
                assert got["ret"] == pytest.approx(want["social_return"], abs=1e-6)
                for m, v in want["metrics"].items():
                    assert got["metrics"][m] == pytest.approx(v, abs=1e-6), m


def assert_offline(html: str) -> None:
    """No resource is fetched: no external script, style, image or request."""
    for pat in (
        r"<script[^>]*\bsrc=",
        r"<link\b",
        r"@import",
        r"\bfetch\(",
        r"XMLHttpRequest",
        r"url\(\s*['\"]?https?:",
        r"\b(?:src|href)=['\"]?https?:",
    ):
        assert not re.search(pat, html), pat


# ---- a report over every initial fire (169 states) of two small random runs ----------------
@pytest.fixture(scope="module")
def full(tmp_path_factory) -> Path:
    """MG and MMDP runs (small random networks: they play like untrained agents) evaluated from
    all 169 fires of scenario1, with replays, and their report (greedy reference included)."""
    runs = tmp_path_factory.mktemp("explorer") / "runs"
    for setting in ("mg", "mmdp"):
        cfg = load_scenario("scenario1", setting=setting)
        run = fake_run(runs / "scenario1" / setting / "seed0", cfg, seed=len(setting))
        assert evaluate_main(["--policy", str(run), "--episodes", "4", "--quiet"]) == 0
    assert report_main(["--runs", str(runs), "--bootstrap", "50"]) == 0
    return runs


def test_page_is_complete_small_and_offline(full):
    report = full / REPORT_DIR
    page = report / EXPLORER_FILE
    for setting in ("mg", "mmdp"):
        rep = load_replays(full / "scenario1" / setting / "seed0" / EVAL_DIR)
        assert rep.centers.shape == (169, 2) and rep.episodes >= 1
    data = page_data(page)
    (sc,) = data["scenarios"]
    assert len(sc["states"]["x"]) == 169 and len(sc["replays"]) == 169
    assert {m["key"] for m in sc["maps"]} >= {"spoa", "v_mg", "v_mmdp", "gap"}  # greedy reference: a gap
    t3 = pd.read_csv(report / TABLE3_CSV).iloc[0]
    assert sc["table3"]["epoa"] == pytest.approx(t3.epoa, abs=1e-6)
    size = page.stat().st_size
    print(f"explorer.html of a 169-state scenario: {size} bytes")
    assert size < MAX_PAGE_BYTES
    assert_offline(page.read_text())
    check_against_files(report, full)


def start_browser():
    """A headless Chromium under Selenium (system binaries, so Selenium Manager downloads nothing),
    or ``pytest.skip`` / ``pytest.fail`` (``WILDFIRE_REQUIRE_BROWSER=1``) saying why not."""
    why = None
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError as e:
        why = f"selenium is not installed ({e}); pip install -e '.[test]'"
    if why is None and not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()):
        why = (
            f"no browser: {CHROMIUM} or {CHROMEDRIVER} is missing (apt-get install chromium chromium-driver)"
        )
    if why is None:
        opts = webdriver.ChromeOptions()
        opts.binary_location = CHROMIUM
        for a in (
            "--headless=new",
            "--no-sandbox",
            "--disable-dev-shm-usage",
            "--disable-gpu",
            "--window-size=1366,900",
        ):
            opts.add_argument(a)
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        try:
            return webdriver.Chrome(options=opts, service=Service(CHROMEDRIVER))
        except Exception as e:  # noqa: BLE001 - any failure to start the browser is the reason to skip
            why = f"Chromium did not start under Selenium: {type(e).__name__}: {str(e).splitlines()[0]}"
    if os.environ.get("WILDFIRE_REQUIRE_BROWSER") == "1":
        pytest.fail(f"WILDFIRE_REQUIRE_BROWSER=1 but {why}")
    pytest.skip(why)


@pytest.fixture
def browser():
    """The driver of ``start_browser`` (asked before the report is built, so a skip costs nothing)."""
    d = start_browser()
    yield d
    d.quit()


def wait_for(cond, timeout: float = 10.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError("timed out waiting for the page")


def test_explorer_in_browser(browser, full, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    report = full / REPORT_DIR
    table = pd.read_csv(report / "scenario1" / SPOA_CSV)
    data = page_data(report / EXPLORER_FILE)["scenarios"][0]
    # a state whose right-hand neighbour is a state too (for the keyboard step), and whose MG and
    # MMDP values differ, so a swap would show
    have = set(zip(table.x, table.y, strict=True))
    cand = table[[(x + 1, y) in have for x, y in zip(table.x, table.y, strict=True)]]
    row = cand.loc[(cand.v_mg - cand.v_mmdp).abs().idxmax()]
    x, y = int(row.x), int(row.y)
    d = browser
    d.get((report / EXPLORER_FILE).resolve().as_uri())
    wait_for(lambda: d.find_elements(By.CSS_SELECTOR, "rect.cell"))
    assert len(d.find_elements(By.CSS_SELECTOR, "rect.cell")) == 169
    d.find_element(By.CSS_SELECTOR, f'rect.cell[data-x="{x}"][data-y="{y}"]').click()
    text = lambda i: d.find_element(By.ID, i).text  # noqa: E731
    assert text("sel-title").endswith(f"fire at ({x}, {y})")
    # the numbers shown equal spoa.csv (4 decimals shown: half a unit of the last digit)
    for el_id, col in (("sel-spoa", "spoa"), ("sel-vmg", "v_mg"), ("sel-vmmdp", "v_mmdp")):
        assert abs(float(text(el_id)) - row[col]) <= 0.5e-4 + 1e-9, (el_id, text(el_id), row[col])
    lo, hi = (float(v) for v in text("sel-ci").strip("[]").split(","))
    assert abs(lo - row.ci_low) <= 0.5e-4 + 1e-9 and abs(hi - row.ci_high) <= 0.5e-4 + 1e-9
    # the replay's return and metrics are those of episode_summary (via the page data)
    i = int(row.name)
    for side in ("mg", "mmdp"):
        ep = data["replays"][i][side]["episodes"][0]
        assert abs(float(text(f"{side}-return")) - ep["ret"]) <= 0.5e-4 + 1e-9
        assert abs(float(text(f"{side}-BA-0")) - ep["metrics"]["BA"][0]) <= 0.5e-3 + 1e-9
    # the click plays: the step counter advances, both panels follow, healthy trees are counted
    tmax = int(text("step-max"))
    assert tmax == max(data["replays"][i][s]["episodes"][0]["L"] for s in ("mg", "mmdp")) and tmax >= 2
    wait_for(lambda: int(text("step")) >= 2)
    d.find_element(By.ID, "btn-pause").click()
    t = int(text("step"))
    time.sleep(0.4)
    assert int(text("step")) == t, "pause did not stop the replay"
    d.find_element(By.ID, "btn-first").click()
    assert int(text("step")) == 0
    cfg = load_scenario("scenario1")
    assert int(text("mg-healthy")) == cfg.n**2 - cfg.fire_size**2  # the forest less the initial fire
    d.find_element(By.ID, "btn-fwd").click()
    assert int(text("step")) == 1
    d.execute_script(
        "const s = document.getElementById('scrubber'); s.value = arguments[0];"
        "s.dispatchEvent(new Event('input'));",
        tmax,
    )
    assert int(text("step")) == tmax
    ep = data["replays"][i]["mg"]["episodes"][0]
    assert int(text("mg-healthy")) == cfg.n**2 - ep["burnt"] - count_on_fire_at_end(full, x, y)
    # keyboard: the arrow moves the fire, Enter plays, Space pauses
    d.find_element(By.ID, "heatmap").send_keys(Keys.ARROW_RIGHT)
    assert text("sel-title").endswith(f"fire at ({x + 1}, {y})")
    assert (
        abs(float(text("sel-vmg")) - float(table[(table.x == x + 1) & (table.y == y)].v_mg.iloc[0]))
        <= 0.5e-4 + 1e-9
    )
    d.find_element(By.ID, "heatmap").send_keys(Keys.ENTER)
    wait_for(lambda: int(text("step")) >= 1)
    d.find_element(By.ID, "heatmap").send_keys(Keys.SPACE)
    t = int(text("step"))
    time.sleep(0.4)
    assert int(text("step")) == t, "Space did not pause"
    # map switch: the V_MG map colours by V_MG
    d.find_element(By.ID, "map-v_mg").click()
    assert d.find_element(By.ID, "map-v_mg").get_attribute("aria-pressed") == "true"
    assert "V_MG" in d.find_element(By.ID, "legend").text
    shot = tmp_path / "explorer.png"
    d.find_element(By.CSS_SELECTOR, f'rect.cell[data-x="{x}"][data-y="{y}"]').click()
    time.sleep(0.5)
    d.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000
    print(f"screenshot: {shot}")
    errors = [e for e in d.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors


def count_on_fire_at_end(runs: Path, x: int, y: int) -> int:
    """Trees still burning at the end of the MG replay from fire (x, y) (0 when the fire went out)."""
    from evaluation.montecarlo.replays import trajectory

    folder = runs / "scenario1" / "mg" / "seed0" / EVAL_DIR
    rep = load_replays(folder)
    k = int(np.flatnonzero((rep.centers[:, 0] == x) & (rep.centers[:, 1] == y))[0])
    return int((trajectory(rep, load_evaluation(folder).config, k).trees[-1] == 1).sum())


# ---- the explore command on a small report -------------------------------------------------
def small_report(runs: Path) -> Path:
    states = "7,7;8,7;2,2"
    for setting, seed in (("mg", 0), ("mg", 1), ("mmdp", 0)):  # two MG seeds: a merged worst-of side
        cfg = load_scenario("scenario1", setting=setting)
        run = fake_run(runs / "scenario1" / setting / seed_folder(seed), cfg, seed=10 * seed + len(setting))
        assert evaluate_main(["--policy", str(run), "--episodes", "4", "--states", states, "--quiet"]) == 0
    assert report_main(["--runs", str(runs), "--bootstrap", "20", "--no-references"]) == 0
    return runs / REPORT_DIR


def test_explore_command_records_missing_replays(tmp_path, capsys):
    runs = tmp_path / "runs"
    report = small_report(runs)
    page = report / EXPLORER_FILE
    assert page.exists() and "Explorer: explorer.html" in (report / REPORT_MD).read_text()
    mg_eval = runs / "scenario1" / "mg" / "seed0" / EVAL_DIR
    kept = (mg_eval / REPLAYS_FILE).read_bytes()
    (mg_eval / REPLAYS_FILE).unlink()
    page.unlink()
    capsys.readouterr()
    assert job_main(["explore", "--runs", str(runs), "--no-record"]) == 2
    assert "no replays" in capsys.readouterr().err and not page.exists()
    assert job_main(["explore", "--runs", str(runs)]) == 0
    assert capsys.readouterr().out.strip() == str(page)
    assert page.exists()
    with np.load(io.BytesIO(kept)) as z:  # recorded again from the same seed: the same episodes
        np.testing.assert_array_equal(load_replays(mg_eval).changes, z["changes"])
        np.testing.assert_array_equal(load_replays(mg_eval).pos, z["pos"])
    check_against_files(report, runs)
    runs_shown = {p["mg"]["run"] for p in page_data(page)["scenarios"][0]["replays"]}
    worst = load_evaluation(report / "scenario1" / "mg_worst")
    assert runs_shown == {f"mg/seed{k}" for k in worst.values.source}  # each state from its own seed
    # a measured Nash gap of the MG run: a map of the per-state sum of the agents' gains
    # of the MG run behind each state (seed 1's gains are twice seed 0's)
    for k in (0, 1):
        gains = pd.DataFrame(
            {"x": [7, 7, 2], "y": [7, 7, 2], "agent": [0, 1, 0], "gain": [0.25, 0.5, -0.125]}
        )
        gains["gain"] *= 1 + k
        (runs / "scenario1" / "mg" / seed_folder(k) / "nashgap").mkdir()
        gains.to_csv(runs / "scenario1" / "mg" / seed_folder(k) / "nashgap" / "nashgap.csv", index=False)
    assert job_main(["explore", "--runs", str(runs)]) == 0
    sc = page_data(page)["scenarios"][0]
    (nash,) = [m for m in sc["maps"] if m["key"] == "nash"]
    src = dict(
        zip(zip(worst.centers[:, 0], worst.centers[:, 1], strict=True), worst.values.source, strict=True)
    )
    want = {(7, 7): 0.75 * (1 + src[7, 7]), (8, 7): None, (2, 2): -0.125 * (1 + src[2, 2])}
    assert (
        dict(zip(zip(sc["states"]["x"], sc["states"]["y"], strict=True), nash["values"], strict=True)) == want
    )
    # a moved runs folder: the page is still found from the report's relative tails
    moved = tmp_path / "moved"
    shutil.move(str(runs), moved)
    assert job_main(["explore", "--runs", str(moved)]) == 0
    check_against_files(moved / REPORT_DIR, moved)


def test_explore_bad_input(tmp_path, capsys):
    assert job_main(["explore", "--runs", str(tmp_path / "none")]) == 2
    assert "--runs" in capsys.readouterr().err
    (tmp_path / "r").mkdir()
    assert job_main(["explore", "--runs", str(tmp_path / "r")]) == 2
    assert "no table3.csv" in capsys.readouterr().err


def test_main_job_records_replays_of_a_finished_evaluation(tmp_path):
    """A done evaluation without replays is 'resume' to the main job, which records only them."""
    job = EvalJob(TrainJob("scenario1", "mg", 0, tmp_path / "runs", 1024, "quick", 512), episodes=3)
    fake_run(job.train.folder, load_scenario("scenario1", setting="mg"))
    assert evaluate_main(["--policy", str(job.train.folder), "--episodes", "3", "--quiet"]) == 0
    assert job.state() == "done"
    values = (job.folder / EPISODES_FILE).read_bytes()
    (job.folder / REPLAYS_FILE).unlink()
    assert job.state() == "resume"
    run_evaluations([job], workers=1, progress=False)
    assert job.state() == "done" and (job.folder / EPISODES_FILE).read_bytes() == values
    assert load_replays(job.folder).centers.shape == (169, 2)


def test_explorer_follows_merges_of_merges(tmp_path):
    """Optimum best-of-references over two MMDP seeds: each state's cooperative replay is that of
    the seed or reference whose value the report used there."""
    runs = tmp_path / "runs"
    for setting, seed in (("mg", 0), ("mmdp", 0), ("mmdp", 1)):
        cfg = load_scenario("scenario1", setting=setting)
        run = fake_run(runs / "scenario1" / setting / seed_folder(seed), cfg, seed=10 * seed + len(setting))
        assert (
            evaluate_main(["--policy", str(run), "--episodes", "4", "--states", "7,7;8,7;2,2", "--quiet"])
            == 0
        )
    assert report_main(["--runs", str(runs), "--bootstrap", "20", "--optimum", "best-of-references"]) == 0
    report = runs / REPORT_DIR
    check_against_files(report, runs)
    shown = [p["mmdp"]["run"] for p in page_data(report / EXPLORER_FILE)["scenarios"][0]["replays"]]
    opt = load_evaluation(report / "scenario1" / "optimum_best")
    best = load_evaluation(report / "scenario1" / "mmdp_best")
    for i, run in enumerate(shown):
        k = int(opt.values.source[i])  # 0: the best MMDP seed, 1: the greedy reference
        assert run == ("baselines/greedy" if k == 1 else f"mmdp/seed{int(best.values.source[i])}")
