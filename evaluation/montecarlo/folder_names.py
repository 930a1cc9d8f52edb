"""File names of an evaluation folder (layout: ``evaluation.montecarlo.store``), named once for the
code that writes them and the code that reads them; light to import, so that the store and the
replays, which import each other's work, both read them from here."""

from __future__ import annotations

EVAL_FILE = "eval.json"  # the evaluation's settings; ``complete`` once it is finished
EPISODES_FILE = "episodes.npz"  # the per-episode outcomes
VALUES_FILE = "values.csv"  # the per-state values
REPLAYS_FILE = "replays.npz"  # a few recorded episodes per state, for the explorer
PARTS_DIR = "parts"  # the finished units while the run is going
BASELINES_DIR = "baselines"  # <runs>/<scenario>/baselines/<name>/eval: a baseline's evaluation
