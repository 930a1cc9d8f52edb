"""``wildfire-spoa export RUN [--step N] --out DIR``: the weights-only policy of one of a run's
training checkpoints, so the joint policy can be evaluated at any step the run kept (how its
value moves with training), not only at its end.

``DIR`` is a policy folder like a run's own: ``policy.json`` + ``policy.safetensors``, the run's
``game.json`` and ``config.json``, and ``checkpoint.json`` (the run, the checkpoint and its
agent-steps). Every command that takes a policy folder takes it. The checkpoint's models are
loaded into the run's own learners, then exported as training's end exports them."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from wildfire.files import atomic_folder, atomic_write_json, check_writable, read_json

from .help_format import DefaultsHelpFormatter
from .run_folder import CHECKPOINT_STATE, CONFIG, GAME, checkpoint_dirs

CHECKPOINT_RECORD = "checkpoint.json"  # in the exported folder: where its weights come from


def checkpoint_at(run: Path, step: int | None) -> Path:
    """The complete checkpoint of ``run`` at ``step`` agent-steps (its newest when None); an error
    naming the steps it has otherwise."""
    found = checkpoint_dirs(run)
    if not found:
        raise FileNotFoundError(
            f"run = {str(run)!r} has no complete checkpoint (no checkpoints/step_*/{CHECKPOINT_STATE})"
        )
    if step is None:
        return found[-1]
    by_step = {int(read_json(p / CHECKPOINT_STATE)["agent_steps"]): p for p in found}
    if step not in by_step:
        raise ValueError(f"step = {step} is not a checkpoint of {run}; it has {sorted(by_step)}")
    return by_step[step]


def export_checkpoint(run: Path, dest: Path, step: int | None = None) -> Path:
    """Write the policy of ``run``'s checkpoint at ``step`` (newest when None) into ``dest``,
    replacing it as one change; returns ``dest``."""
    from .learners import load_trained

    run, dest = Path(run), Path(dest)
    for name in (GAME, CONFIG):
        if not (run / name).is_file():
            raise FileNotFoundError(f"run = {str(run)!r} is not a run folder: it has no {name}")
    ck = checkpoint_at(run, step)
    trainer = load_trained(run, states=ck)
    if not trainer.exportable:
        raise ValueError(f"run = {str(run)!r} is a {trainer.algo} run: its policy has no weights-only form")
    with atomic_folder(dest) as tmp:
        trainer.export(tmp)
        for name in (GAME, CONFIG):
            shutil.copy2(run / name, tmp / name)
        atomic_write_json(
            tmp / CHECKPOINT_RECORD,
            {"run": str(run.resolve()), "checkpoint": ck.name, "agent_steps": int(trainer.agent_steps)},
        )
    return dest


def main(argv: list[str] | None = None) -> int:
    """Console entry point: export one checkpoint's policy."""
    ap = argparse.ArgumentParser(
        prog="wildfire-spoa export",
        description=__doc__.split("\n\n")[0],
        formatter_class=DefaultsHelpFormatter,
    )
    ap.add_argument("run", type=Path, help="run folder with checkpoints/")
    ap.add_argument(
        "--step", type=int, default=None, help="the checkpoint's agent-steps (default: the newest)"
    )
    ap.add_argument("--out", type=Path, required=True, help="policy folder to write")
    args = ap.parse_args(argv)
    try:
        check_writable(args.out, "--out", create=False)
        ck = checkpoint_at(args.run, args.step)  # before the learners are built
        export_checkpoint(args.run, args.out, int(read_json(ck / CHECKPOINT_STATE)["agent_steps"]))
    except (FileNotFoundError, ValueError) as e:
        print(f"wildfire-spoa export: {e}", file=sys.stderr)
        return 2
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
