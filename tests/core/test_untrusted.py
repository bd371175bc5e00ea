"""Hostile recordings, as another installation (or an attacker) could leave them: a FIFO,
links to devices and to large files outside, a decompression bomb. Each is refused with
its reason — quickly, without reading what it points to — and the batch goes on."""

from __future__ import annotations

import json
import os
import shutil
import struct
import zlib
from pathlib import Path

import pytest

from core.archive.reteach import reteach, settings_key
from core.errors import FormatError
from core.formats.recording import Recording
from core.formats.untrusted import MAX_PIXELS, read_json_file, read_regular
from core.sim.record import record
from core.sim.workpieces import make_workpiece

pytestmark = pytest.mark.timeout(60)  # a hang is a failure, not a stuck suite


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("good")
    record(make_workpiece("flat", seed=4), root / "rec", frames=12, seed=4)
    return root / "rec"


def _copy(good: Path, where: Path) -> Path:
    shutil.copytree(good, where)
    return where


def _png(width: int, height: int, rows: int | None = None) -> bytes:
    """A grey 8-bit PNG of ``width``×``height`` zeros (a bomb: small file, huge image)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    z = zlib.compressobj(9)
    row = b"\x00" * (width + 1)
    body = b"".join(z.compress(row) for _ in range(height if rows is None else rows))
    body += z.flush()
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", body) + \
        chunk(b"IEND", b"")


def _big_outside(tmp_path: Path) -> Path:
    big = tmp_path / "outside" / "big.bin"
    big.parent.mkdir()
    with big.open("wb") as f:  # 1.5 GB, sparse: no disk used
        f.truncate(1_500_000_000)
    return big


def test_a_fifo_is_refused_without_waiting(good, tmp_path):
    rec = _copy(good, tmp_path / "fifo")
    (rec / "frames.jsonl").unlink()
    os.mkfifo(rec / "frames.jsonl")
    with pytest.raises(FormatError, match="not a regular file"):  # (a wait: the timeout)
        Recording.open(rec)
    assert settings_key({}, rec)  # the batch's key does not wait either


@pytest.mark.parametrize("target", ["/dev/zero", "big", "inside-dir"])
def test_links_out_of_the_recording_are_not_followed(good, tmp_path, target):
    rec = _copy(good, tmp_path / "linked")
    dest = {"/dev/zero": Path("/dev/zero"), "big": _big_outside(tmp_path),
            "inside-dir": rec / "frames"}[target]
    (rec / "frames.jsonl").unlink()
    (rec / "frames.jsonl").symlink_to(dest)
    with pytest.raises(FormatError, match="outside the recording|not a regular file"):
        Recording.open(rec)
    with pytest.raises(FormatError):  # and read directly: a link is never followed
        read_regular(rec / "frames.jsonl", 1 << 20)


def test_an_outside_ground_truth_is_not_read(good, tmp_path):
    rec = _copy(good, tmp_path / "gt")
    secret = tmp_path / "secret.json"
    secret.write_text(json.dumps({"seam": [[0, 0, 0], [1, 1, 1]]}))
    (rec / "ground_truth.json").unlink(missing_ok=True)
    (rec / "ground_truth.json").symlink_to(secret)
    with pytest.raises(FormatError, match="outside the recording"):
        Recording.open(rec).ground_truth()
    row = reteach(tmp_path, "gt", {}).row
    assert row["status"] == "error" and "ground_truth.json" in row["reason"]
    assert row["rms_mm"] is None  # not scored against the file outside


def test_sizes_are_limited_before_reading(tmp_path, good):
    big = _big_outside(tmp_path)
    with pytest.raises(FormatError, match="over the limit"):
        read_json_file(big)
    rec = _copy(good, tmp_path / "huge")
    meta = json.loads((rec / "recording.json").read_text())
    meta["image_size"] = [10_000, 10_000]  # 100 MP: beyond any camera we take
    (rec / "recording.json").write_text(json.dumps(meta))
    with pytest.raises(FormatError, match="beyond the limits"):
        Recording.open(rec, check_images=False)
    assert 10_000 * 10_000 > MAX_PIXELS


def test_a_decompression_bomb_is_refused_before_decoding(good, tmp_path):
    rec = _copy(good, tmp_path / "bomb")
    recording = Recording.open(rec)
    first = rec / recording.frames[0].file
    first.write_bytes(_png(7000, 7000))  # 49 MP in a small file
    with pytest.raises(FormatError, match="7000×7000"):
        Recording.open(rec)  # the header check
    with pytest.raises(FormatError, match="7000×7000"):
        recording.image(0)  # and the decoding, opened before the file changed


def test_the_batch_goes_on_past_hostile_recordings(good, tmp_path):
    archive = tmp_path / "archive"
    _copy(good, archive / "ok")
    fifo = _copy(good, archive / "fifo")
    (fifo / "frames.jsonl").unlink()
    os.mkfifo(fifo / "frames.jsonl")
    zero = _copy(good, archive / "zero")
    (zero / "frames.jsonl").unlink()
    (zero / "frames.jsonl").symlink_to("/dev/zero")
    bomb = _copy(good, archive / "bomb")
    (bomb / Recording.open(good).frames[0].file).write_bytes(_png(7000, 7000))
    rows = {name: reteach(archive, name, {}).row for name in ("ok", "fifo", "zero", "bomb")}
    assert rows["ok"]["status"] == "ok", rows["ok"]
    for name in ("fifo", "zero", "bomb"):
        assert rows[name]["status"] == "error" and rows[name]["reason"], name
    assert "not a regular file" in rows["fifo"]["reason"]
    assert "outside the recording" in rows["zero"]["reason"]
    assert "7000×7000" in rows["bomb"]["reason"]

