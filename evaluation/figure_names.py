"""File stems of the report's figures that other code finds by name (results/, the campaign's
checks); light to import, unlike the report itself."""

from __future__ import annotations

FIG8_PREFIX = "fig8_"  # how every Fig. 8 file's stem starts


def fig8_stem(base: str) -> str:
    """The file stem of Fig. 8 for the altruism family of scenario ``base``."""
    return f"{FIG8_PREFIX}dpoa_vs_w" if base == "scenario1" else f"{FIG8_PREFIX}{base}_dpoa_vs_w"
