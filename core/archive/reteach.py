"""Re-teaching one archived recording: the path a replay teaches with given settings, its
summary row (frames, length, gap widths, bridged stretches and, where the recording has a
``ground_truth.json``, the error against the true seam), never an exception — a recording
that cannot be read or taught is a row with its reason."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from core.errors import FormatError
from core.formats.pathfile import document_text
from core.formats.untrusted import MAX_JSONL_BYTES, read_regular
from core.geometry.polyline import polyline_distance
from core.teach.session import TeachingSession, TeachParams, result_document
from core.teach.sources import RecordingSource
from core.version import package_version

#: the summary's columns, in order (``docs``: README, *Archive re-evaluation*)
COLUMNS = ("recording", "status", "reason", "frames", "dropped", "length_mm", "points",
           "gap_min_mm", "gap_median_mm", "gap_max_mm", "step_median_mm", "step_max_mm",
           "bridged_stretches", "verdict", "out_of_window", "verdict_reason", "rms_mm",
           "worst_mm", "normal_rms_deg", "seconds", "key")


def find_recordings(archive: Path) -> list[str]:
    """Every recording folder (one with ``recording.json``) under ``archive``, as paths
    relative to it (POSIX), sorted; the archive itself when it is one."""
    found = sorted(p.parent.relative_to(archive).as_posix()
                   for p in archive.rglob("recording.json") if p.is_file())
    return found


def apply_overrides(config: TeachParams, overrides: Mapping[str, str]) -> TeachParams:
    """``config`` with ``section.field=value`` settings applied (``groove.window=6``,
    ``pair_window_frames=3``); the value is parsed as the field's type. ValueError naming the
    setting for an unknown name or a value of the wrong type."""
    for dotted, text in overrides.items():
        names = dotted.split(".")
        config = _replace(config, names, text, dotted)
    return config


def _replace(obj: Any, names: list[str], text: str, dotted: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(obj)}
    if names[0] not in fields:
        raise ValueError(f"--set {dotted}: no setting {names[0]!r} in {type(obj).__name__} "
                         f"(known: {', '.join(sorted(fields))})")
    current = getattr(obj, names[0])
    if len(names) > 1:
        if not dataclasses.is_dataclass(current):
            raise ValueError(f"--set {dotted}: {names[0]!r} has no settings below it")
        value = _replace(current, names[1:], text, dotted)
    else:
        if dataclasses.is_dataclass(current):
            raise ValueError(f"--set {dotted}: name one of its settings "
                             f"({', '.join(f.name for f in dataclasses.fields(current))})")
        value = _parse(text, current, typing.get_type_hints(type(obj))[names[0]], dotted)
    try:
        return dataclasses.replace(obj, **{names[0]: value})
    except ValueError as exc:  # out of its declared range (core.bounds)
        message = str(exc)
        if message.startswith("--set "):
            raise
        raise ValueError(f"--set {dotted}: {message.partition(': ')[2] or message}") from None


def _parse(text: str, current: Any, hint: Any, dotted: str) -> Any:
    args = typing.get_args(hint)
    if typing.get_origin(hint) is typing.Literal:
        if text not in args:
            raise ValueError(f"--set {dotted}: one of {', '.join(map(str, args))}")
        return text
    try:
        if isinstance(current, bool):
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError(text)
            return text.lower() in ("true", "1")
        if isinstance(current, int):
            return int(text)
        if isinstance(current, float):
            value = float(text)
            if not np.isfinite(value):
                raise ValueError(text)
            return value
    except ValueError:
        raise ValueError(f"--set {dotted}: {text!r} is not a {type(current).__name__}") from None
    return text


def settings_key(overrides: Mapping[str, str], recording: Path) -> str:
    """What a result was made from: seamteach's version, the settings and the recording's
    own documents (a new release or a re-recorded folder is taught again); 16 hex digits."""
    h = hashlib.sha256(json.dumps([package_version(), sorted(overrides.items())]).encode())
    for name in ("recording.json", "frames.jsonl"):
        try:
            h.update(read_regular(recording / name, MAX_JSONL_BYTES))
        except FormatError:  # missing, not a file, too large: the row will say why
            h.update(b"unreadable")
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class Reteached:
    """One recording re-taught: its summary ``row`` (:data:`COLUMNS`) and the path
    document's JSON text (compact, None when it failed): text, not the document's
    objects, which take ten times as much memory on a long recording (its detections are
    streamed from the session's log into it) and are shipped from a batch worker."""

    row: dict[str, Any]
    document: str | None


def reteach(archive: Path, relative: str, overrides: Mapping[str, str], *,
            decode_threads: int = 2) -> Reteached:
    """Re-teach the recording ``archive / relative`` with ``overrides`` (see the module).
    ``decode_threads``: the frames are decoded ahead in that many threads (0: each when
    it is needed, in this thread — a batch worker that is one core of a cluster)."""
    folder = archive / relative
    key = settings_key(overrides, folder)
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(recording=relative, key=key)
    t0 = time.perf_counter()
    try:
        config = apply_overrides(TeachParams(), overrides)
        src = RecordingSource(folder, workers=decode_threads,
                              prefetch=6 if decode_threads > 0 else 0)
        gt = src.recording.ground_truth()
        session = TeachingSession(src, config)
        st = session.run()
    except (FormatError, ValueError, OSError) as exc:
        return Reteached({**row, "status": "error", "reason": str(exc),
                          "seconds": round(time.perf_counter() - t0, 3)}, None)
    row.update(frames=st.frames, dropped=st.dropped, seconds=round(time.perf_counter() - t0, 3))
    if st.state != "done" or st.path is None or len(st.path) == 0:
        return Reteached({**row, "status": "error",
                          "reason": st.reason or "no path was taught"}, None)
    path = st.path
    width = path.width[np.isfinite(path.width)]
    bridged = st.raw_points.confidence == 0.0
    row.update(status="ok", reason=st.reason, length_mm=round(path.length_mm, 3),
               points=len(path), bridged_stretches=int(np.count_nonzero(
                   np.diff(bridged.astype(np.int8), prepend=0) == 1)))
    if width.size:
        row.update(gap_min_mm=round(float(width.min()), 5),
                   gap_median_mm=round(float(np.median(width)), 5),
                   gap_max_mm=round(float(width.max()), 5))
    step = np.abs(path.step[np.isfinite(path.step)]) if len(path.step) == len(path) \
        else np.zeros(0)
    if step.size:
        row.update(step_median_mm=round(float(np.median(step)), 5),
                   step_max_mm=round(float(step.max()), 5))
    if gt is not None and len(gt.get("seam", ())) >= 2:
        seam = np.asarray(gt["seam"], float)
        dist = polyline_distance(path.p, seam)
        row.update(rms_mm=round(float(np.sqrt(np.mean(dist**2))), 5),
                   worst_mm=round(float(dist.max()), 5))
        if len(gt.get("normals", ())) == len(seam):
            _, k = cKDTree(seam).query(path.p)
            cos = np.einsum("ij,ij->i", path.n, np.asarray(gt["normals"], float)[k])
            angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
            row["normal_rms_deg"] = round(float(np.sqrt(np.mean(angle**2))), 4)
    doc = result_document(session, st, {"batch": {"recording": relative, "key": key,
                                                  "settings": dict(overrides)}},
                          detections=False)
    return Reteached(row, "".join(document_text(doc, session.detections)))
