"""One operator's control panel (viser GUI of one browser): its own fields, choices and
tabs, over the engine and database every browser shares.

Layout (fits 1280×720 without scrolling for the job's first steps): the sensor column
docked left (LED image with the groove, the colour legend of the scene, the laser image,
the tracking error); the control column docked right — the hint what to do next and the
state above tabs *Teach* (source, speed, Start/Stop, live figures), *Paths* (save, show,
delete, compare), *Export*, *Robot* (the program check, the arm played along the
path), *View* (layers, fit to work, view presets) and *Cell*.

Each tab is a module of ``frontend/tabs/`` (its widgets and callbacks); this shell lays
them out and holds what they share. Every callback runs through :meth:`Panel.run`:
refused for a client not logged in and for a control disabled now (checked on the
server), a failure becomes a notification to that client; deleting and replacing ask
first in a modal.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import viser

from core.teach.session import SessionState
from frontend.actions import ConsoleActions, SavedPath
from frontend.plots import tracking_plot
from frontend.scene import SceneView, legend_html
from frontend.tabhost import Colour, PanelHost
from frontend.tabs.calibrate import CalibrateTab
from frontend.tabs.cell import CellTab
from frontend.tabs.export import ExportTab
from frontend.tabs.inspect import InspectTab
from frontend.tabs.paths import PathsTab
from frontend.tabs.robot import RobotTab
from frontend.tabs.teach import TeachTab
from frontend.tabs.view import ViewTab
from frontend.throttle import Throttle

#: the fastest each live element of a panel is sent (s): the state, the hint and the
#: buttons go at once; the LED image ~6/s, the figures, the laser image and the plot less
MIN_INTERVAL_S = {"led": 0.15, "laser": 0.4, "status": 0.4, "tracking": 0.6}
#: pixels: the sensor column (images ~360 px wide) and the control column
SENSOR_WIDTH, CONTROL_WIDTH = 380, 390


def _blank(width: int = 640, height: int = 480) -> np.ndarray:
    return np.full((height, width, 3), 24, np.uint8)


class Panel:
    def __init__(self, gui: viser.GuiApi, client: Any, actions: ConsoleActions,
                 scene: SceneView, lock: threading.RLock, host: PanelHost, *,
                 admitted: Callable[[Any], bool] = lambda _c: True,
                 throttle: Throttle | None = None) -> None:
        self.gui, self.client, self.actions, self.scene, self.lock = (gui, client, actions,
                                                                      scene, lock)
        self.host = host
        #: may this client act (logged in)?
        self.admitted = admitted
        self._error: Any = None  # the error notification on screen (replaced by the next)
        self._modal: Any = None
        #: the open question's answers (label → action)
        self.pending: dict[str, Callable[[Any], None]] = {}
        self.modal_buttons: dict[str, Any] = {}
        #: the operator changed the source after a session ended: show the idle sensor
        self.released = False
        self._shown: dict[str, object] = {}
        self.throttle = throttle or Throttle(MIN_INTERVAL_S)
        gui.configure_theme(show_logo=False, show_share_button=False,
                            brand_color=(40, 110, 200))
        main = gui.main_panel
        main.dock_right()
        main.set_width(CONTROL_WIDTH)
        self.sensor_panel = gui.add_panel()
        with self.sensor_panel.add_tab("Sensor", icon=viser.Icon.CAMERA):
            self.led = gui.add_image(_blank(), label="LED: groove (green measured, "
                                     "magenta bridged)", format="jpeg", jpeg_quality=80)
            self.legend = gui.add_html(legend_html(()))
            self.laser = gui.add_image(_blank(), label="Laser: stripe centres",
                                       format="jpeg", jpeg_quality=80)
            self.tracking = tracking_plot(gui)
        self.sensor_panel.dock_left()
        self.sensor_panel.set_width(SENSOR_WIDTH)

        self.headline = gui.add_markdown("starting…")
        tabs = gui.add_tab_group()
        with tabs.add_tab("Teach", icon=viser.Icon.PLAYER_PLAY):
            self.teach = TeachTab(self)
        with tabs.add_tab("Paths", icon=viser.Icon.ROUTE):
            self.paths = PathsTab(self)
        with tabs.add_tab("Export", icon=viser.Icon.DOWNLOAD):
            self.export = ExportTab(self)
        with tabs.add_tab("Robot", icon=viser.Icon.ROBOT):
            self.robot = RobotTab(self)
        with tabs.add_tab("Inspect", icon=viser.Icon.RULER_MEASURE):
            self.inspection = InspectTab(self)
        with tabs.add_tab("View", icon=viser.Icon.EYE):
            self.view = ViewTab(self)
        with tabs.add_tab("Cell", icon=viser.Icon.ROBOT):
            self.cell = CellTab(self)
        with tabs.add_tab("Calibrate", icon=viser.Icon.TARGET):
            self.calibrate = CalibrateTab(self)

    # -- what the tabs share ------------------------------------------------------------
    def guard(self, fn: Callable[[viser.GuiEvent], None]) -> Callable[[viser.GuiEvent], None]:
        """``fn`` as a widget's callback: through :meth:`run`, and never for a value set
        here on the server."""
        def guarded(event: viser.GuiEvent) -> None:
            if event.client is None:  # a value set here on the server: not an operator
                return
            self.run(fn, event)
        return guarded

    def run(self, fn: Callable[[viser.GuiEvent], None], event: Any) -> bool:
        """Run a control's callback — only for a logged-in client (when the console has a
        token) and never for a control that is disabled now (a disabled button is also
        refused here, on the server); a failure becomes a notification to the client that
        clicked (with the reason). True when it succeeded."""
        if not self.admitted(event.client):
            self.notify(event.client, "Not logged in", "log in with the console's token "
                        "first", error=True)
            return False
        target = getattr(event, "target", None)
        if target is not None and getattr(target, "disabled", False):
            self.notify(event.client, "Not available now", "this control is disabled in "
                        "the current state", error=True)
            return False
        try:
            fn(event)
            return True
        except Exception as exc:  # shown to the operator, never a frozen page
            self.notify(event.client, "Failed", f"{exc}", error=True)
            return False

    def notify(self, client: Any, title: str, body: str, error: bool = False) -> None:
        """A notification for ``client`` (this panel's browser when None): successes
        close by themselves; an error stays until dismissed or replaced by the next
        notification of this panel."""
        target = client if client is not None else self.client
        if target is None:
            return
        if self._error is not None and target is self.client:
            try:
                self._error.remove()
            except Exception:  # already closed by the operator
                pass
            self._error = None
        handle = target.add_notification(title, body, color="red" if error else "green",
                                         auto_close_seconds=None if error else 5.0)
        if error and target is self.client:
            self._error = handle

    def ask(self, title: str, text: str, choices: list[tuple[str, Colour | None,
                                                             Callable[[Any], None]]]
            ) -> None:
        """A modal with ``text`` and one button per choice (label, colour, action) and
        Cancel; a button closes it and runs its action (:meth:`answer`)."""
        self.answer("Cancel", None)  # (one question at a time)
        with self.gui.add_modal(title) as modal:
            self.gui.add_markdown(text)
            buttons = [self.gui.add_button(label, color=colour)
                       for label, colour, _ in choices + [("Cancel", None, lambda _e: None)]]
        self._modal = modal
        self.pending = {label: action for label, _, action in choices}
        self.modal_buttons = {b.label: b for b in buttons}
        for button in buttons:
            button.on_click(self._answers(button.label))

    def _answers(self, label: str) -> Callable[[viser.GuiEvent], None]:
        def on_click(event: viser.GuiEvent) -> None:
            self.answer(label, event)
        return on_click

    def answer(self, label: str, event: Any) -> bool:
        """The operator's answer to the open question: its action runs (through
        :meth:`run`, so refused for a client not logged in); Cancel only closes."""
        if self._modal is not None:
            self._modal.close()
            self._modal = None
        action = self.pending.pop(label, None)
        self.pending = {}
        if action is None or event is None or event.client is None:
            return False
        return self.run(action, event)

    def close(self) -> None:
        """Forget this panel (its browser left); viser drops the client's GUI itself."""
        self._modal = None

    def selected_path(self) -> SavedPath:
        return self.paths.selected()

    def saved_paths(self) -> dict[str, SavedPath]:
        return self.paths.paths

    def export_choice(self) -> tuple[str, dict[str, Any]]:
        return self.export.format_keys[self.export.format.value], self.export.options()

    # -- what the console shows on every panel --------------------------------------------
    def show_paths(self, paths: Sequence[SavedPath]) -> None:
        self.paths.show_paths(paths)
        self.export.enable(bool(paths))
        self.robot.enable(bool(paths))
        self.inspection.enable(bool(paths))

    def show_layer(self, key: str, visible: bool) -> None:
        self.view.show_layer(key, visible)

    def set_text(self, handle: Any, key: str, content: str, urgent: bool = False) -> None:
        """Set a markdown's content when it changed (nothing sent otherwise); ``urgent``
        (not live: the end, idle) skips the rate limit (:data:`MIN_INTERVAL_S`: the
        browser, often software WebGL on a cell PC, stays free for the operator's
        clicks; the newest value is sent at the next refresh after the interval)."""
        if self._shown.get(key) != content and self.throttle.due(key, urgent=urgent):
            self._shown[key] = content
            handle.content = content

    def set_image(self, handle: Any, key: str, image: np.ndarray | None,
                  urgent: bool = False) -> None:
        """Set an image when it is a new one (by identity)."""
        if image is not None and self._shown.get(key) is not image and \
                self.throttle.due(key, urgent=urgent):
            self._shown[key] = image
            handle.image = image

    def sync(self, st: SessionState | None, *, preparing: bool = False) -> None:
        """Enable the controls the state allows (no Start while ``preparing`` the
        vision kernels)."""
        self.teach.sync(st, preparing=preparing)
        self.paths.sync(st)
        self.cell.sync_stage()

    def show_tracking(self, history: tuple[tuple[float, float], ...],
                      urgent: bool = False) -> None:
        if len(history) < 2 or self._shown.get("tracking") is history or \
                not self.throttle.due("tracking", urgent=urgent):
            return
        self._shown["tracking"] = history
        h = np.asarray(history, float)
        self.tracking.data = (h[:, 0] - h[-1, 0], h[:, 1])
