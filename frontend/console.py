"""The operator console in viser: live LED and laser images of the sensor and the
workpiece's seam in 3D. Shows what the core computes; computes no geometry itself."""

from __future__ import annotations

import threading

import cv2
import numpy as np
import viser

from core.sim.live import LiveSimulation


class Console:
    """A viser server showing ``live``; a refresh thread pushes the newest frames."""

    def __init__(self, live: LiveSimulation, host: str = "127.0.0.1", port: int = 8080,
                 refresh_hz: float = 5.0) -> None:
        self.live = live
        self.server = viser.ViserServer(host=host, port=port, label="seamteach", verbose=False)
        blank = np.zeros((300, 400), np.uint8)
        self.status = self.server.gui.add_markdown("**Simulated sensor** — starting…")
        self.led = self.server.gui.add_image(blank, label="LED frame", format="jpeg")
        self.laser = self.server.gui.add_image(blank, label="Laser frame", format="jpeg")
        seam, _ = live.workpiece.seam_truth(spacing=0.5)
        segments = np.stack([seam[:-1], seam[1:]], axis=1) * 1e-3  # viser scene in metres
        self.server.scene.add_line_segments("/workpiece/seam", segments.astype(np.float32),
                                            colors=(255, 160, 0), thickness=2.0,
                                            thickness_units="screen")
        self._period = 1.0 / refresh_hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._refresh, name="seamteach-console",
                                        daemon=True)
        self._thread.start()

    def _refresh(self) -> None:
        last = -1
        while not self._stop.wait(self._period):
            state = self.live.latest.get()
            if state.error:
                self.status.content = f"**Sensor error:** {state.error}"
                continue
            newest = max((f.index for f in (state.led, state.laser) if f is not None),
                         default=-1)
            if newest == last:
                continue
            last = newest
            for frame, handle in ((state.led, self.led), (state.laser, self.laser)):
                if frame is not None:
                    handle.image = cv2.resize(frame.image, (400, 300),
                                              interpolation=cv2.INTER_AREA)
            self.status.content = (f"**Simulated sensor** · {self.live.workpiece.name} · "
                                   f"frame {newest} · pass {state.passes + 1}")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.server.stop()
