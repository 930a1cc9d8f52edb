"""The report: Table 3, figures, the behaviour and mid-fire sections, the learning curves, and the explorer page with its assets."""
