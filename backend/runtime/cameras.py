"""The server's Basler cameras: enumeration, and opening one as a session's or the idle
preview's source. When the device is pylon's camera emulation, it plays the recording of
``SEAMTEACH_CAMERA_EMULATION`` through the emulation hook (:mod:`core.camera.emulation`);
a real camera runs on the sensor's calibration in the data folder."""

from __future__ import annotations

import os
from pathlib import Path

from backend.schemas import BaslerSourceSpec, CameraInfoModel, CameraList
from core.camera.basler import BaslerGrabber, BaslerOptions, CameraInfo, list_cameras, sdk_problem
from core.camera.source import CameraSource, LightScheme
from core.errors import FormatError
from core.formats.calibfile import load_calibration
from core.formats.recording import Recording


class CameraUnavailable(RuntimeError):
    """No camera can be opened as asked (no SDK, no such serial, no calibration)."""


def enable_emulation(recording: Path | None) -> None:
    """Make pylon enumerate its camera emulation (before its first enumeration) when a
    recording is set for it to play."""
    if recording is not None:
        os.environ.setdefault("PYLON_CAMEMU", "1")


def cameras(selected: BaslerSourceSpec | None = None) -> CameraList:
    """What ``GET /api/cameras`` answers."""
    problem = sdk_problem()
    if problem is not None:
        return CameraList(available=False, reason=problem, selected=selected)
    return CameraList(available=True, selected=selected, cameras=[
        CameraInfoModel.model_validate(c) for c in list_cameras()])


def find(spec: BaslerSourceSpec) -> CameraInfo:
    """The camera ``spec`` names (its serial, or the first one), or CameraUnavailable."""
    problem = sdk_problem()
    if problem is not None:
        raise CameraUnavailable(problem)
    found = [c for c in list_cameras() if spec.serial is None or c.serial == spec.serial]
    if not found:
        raise CameraUnavailable(f"no Basler camera with serial {spec.serial}" if spec.serial
                                else "no Basler camera found")
    return found[0]


def options(spec: BaslerSourceSpec, fps: float, serial: str) -> BaslerOptions:
    return BaslerOptions(serial=serial, pixel_format=spec.pixel_format,
                         exposure_led_us=spec.exposure_led_us,
                         exposure_laser_us=spec.exposure_laser_us, gain_db=spec.gain_db,
                         trigger=spec.trigger, trigger_line=spec.trigger_line, frame_rate=fps,
                         lights=LightScheme(spec.lights, led_line=spec.led_line),
                         timeout_s=spec.timeout_s)


#: why a camera cannot teach without the sensor's calibration file
CALIBRATION_MISSING = ("a camera needs the sensor's calibration.json in the data folder "
                       "(PUT /api/calibration)")


def check(spec: BaslerSourceSpec, *, emulation: Path | None, calibration_file: Path
          ) -> CameraInfo:
    """What can be checked before opening (at once, for a clear 409): the camera exists,
    and the emulation has a recording or the camera a calibration."""
    info = find(spec)
    if info.emulated:
        if emulation is None:
            raise CameraUnavailable(f"{info.name} is pylon's camera emulation: it plays a "
                                    "recording (set SEAMTEACH_CAMERA_EMULATION to one)")
    elif not calibration_file.is_file():
        raise CameraUnavailable(CALIBRATION_MISSING)
    return info


def open_camera(spec: BaslerSourceSpec, *, fps: float, speed_mm_min: float,
                emulation: Path | None, calibration_file: Path, loop: bool = False
                ) -> CameraSource:
    """The camera ``spec`` names as a frame source (see the module); ``loop``: an
    emulation plays its recording over and over (the idle preview)."""
    info = check(spec, emulation=emulation, calibration_file=calibration_file)
    if info.emulated:
        assert emulation is not None
        from core.camera.emulation import playback

        try:
            rec = Recording.open(emulation, check_images=False)
        except FormatError as exc:
            raise CameraUnavailable(f"the emulation's recording: {exc}") from None
        grabber, stage = playback(rec, options(spec, rec.fps, info.serial), live=True,
                                  loop=loop)
        return CameraSource(grabber, rec.calibration, stage=None if loop else stage,
                            fps=rec.fps, timeout_s=spec.timeout_s,
                            speed_mm_min=speed_mm_min, waiting_for=grabber.inner.waiting_for)
    calibration = load_calibration(calibration_file)
    real = BaslerGrabber(options(spec, fps, info.serial), calibration.image_size)
    # no stage driver is configured: positions are the camera's alone (open loop)
    return CameraSource(real, calibration, fps=fps, timeout_s=spec.timeout_s,
                        speed_mm_min=speed_mm_min, waiting_for=real.waiting_for)
