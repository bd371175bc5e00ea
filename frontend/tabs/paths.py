"""*Paths*: save the taught path (asking before a name is reused), show, hide and delete
saved paths (asking first), compare two of them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import viser

from core.teach.session import SessionState
from frontend.actions import SavedPath, path_label
from frontend.fields import set_value
from frontend.plots import deviation_plot
from frontend.scene import legend_html
from frontend.tabhost import TabHost
from frontend.tabs import NONE


class PathsTab:
    def __init__(self, panel: TabHost) -> None:
        self.panel = panel
        gui, guard = panel.gui, panel.guard
        #: dropdown label → saved path
        self.paths: dict[str, SavedPath] = {}
        self._last_raw: Any = None  # the raw points of the state last shown
        self._saved_raw: Any = None  # … and of the state last saved
        self.name = gui.add_text("Path name", "seam")
        self.save = gui.add_button("Save path", icon=viser.Icon.DEVICE_FLOPPY, disabled=True)
        self.save.on_click(guard(self.on_save))
        self.saved = gui.add_dropdown("Saved paths", (NONE,))
        self.show = gui.add_button("Show", icon=viser.Icon.EYE, disabled=True)
        self.show.on_click(guard(self.on_show))
        self.hide = gui.add_button("Hide", icon=viser.Icon.EYE_OFF, disabled=True)
        self.hide.on_click(guard(self.on_hide))
        self.delete = gui.add_button("Delete…", color="red", icon=viser.Icon.TRASH, disabled=True)
        self.delete.on_click(guard(self.on_delete))
        with gui.add_folder("Compare"):
            self.reference = gui.add_dropdown("Reference", (NONE,))
            self.other = gui.add_dropdown("Other", (NONE,))
            self.compare = gui.add_button("Compare", icon=viser.Icon.CHART_LINE)
            self.compare.on_click(guard(self.on_compare))
            self.compare_text = gui.add_markdown("")
            self.compare_plot = deviation_plot(gui)

    def selected(self, dropdown: viser.GuiDropdownHandle | None = None) -> SavedPath:
        """The saved path chosen in ``dropdown`` (the list by default)."""
        chosen = self.paths.get((dropdown or self.saved).value)
        if chosen is None:
            raise ValueError("no saved path selected: save one first")
        return chosen

    def show_paths(self, paths: Sequence[SavedPath]) -> None:
        """The saved paths in the three dropdowns (keeping this operator's choices; a new
        path is selected in the list and compared against the one before)."""
        known = set(self.paths)
        self.paths = {path_label(p): p for p in paths}
        options = tuple(self.paths) or (NONE,)
        new = bool(known) and options[0] not in known
        for dd in (self.saved, self.reference, self.other):
            previous = dd.value
            dd.options = options
            if previous in self.paths:
                set_value(dd, previous)
            else:  # newest for the list and "other", the one before for the reference
                set_value(dd, options[min(1, len(options) - 1)] if dd is self.reference
                          else options[0])
        if len(paths) >= 2 and (new or self.reference.value == self.other.value):
            # a new path, or both the same: compare the two newest
            set_value(self.other, options[0])
            set_value(self.reference, options[1])
        for button in (self.show, self.hide, self.delete):
            button.disabled = not paths
        self.compare.disabled = len(paths) < 2
        self.panel.legend.content = legend_html(self.panel.scene.saved_legend(
            {p.id: p.name for p in self.paths.values()}))

    def sync(self, st: SessionState | None) -> None:
        """Save is enabled by new points (and disabled again once they are saved)."""
        self._last_raw = st.raw if st is not None else None
        self.save.disabled = st is None or not st.raw or st.raw is self._saved_raw

    def on_save(self, event: viser.GuiEvent) -> None:
        name = self.name.value.strip()
        if not name:
            raise ValueError("path name: give the path a name")
        existing, free = self.panel.actions.path_named(name)
        if existing is None:
            self._save(event, name, replace=False)
            return
        self.panel.ask("Name already used",
                       f"A path named **{name}** exists: {path_label(existing)}.",
                       [(f"Save as '{free}'", "green",
                         lambda e: self._save(e, free, replace=False)),
                        (f"Replace #{existing.id}", "red",
                         lambda e: self._save(e, name, replace=True))])

    def _save(self, event: Any, name: str, replace: bool) -> None:
        saved = self.panel.actions.save(name, replace=replace)
        self._saved_raw = self._last_raw  # this session's points are saved
        self.save.disabled = True
        set_value(self.name, saved.name)
        self.panel.host.paths_changed()
        set_value(self.saved, path_label(saved))
        self.panel.notify(event.client, "Path replaced" if replace else "Path saved",
                          path_label(saved))

    def on_show(self, _: viser.GuiEvent) -> None:
        chosen = self.selected()
        path = self.panel.actions.path(chosen.id)
        with self.panel.lock:
            self.panel.scene.show_saved(chosen.id, path)
        self.panel.host.paths_changed()

    def on_hide(self, _: viser.GuiEvent) -> None:
        chosen = self.selected()
        with self.panel.lock:
            self.panel.scene.hide_saved(chosen.id)
        self.panel.host.paths_changed()

    def on_delete(self, _: viser.GuiEvent) -> None:
        chosen = self.selected()
        self.panel.ask("Delete path", f"Delete **{path_label(chosen)}** and its export "
                       "history? This cannot be undone.",
                       [("Delete", "red", lambda e: self._delete(e, chosen))])

    def _delete(self, event: Any, chosen: SavedPath) -> None:
        self.panel.actions.delete(chosen.id)
        with self.panel.lock:
            self.panel.scene.hide_saved(chosen.id)
        self.panel.host.paths_changed()
        self.panel.notify(event.client, "Path deleted", path_label(chosen))

    def on_compare(self, _: viser.GuiEvent) -> None:
        ref, other = self.selected(self.reference), self.selected(self.other)
        if ref.id == other.id:
            raise ValueError("compare: choose two different paths")
        c = self.panel.actions.compare(ref.id, other.id)
        off = np.round(c.mean_offset_mm, 4) + 0.0  # (no "-0.0000")
        self.compare_text.content = (
            f"**{other.name}** against **{ref.name}**  \n"
            f"max {c.max_mm:.4f} mm · RMS {c.rms_mm:.4f} mm  \n"
            f"mean offset [{off[0]:+.4f}, {off[1]:+.4f}, {off[2]:+.4f}] mm  \n"
            f"rotation {c.rotation_deg:.3f}°")
        self.compare_plot.data = (np.arange(len(c.deviation_mm), dtype=float),
                                  np.asarray(c.deviation_mm, float))
        self.compare_plot.visible = True
