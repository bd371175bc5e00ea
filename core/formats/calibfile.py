"""The sensor calibration (``seamteach-calibration/1``): camera, laser planes, hand-eye.

Reading validates every field and names the bad one; writing is atomic (temporary file,
then rename), so a good calibration is never replaced by a half-written one.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.errors import FormatError, check_format_version
from core.formats.atomic import atomic_write_text
from core.formats.jsonvalues import check_depth, number
from core.formats.untrusted import check_image_size, read_json_file
from core.geometry.camera import CameraModel
from core.geometry.transforms import is_rigid

CALIBRATION_FORMAT = "seamteach-calibration/1"
_FAMILY = "seamteach-calibration"
_UNIT_TOL = 1e-6
_KNOWN_KEYS = {"format", "image_size", "camera_matrix", "dist_coeffs", "laser_planes",
               "T_world_camera"}


@dataclass(frozen=True)
class LaserPlane:
    """A laser light plane in the camera frame: points X (mm) with ``normal · X = d``."""

    normal: NDArray[np.float64]
    d: float

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=np.float64).reshape(-1)
        if n.shape != (3,) or not np.all(np.isfinite(n)):
            raise ValueError("laser plane normal must be 3 finite numbers")
        length = float(np.linalg.norm(n))
        if abs(length - 1.0) > _UNIT_TOL:
            raise ValueError(f"laser plane normal has length {length:.6g}, must be a unit vector")
        if not math.isfinite(self.d):
            raise ValueError("laser plane d must be finite")
        n.setflags(write=False)
        object.__setattr__(self, "normal", n)
        object.__setattr__(self, "d", float(self.d))

    @classmethod
    def from_normal(cls, normal: ArrayLike, d: float) -> LaserPlane:
        """Plane from any non-zero normal, rescaled so that it is unit length."""
        n = np.asarray(normal, dtype=np.float64)
        s = float(np.linalg.norm(n))
        return cls(n / s, float(d) / s)

    def distance(self, p_cam: ArrayLike) -> NDArray[np.float64]:
        """Signed distance (mm) of points ``p_cam`` (…×3, camera frame) from the plane."""
        return np.asarray(p_cam, dtype=np.float64) @ self.normal - self.d

    def ray_scale(self, rays_cam: ArrayLike) -> NDArray[np.float64]:
        """Per ray direction S (…×3, camera frame) the factor ``d / (nᵀ S)`` that takes
        it to the plane; NaN for rays parallel to the plane or meeting it behind the
        camera."""
        S = np.asarray(rays_cam, dtype=np.float64)
        denom = S @ self.normal
        scale = np.full(denom.shape, np.nan)
        np.divide(self.d, denom, out=scale, where=np.abs(denom) > 1e-12)
        scale[~(scale > 0)] = np.nan
        return scale

    def intersect_rays(self, rays_cam: ArrayLike) -> NDArray[np.float64]:
        """Points (…×3, mm, camera frame) where rays from the optical centre meet the plane.

        ``Q = d / (nᵀ S) · S`` for each ray direction S; rays parallel to the plane or
        meeting it behind the camera give NaN.
        """
        S = np.asarray(rays_cam, dtype=np.float64)
        return S * self.ray_scale(S)[..., None]


@dataclass(frozen=True)
class Calibration:
    """Everything needed to turn pixels into millimetres in the world frame.

    ``camera``: intrinsics; ``laser_planes``: one plane per laser line, camera frame;
    ``T_world_camera``: 4×4 hand-eye transform, camera frame into world frame (mm);
    ``extras``: further keys of the file (quality figures…), kept on rewrite.
    """

    camera: CameraModel
    laser_planes: tuple[LaserPlane, ...]
    T_world_camera: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    extras: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        T = np.asarray(self.T_world_camera, dtype=np.float64)
        if not is_rigid(T):
            raise ValueError("T_world_camera must be a rigid 4×4 transform")
        T.setflags(write=False)
        object.__setattr__(self, "T_world_camera", T)
        object.__setattr__(self, "laser_planes", tuple(self.laser_planes))
        object.__setattr__(self, "extras", dict(self.extras))

    @property
    def image_size(self) -> tuple[int, int]:
        return self.camera.image_size

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of this calibration (extras first, then the fixed keys)."""
        doc: dict[str, Any] = {k: v for k, v in self.extras.items() if k not in _KNOWN_KEYS}
        doc.update({
            "format": CALIBRATION_FORMAT,
            "image_size": list(self.camera.image_size),
            "camera_matrix": self.camera.K.tolist(),
            "dist_coeffs": self.camera.dist.tolist(),
            "laser_planes": [{"normal": p.normal.tolist(), "d": p.d} for p in self.laser_planes],
            "T_world_camera": self.T_world_camera.tolist(),
        })
        return doc


def _matrix(doc: Mapping[str, Any], key: str, shape: tuple[int, ...], where: str) -> np.ndarray:
    if key not in doc:
        raise FormatError(f"{where}: missing field '{key}'")
    def flat(v: Any, dims: tuple[int, ...], at: str) -> list[float]:
        if not dims:
            return [number(v, at, limit=1e9)]
        if not isinstance(v, list) or len(v) != dims[0]:
            try:
                got = np.shape(doc[key])
            except (ValueError, TypeError):
                got = "irregular"
            raise FormatError(f"{where}: field '{key}' has shape {got}, expected {shape} "
                              "(numbers)")
        return [x for k, e in enumerate(v) for x in flat(e, dims[1:], f"{at}[{k}]")]

    a = np.array(flat(doc[key], shape, f"{where}: field '{key}'"), dtype=np.float64
                 ).reshape(shape)
    if a.shape != shape:
        raise FormatError(f"{where}: field '{key}' has shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        raise FormatError(f"{where}: field '{key}' contains a non-finite value")
    return a


def calibration_from_dict(doc: Any, where: str = "calibration") -> Calibration:
    """Validate a parsed ``calibration.json`` document; errors name ``where`` and the field."""
    if not isinstance(doc, Mapping):
        raise FormatError(f"{where}: a calibration must be a JSON object")
    check_depth(doc, where)
    check_format_version(doc.get("format"), _FAMILY, 1, where)
    size = doc.get("image_size")
    if (not isinstance(size, Sequence) or len(size) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise FormatError(f"{where}: field 'image_size' must be [width, height], positive integers")
    check_image_size(size[0], size[1], f"{where}: field 'image_size'")
    K = _matrix(doc, "camera_matrix", (3, 3), where)
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0:
        raise FormatError(f"{where}: field 'camera_matrix' must be [[fx,s,cx],[0,fy,cy],[0,0,1]] "
                          "with fx, fy > 0")
    dist_raw = doc.get("dist_coeffs")
    if not isinstance(dist_raw, Sequence) or len(dist_raw) not in (4, 5, 8, 12, 14):
        raise FormatError(f"{where}: field 'dist_coeffs' must hold 4, 5, 8, 12 or 14 numbers "
                          "(OpenCV order k1, k2, p1, p2, k3, ...)")
    dist = _matrix(doc, "dist_coeffs", (len(dist_raw),), where)
    planes_raw = doc.get("laser_planes")
    if not isinstance(planes_raw, Sequence) or isinstance(planes_raw, str):
        raise FormatError(f"{where}: field 'laser_planes' must be a list of {{normal, d}}")
    planes = []
    for i, p in enumerate(planes_raw):
        name = f"laser_planes[{i}]"
        if not isinstance(p, Mapping):
            raise FormatError(f"{where}: {name} must be an object with 'normal' and 'd'")
        n = _matrix(p, "normal", (3,), f"{where}: {name}")
        length = float(np.linalg.norm(n))
        if abs(length - 1.0) > _UNIT_TOL:
            raise FormatError(f"{where}: {name}.normal has length {length:.6g}; "
                              "it must be a unit vector")
        d = number(p.get("d"), f"{where}: {name}.d (mm)")
        planes.append(LaserPlane(n, d))
    T = _matrix(doc, "T_world_camera", (4, 4), where)
    if not is_rigid(T):
        raise FormatError(f"{where}: field 'T_world_camera' is not a rigid transform "
                          "(orthonormal rotation, det +1, last row 0 0 0 1)")
    camera = CameraModel((int(size[0]), int(size[1])), K, dist)
    extras = {k: v for k, v in doc.items() if k not in _KNOWN_KEYS}
    return Calibration(camera, tuple(planes), T, extras)


def load_calibration(path: str | Path) -> Calibration:
    """Read and validate a ``calibration.json`` file."""
    path = Path(path)
    return calibration_from_dict(read_json_file(path), str(path))


def save_calibration(calibration: Calibration, path: str | Path) -> Path:
    """Write ``calibration`` atomically to ``path`` (temporary file, then rename)."""
    path = Path(path)
    atomic_write_text(path, json.dumps(calibration.to_dict(), indent=1) + "\n")
    return path


def calibration_fingerprint(doc: Mapping[str, Any] | None) -> str:
    """A calibration document's identity for traceability: its own ``version`` or ``id``
    key where it has one, with the first 12 hex digits of the SHA-256 of its canonical
    JSON (sorted keys, no spaces); "none" without a calibration."""
    if not doc:
        return "none"
    digest = hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":"),
                                       default=str).encode()).hexdigest()[:12]
    own = next((str(doc[k]) for k in ("version", "id") if doc.get(k) not in (None, "")), "")
    return f"{own[:60]} (sha256:{digest})" if own else f"sha256:{digest}"
