"""Writing calibration results into ``calibration.json`` without losing anything: the
other parts of an existing calibration are kept, the previous file is kept as
``<name>.previous.json``, and the new file is written atomically (temporary file, then
rename), so a failed or interrupted calibration never replaces a good one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from calibration.errors import CalibrationError
from core.errors import FormatError
from core.formats.atomic import atomic_copy
from core.formats.calibfile import Calibration, LaserPlane, load_calibration, save_calibration
from core.geometry.camera import CameraModel


def previous_path(path: Path) -> Path:
    return path.with_name(path.stem + ".previous" + path.suffix)


def read_existing(path: Path) -> Calibration:
    """The calibration a laser or hand-eye step builds on (its intrinsics)."""
    try:
        return load_calibration(path)
    except FormatError as exc:
        raise CalibrationError(f"cannot use {path} (calibrate the intrinsics first): "
                               f"{exc}") from None


def update_calibration(path: str | Path, *, camera: CameraModel | None = None,
                       laser_planes: tuple[LaserPlane, ...] | None = None,
                       T_world_camera: NDArray[np.float64] | None = None,
                       quality: dict[str, Any] | None = None) -> tuple[Calibration, list[str]]:
    """Write ``path`` with the given parts replaced and the rest kept from the existing
    file (a new camera starts a new file when there is none). Returns the calibration
    written and notes for the operator (e.g. parts that now need recalibrating)."""
    path = Path(path)
    notes: list[str] = []
    old: Calibration | None = None
    if path.exists():
        try:
            old = load_calibration(path)
        except FormatError as exc:
            if camera is None:
                raise CalibrationError(f"cannot update {path}: {exc}") from None
            notes.append(f"the existing {path.name} was not valid ({exc}); it is kept as "
                         f"{previous_path(path).name}")
    if old is None and camera is None:
        raise CalibrationError(f"{path} does not exist: calibrate the intrinsics first")
    cam = camera or old.camera  # type: ignore[union-attr]
    planes = laser_planes if laser_planes is not None else (old.laser_planes if old else ())
    T = T_world_camera if T_world_camera is not None else (
        old.T_world_camera if old else np.eye(4))
    extras = dict(old.extras) if old else {}
    if old is not None and camera is not None:
        if old.camera.image_size != camera.image_size:
            planes, T = (), np.eye(4)
            notes.append("image size changed: laser planes and hand-eye dropped")
        elif (old.laser_planes or not np.allclose(old.T_world_camera, np.eye(4))):
            notes.append("new intrinsics: recalibrate the laser planes and the hand-eye, "
                         "which were measured with the old ones")
    extras.update(quality or {})
    cal = Calibration(cam, tuple(planes), T, extras)
    if path.exists():
        atomic_copy(path, previous_path(path))
    save_calibration(cal, path)
    return cal, notes
