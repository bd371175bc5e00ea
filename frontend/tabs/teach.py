"""*Teach*: the source (the simulated workpiece, a recording, a Basler camera with its
exposures and gain, a GenICam device), the speed, Start and Stop, the live figures."""

from __future__ import annotations

from typing import Any

import viser

from core.teach.session import SessionState
from frontend.fields import number_field, set_value
from frontend.tabhost import TabHost
from frontend.tabs import NONE

SOURCES = ("simulated", "recording", "basler", "camera")
STAGES = ("twin", "OPC UA")


class TeachTab:
    def __init__(self, panel: TabHost) -> None:
        self.panel = panel
        gui, actions, guard = panel.gui, panel.actions, panel.guard
        start = actions.schema("start")
        self.source = gui.add_dropdown("Source", SOURCES, initial_value="simulated")
        self.source.on_update(guard(self.on_source))
        pieces = actions.workpieces()
        current = actions.workpiece()
        self.workpiece = gui.add_dropdown(
            "Workpiece", pieces, initial_value=current.name
            if current is not None and current.name in pieces else pieces[0])
        self.workpiece.on_update(guard(self.on_source))
        #: the stage the twin's part rides on: its own, or the cell's PLC over OPC UA
        self.stage = gui.add_dropdown("Stage", STAGES, initial_value=STAGES[0],
                                      visible=actions.stage().configured,
                                      hint="OPC UA: the PLC moves the stage (Cell tab)")
        self.stage.on_update(guard(self.on_source))
        self.recording = gui.add_dropdown("Recording", self._recording_options(),
                                          visible=False)
        camera = actions.schema("camera")
        self.camera = gui.add_dropdown("Camera", (NONE,), visible=False)
        self.exposure_led = number_field(gui, "LED exposure (µs)", camera,
                                         "exposure_led_us", 10.0, visible=False)
        self.exposure_laser = number_field(gui, "Laser exposure (µs)", camera,
                                           "exposure_laser_us", 10.0, visible=False)
        self.gain = number_field(gui, "Gain (dB)", camera, "gain_db", 0.1, visible=False)
        for widget in (self.camera, self.exposure_led, self.exposure_laser, self.gain):
            widget.on_update(guard(self.on_camera))
        self.camera_note = gui.add_markdown("", visible=False)
        self._cameras: dict[str, str] = {}  # dropdown label → serial
        self.device = number_field(gui, "GenICam device (experimental)", start,
                                   "source.device", 1, visible=False)
        self.speed = number_field(gui, "Speed (mm/min)", start, "speed_mm_min", 10.0)
        self.speed.on_update(guard(self.on_setup))
        self.start = gui.add_button("Start teaching", color="green", icon=viser.Icon.PLAYER_PLAY)
        self.start.on_click(guard(self.on_start))
        self.stop = gui.add_button("Stop", color="red", icon=viser.Icon.PLAYER_STOP, disabled=True)
        self.stop.on_click(guard(self.on_stop))
        self.status = gui.add_markdown("")

    def _recording_options(self) -> tuple[str, ...]:
        return tuple(self.panel.actions.recordings()) or (NONE,)

    def on_source(self, _: viser.GuiEvent) -> None:
        kind = self.source.value
        actions = self.panel.actions
        self.workpiece.visible = kind == "simulated"
        self.stage.visible = kind == "simulated" and actions.stage().configured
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
                actions.select_camera(self.camera_settings())
        elif actions.cameras().selected is not None:
            actions.select_camera(None)  # the simulated twin again
        self.panel.released = True  # setting up the next job: the idle sensor again
        self.on_setup(_)

    def on_setup(self, _: viser.GuiEvent) -> None:
        """The operator set up a start (part, speed): the server builds it ahead where
        it can (the simulated twin), so that Start answers at once."""
        if self.source.value == "simulated" and self.stage.value == STAGES[0]:
            self.panel.actions.prepare(self.start_request("simulated"))

    def _list_cameras(self) -> None:
        """The camera dropdown from what the server enumerates now (serial and model)."""
        found = self.panel.actions.cameras()
        self._cameras = {f"{c.model} {c.serial}" + (" (emulation)" if c.emulated else ""):
                         c.serial for c in found.cameras}
        options = tuple(self._cameras) or (NONE,)
        self.camera.options = options
        selected = found.selected.serial if found.selected is not None else None
        set_value(self.camera, next((label for label, serial in self._cameras.items()
                                     if serial == selected), options[0]))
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
            self.panel.actions.select_camera(self.camera_settings())
            self.panel.released = True

    def source_request(self, kind: str) -> dict[str, Any]:
        """The source as ``POST /api/teach/start`` takes it."""
        if kind == "simulated":
            return {"kind": kind, "workpiece": self.workpiece.value,
                    "stage": "opcua" if self.stage.value == "OPC UA" else "twin"}
        if kind == "recording":
            return {"kind": kind, "path": self.recording.value}
        if kind == "basler":
            return {"kind": kind, **self.camera_settings()}
        return {"kind": kind, "device": int(self.device.value)}

    def start_request(self, kind: str) -> dict[str, Any]:
        """The start as ``POST /api/teach/start`` takes it."""
        return {"source": self.source_request(kind), "speed_mm_min": float(self.speed.value)}

    def on_start(self, event: viser.GuiEvent) -> None:
        kind = self.source.value
        if kind == "recording" and self.recording.value == NONE:
            raise ValueError("no recording in the data folder's recordings/")
        self.start.disabled = True
        self.panel.headline.content = "**Starting…**  \nstarting"
        try:
            self.panel.actions.start(self.start_request(kind))
        except Exception:
            self.start.disabled = False
            raise
        self.panel.released = False
        self.panel.notify(event.client, "Teaching started", f"source: {kind}")

    def on_stop(self, _: viser.GuiEvent) -> None:
        self.stop.disabled = True
        self.panel.actions.stop()

    def sync(self, st: SessionState | None, *, preparing: bool = False) -> None:
        """Start while idle (and the vision kernels are ready: not ``preparing``), Stop
        while running; the source is fixed while it runs."""
        running = st is not None and not st.finished
        self.start.disabled = running or preparing
        self.stop.disabled = not running
        for widget in (self.source, self.workpiece, self.stage, self.recording, self.device,
                       self.speed, self.camera, self.exposure_led, self.exposure_laser, self.gain):
            widget.disabled = running
