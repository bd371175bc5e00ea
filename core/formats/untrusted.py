"""Reading files that came from elsewhere (recordings from other installations, archives,
uploaded documents) within limits: regular files only (a FIFO, a device or a socket is
refused without being waited on), never through a link at the last step, at most a given
number of bytes, and images no larger than :data:`MAX_PIXELS`, checked before decoding.
Each refusal is a :class:`core.errors.FormatError` naming the file."""

from __future__ import annotations

import errno
import json
import os
import stat
from pathlib import Path
from typing import Any

from core.errors import FormatError

#: the largest image side and image any file may declare (a 50 MP camera: 100 MB at 16 bit)
MAX_IMAGE_SIDE = 32_768
MAX_PIXELS = 50_000_000
#: the largest JSON document read (calibration, recording.json, ground truth, a path)
MAX_JSON_BYTES = 64 * 1024 * 1024
#: the largest frames.jsonl (about 400,000 frames)
MAX_JSONL_BYTES = 64 * 1024 * 1024
#: the largest image file (a 50 MP 16-bit PNG stored without compression, and more)
MAX_IMAGE_BYTES = 128 * 1024 * 1024


def open_regular(path: Path, where: str | None = None) -> int:
    """A read-only descriptor of the regular file ``path`` (opened without following a
    link at its last component and without waiting on a FIFO); FormatError otherwise.
    The caller closes it."""
    name = where or str(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise FormatError(f"{name}: file not found") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:  # the last component is a link
            raise FormatError(f"{name}: is a link, not a file") from None
        raise FormatError(f"{name}: cannot open: {exc.strerror}") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise FormatError(f"{name}: not a regular file")
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def read_regular(path: Path, limit: int, where: str | None = None) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them (FormatError for a
    larger one, before reading it, and for anything :func:`open_regular` refuses)."""
    name = where or str(path)
    fd = open_regular(path, where)
    try:
        size = os.fstat(fd).st_size
        if size > limit:
            raise FormatError(f"{name}: {size} bytes, over the limit of {limit}")
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:  # it grew while being read
                raise FormatError(f"{name}: over the limit of {limit} bytes")
        return b"".join(chunks)
    except OSError as exc:
        raise FormatError(f"{name}: cannot read: {exc.strerror}") from None
    finally:
        os.close(fd)


def check_image_size(width: int, height: int, where: str) -> None:
    """FormatError naming ``where`` unless width × height is a size an image may have."""
    if not (0 < width <= MAX_IMAGE_SIDE and 0 < height <= MAX_IMAGE_SIDE) or \
            width * height > MAX_PIXELS:
        raise FormatError(f"{where}: image size {width}×{height} is beyond the limits "
                          f"({MAX_IMAGE_SIDE} px a side, {MAX_PIXELS} pixels)")


def read_json_file(path: Path, limit: int = MAX_JSON_BYTES) -> Any:
    """Parse a JSON file (regular, at most ``limit`` bytes); a missing, unreadable,
    oversized or malformed file is a FormatError that names the file (and the line and
    column of a syntax error)."""
    raw = read_regular(Path(path), limit)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError(f"{path}: cannot read: {exc}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: invalid JSON at line {exc.lineno} column {exc.colno}: "
                          f"{exc.msg}") from None
    except RecursionError:
        raise FormatError(f"{path}: JSON nested too deeply") from None
