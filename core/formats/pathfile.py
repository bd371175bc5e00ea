"""The taught path as data and as a document: raw fused points and the processed path
(workpiece frame, mm), read and written as ``seamteach-path/1`` (``docs/formats.md``).
How the processed path is made from the raw points is :mod:`core.teach.path`."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.errors import FormatError, check_format_version
from core.formats.atomic import atomic_write_text, atomic_writer
from core.formats.jsonvalues import check_depth, integer, number, numbers
from core.formats.untrusted import read_json_file

PATH_FORMAT = "seamteach-path/1"


@dataclass(frozen=True)
class RawPoints:
    """Fused seam points in travel order (workpiece frame, mm): ``p`` N×3, ``n`` N×3 unit
    normals, ``t`` N exposure times (s) and ``frame`` N LED frame indices they came from,
    ``width`` N gap widths (mm, NaN unmeasured), ``weight`` N (fusion support),
    ``confidence`` N (the groove's, 0..1; 0 where the point was bridged; default, or
    given empty: 1) and ``step`` N (high-low step between the plates, mm, signed as the
    fusion signs it — ``core.vision.fusion.SeamPoints.step_signed_mm``; its magnitude is
    the step, and the path document writes the magnitude; NaN unmeasured, the
    default)."""

    p: NDArray[np.float64]
    n: NDArray[np.float64]
    t: NDArray[np.float64]
    frame: NDArray[np.int64]
    width: NDArray[np.float64]
    weight: NDArray[np.float64]
    confidence: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    step: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        k = len(self.p)
        if k and len(self.confidence) == 0:
            object.__setattr__(self, "confidence", np.ones(k))
        if k and len(self.step) == 0:
            object.__setattr__(self, "step", np.full(k, np.nan))

    @staticmethod
    def empty() -> RawPoints:
        z = np.zeros(0)
        return RawPoints(np.zeros((0, 3)), np.zeros((0, 3)), z, np.zeros(0, np.int64), z, z)

    def __len__(self) -> int:
        return len(self.p)

    @staticmethod
    def concat(parts: list[RawPoints]) -> RawPoints:
        if not parts:
            return RawPoints.empty()
        return RawPoints(*(np.concatenate([getattr(q, k) for q in parts])
                           for k in ("p", "n", "t", "frame", "width", "weight",
                                     "confidence", "step")))


@dataclass(frozen=True)
class ProcessedPath:
    """Resampled path (workpiece frame): ``p`` M×3, ``tangent`` M×3 and ``n`` M×3 unit,
    ``width`` M (mm, NaN where unmeasured), ``t`` and ``frame`` of the nearest raw
    point, ``inliers``: mask over the raw points that were used, ``confidence`` M (mean
    groove confidence of the raw points within the window, 0..1) and ``step`` M (the
    high-low step there: the magnitude of the raw points' signed median, mm; NaN where
    unmeasured)."""

    p: NDArray[np.float64]
    tangent: NDArray[np.float64]
    n: NDArray[np.float64]
    width: NDArray[np.float64]
    t: NDArray[np.float64]
    frame: NDArray[np.int64]
    inliers: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))
    confidence: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    step: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.p)

    @property
    def length_mm(self) -> float:
        return float(np.linalg.norm(np.diff(self.p, axis=0), axis=1).sum()) if len(self) > 1 \
            else 0.0


@dataclass(frozen=True)
class Detection:
    """One LED frame's groove for the path document: ``seam_px`` K×2 (empty if none)."""

    frame: int
    valid: bool
    seam_px: NDArray[np.float64]


def path_document(path: ProcessedPath, detections: Iterable[Detection], raw: RawPoints | None,
                  meta: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``seamteach-path/1`` document (formats.md), with tangent, gap width, groove
    confidence, high-low step and the raw points as extra keys."""
    def r(a: NDArray, nd: int = 5) -> list:
        return np.round(a, nd).tolist()

    def opt(x: float, nd: int = 5) -> float | None:
        return None if not np.isfinite(x) else round(float(x), nd)

    conf = path.confidence if len(path.confidence) == len(path) else np.ones(len(path))
    step = path.step if len(path.step) == len(path) else np.full(len(path), np.nan)

    doc: dict[str, Any] = dict(meta or {})
    doc.update({"format": PATH_FORMAT, "units": "mm", "frame": "workpiece"})
    doc["points"] = [
        {"p": r(path.p[i]), "n": r(path.n[i], 6), "t": round(float(path.t[i]), 6),
         "frame": int(path.frame[i]), "tangent": r(path.tangent[i], 6),
         "width_mm": opt(path.width[i]), "confidence": round(float(conf[i]), 3),
         "step_mm": opt(step[i])}
        for i in range(len(path))]
    doc["detections"] = [detection_entry(d) for d in detections]
    if raw is not None:
        doc["raw_points"] = {"p": r(raw.p), "n": r(raw.n, 6), "t": r(raw.t, 6),
                             "frame": raw.frame.tolist(),
                             "width_mm": [opt(x) for x in raw.width],
                             "confidence": r(raw.confidence, 3),
                             "step_mm": [opt(x) for x in np.abs(raw.step)]}
    return doc


def detection_entry(d: Detection) -> dict[str, Any]:
    """A detection as the document's ``detections`` entry (pixels to 0.01 px)."""
    return {"frame": d.frame, "valid": bool(d.valid),
            "seam_px": np.round(d.seam_px, 2).tolist() if d.valid else []}


def document_text(doc: dict[str, Any], detections: Iterable[Detection]) -> Iterator[str]:
    """The compact JSON text of ``doc`` with its ``detections`` entry taken from
    ``detections``, one detection at a time: pieces whose concatenation is
    ``json.dumps({**doc, "detections": [...]}, separators=(",", ":"))`` (the entry where
    ``doc`` has one, e.g. empty from :func:`path_document`, else last), while only one
    detection's lists are in memory — a long run's (tens of thousands of frames) would
    take ten times the text as Python objects."""
    def dumps(value: Any) -> str:
        return json.dumps(value, separators=(",", ":"))

    keys = list(doc) + ([] if "detections" in doc else ["detections"])
    yield "{"
    for i, key in enumerate(keys):
        if not isinstance(key, str):
            raise TypeError(f"document keys are strings, not {key!r}")
        yield ("," if i else "") + dumps(key) + ":"
        if key == "detections":
            yield "["
            for k, d in enumerate(detections):
                yield ("," if k else "") + dumps(detection_entry(d))
            yield "]"
        else:
            yield dumps(doc[key])
    yield "}"


def save_path(doc: dict[str, Any], out: str | Path,
              detections: Iterable[Detection] | None = None) -> Path:
    """Write a path document atomically; with ``detections``, its ``detections`` entry
    written from them one at a time (:func:`document_text`: memory for one detection,
    not the whole list)."""
    if detections is None:
        atomic_write_text(Path(out), json.dumps(doc, separators=(",", ":")))
        return Path(out)
    with atomic_writer(out) as f:
        for piece in document_text(doc, detections):
            f.write(piece.encode("utf-8"))
    return Path(out)


@dataclass(frozen=True)
class PathFile:
    """A read ``seamteach-path/1``: points (M×3), normals (M×3), t (M), frame (M), the
    detections, and the whole document (extra keys included)."""

    p: NDArray[np.float64]
    n: NDArray[np.float64]
    t: NDArray[np.float64]
    frame: NDArray[np.int64]
    detections: list[Detection]
    document: dict[str, Any]

    def processed(self) -> ProcessedPath:
        """The document's points as a processed path (workpiece frame, mm): tangent,
        gap width, confidence and step from the document's extra keys where it has them
        (another tool's file may not: then the tangent along the polyline, width and
        step unmeasured, confidence 1)."""
        pts = self.document.get("points", [])
        m = len(self.p)

        def column(key: str, size: int | None, fill: float) -> NDArray[np.float64]:
            values = [e.get(key) if isinstance(e, dict) else None for e in pts[:m]]
            out = np.full((m, size) if size else m, fill, dtype=np.float64)
            for i, v in enumerate(values):
                try:  # extra keys are not validated: a malformed one counts as absent
                    x = np.asarray(v, dtype=np.float64)
                except (TypeError, ValueError):
                    continue
                if x.shape == out[i].shape and np.all(np.isfinite(x)):
                    out[i] = x
            return out

        tangent = column("tangent", 3, np.nan)
        missing = ~np.all(np.isfinite(tangent), axis=1)
        if np.any(missing) and m > 1:
            d = np.gradient(self.p, axis=0)
            tangent[missing] = d[missing] / np.maximum(
                np.linalg.norm(d[missing], axis=1, keepdims=True), 1e-12)
        elif np.any(missing):
            tangent[missing] = (0.0, 1.0, 0.0)
        return ProcessedPath(self.p, tangent, self.n, column("width_mm", 0, np.nan), self.t,
                             self.frame, np.ones(m, bool), column("confidence", 0, 1.0),
                             column("step_mm", 0, np.nan))


#: the most points a path document may hold (200 m at the default 1 mm spacing)
MAX_POINTS = 200_000


def path_from_document(doc: Any, where: str = "path") -> PathFile:
    """Validate a ``seamteach-path/1`` document; errors name the entry and field."""
    if not isinstance(doc, dict):
        raise FormatError(f"{where}: a path must be a JSON object")
    check_format_version(doc.get("format"), "seamteach-path", 1, where)
    if doc.get("units", "mm") != "mm" or doc.get("frame", "workpiece") != "workpiece":
        raise FormatError(f"{where}: units must be 'mm' and frame 'workpiece'")
    check_depth(doc, where)
    pts = doc.get("points")
    if not isinstance(pts, list):
        raise FormatError(f"{where}: 'points' must be a list")
    if len(pts) > MAX_POINTS:
        raise FormatError(f"{where}: 'points' holds {len(pts)} points, at most {MAX_POINTS}")
    P, N, T, F = [], [], [], []
    for i, e in enumerate(pts):
        if not isinstance(e, dict):
            raise FormatError(f"{where}: points[{i}] must be an object")
        p = numbers(e.get("p"), 3, f"{where}: points[{i}].p")
        n = numbers(e.get("n"), 3, f"{where}: points[{i}].n", limit=2.0)
        norm = float(np.linalg.norm(n))
        if abs(norm - 1.0) > 1e-3:
            raise FormatError(f"{where}: points[{i}].n has length {norm:.4g}, must be unit")
        P.append(p)
        N.append(n)
        T.append(number(e.get("t", 0.0), f"{where}: points[{i}].t", limit=1e9))
        F.append(integer(e.get("frame", -1), f"{where}: points[{i}].frame"))
    raw_dets = doc.get("detections", [])
    if not isinstance(raw_dets, list):
        raise FormatError(f"{where}: 'detections' must be a list")
    dets = []
    for i, d in enumerate(raw_dets):
        if not isinstance(d, dict):
            raise FormatError(f"{where}: detections[{i}] must be an object")
        frame = integer(d.get("frame"), f"{where}: detections[{i}].frame")
        raw_px = d.get("seam_px") or []
        if not isinstance(raw_px, list):
            raise FormatError(f"{where}: detections[{i}].seam_px must be a list of [u, v]")
        px = np.array([numbers(q, 2, f"{where}: detections[{i}].seam_px[{k}]", limit=1e6)
                       for k, q in enumerate(raw_px)], dtype=np.float64).reshape(-1, 2)
        dets.append(Detection(frame, bool(d.get("valid", len(px) > 0)), px))
    as_arr = np.asarray
    return PathFile(as_arr(P, float).reshape(-1, 3), as_arr(N, float).reshape(-1, 3),
                    as_arr(T, float), as_arr(F, np.int64), dets, doc)


def load_path(path: str | Path) -> PathFile:
    p = Path(path)
    return path_from_document(read_json_file(p), str(p))
