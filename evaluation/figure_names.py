"""File stems of the report's figures (each saved as ``<stem>.png`` and ``.pdf``), named once for
the code that draws them and the code that finds them (results/, the main job's summary, the
campaign's checks); light to import, unlike the report itself."""

from __future__ import annotations

SPOA_HEATMAP = "spoa_heatmap"  # a scenario's sPoA map with its critical states
TRUST_HEATMAP = "trust_heatmap"  # a scenario's sPoA beside what says how far to trust it
FIG4_STEM = "fig4_learning_curves"  # a scenario's learning curves, MG beside MMDP (and its .csv)
FIG7_STEM = "fig7_wind"  # a windy scenario's wind field beside its sPoA
FIG8_PREFIX = "fig8_"  # how every Fig. 8 file's stem starts
BEHAVIOUR_KINDS = ("spider", "visitation")  # the behaviour figures drawn at each chosen fire


def fig8_stem(base: str) -> str:
    """The file stem of Fig. 8 for the altruism family of scenario ``base``."""
    return f"{FIG8_PREFIX}dpoa_vs_w" if base == "scenario1" else f"{FIG8_PREFIX}{base}_dpoa_vs_w"


def behaviour_stem(kind: str, tag: str, cell: tuple[int, int]) -> str:
    """The stem of a behaviour figure, ``kind`` one of ``BEHAVIOUR_KINDS``, at the fire ``cell``
    chosen as ``tag`` (``high`` or ``low`` sPoA, or ``chosen`` by the campaign)."""
    return f"{kind}_{tag}_{cell[0]}_{cell[1]}"
