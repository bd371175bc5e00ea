"""The control panel (viser GUI): live images, status, tracking error plot, and the
controls of the whole job — teach, save, show, delete, export, compare. Buttons follow
the engine's state; a failed action shows a notification with the reason (the page never
freezes: every callback catches)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from core.groove import GrooveDetection
from core.session import SessionState
from frontend.actions import ConsoleActions, SavedPath, StartOptions
from frontend.scene import SceneView

NONE = "(none)"
SOURCES = ("simulated", "recording", "camera")
_UPLOT_SCALES: dict[str, Any] = {"x": {"time": False, "auto": True}, "y": {"auto": True}}


def _blank(width: int = 640, height: int = 480) -> np.ndarray:
    return np.full((height, width, 3), 24, np.uint8)


def groove_line(groove: GrooveDetection | None) -> str:
    """The last LED frame's groove in one line: how much of it was measured (the rest
    bridged over scratches, tacks, glare), its mean confidence, and seam ends in view."""
    if groove is None:
        return "groove —"
    if not groove.valid:
        return f"groove not found: {groove.reason}"
    measured = ~np.asarray(groove.interpolated, bool)
    conf = np.asarray(groove.confidence, float)
    mean = float(conf.mean()) if conf.size else float(measured.mean())
    ends = [side for side, e in zip(("left", "right"), groove.ends, strict=True) if e]
    return (f"groove {100.0 * measured.mean():.0f} % measured · confidence {mean:.2f}"
            + (f" · seam ends in view ({', '.join(ends)})" if ends else ""))


#: what to do next, per session state (the status block's first line)
HINTS = {
    "idle": "Choose a source and press *Start teaching*.",
    "starting": "Starting… the sensor is being opened; *Stop* cancels.",
    "running": "Teaching: the path grows in the scene; *Stop* ends it and keeps the path.",
    "finishing": "Processing the path…",
    "done": "Done: name the path and *Save path*, then export it.",
    "error": "Stopped by an error (below): fix the source and start again.",
}


def status_markdown(st: SessionState | None, generation: int, path_points: int,
                    path_length_mm: float, gap_mm: float, idle_note: str = "") -> str:
    """The status block of the panel (markdown): a hint what to do next, then the
    figures."""
    if st is None:
        return f"{HINTS['idle']}  \n**idle** · no session yet{idle_note}"
    t = st.timings_ms
    stages = " · ".join(f"{k} {t[k]:.1f} ms" for k in ("groove", "laser", "fusion",
                                                        "tracking", "frame") if k in t)
    lines = [HINTS.get(st.state, ""), f"**{st.state}** · session {generation} · {st.source}",
             f"{st.fps:.1f} frames/s · frames {st.frames} (LED {st.led_frames}, "
             f"laser {st.laser_frames}, dropped {st.dropped})",
             stages or "no timings yet",
             f"points taught {path_points} · path {path_length_mm:.1f} mm · gap "
             + (f"{gap_mm:.3f} mm" if np.isfinite(gap_mm) else "—"),
             "tracking error " + (f"{st.tracking_error_mm:+.3f} mm"
                                  if np.isfinite(st.tracking_error_mm) else "—")]
    if st.state == "done" and st.path is not None:
        lines += summary_lines(st)  # a normal end: what was taught, not the last hiccup
    else:
        lines.append(groove_line(st.groove))
    if st.reason:
        lines.append(f"end: {st.reason}")
    if st.last_problem and st.state != "done":
        lines.append(f"last problem: {st.last_problem}")
    return "  \n".join(lines) + idle_note


def summary_lines(st: SessionState) -> list[str]:
    """The end-of-teaching summary: the path's length and points, the gap width's
    min/median/max, the share of bridged (low-confidence) points, the tracking error and
    the frames dropped."""
    path = st.path
    assert path is not None
    out = [f"**taught** {len(path)} points over {path.length_mm:.1f} mm"]
    w = path.width[np.isfinite(path.width)] if len(path.width) else np.zeros(0)
    if w.size:
        out.append(f"gap width min {w.min():.3f} · median {np.median(w):.3f} · max "
                   f"{w.max():.3f} mm")
    if len(path.confidence) == len(path) and len(path):
        out.append(f"bridged {100.0 * float(np.mean(path.confidence < 0.5)):.0f} % of the "
                   f"path · mean confidence {float(np.mean(path.confidence)):.2f}")
    step = path.step[np.isfinite(path.step)] if len(path.step) else np.zeros(0)
    if step.size and float(np.median(step)) > 0.02:
        out.append(f"high-low step median {np.median(step):.3f} mm")
    err = np.array([e for _, e in st.tracking])
    out.append("tracking error RMS " + (f"{np.sqrt(np.mean(err**2)):.3f} mm" if err.size
                                        else "—") + f" · frames dropped {st.dropped}")
    return out


class Panel:
    def __init__(self, server: viser.ViserServer, actions: ConsoleActions, scene: SceneView,
                 lock: threading.RLock, admitted: Callable[[Any], bool] = lambda _c: True
                 ) -> None:
        self.server, self.actions, self.scene, self.lock = server, actions, scene, lock
        #: may this client act (logged in)?
        self.admitted = admitted
        self._paths: dict[str, SavedPath] = {}
        self._last_raw: Any = None  # the raw points of the state last shown
        self._saved_raw: Any = None  # … and of the state last saved
        gui = server.gui
        with gui.add_folder("Sensor"):
            self.led = gui.add_image(_blank(), label="LED: groove (green measured, magenta "
                                     "bridged)", format="jpeg", jpeg_quality=80)
            self.laser = gui.add_image(_blank(), label="Laser: stripe centres",
                                       format="jpeg", jpeg_quality=80)
        with gui.add_folder("Status"):
            self.status = gui.add_markdown("starting…")
            self.tracking = gui.add_uplot(
                (np.zeros(1), np.zeros(1)),
                ({"label": "t (s)"}, {"label": "tracking error (mm)", "stroke": "#e0503c",
                                      "width": 2}),
                title="Tracking error", scales=_UPLOT_SCALES, aspect=2.2)
        with gui.add_folder("Teach"):
            self.source = gui.add_dropdown("Source", SOURCES, initial_value="simulated")
            pieces = actions.workpieces()
            current = actions.workpiece()
            self.workpiece = gui.add_dropdown(
                "Workpiece", pieces, initial_value=current.name
                if current is not None and current.name in pieces else pieces[0])
            self.recording = gui.add_dropdown("Recording", self._recording_options(),
                                              visible=False)
            self.cti = gui.add_text("GenTL producer (.cti)", "", visible=False)
            self.device = gui.add_number("Camera index", 0, min=0, max=64, step=1,
                                         visible=False)
            self.speed = gui.add_number("Speed (mm/min)", 2300.0, min=100.0, max=20000.0,
                                        step=10.0)
            self.start = gui.add_button("Start teaching", color="green", icon="player-play")
            self.stop = gui.add_button("Stop", color="red", icon="player-stop", disabled=True)
        with gui.add_folder("Paths"):
            self.name = gui.add_text("Path name", "seam")
            self.save = gui.add_button("Save path", icon="device-floppy", disabled=True)
            self.saved = gui.add_dropdown("Saved paths", (NONE,))
            self.show = gui.add_button("Show", icon="eye")
            self.hide = gui.add_button("Hide", icon="eye-off")
            self.delete = gui.add_button("Delete", color="red", icon="trash")
        with gui.add_folder("Export"):
            formats = actions.formats()
            self._format_keys = {f"{title} ({key})": key for key, title in formats.items()}
            labels = tuple(self._format_keys)
            self.format = gui.add_dropdown("Format", labels, initial_value=labels[0])
            self.tcp_speed = gui.add_number("Speed (mm/s)", 10.0, min=0.1, max=10000.0,
                                            step=0.1)
            self.travel = gui.add_number("Travel angle (°, push > 0)", 10.0, min=-60.0,
                                         max=60.0, step=0.5)
            self.work = gui.add_number("Work angle (°)", 0.0, min=-60.0, max=60.0, step=0.5)
            self.approach = gui.add_number("Approach (mm)", 20.0, min=0.0, max=1000.0,
                                           step=1.0)
            self.tolerance = gui.add_number("Position tolerance (mm)", 0.05, min=0.0,
                                            max=10.0, step=0.01)
            self.ori_tolerance = gui.add_number("Orientation tolerance (°)", 0.5, min=0.01,
                                                max=10.0, step=0.05)
            self.weld = gui.add_checkbox("Weld (arc on)", False,
                                         hint="off: a dry run, the arc stays off")
            self.preview = gui.add_button("Preview program", icon="eye")
            self.download = gui.add_button("Download program", icon="download")
            self.preview_text = gui.add_markdown("")
        with gui.add_folder("Robot cell", expand_by_default=False):
            self.cell_version = gui.add_markdown("")
            self.tcp_xyz = gui.add_vector3("Tool TCP (mm)", (0.0, 0.0, 300.0), step=0.1)
            self.tcp_rpy = gui.add_vector3("Tool TCP rx ry rz (°)", (0.0, 0.0, 0.0), step=0.1)
            self.tool_mass = gui.add_number("Tool mass (kg)", 3.5, min=0.01, max=1000.0,
                                            step=0.1)
            self.tool_number = gui.add_number("Tool number", 1, min=1, max=64, step=1)
            self.wobj_xyz = gui.add_vector3("Work object (mm)", (0.0, 0.0, 0.0), step=0.1)
            self.wobj_rpy = gui.add_vector3("Work object rx ry rz (°)", (0.0, 0.0, 0.0),
                                            step=0.1)
            self.wobj_number = gui.add_number("User frame number", 1, min=1, max=64, step=1)
            self.home = gui.add_text("Home joints (°, 6 or empty)", "")
            self.approach_speed = gui.add_number("Approach speed (mm/s)", 50.0, min=0.1,
                                                 max=5000.0, step=1.0)
            self.apply_cell = gui.add_button("Save cell setup", icon="device-floppy")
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

        self.source.on_update(self._guard(self.on_source))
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
        self.refresh_paths()
        self.show_cell(actions.cell())

    # -- plumbing -------------------------------------------------------------------
    def _guard(self, fn: Callable[[viser.GuiEvent], None]) -> Callable[[viser.GuiEvent], None]:
        return lambda event: self.run(fn, event)

    def run(self, fn: Callable[[viser.GuiEvent], None], event: viser.GuiEvent) -> bool:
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

    def notify(self, client: viser.ClientHandle | None, title: str, body: str,
               error: bool = False) -> None:
        """A notification for ``client`` (all clients when None)."""
        clients = [client] if client is not None else list(self.server.get_clients().values())
        for c in clients:
            c.add_notification(title, body, color="red" if error else "green",
                               auto_close_seconds=None if error else 6.0)

    def _recording_options(self) -> tuple[str, ...]:
        return tuple(self.actions.recordings()) or (NONE,)

    def _selected(self, dropdown: viser.GuiDropdownHandle) -> SavedPath:
        chosen = self._paths.get(dropdown.value)
        if chosen is None:
            raise ValueError("no saved path selected: save one first")
        return chosen

    def refresh_paths(self) -> None:
        """Re-read the saved paths into the three dropdowns (keeping the choices)."""
        paths = self.actions.paths()
        with self.lock:
            self._show_paths(paths)

    def _show_paths(self, paths: list[SavedPath]) -> None:
        known = set(self._paths)
        self._paths = {p.label: p for p in paths}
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

    # -- callbacks ------------------------------------------------------------------
    def on_source(self, _: viser.GuiEvent) -> None:
        kind = self.source.value
        self.workpiece.visible = kind == "simulated"
        self.recording.visible = kind == "recording"
        self.cti.visible = self.device.visible = kind == "camera"
        if kind == "recording":
            self.recording.options = self._recording_options()

    def on_start(self, event: viser.GuiEvent) -> None:
        kind = self.source.value
        if kind == "recording" and self.recording.value == NONE:
            raise ValueError("no recording in the data folder's recordings/")
        self.start.disabled = True
        try:
            self.actions.start(StartOptions(
                kind=kind, workpiece=self.workpiece.value,
                recording=self.recording.value if kind == "recording" else "",
                cti_file=self.cti.value, device=int(self.device.value),
                speed_mm_min=float(self.speed.value)))
        except Exception:
            self.start.disabled = False
            raise
        self.notify(event.client, "Teaching started", f"source: {kind}")

    def on_stop(self, _: viser.GuiEvent) -> None:
        self.stop.disabled = True
        self.actions.stop()

    def on_save(self, event: viser.GuiEvent) -> None:
        name = self.name.value.strip()
        if not name:
            raise ValueError("path name: give the path a name")
        saved = self.actions.save(name)
        self._saved_raw = self._last_raw  # this session's points are saved
        self.save.disabled = True
        self.refresh_paths()
        self.saved.value = saved.label
        self.notify(event.client, "Path saved", saved.label)

    def on_show(self, _: viser.GuiEvent) -> None:
        chosen = self._selected(self.saved)
        path = self.actions.path(chosen.id)
        with self.lock:
            self.scene.show_saved(chosen.id, path)

    def on_hide(self, _: viser.GuiEvent) -> None:
        chosen = self._selected(self.saved)
        with self.lock:
            self.scene.hide_saved(chosen.id)

    def on_delete(self, event: viser.GuiEvent) -> None:
        chosen = self._selected(self.saved)
        self.actions.delete(chosen.id)
        with self.lock:
            self.scene.hide_saved(chosen.id)
        self.refresh_paths()
        self.notify(event.client, "Path deleted", chosen.label)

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
        lines = [f"**{pv.filename}** · {chosen.label}"]
        if s:
            lines.append(f"{int(s['targets'])} targets · {int(s['exact_stops'])} exact stops · "
                         f"{int(s['blends'])} blends · {int(s['corner_turns'])} corner turns  \n"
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
    def sync(self, st: SessionState | None) -> None:
        """Enable the controls the state allows."""
        running = st is not None and not st.finished
        self.start.disabled = running
        self.stop.disabled = not running
        for widget in (self.source, self.workpiece, self.recording, self.cti, self.device,
                       self.speed):
            widget.disabled = running
        # (disabled again once these points are saved; new points enable it)
        self._last_raw = st.raw if st is not None else None
        self.save.disabled = st is None or not st.raw or st.raw is self._saved_raw

    def show_tracking(self, history: tuple[tuple[float, float], ...]) -> None:
        if len(history) < 2:
            return
        h = np.asarray(history, float)
        self.tracking.data = (h[:, 0] - h[-1, 0], h[:, 1])
