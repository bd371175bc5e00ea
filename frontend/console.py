"""The operator console: a viser server in the backend's process showing the engine's
state (one shared scene, one panel per browser) and acting on it through
:class:`frontend.actions.ConsoleActions`.

Each browser that connects gets its own :class:`frontend.panel.Panel` (viser's per-client
GUI): its fields, selections and tabs are its own; the engine, the database and the 3D
scene are shared, and every panel shows every change. A refresh thread reads the newest
state ``refresh_hz`` times a second and sends what changed — images (downscaled JPEG,
encoded once per change), the new path chunks, the laser cloud, the status. It never
waits for the worker (states are immutable snapshots) and does nothing while no browser
is connected, so a console nobody watches costs the worker nothing.
"""

from __future__ import annotations

import logging
import secrets
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import viser

from core.teach.session import SessionState
from frontend.actions import ConsoleActions
from frontend.gate import CLIENT_HEADER, RELAY_HEADER, RelayGate
from frontend.images import laser_view, led_view, preview_rgb
from frontend.login import LoginGuard, LoginResult
from frontend.panel import Panel
from frontend.scene import SceneView, camera_view
from frontend.status import headline, status_markdown
from frontend.throttle import Throttle

log = logging.getLogger("seamteach.console")
#: while teaching, the fastest the scene's layers are re-sent (s): the stage position ~6
#: times a second, the path ~5, the laser points ~4, the growing cloud ~2 (at once at
#: the end)
SCENE_INTERVAL_S = {"path": 0.2, "laser": 0.25, "cloud": 0.5, "stage": 0.15}


class Console:
    def __init__(self, actions: ConsoleActions, host: str = "127.0.0.1", port: int = 0,
                 refresh_hz: float = 12.0, image_width: int = 640,
                 chunk_mm: float = 20.0, start: bool = True, token: str | None = None,
                 max_login_attempts: int = 5, relay_secret: str | None = None,
                 login_clock: Callable[[], float] = time.monotonic) -> None:
        self.actions = actions
        self.image_width = image_width
        self.server = viser.ViserServer(host=host, port=port, label="seamteach",
                                        verbose=False)
        if port and self.server.get_port() != port:  # viser moves on when it is taken
            self.server.stop()
            raise OSError(f"console port {port} is taken")
        #: what the relay sends to be let in (frontend.gate): per process, never stored
        self.relay_secret = relay_secret or secrets.token_urlsafe(32)
        self.gate = RelayGate(self.server, self.relay_secret)
        self.token = token
        self.logins = None if token is None else LoginGuard(
            token, max_attempts=max_login_attempts, clock=login_clock)
        self.logged_in: set[int] = set()
        self.lock = threading.RLock()
        self.scene = SceneView(self.server, chunk_mm=chunk_mm)
        #: client id → that browser's panel
        self.panels: dict[int, Panel] = {}
        #: the images on screen now: every panel shows these (a new one at once)
        self.images: dict[str, np.ndarray | None] = {"led": None, "laser": None}
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        # every browser starts looking at the work (the torch before any), z up
        self.server.initial_camera.position = (0.09, -0.11, 0.09)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.0)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        self.server.initial_camera.near = 0.001  # (the scene is a few cm across)
        self.generation = -1
        self.refreshes = 0
        #: re-read the saved paths every this many refreshes (~2 s)
        self.paths_every = max(1, round(2.0 * refresh_hz))
        #: wall time of the latest refreshes (s), for benchmarks
        self.refresh_s: deque[float] = deque(maxlen=2000)
        self._shown: dict[str, object] = {}  # what was last sent, by identity
        #: while teaching, the scene's heavier layers go at most every
        #: :data:`SCENE_INTERVAL_S` (the browser rebuilds their buffers each time); the
        #: stage position and the end go at once
        self.scene_throttle = Throttle(SCENE_INTERVAL_S)
        #: the images on screen are the idle sensor's (set by each refresh)
        self.previewing = False
        self._notified_end = -1
        self._laser_index = -1  # newest laser frame added to the surface cloud
        self._period = 1.0 / refresh_hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="seamteach-console",
                                        daemon=True)
        with self.lock:
            self._show_calibration()
        if start:
            self._thread.start()

    @property
    def port(self) -> int:
        return self.server.get_port()

    def relay_headers(self, address: str) -> dict[str, str]:
        """What the relay sends with a browser's websocket (at ``address``) to be let in
        (:class:`frontend.gate.RelayGate`)."""
        return {RELAY_HEADER: self.relay_secret, CLIENT_HEADER: address}

    @property
    def client_root(self) -> Path:
        """The folder of viser's browser client (served by the REST app at /console/)."""
        return Path(viser.__file__).resolve().parent / "client" / "build"

    # -- login (with a token: per browser, before any control acts) ----------------------
    def admitted(self, client: Any) -> bool:
        return self.token is None or getattr(client, "client_id", None) in self.logged_in

    def login(self, client_id: int, given: str) -> LoginResult:
        """Check a client's token (bytes compared, any Unicode) within the limits of
        :class:`frontend.login.LoginGuard`, counted by the browser's address."""
        assert self.logins is not None
        result = self.logins.check(self.gate.address.get(client_id, "local"), given)
        if result.ok:
            self.logged_in.add(client_id)
        return result

    # -- panels, one per browser --------------------------------------------------------
    def open_panel(self, client: Any, gui: viser.GuiApi | None = None) -> Panel:
        """Build ``client``'s panel (on its own GUI; tests may pass another) showing the
        current state."""
        with self.lock:
            panel = Panel(gui if gui is not None else client.gui, client, self.actions,
                          self.scene, self.lock, self, admitted=self.admitted)
            panel.show_paths(self.actions.paths())
            panel.inspection.show_specs()
            self._show_panel(panel, *self.actions.session())
            # listed once it shows the state: a click before that would act on an empty list
            self.panels[getattr(client, "client_id", id(client))] = panel
        return panel

    @property
    def panel(self) -> Panel:
        """The newest browser's panel (tests and benchmarks with one browser)."""
        if not self.panels:
            raise LookupError("no browser is connected")
        return next(reversed(self.panels.values()))

    def paths_changed(self) -> None:
        paths = self.actions.paths()
        with self.lock:
            for panel in list(self.panels.values()):
                panel.show_paths(paths)

    def layer_changed(self, layer: str, visible: bool) -> None:
        with self.lock:
            self.scene.set_layer(layer, visible)
            for panel in list(self.panels.values()):
                panel.show_layer(layer, visible)

    def view(self, client: Any, preset: str,
             bounds: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """Move one browser's camera to a view preset (:func:`frontend.scene.camera_view`)
        of the work, or of ``bounds`` (a box in the world frame, mm)."""
        camera = client.camera
        if bounds is None:
            with self.lock:
                bounds = self.scene.work_bounds()
        vfov = float(camera.fov)
        aspect = float(camera.image_width) / max(float(camera.image_height), 1.0)
        hfov = 2.0 * np.arctan(np.tan(0.5 * vfov) * aspect)
        position, look_at = camera_view(preset, bounds, min(vfov, hfov))
        with client.atomic():  # (position first: setting it moves look_at along)
            camera.up_direction = (0.0, 0.0, 1.0)
            camera.position = tuple(position)
            camera.look_at = tuple(look_at)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        if client.client_id in self.gate.refused:  # (the gate handles none of its messages)
            return
        try:
            self.refresh()  # the scene as of now (the refresh thread idles without clients)
        except Exception:
            log.exception("console refresh failed")
        self.open_panel(client)
        fitted: dict[str, Any] = {"size": None, "position": None}

        def fit(camera: Any) -> None:
            # fit the work once the browser reports its canvas, and again when the canvas
            # changes size (the docked columns settle) until the operator moves the view
            size = (camera.image_width, camera.image_height)
            moved = fitted["position"] is not None and not np.allclose(
                camera.position, fitted["position"], atol=1e-6)
            if size == fitted["size"] or moved:
                return
            fitted["size"] = size
            try:
                self.view(client, "fit")
            except Exception:  # the camera is the browser's: a failure costs the view only
                log.exception("initial view failed")
            fitted["position"] = np.array(camera.position, float)

        client.camera.on_update(fit)
        if self.token is None:
            return
        with client.gui.add_modal("seamteach: log in") as modal:
            client.gui.add_markdown("The console needs its token before any control acts.")
            field = client.gui.add_text("Token", "")
            button = client.gui.add_button("Log in", icon=viser.Icon.LOGIN)

        @button.on_click
        def _(_event: viser.GuiEvent) -> None:
            result = self.login(client.client_id, field.value)
            if result.ok:
                modal.close()
                client.add_notification("Logged in", "the controls act now", color="green",
                                        auto_close_seconds=4.0)
            elif result.retry_after_s > 0:
                client.add_notification("Login refused", f"{result.reason}: try again in "
                                        f"{result.retry_after_s:.0f} s", color="red",
                                        auto_close_seconds=6.0)
            else:
                client.add_notification("Wrong token", f"{result.tries_left} tries left",
                                        color="red", auto_close_seconds=6.0)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self.logged_in.discard(client.client_id)
        with self.lock:
            panel = self.panels.pop(client.client_id, None)
        if panel is not None:
            panel.close()

    def _loop(self) -> None:
        while not self._stop.wait(self._period):
            if not self.server.get_clients():
                continue
            try:
                self.refresh()
            except Exception:  # the console keeps running; the reason is logged
                log.exception("console refresh failed")

    # -- one refresh ------------------------------------------------------------------
    def refresh(self) -> None:
        """Read the engine's newest state and send what changed (one step of the
        refresh thread; tests call it directly)."""
        t0 = time.perf_counter()
        generation, st = self.actions.session()
        with self.lock:
            if generation != self.generation:
                self.generation = generation
                self.scene.reset()
                self._shown.clear()
                self._laser_index = -1
                self._show_calibration()
                for panel in self.panels.values():
                    panel.released = False
            self.scene.set_workpiece(self.actions.workpiece())
            with self.server.atomic():  # one refresh's scene changes: one render
                if st is not None:
                    self._session(st)
                self._preview(st)
            for panel in list(self.panels.values()):
                self._show_panel(panel, generation, st)
            if st is not None and st.finished and self._notified_end != generation:
                self._notified_end = generation
                for panel in list(self.panels.values()):
                    if st.state == "error":
                        panel.notify(None, "Teaching failed", st.reason, error=True)
                    else:
                        panel.notify(None, "Teaching done", f"{st.reason}; "
                                     f"{len(st.path) if st.path is not None else 0} "
                                     "path points")
            if self.refreshes % self.paths_every == 0:  # changed elsewhere (REST)
                paths = self.actions.paths()
                for panel in list(self.panels.values()):
                    panel.show_paths(paths)
                self._show_calibration()
        self.refreshes += 1
        self.refresh_s.append(time.perf_counter() - t0)

    def _show_calibration(self) -> None:
        try:  # e.g. an invalid calibration.json: keep the last one, the console runs
            self.scene.set_calibration(self.actions.calibration())
        except Exception as exc:
            log.warning("calibration not shown: %s", exc)

    def _changed(self, key: str, value: object) -> bool:
        if value is None or self._shown.get(key) is value:
            return False
        self._shown[key] = value
        return True

    def _session(self, st: SessionState) -> None:
        live = not st.finished
        if self.scene_throttle.due("path", urgent=not live):
            self.scene.update_path(st.raw)
        if st.state == "done" and st.path is not None:
            self.scene.show_final(st.path)
        for index, points in st.laser_recent:  # every laser frame since the last refresh
            if index > self._laser_index:
                self.scene.accumulate(points, send=False)
                self._laser_index = index
        if self.scene_throttle.due("cloud", urgent=not live):
            self.scene.flush_cloud()
        due = self.scene_throttle.due
        if due("laser", urgent=not live) and self._changed("laser_work", st.laser_work):
            self.scene.show_laser(st.laser_work)
        if st.frames and due("stage", urgent=not live) and self._changed("stage", st.stage):
            self.scene.move_stage(st.stage)
        # the live images, encoded once for every panel; they stay after the end
        if st.led_image is not None and self._changed("led", st.led_image):
            self.images["led"] = led_view(st.led_image, st.groove, self.image_width)
        if st.laser_image is not None and self._changed("laser", st.laser_image):
            self.images["laser"] = laser_view(st.laser_image, st.stripes, self.image_width)

    def _wants_preview(self, st: SessionState | None) -> bool:
        """The idle sensor is shown before any session, and after one has ended once an
        operator sets up the next job (changes the source or the part)."""
        if st is None:
            return True
        return st.finished and any(p.released for p in self.panels.values())

    def _preview(self, st: SessionState | None) -> None:
        """The idle sensor's newest images when wanted; ``self.previewing`` says whether
        the images on screen are the idle sensor's (read once per refresh)."""
        self.previewing = False
        if not self._wants_preview(st):
            return
        state = self.actions.preview()
        if state is None:
            return
        self.previewing = True
        for light in ("led", "laser"):
            frame = getattr(state, light)
            if frame is not None and self._changed(f"preview_{light}", frame):
                self.images[light] = preview_rgb(frame.image, self.image_width)[0]
                if st is None and self.scene_throttle.due("stage"):
                    self.scene.move_stage(frame.stage)

    def _show_panel(self, panel: Panel, generation: int, st: SessionState | None) -> None:
        live = st is not None and not st.finished
        preparing = self.actions.preparing()
        panel.sync(st, preparing=bool(preparing))
        panel.set_text(panel.headline, "headline", headline(st, generation, preparing))
        preview = not live and self.previewing
        note = "  \n*images: the idle sensor (live preview)*" if preview else \
            "  \n*images: the session's last frames*" if st is not None and st.finished \
            else ""
        chunks = self.scene.live.ordered()
        gap = float("nan")
        if chunks:
            w = chunks[-1].width[np.isfinite(chunks[-1].width)]
            gap = float(np.median(w)) if w.size else gap
        if st is not None and st.path is not None:  # finished: the processed path
            points, length = len(st.path), st.path.length_mm
        else:
            points, length = self.scene.live.points, self.scene.live.length_mm
        # the end at once; live and the idle sensor's images at the panel's rates
        finished = st is not None and st.finished
        if st is not None and st.state == "done" and st.path is not None:
            note = f"  \n{panel.inspection.session_verdict(generation)}" + note
        panel.set_text(panel.teach.status, "status", status_markdown(st, points, length, gap, note),
                       finished)
        panel.set_image(panel.led, "led", self.images["led"], finished and not preview)
        panel.set_image(panel.laser, "laser", self.images["laser"], finished and not preview)
        if st is not None:
            panel.show_tracking(st.tracking, finished)

    def wait_clients(self, count: int, timeout: float = 10.0) -> bool:
        """Block until ``count`` browsers are connected (benchmarks, tests)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if len(self.server.get_clients()) >= count:
                return True
            time.sleep(0.05)
        return False

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.server.stop()
