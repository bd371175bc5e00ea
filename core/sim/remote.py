"""The simulated sensor in its own process, as a real camera delivers frames: the
rendering (20–30 ms a frame) no longer shares the teaching worker's interpreter with the
server, and the next frame is rendered while the worker processes the current one.

Closed-loop semantics are those of :class:`core.sim.source.SimulatedSource` exactly: frame
k+1 is rendered where the stage is after frame k's period, and each period moves the
stage with the latest velocity command received before the frame is read.
"""

from __future__ import annotations

import multiprocessing
import pickle
import time
from typing import Any

import numpy as np

from core.children import end_with_parent
from core.sim.source import SimulatedSource
from core.teach.sources import Frame


def twin_key(workpiece: Any, kwargs: dict[str, Any]) -> bytes:
    """What tells two twins apart: the workpiece and the sensor's arguments, pickled."""
    return pickle.dumps((workpiece, sorted(kwargs.items())))


def _build(workpiece: Any, kwargs: dict[str, Any],
           old: tuple[bytes, SimulatedSource] | None, *, strict: bool = False
           ) -> tuple[bytes, SimulatedSource] | None:
    """A twin and its key; the texture of ``old`` is reused when it is the same workpiece
    (another speed or frame rate: the texture is most of the build). A failure is None
    (a wrong guess only makes the start slower) unless ``strict``."""
    albedo = None
    if old is not None and pickle.dumps(old[1].workpiece) == pickle.dumps(workpiece):
        albedo = old[1].sensor.renderer.albedo
    try:
        return twin_key(workpiece, kwargs), SimulatedSource(workpiece, albedo=albedo, **kwargs)
    except Exception:
        if strict:
            raise
        return None


def _serve(conn: Any) -> None:
    end_with_parent()  # busy building a twin, it would not notice the pipe close
    try:
        # spawned ahead of use: the imports are done while it waits; asked to prepare, it
        # builds the twin it expects (its textures take a second or more) before the open.
        # Asked again (the operator changed the part), it builds the newest one asked for
        # (those asked for meanwhile are skipped) and reports each as done.
        prepared: tuple[bytes, SimulatedSource] | None = None
        conn.send(("idle", None))  # imported: ready to open
        msg = conn.recv()
        while msg[0] == "prepare":
            asked = 1
            while conn.poll(0):  # only the newest of those waiting is built
                later = conn.recv()
                if later[0] != "prepare":
                    break
                msg, asked, later = later, asked + 1, None
            else:
                later = None
            key = twin_key(msg[1], msg[2])
            if prepared is None or prepared[0] != key:
                prepared = _build(msg[1], msg[2], prepared)
            for _ in range(asked):
                conn.send(("idle", key))  # prepared
            msg = later if later is not None else conn.recv()
        if msg[0] != "open":
            return
        _, workpiece, kwargs = msg
        hit = prepared is not None and prepared[0] == twin_key(workpiece, kwargs)
        if not hit:
            prepared = _build(workpiece, kwargs, prepared, strict=True)
        assert prepared is not None
        src = prepared[1]
        conn.send(("ready", src.calibration, src.vy, src.name, hit))
        sensor, stage = src.sensor, src.stage
        dt = 1.0 / src.fps

        def next_frame():
            return None if src.past_end() else sensor.capture()

        pending = next_frame()
        while True:
            msg = conn.recv()
            if msg[0] == "cmd":
                src.command_velocity(msg[1], msg[2])
            elif msg[0] == "read":
                if pending is None:
                    conn.send(("end",))
                    continue
                f = pending
                conn.send(("frame", f.index, f.t, f.light, f.stage, f.image,
                           any(stage.at_limit)))
                stage.advance(dt)  # this frame's period, with the latest command
                pending = next_frame()  # rendered while the worker processes this one
            else:
                return
    except Exception as exc:  # reported to the reader, who raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


class SensorProcess:
    """A child process for the simulated sensor, spawned ahead of use: it imports the
    simulator while nobody waits, then serves one :class:`RemoteSimulatedSource`."""

    def __init__(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve, args=(child,), daemon=True,
                                name="seamteach-sim-sensor")
        self.proc.start()
        child.close()
        self._imported = False  # the process has imported the simulator
        self._asked = 0  # twins asked to prepare
        self._prepared = 0  # of them, reported done

    def wait_ready(self, timeout: float) -> bool:
        """Wait until the process has imported the simulator and built the twin it was
        asked to prepare last (True), or ``timeout`` s have passed (False)."""
        deadline = time.monotonic() + timeout
        while not self._imported or self._prepared < self._asked:
            left = deadline - time.monotonic()
            if left <= 0 or not self.conn.poll(left):
                return False
            try:
                msg = self.conn.recv()
            except (EOFError, OSError):
                return False  # (ended: the open reports it)
            if msg[0] == "idle":
                if msg[1] is None:
                    self._imported = True
                else:
                    self._prepared += 1
        return True

    def prepare(self, workpiece: Any, **kwargs: Any) -> None:
        """Build the twin of ``workpiece`` with the :class:`SimulatedSource` arguments
        ``kwargs`` now, while nobody waits: an open with the same ones starts at once.
        Called again before the open (the part changed), the newest twin replaces it."""
        try:
            self.conn.send(("prepare", workpiece, kwargs))
            self._asked += 1
        except (BrokenPipeError, OSError):
            pass  # the open reports it

    def close(self, timeout: float = 2.0) -> None:
        """End the process (unused, or when its source closes)."""
        try:
            self.conn.send(("close",))
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(timeout)
        if self.proc.is_alive():  # (busy preparing a twin, say)
            self.proc.terminate()
            self.proc.join(timeout)
        self.conn.close()


class RemoteSimulatedSource:
    """:class:`core.sim.source.SimulatedSource` rendered in a child process (same arguments),
    a :class:`SensorProcess` spawned earlier if given. ``realtime`` pacing happens here,
    in the reader's process."""

    closed_loop = True

    def __init__(self, workpiece: Any, realtime: bool = False, start_timeout_s: float = 120.0,
                 process: SensorProcess | None = None, **kwargs: Any) -> None:
        self.workpiece = workpiece  # (the ground truth, for displays)
        self._process = process if process is not None else SensorProcess()
        self._conn, self._proc = self._process.conn, self._process.proc
        try:
            self._conn.send(("open", workpiece, kwargs))
        except (BrokenPipeError, OSError):
            raise RuntimeError("the simulated sensor process ended before it was used "
                               f"(exit code {self._proc.exitcode})") from None
        if not self._conn.poll(start_timeout_s):
            self._proc.terminate()
            raise RuntimeError("the simulated sensor process did not start")
        msg = self._recv()
        while msg[0] == "idle":  # (the process's own news that nobody read)
            msg = self._recv()
        if msg[0] != "ready":
            raise RuntimeError(f"the simulated sensor failed: {msg[1]}")
        _, self.calibration, self.vy, self.name, self.prepared = msg
        self.fps = float(kwargs.get("fps", 30.0))
        self.realtime = realtime
        self._at_limit = False
        self._t0 = time.monotonic()
        self._closed = False

    def read(self) -> Frame | None:
        if self._closed:
            return None
        try:
            self._conn.send(("read",))
        except (BrokenPipeError, OSError):
            raise RuntimeError("the simulated sensor process ended unexpectedly "
                               f"(exit code {self._proc.exitcode})") from None
        msg = self._recv()
        if msg[0] == "end":
            return None
        if msg[0] == "error":
            raise RuntimeError(f"simulated sensor: {msg[1]}")
        _, index, t, light, stage, image, at_limit = msg
        self._at_limit = at_limit
        if self.realtime:
            delay = self._t0 + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        return Frame(index, t, light, np.asarray(stage, float), image)

    def _recv(self) -> tuple:
        try:
            return self._conn.recv()
        except EOFError:
            raise RuntimeError("the simulated sensor process ended unexpectedly "
                               f"(exit code {self._proc.exitcode})") from None

    def command_velocity(self, vx_mm_s: float, vy_mm_s: float | None = None) -> None:
        if not self._closed:
            try:
                self._conn.send(("cmd", float(vx_mm_s),
                                 None if vy_mm_s is None else float(vy_mm_s)))
            except (BrokenPipeError, OSError):
                pass  # reported by the next read

    def at_limit(self) -> bool:
        return self._at_limit

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._process.close(5.0)
