"""Which evaluations the report pairs: a scenario's MG and MMDP runs by seed, merged per state
(worst MG, best MMDP) or the lowest seed alone, and the Fig. 8 rule that lets MG(w) borrow the
MMDP evaluation of the same game without w."""

from __future__ import annotations

from pathlib import Path

from agents.run_folder import EVAL_DIR, seed_folders
from wildfire.scenarios import ALTRUISM_VARIANT

from ..montecarlo.folder_names import EVAL_FILE
from ..montecarlo.store import EvalData, combine_evaluations, game_key, load_evaluation


def find_evaluations(runs: Path, scenario: str, setting: str) -> list[Path]:
    """Finished evaluation folders ``<runs>/<scenario>/<setting>/seed<k>/eval``, by seed."""
    found = []
    for _, d in seed_folders(runs / scenario / setting):
        ev = d / EVAL_DIR
        if (ev / EVAL_FILE).exists():
            try:
                load_evaluation(ev)
            except ValueError:
                continue
            found.append(ev)
    return found


def side(evals: list[Path], mode: str, dest: Path, single: bool) -> EvalData:
    """One evaluation, or the per-state best/worst merge of several."""
    if single or len(evals) == 1:
        return load_evaluation(evals[0])
    return load_evaluation(combine_evaluations(evals, mode, dest))


W_RE = ALTRUISM_VARIANT  # <base>-w<w>
W_FREE = ("name", "altruism_weight")  # the MMDP reward (eq. 17) does not read the altruism weight
PAIRING_RULE = (
    "the MMDP reward (eq. 17) does not depend on the altruism weight w, so an MG run of "
    "`<base>-w<w>` without an MMDP evaluation of its own is paired with the MMDP evaluation of "
    "`<base>` or of another `<base>-w*` folder (in that order) whose game equals the MG game with "
    "`altruism_weight` and `name` left out"
)


def mmdp_partner(runs: Path, sc: str, mg_eval: Path) -> tuple[str, list[Path]]:
    """The scenario folder and MMDP evaluations that serve MG scenario ``sc`` (``PAIRING_RULE``):
    its own, else those of ``<base>`` or ``<base>-w*`` with the same game but for w and name."""
    own = find_evaluations(runs, sc, "mmdp")
    if own:
        return sc, own
    m = W_RE.match(sc)
    base = m.group("base") if m else sc
    others = sorted(
        d.name
        for d in runs.iterdir()
        if d.is_dir() and d.name != sc and (mm := W_RE.match(d.name)) and mm.group("base") == base
    )
    key = game_key(load_evaluation(mg_eval).meta["game"], W_FREE)
    for cand in [c for c in (base, *others) if c != sc]:
        ev = find_evaluations(runs, cand, "mmdp")
        if ev and game_key(load_evaluation(ev[0]).meta["game"], W_FREE) == key:
            return cand, ev
    return sc, []
