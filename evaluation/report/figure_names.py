"""File names of the report: its tables' files and its figures' stems (each figure saved as
``<stem>.png`` and ``.pdf``), named once for the code that writes them and the code that finds them
(results/, the main job's summary, the campaign's checks); light to import, unlike the report itself."""

from __future__ import annotations

REPORT_DIR = "report"  # the report's folder in a runs folder (by default)
REPORT_MD = "report.md"  # the report's text: Table 3, sources, critical states, sections
TABLE3_CSV = "table3.csv"  # Table 3: of every scenario in the report's folder, of one in its own
TABLE3_MD = "table3.md"
TABLE3_TEX = "table3.tex"
TABLE3_SEEDS_CSV = (
    "table3_seeds.csv"  # Table 3 per MG seed (each against the same optimum), with its Nash gap
)
SPOA_CSV = "spoa.csv"  # a scenario's sPoA per state
SPOA_SEEDS_CSV = "spoa_seeds.csv"  # per MG seed and fire: V_MG and sPoA against the same optimum
SPOA_JSON = "spoa.json"  # a scenario's summary and the evaluations it compares
OPTIMALITY_CSV = "optimality.csv"  # the MMDP side against the cooperative references, per state
NASHGAP_AGENTS_CSV = "nashgap_agents.csv"  # each MG agent's Nash gain
NASHGAP_CANDIDATES_CSV = "nashgap_candidates.csv"  # every candidate's gain on the selection stream
BEHAVIOUR_CSV = "behaviour.csv"  # the behaviour metrics at the chosen fires

FIG5_STEM = "fig5_spoa"  # every scenario's sPoA map

SPOA_HEATMAP = "spoa_heatmap"  # a scenario's sPoA map with its critical states
DECOMPOSITION_HEATMAP = "decomposition_heatmap"  # sPoA beside its two factors (a w = 1 control)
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
