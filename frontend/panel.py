"""One operator's control panel (viser GUI of one browser): its own fields, choices and
tabs, over the engine and database every browser shares.

Layout (fits 1280×720 without scrolling for the job's first steps): the sensor column
docked left (LED image with the groove, the colour legend of the scene, the laser image,
the tracking error); the control column docked right — the hint what to do next and the
state above tabs *Teach* (source, speed, Start/Stop, live figures), *Paths* (save, show,
delete, compare), *Export*, *View* (layers, fit to work, view presets) and *Cell*.

Every callback runs through :meth:`Panel.run`: refused for a client not logged in and for
a control disabled now (checked on the server), a failure becomes a notification to that
client; deleting and replacing ask first in a modal.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import viser

from core.export.motion import summary_sentence
from core.teach.session import SessionState
from frontend.actions import ConsoleActions, SavedPath, path_label
from frontend.fields import number_field
from frontend.scene import LAYERS, SceneView, legend_html

NONE = "(none)"
SOURCES = ("simulated", "recording", "basler", "camera")
_UPLOT_SCALES: dict[str, Any] = {"x": {"time": False, "auto": True}, "y": {"auto": True}}
#: the fastest each live element of a panel is sent (s): the state, the hint and the
#: buttons go at once; the LED image ~6/s, the figures, the laser image and the plot less
MIN_INTERVAL_S = {"led": 0.15, "laser": 0.4, "status": 0.4, "tracking": 0.6}
#: pixels: the sensor column (images ~360 px wide) and the control column
SENSOR_WIDTH, CONTROL_WIDTH = 380, 390


def _blank(width: int = 640, height: int = 480) -> np.ndarray:
    return np.full((height, width, 3), 24, np.uint8)


class PanelHost(Protocol):
    """What a panel asks of the console that owns every panel."""

    def paths_changed(self) -> None:
        """Saved paths changed here: every panel re-reads them."""

    def layer_changed(self, layer: str, visible: bool) -> None:
        """A scene layer switched here: the shared scene and every panel follow."""

    def view(self, client: Any, preset: str) -> None:
        """Move this client's camera to a view preset."""


class Panel:
    def __init__(self, gui: viser.GuiApi, client: Any, actions: ConsoleActions,
                 scene: SceneView, lock: threading.RLock, host: PanelHost, *,
                 admitted: Callable[[Any], bool] = lambda _c: True) -> None:
        self.gui, self.client, self.actions, self.scene, self.lock = (gui, client, actions,
                                                                      scene, lock)
        self.host = host
        #: may this client act (logged in)?
        self.admitted = admitted
        self._paths: dict[str, SavedPath] = {}
        self._last_raw: Any = None  # the raw points of the state last shown
        self._saved_raw: Any = None  # … and of the state last saved
        self._error: Any = None  # the error notification on screen (replaced by the next)
        self._modal: Any = None
        #: the open question's answers (label → action)
        self.pending: dict[str, Callable[[Any], None]] = {}
        self.modal_buttons: dict[str, Any] = {}
        #: the operator changed the source after a session ended: show the idle sensor
        self.released = False
        self._shown: dict[str, object] = {}
        self._sent_at: dict[str, float] = {}
        gui.configure_theme(show_logo=False, show_share_button=False,
                            brand_color=(40, 110, 200))
        main = gui.main_panel
        main.dock_right()
        main.set_width(CONTROL_WIDTH)
        self.sensor_panel = gui.add_panel()
        with self.sensor_panel.add_tab("Sensor", icon="camera"):
            self.led = gui.add_image(_blank(), label="LED: groove (green measured, "
                                     "magenta bridged)", format="jpeg", jpeg_quality=80)
            self.legend = gui.add_html(legend_html(()))
            self.laser = gui.add_image(_blank(), label="Laser: stripe centres",
                                       format="jpeg", jpeg_quality=80)
            self.tracking = gui.add_uplot(
                (np.zeros(1), np.zeros(1)),
                ({"label": "t (s)"}, {"label": "tracking error (mm)", "stroke": "#e0503c",
                                      "width": 2}),
                title="Tracking error", scales=_UPLOT_SCALES, aspect=2.2)
        self.sensor_panel.dock_left()
        self.sensor_panel.set_width(SENSOR_WIDTH)

        self.headline = gui.add_markdown("starting…")
        tabs = gui.add_tab_group()
        with tabs.add_tab("Teach", icon="player-play"):
            start = actions.schema("start")
            self.source = gui.add_dropdown("Source", SOURCES, initial_value="simulated")
            pieces = actions.workpieces()
            current = actions.workpiece()
            self.workpiece = gui.add_dropdown(
                "Workpiece", pieces, initial_value=current.name
                if current is not None and current.name in pieces else pieces[0])
            self.recording = gui.add_dropdown("Recording", self._recording_options(),
                                              visible=False)
            camera = actions.schema("camera")
            self.camera = gui.add_dropdown("Camera", (NONE,), visible=False)
            self.exposure_led = number_field(gui, "LED exposure (µs)", camera,
                                             "exposure_led_us", 10.0, visible=False)
            self.exposure_laser = number_field(gui, "Laser exposure (µs)", camera,
                                               "exposure_laser_us", 10.0, visible=False)
            self.gain = number_field(gui, "Gain (dB)", camera, "gain_db", 0.1, visible=False)
            self.camera_note = gui.add_markdown("", visible=False)
            self._cameras: dict[str, str] = {}  # dropdown label → serial
            self.device = number_field(gui, "GenICam device (experimental)", start,
                                       "source.device", 1, visible=False)
            self.speed = number_field(gui, "Speed (mm/min)", start, "speed_mm_min", 10.0)
            self.start = gui.add_button("Start teaching", color="green", icon="player-play")
            self.stop = gui.add_button("Stop", color="red", icon="player-stop", disabled=True)
            self.status = gui.add_markdown("")
        with tabs.add_tab("Paths", icon="route"):
            self.name = gui.add_text("Path name", "seam")
            self.save = gui.add_button("Save path", icon="device-floppy", disabled=True)
            self.saved = gui.add_dropdown("Saved paths", (NONE,))
            self.show = gui.add_button("Show", icon="eye")
            self.hide = gui.add_button("Hide", icon="eye-off")
            self.delete = gui.add_button("Delete…", color="red", icon="trash")
            with gui.add_folder("Compare"):
                self.reference = gui.add_dropdown("Reference", (NONE,))
                self.other = gui.add_dropdown("Other", (NONE,))
                self.compare = gui.add_button("Compare", icon="chart-line")
                self.compare_text = gui.add_markdown("")
                self.compare_plot = gui.add_uplot(
                    (np.zeros(1), np.zeros(1)),
                    ({"label": "point"}, {"label": "deviation (mm)", "stroke": "#3c78e0",
                                          "width": 2}),
                    title="Deviation from the reference", scales=_UPLOT_SCALES, aspect=2.2,
                    visible=False)
        with tabs.add_tab("Export", icon="download"):
            formats = actions.formats()
            self._format_keys = {f"{title} ({key})": key for key, title in formats.items()}
            labels = tuple(self._format_keys)
            self.format = gui.add_dropdown("Format", labels, initial_value=labels[0])
            export = actions.schema("export")
            self.tcp_speed = number_field(gui, "Speed (mm/s)", export, "speed_mm_s", 0.1)
            self.travel = number_field(gui, "Travel angle (°, push > 0)", export,
                                       "travel_deg", 0.5)
            self.work = number_field(gui, "Work angle (°)", export, "work_deg", 0.5)
            self.approach = number_field(gui, "Approach (mm)", export, "approach_mm", 1.0)
            self.tolerance = number_field(gui, "Position tolerance (mm)", export,
                                          "chord_tolerance_mm", 0.01)
            self.ori_tolerance = number_field(gui, "Orientation tolerance (°)", export,
                                              "orientation_tolerance_deg", 0.05)
            self.weld = gui.add_checkbox("Weld (arc on)", False,
                                         hint="off: a dry run, the arc stays off")
            self.preview = gui.add_button("Preview program", icon="eye")
            self.download = gui.add_button("Download program", icon="download")
            self.preview_text = gui.add_markdown("")
        with tabs.add_tab("View", icon="eye"):
            gui.add_markdown("Layers (the scene is shared: every browser sees the switch)")
            self.layers = {key: gui.add_checkbox(title, scene.layers[key])
                           for key, title in LAYERS.items()}
            self.fit = gui.add_button("Fit to work", icon="zoom-in")
            self.views = gui.add_button_group("View", ("top", "side", "torch"))
        with tabs.add_tab("Cell", icon="robot"):
            self.cell_version = gui.add_markdown("")
            self.tcp_xyz = gui.add_vector3("Tool TCP (mm)", (0.0, 0.0, 300.0), step=0.1)
            self.tcp_rpy = gui.add_vector3("Tool TCP rx ry rz (°)", (0.0, 0.0, 0.0), step=0.1)
            cell = actions.schema("cell")
            self.tool_mass = number_field(gui, "Tool mass (kg)", cell, "tool.mass_kg", 0.1)
            self.tool_number = number_field(gui, "Tool number", cell, "tool.number", 1)
            self.wobj_xyz = gui.add_vector3("Work object (mm)", (0.0, 0.0, 0.0), step=0.1)
            self.wobj_rpy = gui.add_vector3("Work object rx ry rz (°)", (0.0, 0.0, 0.0),
                                            step=0.1)
            self.wobj_number = number_field(gui, "User frame number", cell,
                                            "work_object.number", 1)
            self.home = gui.add_text("Home joints (°, 6 or empty)", "")
            self.approach_speed = number_field(gui, "Approach speed (mm/s)", cell,
                                               "approach_speed_mm_s", 1.0)
            self.apply_cell = gui.add_button("Save cell setup", icon="device-floppy")

        self.source.on_update(self._guard(self.on_source))
        self.workpiece.on_update(self._guard(self.on_source))
        for widget in (self.camera, self.exposure_led, self.exposure_laser, self.gain):
            widget.on_update(self._guard(self.on_camera))
        self.start.on_click(self._guard(self.on_start))
        self.stop.on_click(self._guard(self.on_stop))
        self.save.on_click(self._guard(self.on_save))
        self.show.on_click(self._guard(self.on_show))
        self.hide.on_click(self._guard(self.on_hide))
        self.delete.on_click(self._guard(self.on_delete))
        self.download.on_click(self._guard(self.on_download))
        self.preview.on_click(self._guard(self.on_preview))
        self.apply_cell.on_click(self._guard(self.on_apply_cell))
        self.compare.on_click(self._guard(self.on_compare))
        self.fit.on_click(self._guard(lambda e: self.host.view(e.client, "fit")))
        self.views.on_click(self._guard(lambda e: self.host.view(e.client, self.views.value)))
        for key, box in self.layers.items():
            box.on_update(self._guard(self._layer_switch(key)))
        self.show_cell(actions.cell())

    # -- plumbing -------------------------------------------------------------------
    def _guard(self, fn: Callable[[viser.GuiEvent], None]) -> Callable[[viser.GuiEvent], None]:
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

    def close(self) -> None:
        """Forget this panel (its browser left); viser drops the client's GUI itself."""
        self._modal = None

    def _recording_options(self) -> tuple[str, ...]:
        return tuple(self.actions.recordings()) or (NONE,)

    def _selected(self, dropdown: viser.GuiDropdownHandle) -> SavedPath:
        chosen = self._paths.get(dropdown.value)
        if chosen is None:
            raise ValueError("no saved path selected: save one first")
        return chosen

    def _layer_switch(self, key: str) -> Callable[[viser.GuiEvent], None]:
        def switch(_: viser.GuiEvent) -> None:
            self.host.layer_changed(key, bool(self.layers[key].value))
        return switch

    def show_layer(self, key: str, visible: bool) -> None:
        self.layers[key].value = visible  # (a server-side set: the guard ignores it)

    def show_paths(self, paths: list[SavedPath]) -> None:
        """The saved paths in the three dropdowns (keeping this operator's choices; a new
        path is selected in the list and compared against the one before)."""
        known = set(self._paths)
        self._paths = {path_label(p): p for p in paths}
        options = tuple(self._paths) or (NONE,)
        new = bool(known) and options[0] not in known
        for dd in (self.saved, self.reference, self.other):
            previous = dd.value
            dd.options = options
            if previous in self._paths:
                dd.value = previous
            else:  # newest for the list and "other", the one before for the reference
                dd.value = options[min(1, len(options) - 1)] if dd is self.reference \
                    else options[0]
        if len(paths) >= 2 and (new or self.reference.value == self.other.value):
            # a new path, or both the same: compare the two newest
            self.other.value, self.reference.value = options[0], options[1]
        have = bool(paths)
        for button in (self.show, self.hide, self.delete, self.download, self.preview):
            button.disabled = not have
        self.compare.disabled = len(paths) < 2
        self.legend.content = legend_html(self.scene.saved_legend(self._paths_by_id()))

    def _paths_by_id(self) -> dict[int, str]:
        return {p.id: p.name for p in self._paths.values()}

    def _ask(self, title: str, text: str, choices: list[tuple[str, str | None,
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
            button.on_click(lambda event, label=button.label: self.answer(label, event))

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

    # -- callbacks ------------------------------------------------------------------
    def on_source(self, _: viser.GuiEvent) -> None:
        kind = self.source.value
        self.workpiece.visible = kind == "simulated"
        self.recording.visible = kind == "recording"
        self.device.visible = kind == "camera"
        basler = kind == "basler"
        for widget in (self.camera, self.exposure_led, self.exposure_laser, self.gain,
                       self.camera_note):
            widget.visible = basler
        if kind == "recording":
            self.recording.options = self._recording_options()
        if basler:
            self._list_cameras()
            if self._cameras:
                self.actions.select_camera(self.camera_settings())
        elif self.actions.cameras().selected is not None:
            self.actions.select_camera(None)  # the simulated twin again
        self.released = True  # setting up the next job: the idle sensor again

    def _list_cameras(self) -> None:
        """The camera dropdown from what the server enumerates now (serial and model)."""
        found = self.actions.cameras()
        self._cameras = {f"{c.model} {c.serial}" + (" (emulation)" if c.emulated else ""):
                         c.serial for c in found.cameras}
        options = tuple(self._cameras) or (NONE,)
        self.camera.options = options
        selected = found.selected.serial if found.selected is not None else None
        self.camera.value = next((label for label, serial in self._cameras.items()
                                  if serial == selected), options[0])
        self.camera_note.content = "" if self._cameras else \
            f"*no camera: {found.reason or 'pylon enumerates none'}*"

    def camera_settings(self) -> dict[str, Any]:
        """The camera and its exposures and gain as ``PUT /api/camera`` takes them."""
        serial = self._cameras.get(self.camera.value)
        if serial is None:
            raise ValueError("camera: no Basler camera found")
        return {"serial": serial, "exposure_led_us": float(self.exposure_led.value),
                "exposure_laser_us": float(self.exposure_laser.value),
                "gain_db": float(self.gain.value)}

    def on_camera(self, _: viser.GuiEvent) -> None:
        """A camera setting changed (idle only): the preview shows it at once."""
        if self.source.value == "basler" and self._cameras:
            self.actions.select_camera(self.camera_settings())
            self.released = True

    def source_request(self, kind: str) -> dict[str, Any]:
        """The source as ``POST /api/teach/start`` takes it."""
        if kind == "simulated":
            return {"kind": kind, "workpiece": self.workpiece.value}
        if kind == "recording":
            return {"kind": kind, "path": self.recording.value}
        if kind == "basler":
            return {"kind": kind, **self.camera_settings()}
        return {"kind": kind, "device": int(self.device.value)}

    def on_start(self, event: viser.GuiEvent) -> None:
        kind = self.source.value
        if kind == "recording" and self.recording.value == NONE:
            raise ValueError("no recording in the data folder's recordings/")
        self.start.disabled = True
        self.headline.content = "**Starting…**  \nstarting"
        try:
            self.actions.start({"source": self.source_request(kind),
                                "speed_mm_min": float(self.speed.value)})
        except Exception:
            self.start.disabled = False
            raise
        self.released = False
        self.notify(event.client, "Teaching started", f"source: {kind}")

    def on_stop(self, _: viser.GuiEvent) -> None:
        self.stop.disabled = True
        self.actions.stop()

    def on_save(self, event: viser.GuiEvent) -> None:
        name = self.name.value.strip()
        if not name:
            raise ValueError("path name: give the path a name")
        existing, free = self.actions.path_named(name)
        if existing is None:
            self._save(event, name, replace=False)
            return
        self._ask("Name already used",
                  f"A path named **{name}** exists: {path_label(existing)}.",
                  [(f"Save as '{free}'", "green",
                    lambda e: self._save(e, free, replace=False)),
                   (f"Replace #{existing.id}", "red",
                    lambda e: self._save(e, name, replace=True))])

    def _save(self, event: Any, name: str, replace: bool) -> None:
        saved = self.actions.save(name, replace=replace)
        self._saved_raw = self._last_raw  # this session's points are saved
        self.save.disabled = True
        self.name.value = saved.name
        self.host.paths_changed()
        self.saved.value = path_label(saved)
        self.notify(event.client, "Path replaced" if replace else "Path saved", path_label(saved))

    def on_show(self, _: viser.GuiEvent) -> None:
        chosen = self._selected(self.saved)
        path = self.actions.path(chosen.id)
        with self.lock:
            self.scene.show_saved(chosen.id, path)
        self.host.paths_changed()

    def on_hide(self, _: viser.GuiEvent) -> None:
        chosen = self._selected(self.saved)
        with self.lock:
            self.scene.hide_saved(chosen.id)
        self.host.paths_changed()

    def on_delete(self, _: viser.GuiEvent) -> None:
        chosen = self._selected(self.saved)
        self._ask("Delete path", f"Delete **{path_label(chosen)}** and its export history? "
                  "This cannot be undone.",
                  [("Delete", "red", lambda e: self._delete(e, chosen))])

    def _delete(self, event: Any, chosen: SavedPath) -> None:
        self.actions.delete(chosen.id)
        with self.lock:
            self.scene.hide_saved(chosen.id)
        self.host.paths_changed()
        self.notify(event.client, "Path deleted", path_label(chosen))

    def export_options(self) -> dict[str, Any]:
        """The export fields as the export request's options."""
        return {"speed_mm_s": float(self.tcp_speed.value),
                "travel_deg": float(self.travel.value), "work_deg": float(self.work.value),
                "approach_mm": float(self.approach.value),
                "chord_tolerance_mm": float(self.tolerance.value),
                "orientation_tolerance_deg": float(self.ori_tolerance.value),
                "weld": bool(self.weld.value)}

    def on_preview(self, _: viser.GuiEvent) -> None:
        chosen = self._selected(self.saved)
        fmt = self._format_keys[self.format.value]
        pv = self.actions.preview_export(chosen.id, fmt, self.export_options())
        s = pv.summary
        lines = [f"**{pv.filename}** · {path_label(chosen)}"]
        if s:
            lines.append(f"{summary_sentence(s)}  \n"
                         f"{s['length_mm']:.1f} mm · {s['duration_s']:.1f} s at "
                         f"{float(self.tcp_speed.value):g} mm/s · "
                         + ("**weld on**" if self.weld.value else "dry run"))
        lines += [f"- {n}" for n in pv.notes]
        self.preview_text.content = "  \n".join(lines) + "\n\n```\n" + "\n".join(
            pv.head[:25]) + "\n```"
        with self.lock:
            self.scene.show_saved(chosen.id, self.actions.path(chosen.id))
            if pv.frames:
                self.scene.show_torch_frames(
                    np.array([f["position_mm"] for f in pv.frames]),
                    np.array([f["quaternion_wxyz"] for f in pv.frames]))
            else:
                self.scene.hide_torch_frames()
        self.host.paths_changed()

    def show_cell(self, current: Any) -> None:
        """The stored cell setup in the fields."""
        c = current.setup
        self.cell_version.content = f"cell setup version {current.version}" + (
            " (built-in default)" if current.version == 0 else "")
        self.tcp_xyz.value = tuple(c.tool.tcp.position_mm)
        self.tcp_rpy.value = tuple(c.tool.tcp.rpy_deg)
        self.tool_mass.value = c.tool.mass_kg
        self.tool_number.value = c.tool.number
        self.wobj_xyz.value = tuple(c.work_object.pose.position_mm)
        self.wobj_rpy.value = tuple(c.work_object.pose.rpy_deg)
        self.wobj_number.value = c.work_object.number
        self.home.value = "" if c.home_joints_deg is None else ", ".join(
            f"{v:g}" for v in c.home_joints_deg)
        self.approach_speed.value = c.approach_speed_mm_s

    def on_apply_cell(self, event: viser.GuiEvent) -> None:
        setup = self.actions.cell().setup.model_dump(mode="json")
        home = self.home.value.strip()
        try:
            joints = None if not home else [float(v) for v in home.replace(",", " ").split()]
        except ValueError:
            raise ValueError("home joints: 6 numbers (degrees) or empty") from None
        setup["tool"].update(tcp={"position_mm": list(self.tcp_xyz.value),
                                  "rpy_deg": list(self.tcp_rpy.value)},
                             mass_kg=float(self.tool_mass.value),
                             number=int(self.tool_number.value))
        setup["work_object"] = {"pose": {"position_mm": list(self.wobj_xyz.value),
                                         "rpy_deg": list(self.wobj_rpy.value)},
                                "number": int(self.wobj_number.value)}
        setup["home_joints_deg"] = joints
        setup["approach_speed_mm_s"] = float(self.approach_speed.value)
        saved = self.actions.put_cell(setup)
        self.show_cell(saved)
        self.notify(event.client, "Cell setup saved", f"version {saved.version}")

    def on_download(self, event: viser.GuiEvent) -> None:
        chosen = self._selected(self.saved)
        fmt = self._format_keys[self.format.value]
        result = self.actions.export(chosen.id, fmt, self.export_options())
        event.client.send_file_download(result.filename, result.content,
                                        save_immediately=True)
        body = result.filename + ("".join(f"\n{n}" for n in result.notes))
        self.notify(event.client, "Program exported", body)

    def on_compare(self, _: viser.GuiEvent) -> None:
        ref, other = self._selected(self.reference), self._selected(self.other)
        if ref.id == other.id:
            raise ValueError("compare: choose two different paths")
        c = self.actions.compare(ref.id, other.id)
        off = np.round(c.mean_offset_mm, 4) + 0.0  # (no "-0.0000")
        self.compare_text.content = (
            f"**{other.name}** against **{ref.name}**  \n"
            f"max {c.max_mm:.4f} mm · RMS {c.rms_mm:.4f} mm  \n"
            f"mean offset [{off[0]:+.4f}, {off[1]:+.4f}, {off[2]:+.4f}] mm  \n"
            f"rotation {c.rotation_deg:.3f}°")
        self.compare_plot.data = (np.arange(len(c.deviation_mm), dtype=float),
                                  np.asarray(c.deviation_mm, float))
        self.compare_plot.visible = True

    # -- state ------------------------------------------------------------------------
    def _due(self, key: str) -> bool:
        """May ``key`` be sent now? At most every :data:`MIN_INTERVAL_S` seconds: the
        browser (often software WebGL on a cell PC) stays free for the operator's
        clicks; the newest value is sent at the next refresh after the interval."""
        now = time.monotonic()
        if now - self._sent_at.get(key, -1e9) < MIN_INTERVAL_S.get(key, 0.0):
            return False
        self._sent_at[key] = now
        return True

    def set_text(self, handle: Any, key: str, content: str, urgent: bool = False) -> None:
        """Set a markdown's content when it changed (nothing sent otherwise); ``urgent``
        (not live: the end, idle) skips the rate limit."""
        if self._shown.get(key) != content and (urgent or self._due(key)):
            self._shown[key] = content
            handle.content = content

    def set_image(self, handle: Any, key: str, image: np.ndarray | None,
                  urgent: bool = False) -> None:
        """Set an image when it is a new one (by identity)."""
        if image is not None and self._shown.get(key) is not image and \
                (urgent or self._due(key)):
            self._shown[key] = image
            handle.image = image

    def sync(self, st: SessionState | None) -> None:
        """Enable the controls the state allows."""
        running = st is not None and not st.finished
        self.start.disabled = running
        self.stop.disabled = not running
        for widget in (self.source, self.workpiece, self.recording, self.device, self.speed,
                       self.camera, self.exposure_led, self.exposure_laser, self.gain):
            widget.disabled = running
        # (disabled again once these points are saved; new points enable it)
        self._last_raw = st.raw if st is not None else None
        self.save.disabled = st is None or not st.raw or st.raw is self._saved_raw

    def show_tracking(self, history: tuple[tuple[float, float], ...],
                      urgent: bool = False) -> None:
        if len(history) < 2 or self._shown.get("tracking") is history or \
                not (urgent or self._due("tracking")):
            return
        self._shown["tracking"] = history
        h = np.asarray(history, float)
        self.tracking.data = (h[:, 0] - h[-1, 0], h[:, 1])
