"""The console's two line plots (uPlot through viser): the tracking error over time and a
path's deviation from a reference."""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

_SCALES: dict[str, Any] = {"x": {"time": False, "auto": True}, "y": {"auto": True}}


def _plot(gui: viser.GuiApi, x_label: str, y_label: str, title: str, colour: str,
          visible: bool = True) -> viser.GuiUplotHandle:
    return gui.add_uplot((np.zeros(1), np.zeros(1)),
                         ({"label": x_label}, {"label": y_label, "stroke": colour, "width": 2}),
                         title=title, scales=_SCALES, aspect=2.2, visible=visible)


def tracking_plot(gui: viser.GuiApi) -> viser.GuiUplotHandle:
    """Tracking error (mm) against time (s, 0 = now)."""
    return _plot(gui, "t (s)", "tracking error (mm)", "Tracking error", "#e0503c")


def deviation_plot(gui: viser.GuiApi) -> viser.GuiUplotHandle:
    """Deviation (mm) per point of the compared path; hidden until a comparison."""
    return _plot(gui, "point", "deviation (mm)", "Deviation from the reference", "#3c78e0",
                 visible=False)
