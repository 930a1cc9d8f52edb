"""Figures: the panels of one figure share their cell coordinates."""

import numpy as np
import pandas as pd

from evaluation.report.plots import wind_panels
from wildfire import load_scenario


def test_the_wind_panel_labels_cells_where_the_spoa_heatmap_beside_it_does():
    cfg = load_scenario("windy1")
    xs, ys = zip(*cfg.initial_fire_centers(), strict=True)
    table = pd.DataFrame({"x": xs, "y": ys, "spoa": np.linspace(1.0, 2.0, len(xs))})
    fig = wind_panels(cfg, table)
    wind, spoa = fig.axes[0], fig.axes[1]
    for get_ticks, get_labels in (("get_xticks", "get_xticklabels"), ("get_yticks", "get_yticklabels")):
        assert np.array_equal(getattr(wind, get_ticks)(), getattr(spoa, get_ticks)())
        labels = [t.get_text() for t in getattr(wind, get_labels)()]
        assert labels == [t.get_text() for t in getattr(spoa, get_labels)()]
        # a label k sits at the centre k + 0.5 of cell k, on both panels
        assert all(
            float(t) == int(lab) + 0.5 for t, lab in zip(getattr(wind, get_ticks)(), labels, strict=True)
        )
    assert wind.get_xlim() == spoa.get_xlim() and wind.get_ylim() == spoa.get_ylim()
    arrows = wind.collections[0].get_offsets()  # the quiver: one arrow at each cell's centre
    assert {(float(x), float(y)) for x, y in arrows} == {
        (x + 0.5, y + 0.5) for y in range(cfg.n) for x in range(cfg.n)
    }
