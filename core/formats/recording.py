"""Recordings (``seamteach-recording/1``): a folder of PNG frames with their metadata.

``Recording.open`` validates the whole folder up front (documents, every line of
``frames.jsonl``, that every image exists with the right size and depth, read from its PNG
header) and names the file, line or frame at fault. ``RecordingWriter`` builds a
recording in a temporary folder and renames it into place only when complete.
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from types import TracebackType
from typing import Any, Literal, TypeGuard

import cv2
import numpy as np
from numpy.typing import NDArray

from core.errors import FormatError, check_format_version
from core.formats.atomic import atomic_directory
from core.formats.calibfile import Calibration, load_calibration
from core.formats.untrusted import (
    MAX_IMAGE_BYTES,
    MAX_JSONL_BYTES,
    check_image_size,
    open_regular,
    read_json_file,
    read_regular,
)
from core.geometry.stage import StagePosition, stage_xyz

RECORDING_FORMAT = "seamteach-recording/1"
Light = Literal["led", "laser"]
LIGHTS: tuple[str, ...] = ("led", "laser")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class FrameInfo:
    """One line of ``frames.jsonl``.

    ``t``: exposure instant, s from the start; ``stage``: stage position ``[sx, sy(, sz)]``
    at that instant, mm, world frame; ``file``: image path relative to the recording.
    """

    index: int
    t: float
    light: Light
    stage: NDArray[np.float64]
    file: str
    extras: Mapping[str, Any] = field(default_factory=dict)

    @property
    def stage_xyz(self) -> NDArray[np.float64]:
        """Stage position as 3 components (sz = 0 when absent), mm."""
        return stage_xyz(self.stage)

    def to_dict(self) -> dict[str, Any]:
        doc = dict(self.extras)
        doc.update({"index": self.index, "t": round(self.t, 6), "light": self.light,
                    "stage": [round(float(v), 6) for v in self.stage], "file": self.file})
        return doc


def _number(value: Any) -> TypeGuard[int | float]:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def parse_frame_line(line: str, where: str) -> FrameInfo:
    """Parse and validate one line of ``frames.jsonl``; ``where`` names it in errors."""
    try:
        doc = json.loads(line)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{where}: invalid JSON ({exc.msg} at column {exc.colno}); "
                          "the file may be truncated") from None
    if not isinstance(doc, dict):
        raise FormatError(f"{where}: each line must be a JSON object")
    index = doc.get("index")
    if not isinstance(index, int) or isinstance(index, bool) or index < 0:
        raise FormatError(f"{where}: 'index' must be a non-negative integer")
    if not _number(doc.get("t")):
        raise FormatError(f"{where}: 't' must be a finite number (s)")
    light = doc.get("light")
    if light not in LIGHTS:
        raise FormatError(f"{where}: unknown light {light!r}; expected 'led' or 'laser'")
    stage = doc.get("stage")
    if (not isinstance(stage, Sequence) or isinstance(stage, str) or len(stage) not in (2, 3)
            or not all(_number(v) for v in stage)):
        raise FormatError(f"{where}: 'stage' must be [sx, sy] or [sx, sy, sz] in mm")
    file = doc.get("file")
    if not isinstance(file, str) or not file:
        raise FormatError(f"{where}: 'file' must be a relative image path")
    rel = PurePosixPath(file)
    if rel.is_absolute() or ".." in rel.parts:
        raise FormatError(f"{where}: 'file' {file!r} must stay inside the recording folder")
    extras = {k: v for k, v in doc.items() if k not in {"index", "t", "light", "stage", "file"}}
    return FrameInfo(index, float(doc["t"]), light, np.asarray(stage, dtype=np.float64), file,
                     extras)


def inside(folder: Path, name: Any, where: str) -> Path:
    """``folder / name`` for a relative ``name`` that stays inside ``folder`` after
    resolving links (recordings travel between installations: a name must never reach
    outside); FormatError naming ``where`` otherwise (without the target's path)."""
    if not isinstance(name, str) or not name or "\x00" in name or len(name) > 255:
        raise FormatError(f"{where} must be a relative file name inside the recording")
    rel = PurePosixPath(name)
    if rel.is_absolute() or ".." in rel.parts or "\\" in name:
        raise FormatError(f"{where} must stay inside the recording folder")
    base = folder.resolve()
    try:
        target = (base / rel).resolve()
    except (OSError, RuntimeError):
        raise FormatError(f"{where} cannot be resolved") from None
    if not target.is_relative_to(base):
        raise FormatError(f"{where} leads outside the recording folder (a link)")
    return target


def png_header(path: Path, where: str | None = None) -> tuple[int, int, int, int]:
    """(width, height, bit depth, colour type) from a PNG file's IHDR chunk (a regular
    file: FormatError naming ``where`` otherwise; ValueError for a file that is no PNG)."""
    fd = open_regular(path, where)
    try:
        head = os.read(fd, 29)
    finally:
        os.close(fd)
    return _ihdr(head)


def _ihdr(head: bytes) -> tuple[int, int, int, int]:
    if len(head) < 29 or head[:8] != _PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise ValueError("not a PNG file")
    width, height, depth, colour = struct.unpack(">IIBB", head[16:26])
    return width, height, depth, colour


@dataclass(frozen=True)
class Recording:
    """A validated recording folder. Images are decoded on demand by :meth:`image`."""

    path: Path
    image_size: tuple[int, int]
    fps: float
    calibration: Calibration
    frames: tuple[FrameInfo, ...]
    meta: Mapping[str, Any]

    @classmethod
    def open(cls, path: str | Path, check_images: bool = True) -> Recording:
        """Open and validate a recording folder (see module docstring)."""
        path = Path(path)
        if not path.is_dir():
            raise FormatError(f"{path}: recording folder not found")
        meta_path = path / "recording.json"
        meta = read_json_file(inside(path, "recording.json", str(meta_path)))
        if not isinstance(meta, dict):
            raise FormatError(f"{meta_path}: must be a JSON object")
        check_format_version(meta.get("format"), "seamteach-recording", 1, str(meta_path))
        size = meta.get("image_size")
        if (not isinstance(size, Sequence) or len(size) != 2
                or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
            raise FormatError(f"{meta_path}: 'image_size' must be [width, height], "
                              "positive integers")
        check_image_size(size[0], size[1], f"{meta_path}: 'image_size'")
        fps = meta.get("fps")
        if not _number(fps) or fps <= 0:
            raise FormatError(f"{meta_path}: 'fps' must be a positive number")
        calib_name = meta.get("calibration", "calibration.json")
        frames_name = meta.get("frames", "frames.jsonl")
        calib_path = inside(path, calib_name, f"{meta_path}: 'calibration'")
        frames_path = inside(path, frames_name, f"{meta_path}: 'frames'")
        calibration = load_calibration(calib_path)
        image_size = (int(size[0]), int(size[1]))
        if calibration.image_size != image_size:
            raise FormatError(f"{path / calib_name}: image_size {list(calibration.image_size)} "
                              f"differs from the recording's {list(image_size)}")
        frames = cls._read_frames(frames_path)
        rec = cls(path, image_size, float(fps), calibration, frames, meta)
        if check_images:
            rec._check_image_headers()
        return rec

    @staticmethod
    def _read_frames(frames_path: Path) -> tuple[FrameInfo, ...]:
        raw = read_regular(frames_path, MAX_JSONL_BYTES)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise FormatError(f"{frames_path}: not UTF-8 text ({exc})") from None
        frames: list[FrameInfo] = []
        seen: dict[int, int] = {}
        lines = text.split("\n")
        for lineno, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            where = f"{frames_path}, line {lineno}"
            info = parse_frame_line(line, where)
            if info.index in seen:
                raise FormatError(f"{where}: frame index {info.index} already used on line "
                                  f"{seen[info.index]}")
            seen[info.index] = lineno
            frames.append(info)
        if not frames:
            raise FormatError(f"{frames_path}: no frames")
        return tuple(frames)

    def _check_image_headers(self) -> None:
        w, h = self.image_size
        for info in self.frames:
            where = f"{self.path}: frame {info.index} ({info.file})"
            file = inside(self.path, info.file, f"frame {info.index}: 'file'")
            if not file.is_file():
                raise FormatError(f"{where}: image file missing")
            try:
                fw, fh, depth, colour = png_header(file, where)
            except FormatError:
                raise
            except (OSError, ValueError):
                raise FormatError(f"{where}: not a readable PNG file") from None
            if (fw, fh) != (w, h):
                raise FormatError(f"{where}: image is {fw}×{fh}, the recording says {w}×{h}")
            if colour != 0 or depth not in (8, 16):
                raise FormatError(f"{where}: must be an 8- or 16-bit single-channel (grey) PNG")

    def __len__(self) -> int:
        return len(self.frames)

    def image(self, i: int) -> np.ndarray:
        """Decode the image of ``frames[i]`` (H×W uint8 or uint16)."""
        info = self.frames[i]
        where = f"{self.path}: frame {info.index} ({info.file})"
        raw = read_regular(inside(self.path, info.file, f"frame {info.index}: 'file'"),
                           MAX_IMAGE_BYTES, where)
        w, h = self.image_size
        try:  # the size the PNG declares, before it is decoded (no decompression bomb)
            fw, fh, _, _ = _ihdr(raw[:29])
        except ValueError:
            raise FormatError(f"{where}: not a PNG file") from None
        if (fw, fh) != (w, h):
            raise FormatError(f"{where}: image is {fw}×{fh}, the recording says {w}×{h}")
        data = np.frombuffer(raw, dtype=np.uint8)
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
        if img is None:
            raise FormatError(f"{where}: cannot decode PNG (corrupt or truncated file)")
        if img.ndim != 2 or img.shape != (h, w) or img.dtype not in (np.uint8, np.uint16):
            raise FormatError(f"{where}: decoded image has shape {img.shape} {img.dtype}, "
                              f"expected {h}×{w} single-channel 8/16-bit")
        return img

    def __iter__(self) -> Iterator[tuple[FrameInfo, np.ndarray]]:
        for i, info in enumerate(self.frames):
            yield info, self.image(i)

    def ground_truth(self) -> dict[str, Any] | None:
        """The optional ``ground_truth.json`` beside the recording, parsed, or None."""
        gt = self.path / "ground_truth.json"
        if not gt.exists() and not gt.is_symlink():
            return None
        return read_json_file(inside(self.path, "ground_truth.json", "ground_truth.json"))


class RecordingWriter:
    """Write a recording folder atomically.

    >>> with RecordingWriter(out, calibration, fps=30.0) as w:   # doctest: +SKIP
    ...     w.add_frame(image, light="led", t=0.0, stage=[0.0, 40.0])

    The folder appears at ``out`` only when the block ends without an exception.
    """

    def __init__(self, out: str | Path, calibration: Calibration, fps: float,
                 meta: Mapping[str, Any] | None = None, overwrite: bool = False,
                 png_compression: int = 1) -> None:
        if fps <= 0:
            raise ValueError("fps must be positive")
        self.out = Path(out)
        self.calibration = calibration
        self.fps = float(fps)
        self.meta = dict(meta or {})
        self._overwrite = overwrite
        self._png_params = [cv2.IMWRITE_PNG_COMPRESSION, int(png_compression)]
        self._ctx: Any = None
        self._tmp: Path | None = None
        self._frames_file: Any = None
        self.count = 0

    def __enter__(self) -> RecordingWriter:
        self._ctx = atomic_directory(self.out, overwrite=self._overwrite)
        self._tmp = self._ctx.__enter__()
        (self._tmp / "frames").mkdir()
        self._frames_file = (self._tmp / "frames.jsonl").open("w", encoding="utf-8")
        return self

    def add_frame(self, image: np.ndarray, light: Light, t: float, stage: StagePosition,
                  **extras: Any) -> FrameInfo:
        """Append one frame (H×W uint8/uint16 image of the calibration's size)."""
        assert self._tmp is not None, "use RecordingWriter as a context manager"
        w, h = self.calibration.image_size
        if image.shape != (h, w) or image.dtype not in (np.uint8, np.uint16):
            raise ValueError(f"frame must be {h}×{w} uint8/uint16, got {image.shape} {image.dtype}")
        if light not in LIGHTS:
            raise ValueError(f"unknown light {light!r}")
        name = f"frames/{self.count:06d}.png"
        ok, buf = cv2.imencode(".png", image, self._png_params)
        if not ok:
            raise OSError(f"PNG encoding failed for frame {self.count}")
        (self._tmp / name).write_bytes(buf.tobytes())
        info = FrameInfo(self.count, float(t), light, np.asarray(stage, dtype=np.float64), name,
                         extras)
        self._frames_file.write(json.dumps(info.to_dict()) + "\n")
        self.count += 1
        return info

    def write_json(self, name: str, doc: Any) -> None:
        """Add a JSON document (e.g. ``ground_truth.json``) to the recording."""
        assert self._tmp is not None, "use RecordingWriter as a context manager"
        (self._tmp / name).write_text(json.dumps(doc) + "\n", encoding="utf-8")

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        assert self._tmp is not None and self._ctx is not None
        self._frames_file.close()
        if exc_type is None and self.count == 0:
            error = ValueError("a recording needs at least one frame")
            self._ctx.__exit__(ValueError, error, None)  # removes the temporary folder
            raise error
        if exc_type is None:
            w, h = self.calibration.image_size
            doc = dict(self.meta)
            doc.update({"format": RECORDING_FORMAT, "image_size": [w, h], "fps": self.fps,
                        "calibration": "calibration.json", "frames": "frames.jsonl"})
            (self._tmp / "calibration.json").write_text(
                json.dumps(self.calibration.to_dict(), indent=1) + "\n", encoding="utf-8")
            (self._tmp / "recording.json").write_text(json.dumps(doc, indent=1) + "\n",
                                                      encoding="utf-8")
        self._ctx.__exit__(exc_type, exc, tb)
