"""A GenICam camera through ``harvesters`` and a GenTL producer (``pip install
'seamteach[camera]'``). **Experimental**: no GenTL producer can be installed on the test
machines (none ships in a registry package), so this grabber has never run against a
camera; the frame handling after it (:class:`core.camera.source.CameraSource`) is tested
with the Basler grabber and pylon's emulation.

The light of each frame comes from its chunk data, enabled here (``ChunkModeActive``,
``ChunkSelector``/``ChunkEnable`` for the scheme's chunk) and read while the frame's buffer
is still held: harvesters updates the chunk nodes of the node map when a buffer is fetched,
so a read after the buffer is queued again may already show the next frame's value.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from core.camera.source import Grabbed, LightScheme
from core.teach.sources import SourceFailed

#: the chunk each light scheme reads (SFNC names)
_CHUNK = {"sequencer": ("SequencerSetActive", "ChunkSequencerSetActive"),
          "line_status": ("LineStatusAll", "ChunkLineStatusAll")}


class HarvestersGrabber:
    """A GenICam camera through harvesters (1.4 API: ``Harvester.add_file``, ``update``,
    ``create``, ``ImageAcquirer.start``/``fetch``). See the module."""

    def __init__(self, cti_file: str, device: int = 0, *,
                 lights: LightScheme | None = None) -> None:
        try:
            from harvesters.core import Harvester
        except ImportError as exc:  # the optional extra
            raise RuntimeError("the camera source needs harvesters: pip install "
                               "'seamteach[camera]'") from exc
        self.lights = lights or LightScheme()
        self._h = Harvester()
        self._h.add_file(cti_file)
        self._h.update()
        if device >= len(self._h.device_info_list):
            self._h.reset()
            raise RuntimeError(f"no GenICam device {device} behind {cti_file} "
                               f"({len(self._h.device_info_list)} found)")
        self._ia = self._h.create(device)
        self.name = f"GenICam camera {device}"
        nm = self._ia.remote_device.node_map
        selector, self._chunk = _CHUNK[self.lights.kind]
        try:
            nm.ChunkModeActive.value = True
            nm.ChunkSelector.value = selector
            nm.ChunkEnable.value = True
        except Exception as exc:  # the camera has no such chunk
            self.close()
            raise RuntimeError(f"the camera cannot send the {selector} chunk that names "
                               f"each frame's light: {exc}") from None
        self._ia.start()

    def grab(self, timeout_s: float) -> Grabbed | None:
        try:
            with self._ia.fetch(timeout=timeout_s) as buffer:
                comp = buffer.payload.components[0]
                image = comp.data.reshape(comp.height, comp.width).copy()
                ts = float(buffer.timestamp_ns) * 1e-9 or None
                counter = int(buffer.frame_id) if hasattr(buffer, "frame_id") else None
                # while the buffer is held: its chunk values, not the next frame's
                nm: Any = self._ia.remote_device.node_map
                value = int(getattr(nm, self._chunk).value)
        except Exception as exc:  # harvesters raises genicam's TimeoutException
            if "Timeout" in type(exc).__name__:
                return None
            raise SourceFailed(f"{self.name}: {type(exc).__name__}: {exc}") from None
        light = self.lights.decode(
            sequencer_set=value if self.lights.kind == "sequencer" else None,
            line_status=value if self.lights.kind == "line_status" else None)
        return Grabbed(np.ascontiguousarray(image), counter, ts, light)

    def close(self) -> None:
        ia, self._ia = getattr(self, "_ia", None), None
        try:
            if ia is not None:
                ia.stop()
                ia.destroy()
        finally:
            self._h.reset()
