"""Training speed of the sPoA predictor on one core: ``train_net`` (subnormal floats flushed to
zero) against the same training with torch's default (subnormals computed), measured in the
same run on the same states, seed and epochs.

Where training makes weights or Adam moments subnormal (it did with the weight decay as an L2
term of Adam, the predictor's recipe before AdamW), CPU arithmetic on them is many times slower and
unflushed epochs slow down as they go; where it does not, the two take the same time. Prints one
JSON object per line (seconds of each, the ratio, the best validation losses of both, which
should agree) and appends them as one record to ``benchmarks/results.jsonl`` (``--no-record``: not).

Usage: ``python benchmarks/predictor_fit_speed.py --states DIR [DIR ...] [--epochs 8]
[--no-record]``, the ``DIR`` being ``wildfire-spoa states`` output folders of one game.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.kernels.threads import limit_threads  # noqa: E402
from benchmarks.results import add_record_options, record_lines  # noqa: E402
from evaluation.predictor.command import _train_net, train_net  # noqa: E402
from evaluation.predictor.data import StateData, load_states_folder, usable  # noqa: E402
from wildfire.checks import int_error  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--states", nargs="+", required=True, help="evaluation.states.evaluate output folders")
    ap.add_argument("--epochs", type=int, default=8, help="training epochs of each variant")
    ap.add_argument("--seed", type=int, default=0)
    add_record_options(ap, "predictor_fit_speed")
    args = ap.parse_args(argv)
    if msg := int_error("--epochs", args.epochs, 1):
        ap.error(msg)
    limit_threads(1)
    loaded = [load_states_folder(f, scored=False) for f in args.states]
    cfg = loaded[0][1]
    data = StateData.concat([d for d, _, _ in loaded])
    data = data.take(usable(data))
    lines = []

    def emit(line: dict) -> None:
        print(json.dumps(line), flush=True)
        lines.append(line)

    train_net(cfg, data.take(np.arange(min(256, len(data)))), args.seed, 1)  # first-call set-up, untimed
    variants = (("subnormals flushed (train_net)", train_net), ("torch default", _train_net))
    seconds = {}
    for name, fn in variants:
        t0 = time.perf_counter()
        _, log = fn(cfg, data, args.seed, args.epochs)
        seconds[name] = time.perf_counter() - t0
        emit(
            {
                "what": name,
                "states": len(data),
                "epochs": log["epochs_run"],
                "seconds": round(seconds[name], 1),
                "best_val_loss": round(log["val_loss"], 5),
            }
        )
    emit({"ratio_default_over_flushed": round(seconds["torch default"] / seconds[variants[0][0]], 2)})
    record_lines(args, lines)


if __name__ == "__main__":
    main()
