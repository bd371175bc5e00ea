"""Basler cameras through pypylon (``pip install 'seamteach[basler]'``).

:func:`list_cameras` enumerates what pylon sees (serial, model; pylon's camera emulation
too when ``PYLON_CAMEMU`` is set by the caller). :class:`BaslerGrabber` opens one by serial
number (or the first), configures it and streams: pixel format, the calibration's frame
size, exposure per light, gain, frame rate (free run) or hardware trigger, the chunk that
names each frame's light (:class:`core.camera.source.LightScheme`), read from the grab
result before its buffer is released. A failed grab (the transport delivered the frame
incomplete) is a frame without image and with pylon's reason; a grab that times out
returns None; a camera that vanished or was closed raises
:class:`core.teach.sources.SourceFailed`.

**Wiring (sequencer scheme, SFNC 2 cameras: ace 2, ace USB, boost).** Two sequencer sets
advanced at every frame start: set 0 exposes ``exposure_led_us`` with output ``led_output``
(``Line2``) driven by *Exposure Active* into the LED driver's enable, set 1 exposes
``exposure_laser_us`` with ``laser_output`` (``Line3``) into the laser's TTL input; the
active set is sent as the ``SequencerSetActive`` chunk of each frame. A camera whose
sequencer sets do not hold the line source refuses at open (the reason names the
parameter): wire the lights with an external toggle instead and use the ``line_status``
scheme (the LED's *on* signal back into an input line, sent as ``LineStatusAll``).

pylon arms its grab timeouts with POSIX timers and signals: a process that installs its own
``SIGALRM`` handler (pytest-timeout's signal method did) was seen to make a grab wait
forever instead of timing out. The server installs none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from core.camera.source import FrameCounter, Grabbed, LightScheme
from core.teach.sources import SourceFailed

PixelFormat = Literal["Mono8", "Mono12", "Mono16"]
#: the device class of pylon's camera emulation
EMULATION_CLASS = "BaslerCamEmu"


@dataclass(frozen=True)
class CameraInfo:
    """One camera pylon enumerates."""

    serial: str
    model: str
    vendor: str
    name: str
    device_class: str

    @property
    def emulated(self) -> bool:
        """pylon's camera emulation, not a camera."""
        return self.device_class == EMULATION_CLASS


@dataclass(frozen=True, kw_only=True)
class BaslerOptions:
    """How to open and run a Basler camera (exposures µs, gain dB, frame rate Hz)."""

    serial: str | None = None
    pixel_format: PixelFormat = "Mono8"
    exposure_led_us: float = 2000.0
    exposure_laser_us: float = 500.0
    gain_db: float = 0.0
    trigger: Literal["free_run", "hardware"] = "free_run"
    trigger_line: str = "Line1"
    frame_rate: float = 30.0
    #: the calibration's image region on the sensor: offset of its top-left pixel (px)
    roi_offset: tuple[int, int] = (0, 0)
    #: how each frame names its light; None: the frames carry no light (only for a
    #: wrapper that names it, :mod:`core.camera.emulation`)
    lights: LightScheme | None = field(default_factory=LightScheme)
    led_output: str = "Line2"
    laser_output: str = "Line3"
    max_buffers: int = 16
    #: a grab that waits longer ends the session (s)
    timeout_s: float = 2.0


def sdk_problem() -> str | None:
    """Why pylon cannot be used here (None: it can)."""
    try:
        import pypylon.pylon  # noqa: F401
    except ImportError:
        return "pypylon is not installed: pip install 'seamteach[basler]'"
    except Exception as exc:  # the SDK's libraries failed to load
        return f"pypylon cannot be loaded: {type(exc).__name__}: {exc}"
    return None


def _pylon() -> Any:
    problem = sdk_problem()
    if problem is not None:
        raise RuntimeError(problem)
    from pypylon import pylon

    return pylon


def list_cameras() -> list[CameraInfo]:
    """The cameras pylon enumerates now (empty without the SDK)."""
    if sdk_problem() is not None:
        return []
    pylon = _pylon()
    return [CameraInfo(d.GetSerialNumber(), d.GetModelName(), d.GetVendorName(),
                       d.GetFriendlyName(), d.GetDeviceClass())
            for d in pylon.TlFactory.GetInstance().EnumerateDevices()]


class CameraSetupError(RuntimeError):
    """The camera refused a setting (the message names the parameter)."""


class _Nodes:
    """Named access to a GenICam node map with the reason in every refusal."""

    def __init__(self, node_map: Any, genicam: Any) -> None:
        self.nm, self.genicam = node_map, genicam

    def has(self, name: str) -> bool:
        return bool(self.genicam.IsAvailable(self.nm.GetNode(name)))

    def set(self, name: str, value: Any) -> None:
        node = self.nm.GetNode(name)
        if not self.genicam.IsAvailable(node):
            raise CameraSetupError(f"the camera has no parameter {name}")
        if not self.genicam.IsWritable(node):
            raise CameraSetupError(f"the camera's {name} cannot be written now")
        if isinstance(value, int | float) and not isinstance(value, bool) and \
                hasattr(node, "GetMin"):
            lo, hi = node.GetMin(), node.GetMax()
            if not lo <= value <= hi:
                raise CameraSetupError(f"{name} = {value:g} is outside the camera's range "
                                       f"{lo:g}…{hi:g}")
        try:
            node.SetValue(value)
        except Exception as exc:  # genicam's exceptions carry the camera's reason
            raise CameraSetupError(f"the camera refused {name} = {value!r}: "
                                   f"{str(exc).splitlines()[0]}") from None

    def set_if(self, name: str, value: Any) -> None:
        if self.has(name):
            self.set(name, value)

    def execute(self, name: str) -> None:
        if not self.has(name):
            raise CameraSetupError(f"the camera has no command {name}")
        self.nm.GetNode(name).Execute()

    def get(self, name: str) -> Any:
        return self.nm.GetNode(name).GetValue()


def configure(nodes: _Nodes, o: BaslerOptions, image_size: tuple[int, int]) -> str:
    """Write ``o`` into the camera; returns what a grab waits for (for timeout reasons)."""
    w, h = image_size
    nodes.set_if("SequencerMode", "Off")
    nodes.set("PixelFormat", o.pixel_format)
    nodes.set_if("OffsetX", 0)
    nodes.set_if("OffsetY", 0)
    nodes.set("Width", w)
    nodes.set("Height", h)
    if o.roi_offset != (0, 0):
        nodes.set("OffsetX", int(o.roi_offset[0]))
        nodes.set("OffsetY", int(o.roi_offset[1]))
    nodes.set_if("ExposureAuto", "Off")
    nodes.set_if("GainAuto", "Off")
    nodes.set_if("ExposureMode", "Timed")
    nodes.set("ExposureTime" if nodes.has("ExposureTime") else "ExposureTimeAbs",
              float(o.exposure_led_us))
    if nodes.has("Gain"):
        nodes.set("Gain", float(o.gain_db))
    elif o.gain_db:
        raise CameraSetupError("the camera has no Gain in dB (an ace classic's GainRaw): "
                               "leave gain_db at 0 and set its gain in pylon Viewer")
    nodes.set_if("TriggerSelector", "FrameStart")
    if o.trigger == "hardware":
        nodes.set("TriggerMode", "On")
        nodes.set("TriggerSource", o.trigger_line)
        nodes.set_if("TriggerActivation", "RisingEdge")
        nodes.set_if("AcquisitionFrameRateEnable", False)
        waiting = f"a trigger on {o.trigger_line}"
    else:
        nodes.set_if("TriggerMode", "Off")
        nodes.set_if("AcquisitionFrameRateEnable", True)
        nodes.set("AcquisitionFrameRate" if nodes.has("AcquisitionFrameRate")
                  else "AcquisitionFrameRateAbs", float(o.frame_rate))
        waiting = f"free-running frames at {o.frame_rate:g} Hz"
    if o.lights is not None:
        _chunks(nodes, o.lights)
        if o.lights.kind == "sequencer":
            _sequencer(nodes, o)
    return waiting


def _chunks(nodes: _Nodes, lights: LightScheme) -> None:
    """Enable the chunk that names each frame's light (and the frame counter's)."""
    chunk = "SequencerSetActive" if lights.kind == "sequencer" else "LineStatusAll"
    try:
        nodes.set("ChunkModeActive", True)
        nodes.set("ChunkSelector", chunk)
        nodes.set("ChunkEnable", True)
    except CameraSetupError as exc:
        raise CameraSetupError(f"the camera cannot send the {chunk} chunk that names each "
                               f"frame's light: {exc}") from None


def _sequencer(nodes: _Nodes, o: BaslerOptions) -> None:
    """Two sets advanced at every frame start (SFNC 2 names): LED and laser."""
    if not nodes.has("SequencerConfigurationMode"):
        raise CameraSetupError("the camera has no SFNC 2 sequencer (SequencerConfigurationMode):"
                               " use the line_status light scheme with an external toggle")
    assert o.lights is not None
    led = o.lights.led_set
    sets = {led: (o.exposure_led_us, o.led_output, o.laser_output),
            1 - led: (o.exposure_laser_us, o.laser_output, o.led_output)}
    exposure = "ExposureTime" if nodes.has("ExposureTime") else "ExposureTimeAbs"
    nodes.set("SequencerConfigurationMode", "On")
    for index in (0, 1):
        us, on, off = sets[index]
        nodes.set("SequencerSetSelector", index)
        nodes.set(exposure, float(us))
        for line, source in ((on, "ExposureActive"), (off, "Off")):
            nodes.set("LineSelector", line)
            nodes.set_if("LineMode", "Output")
            nodes.set("LineSource", source)
        nodes.set("SequencerPathSelector", 0)
        nodes.set("SequencerSetNext", 1 - index)
        nodes.set("SequencerTriggerSource", "FrameStart")
        nodes.execute("SequencerSetSave")
    nodes.set("SequencerConfigurationMode", "Off")
    nodes.set_if("SequencerSetStart", 0)
    nodes.set("SequencerMode", "On")


class BaslerGrabber:
    """One Basler camera, opened, configured and streaming (see the module). ``prepare``
    is called with the opened ``pylon.InstantCamera`` after the configuration and before
    streaming (:mod:`core.camera.emulation` points pylon's emulation at image files)."""

    def __init__(self, options: BaslerOptions, image_size: tuple[int, int], *,
                 prepare: Callable[[Any], None] | None = None) -> None:
        pylon = _pylon()
        from pypylon import genicam

        self._pylon, self._genicam, self.options = pylon, genicam, options
        factory = pylon.TlFactory.GetInstance()
        devices = list(factory.EnumerateDevices())
        if options.serial is not None:
            devices = [d for d in devices if d.GetSerialNumber() == options.serial]
        if not devices:
            raise SourceFailed(f"no Basler camera with serial {options.serial}" if
                               options.serial else "no Basler camera found")
        d = devices[0]
        self.info = CameraInfo(d.GetSerialNumber(), d.GetModelName(), d.GetVendorName(),
                               d.GetFriendlyName(), d.GetDeviceClass())
        self.name = f"Basler {self.info.model} ({self.info.serial})"
        try:
            self.camera = pylon.InstantCamera(factory.CreateDevice(d))
            self.camera.Open()
        except genicam.GenericException as exc:
            raise SourceFailed(f"{self.name} cannot be opened (in use by another program?): "
                               f"{str(exc).splitlines()[0]}") from None
        try:
            nodes = _Nodes(self.camera.GetNodeMap(), genicam)
            self.waiting_for = configure(nodes, options, image_size)
            tick = nodes.get("GevTimestampTickFrequency") if \
                nodes.has("GevTimestampTickFrequency") else 1e9
            self._tick_s = 1.0 / float(tick)
            gige = self.info.device_class == "BaslerGigE"
            self._counter = FrameCounter(period=65535 if gige else None)
            self.camera.MaxNumBuffer.Value = int(options.max_buffers)
            if prepare is not None:
                prepare(self.camera)
            self.camera.StartGrabbing(pylon.GrabStrategy_OneByOne)
        except BaseException:
            self.close()
            raise

    def grab(self, timeout_s: float) -> Grabbed | None:
        pylon, genicam = self._pylon, self._genicam
        try:
            r = self.camera.RetrieveResult(max(int(timeout_s * 1000), 1),
                                           pylon.TimeoutHandling_Return)
        except genicam.GenericException as exc:
            raise SourceFailed(self._gone(str(exc).splitlines()[0])) from None
        if r is None or not r.IsValid():
            if self.camera.IsCameraDeviceRemoved() or not self.camera.IsGrabbing():
                raise SourceFailed(self._gone("it stopped streaming"))
            return None
        try:
            counter = self._counter.step(int(r.GetBlockID()))
            ticks = int(r.GetTimeStamp())
            ts = ticks * self._tick_s if ticks else None
            if not r.GrabSucceeded():
                return Grabbed(None, counter, ts, error=f"frame {counter} incomplete: "
                               f"{r.GetErrorDescription()} (0x{r.GetErrorCode():x})")
            image = np.array(r.GetArray(), copy=True)  # the buffer goes back to pylon
            light = self._light(r)  # this frame's chunk, before the buffer is released
        finally:
            r.Release()
        return Grabbed(image, counter, ts, light)

    def _light(self, r: Any) -> Literal["led", "laser"] | None:
        lights = self.options.lights
        if lights is None:
            return None
        try:
            if lights.kind == "sequencer":
                return lights.decode(sequencer_set=int(r.ChunkSequencerSetActive.Value),
                                     line_status=None)
            return lights.decode(sequencer_set=None,
                                 line_status=int(r.ChunkLineStatusAll.Value))
        except Exception:  # the frame carried no such chunk
            return None

    def _gone(self, why: str) -> str:
        removed = False
        try:
            removed = bool(self.camera.IsCameraDeviceRemoved())
        except Exception:  # the camera object is gone too
            pass
        what = "was disconnected" if removed else "was closed or stopped streaming"
        return f"{self.name} {what} ({why}): check its cable and power; the path so far " \
               "is kept"

    def close(self) -> None:
        camera = getattr(self, "camera", None)
        if camera is None:
            return
        try:
            if camera.IsGrabbing():
                camera.StopGrabbing()
        except Exception:  # already gone
            pass
        try:
            camera.Close()
        except Exception:  # already gone
            pass
