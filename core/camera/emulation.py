"""The emulation hook: pylon's camera emulation playing a recording, for tests and demos.

With ``PYLON_CAMEMU=1`` pylon enumerates an emulated camera (device class
``BaslerCamEmu``); with ``ImageFileMode = On`` and ``ImageFilename = <folder>`` it streams
the folder's PNG files in name order, one per frame, its frame counter (``BlockID``) counting
the files from 0 — a recording's frames through the real SDK. What the emulation cannot
tell, this hook reads from the recording's ``frames.jsonl`` by that frame counter:

- the **light** of each frame (the emulation has no lines, no sequencer, no chunks);
- the **exposure time stamp** (the emulation stamps 0);
- the **stage position** (:class:`PlaybackStage` stands in for the motion axes: it replays
  the recorded positions by frame counter, as a controller latching its encoders on the
  camera's exposure signal would, and reaches its travel limit at the recording's end).

None of this is in the production path: :class:`core.camera.basler.BaslerGrabber` never
reads a recording, and :func:`playback` refuses a device that is not the emulation.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.camera.basler import EMULATION_CLASS, BaslerGrabber, BaslerOptions, list_cameras
from core.camera.source import Grabbed
from core.formats.recording import Recording


class PlaybackStage:
    """The recorded stage positions by frame counter (a :class:`LatchingStage`); velocity
    commands are accepted and ignored (the recording's motion is what it is)."""

    def __init__(self, recording: Recording) -> None:
        self._stages = [f.stage[:2].copy() for f in recording.frames]
        self.latest = -1  # the newest frame counter looked up
        self.commands: list[tuple[float, float]] = []

    def latched_position(self, frame_counter: int) -> NDArray[np.float64] | None:
        self.latest = max(self.latest, frame_counter)
        if 0 <= frame_counter < len(self._stages):
            return self._stages[frame_counter]
        return None

    def read_position(self) -> NDArray[np.float64]:
        i = min(max(self.latest, 0), len(self._stages) - 1)
        return self._stages[i]

    def command_velocity(self, vx: float, vy: float) -> None:
        self.commands.append((vx, vy))

    def at_travel_limit(self) -> bool:
        return self.latest >= len(self._stages) - 1

    def stop(self) -> None:
        self.commands.append((0.0, 0.0))


class PlaybackGrabber:
    """An emulated camera's grabber with each frame's light and time stamp from the
    recording (by the frame counter); frames past the recording's end carry no image, or,
    with ``loop`` (a preview), the recording starts over (as the emulation does)."""

    def __init__(self, inner: BaslerGrabber, recording: Recording, folder: Path,
                 loop: bool = False) -> None:
        self.inner, self.recording, self._folder, self.loop = inner, recording, folder, loop
        self.name = f"{inner.name} playing {recording.path.name}"
        frames = recording.frames
        self._period = frames[-1].t - frames[0].t + 1.0 / recording.fps

    def grab(self, timeout_s: float) -> Grabbed | None:
        g = self.inner.grab(timeout_s)
        if g is None or g.frame_counter is None:
            return g
        n = len(self.recording)
        passes, k = divmod(g.frame_counter, n)
        if passes and not self.loop:
            return replace(g, image=None, error=f"frame {g.frame_counter}: past the end of "
                           f"the recording ({n} frames)")
        info = self.recording.frames[k]
        return replace(g, light=info.light, timestamp_s=info.t + passes * self._period)

    def close(self) -> None:
        try:
            self.inner.close()
        finally:
            shutil.rmtree(self._folder, ignore_errors=True)


def image_folder(recording: Recording) -> Path:
    """A temporary folder of links to the recording's images, named in capture order (the
    emulation plays a folder's files in name order; a recording names its files freely)."""
    folder = Path(tempfile.mkdtemp(prefix="seamteach-camemu-"))
    for k, info in enumerate(recording.frames):
        (folder / f"{k:06d}.png").symlink_to((recording.path / info.file).resolve())
    return folder


def playback(recording: Recording, options: BaslerOptions, *, live: bool = False,
             loop: bool = False) -> tuple[PlaybackGrabber, PlaybackStage]:
    """Open the emulated camera ``options.serial`` (or the first emulated one) playing
    ``recording``: the grabber and the stage that replays the recorded positions.
    ``live``: the emulation paces frames at ``options.frame_rate`` (else as fast as it
    decodes); ``loop``: play it over and over (a preview). Refuses a device that is not
    pylon's emulation."""
    folder = image_folder(recording)

    def prepare(camera: Any) -> None:
        if camera.GetDeviceInfo().GetDeviceClass() != EMULATION_CLASS:
            raise RuntimeError(f"{camera.GetDeviceInfo().GetFriendlyName()} is a camera, "
                               "not pylon's emulation: it cannot play a recording")
        camera.ImageFileMode.Value = "On"
        camera.TestImageSelector.Value = "Off"
        camera.ImageFilename.Value = str(folder)
        if not live:
            camera.AcquisitionFrameRateEnable.Value = False

    opts = replace(options, lights=None, serial=options.serial or _first_emulated())
    try:
        grabber = BaslerGrabber(opts, recording.calibration.image_size, prepare=prepare)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return PlaybackGrabber(grabber, recording, folder, loop), PlaybackStage(recording)


def _first_emulated() -> str | None:
    return next((c.serial for c in list_cameras() if c.emulated), None)
