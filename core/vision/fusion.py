"""Fusion of the 2D groove with the laser point cloud: the seam in 3D with its normal.

For a groove pixel, the camera ray is intersected with the surface fitted to the laser
points near it, each weighted by a Gaussian of its distance to the ray (the paper's
Eqs. 6-14: weighted centroid and covariance, the smallest eigenvector is the normal).

Improvements over the paper (``FusionParams()``; ``FusionParams.paper()`` is the
baseline): the laser points of the laser frames around the LED frame (k ± 1 and k ± 3),
moved into the LED frame's camera coordinates with the stage positions
(:func:`motion_compensate`, :func:`laser_near`: the workpiece moves ~1.3 mm between
frames at 2300 mm/min and 30 fps), so that the support around each ray is dense and
nearly symmetric and a small Gaussian support can be used where the surface curves;
points at the gap's edges (biased) and off the plane (robust refits) are left out; a
pixel needs enough weight close to its ray; the normal at each ray point comes from a
linear normal field fitted to the neighbouring plane fits (a plane's normal belongs to
its weighted centroid, which one-sided support moves off the ray on curved parts).

All points and normals are in the camera frame of the LED frame, in mm; normals point
out of the material, toward the camera.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from core.bounds import bounded, check_bounds, param
from core.formats.calibfile import Calibration
from core.geometry import transforms
from core.geometry.camera import CameraModel
from core.geometry.stage import StagePosition, stage_xyz
from core.vision import _fusion_kernels as _k
from core.vision.groove import GrooveDetection
from core.vision.laser import LaserPoints


@dataclass(frozen=True)
class FusionParams:
    """Settings of :func:`fuse` (defaults: the improved fusion; ``paper()`` the paper's
    Gaussian-weighted plane fit). Each field: default, unit, range and what it does, in
    its declaration; a ``None`` turns its feature off."""

    sigma_mm: float = bounded(0.6, 0.0, 10.0, lo_open=True, unit="mm", doc="Gaussian "
                              "weight of a laser point by its distance to the seam pixel's ray")
    support_mm: float = bounded(3.0, 0.01, 50.0, unit="mm", doc="points farther from the "
                                "ray are ignored (and beyond 3 σ)")
    min_points: int = bounded(12, 3, 100000, doc="laser points a fit needs")
    min_weight: float = bounded(15.0, 0.0, math.inf, doc="sum of weights a pixel needs "
                                "(points close to its ray)")
    field_min_weight: float = bounded(10.0, 0.0, math.inf, doc="… and a fit needs to "
                                      "support the normal field")
    normal_field_mm: float | None = bounded(3.0, 0.0, 100.0, lo_open=True, unit="mm",
                                            doc="radius of the normal-field fit (None: off)")
    pixel_step: int = bounded(48, 1, 10000, unit="px", doc="a groove pixel is fused every "
                              "this many px along u (48 px: 0.6 mm)")
    min_spread_mm: float = bounded(0.25, 0.0, 50.0, unit="mm", doc="the points must span a "
                                   "surface, not a line")
    robust_iterations: int = bounded(1, 0, 10, doc="refits without the points off the plane")
    min_outlier_mm: float = bounded(0.02, 0.0, 10.0, unit="mm", doc="a point this close to "
                                    "the plane is never an outlier")
    groove_clearance_px: float = bounded(6.0, 0.0, 200.0, unit="px", doc="laser points this "
                                         "close to the groove are dropped")
    step_threshold_mm: float | None = bounded(
        0.02, 0.0, 10.0, lo_open=True, unit="mm", doc="a high-low step: each plate fitted "
        "on its own side of the gap; where the two planes are this far apart at the ray the "
        "seam point lies between them (None: one plane across the gap, the paper)")
    max_centroid_offset_mm: float | None = bounded(
        0.6, 0.0, 50.0, lo_open=True, unit="mm", doc="the support's centroid at most this "
        "far from the ray (None: off)")
    two_sided_support: bool = param(True, doc="laser points before and after the pixel, "
                                    "along the seam")
    refit_with_field: bool = param(True, doc="the point from the smoothed normal (else "
                                   "from its own fit)")
    edge_centroid_offset_mm: float = bounded(0.3, 0.0, 50.0, unit="mm", doc="beyond this "
                                             "centroid offset an outermost point's normal "
                                             "is its inner neighbour's")
    step_two_sided_only: bool = param(True, doc="across a step, a point needs both plates' "
                                      "fits")
    step_side_weight: float = bounded(5.0, 0.0, math.inf, doc="weight each plate's fit "
                                      "needs near the ray")
    gross_outlier_mm: float = bounded(1.0, 0.0, math.inf, lo_open=True, unit="mm",
                                      doc="depth off a robust surface through all the "
                                      "points (inf: off)")

    def __post_init__(self) -> None:
        check_bounds(self)

    @classmethod
    def paper(cls) -> FusionParams:
        """The paper's Gaussian-weighted plane fit."""
        return cls(sigma_mm=0.8, support_mm=2.5, min_weight=0.0, robust_iterations=0,
                   groove_clearance_px=0.0, normal_field_mm=None, step_threshold_mm=None,
                   max_centroid_offset_mm=None, gross_outlier_mm=math.inf,
                   two_sided_support=False, refit_with_field=False)


@dataclass(frozen=True)
class SeamPoints:
    """Fused seam points of one LED frame (camera frame of that frame, mm).

    ``points_cam`` N×3, ``normals_cam`` N×3 unit (toward the camera), ``pixels`` N×2 the
    groove pixels they belong to, ``weight`` N (sum of Gaussian weights), ``residual_mm``
    N (weighted RMS distance of the laser points from the fitted surface), ``width_mm`` N
    (gap width; NaN where the groove width was not measured), ``step_mm`` N (high-low
    misalignment: the distance between the two plates' planes at the seam point, ≥ 0;
    NaN where one side had no support), ``step_signed_mm`` N (the same with its sign: +
    where the plate beside the groove's larger image y is the higher, toward the camera —
    within one sensor's frames a fixed side of the seam, so that averaging it along the
    seam does not turn noise on a level joint into a step), ``confidence`` N (the
    groove's confidence at the pixel, 0..1), ``centre`` the index of the point nearest
    the image centre column (−1 if none). ``valid`` False with a ``reason`` when no
    groove pixel had laser support.

    Seam point rule across a high-low step (the two planes more than
    ``FusionParams.step_threshold_mm`` apart at the ray): the ray meets the mid-plane of
    the two plates' planes — the gap centre at the mean height of the two edges, which
    is where the dark gap's centre line lies in the image — and the normal is the mean
    of the two plates' normals.
    """

    valid: bool
    points_cam: NDArray[np.float64]
    normals_cam: NDArray[np.float64]
    pixels: NDArray[np.float64]
    weight: NDArray[np.float64]
    residual_mm: NDArray[np.float64]
    width_mm: NDArray[np.float64]
    centre: int = -1
    reason: str = ""
    step_mm: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    confidence: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    step_signed_mm: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.points_cam)

    @staticmethod
    def failed(reason: str) -> SeamPoints:
        z2, z3, z1 = np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0)
        return SeamPoints(False, z3, z3.copy(), z2, z1, z1.copy(), z1.copy(), -1, reason,
                          z1.copy(), z1.copy(), z1.copy())


def motion_compensate(points: LaserPoints, calibration: Calibration, stage_laser: StagePosition,
                      stage_led: StagePosition) -> LaserPoints:
    """Move laser points seen at stage position ``stage_laser`` into the camera frame of
    a frame taken at ``stage_led`` (the workpiece moved by the stage difference).

    ``P_work = T_world_camera · P_C − s`` holds for both frames, so
    ``P_C' = T_world_camera⁻¹ · (T_world_camera · P_C + s_led − s_laser)``.
    """
    ds = stage_xyz(stage_led) - stage_xyz(stage_laser)
    R = calibration.T_world_camera[:3, :3]
    shift_cam = R.T @ ds  # a pure translation, expressed in the camera frame
    return LaserPoints(points.points_cam + shift_cam, points.plane, points.uv)


def fuse(groove: GrooveDetection, laser: LaserPoints, calibration: Calibration,
         params: FusionParams | None = None) -> SeamPoints:
    """3D seam points for the groove pixels that have laser support.

    Evaluates every ``pixel_step``-th px of the groove and always the pixel nearest the
    image centre column. A pixel whose nearby laser points do not span a surface (e.g.
    one stripe only: a line) gets no point.

    The laser points are compared with the groove in undistorted normalized coordinates
    (the groove's picked pixels are undistorted once; the points only divided by z), so
    that no laser point has to be projected through the lens model. Stages: the picked
    pixels' rays, the laser points near the groove, the pixels they support, a plane fit
    per pixel (one per plate across a step), the rays met with the planes.

    Parameters
    ----------
    groove : GrooveDetection
        The groove of the LED frame (:func:`core.vision.groove.detect_groove`), px.
    laser : LaserPoints
        Laser points already in the LED frame's camera frame (mm): one laser frame, or
        several moved there by :func:`laser_near`.
    calibration : Calibration
        The camera whose rays are met with the fitted planes.
    params : FusionParams, optional
        The fusion's settings (default: the improved fusion).

    Returns
    -------
    SeamPoints
        ``points_cam`` (N, 3) mm and ``normals_cam`` (N, 3) unit, toward the camera, in
        the LED frame's camera frame; ``pixels`` (N, 2) px; ``width_mm``, ``step_mm``,
        ``confidence`` (N,); ``valid`` False with a ``reason`` when no pixel had laser
        support.
    """
    p = params or FusionParams()
    if not groove.valid:
        return SeamPoints.failed(f"no groove: {groove.reason}")
    if len(laser) < p.min_points:
        return SeamPoints.failed(f"too few laser points ({len(laser)})")
    cam = calibration.camera
    pick, rays, ends = _picked_rays(groove, cam, p)
    if pick is None:
        return SeamPoints.failed("the groove is not a function of the image column")
    # (compiled, one call) the laser points clear of the gap's edges (the gap swallows
    # part of the stripe's profile: biased) and within the support of the rays, sorted
    # along the groove, less the gross outliers — a stray reflection triangulated mm off
    # the surface: far from a robust quadratic depth surface through all of them (from
    # 15 points on; curved parts stay well inside the limit over one view); the rays
    # with enough points near them along the groove (on both sides of the ray with
    # ``two_sided_support``: beyond the end of the laser's coverage a fit is one-sided
    # and its tilt extrapolated); a Gaussian-weighted robust plane fit per ray (fits
    # down to ``field_min_weight`` support the normal field, points need
    # ``min_weight``), one per plate across a high-low step (``_k.two_plates``); no
    # point where the support's centroid is off the ray (lopsided support along the
    # groove rests on an extrapolated tilt); each good fit's ray met with its plane —
    # with the normal field, the plane of the smoothed normal through the fit's centroid
    # (a fit's own tilt, from few or biased points or one-sided support across a step,
    # would move the point by the tilt times the centroid's distance from the ray), an
    # outermost point whose support is off its ray taking its inner neighbour's normal —;
    # and the gap widths, each end of the width on its own plate (``_k.gap_widths``)
    status, count, kept, X, normals, wsum, rms, widths, step = _k.fuse_rays(
        laser.points_cam, rays, ends, groove.width_px[pick], groove.width_px, cam.fy,
        p.groove_clearance_px, min(p.support_mm, 3.0 * p.sigma_mm), p.gross_outlier_mm,
        p.min_points, p.two_sided_support, p.sigma_mm, p.robust_iterations,
        p.min_outlier_mm, p.min_spread_mm, p.field_min_weight, p.min_weight,
        p.step_threshold_mm is not None, p.step_side_weight, p.step_threshold_mm or 0.0,
        p.step_two_sided_only, p.max_centroid_offset_mm is not None,
        p.max_centroid_offset_mm or 0.0, float(p.normal_field_mm or 0.0),
        p.refit_with_field, p.edge_centroid_offset_mm)
    if status:
        return SeamPoints.failed(_FAILURES[status].format(count=count))
    pick = pick[kept]
    px = groove.pixels
    centre = int(np.argmin(np.abs(px[pick, 0] - cam.cx)))
    conf = groove.confidence[pick] if len(groove.confidence) == len(px) else np.where(
        groove.interpolated[pick], 0.0, 1.0)
    return SeamPoints(True, X, normals, px[pick], wsum, rms, widths, centre, "", np.abs(step),
                      conf, step)


#: why ``_k.fuse_rays`` found no seam point, by its status
_FAILURES = {1: "too few laser points near the groove ({count})",
             2: "no groove pixel has enough laser points near its ray",
             3: "the laser points near the groove do not span a surface (a single stripe)",
             4: "no groove pixel has enough laser weight near its ray"}


def _picked_rays(groove: GrooveDetection, cam: CameraModel, p: FusionParams
                 ) -> tuple[NDArray[np.intp] | None, NDArray[np.float64], NDArray[np.float64]]:
    """The groove pixels evaluated (indices K: every ``pixel_step``-th px and the one
    nearest the centre column), their rays (K×3, z = 1, camera frame) and the rays of
    the ends of their gap widths (2×K×3); indices None when the rays do not increase
    in x (the groove is not a function of the image column)."""
    px = groove.pixels
    n_px = len(px)
    spacing = (px[-1, 0] - px[0, 0]) / (n_px - 1) if n_px > 1 else 1.0
    every = max(int(round(p.pixel_step / max(spacing, 1e-9))), 1)
    centre_idx = int(np.argmin(np.abs(px[:, 0] - cam.cx)))
    pick = np.arange(0, n_px, every)
    if centre_idx % every:
        at = centre_idx // every + 1
        pick = np.concatenate((pick[:at], [centre_idx], pick[at:]))
    # one undistortion for the picked pixels and the ends of their gap widths (z = 1
    # rays): the picked pixels, then the ends on one side, then on the other
    k = pick.size
    all_rays = cam.rays(_k.gap_end_pixels(px, groove.width_px, pick), normalize=False)
    rays = all_rays[:k]
    ends = all_rays[k:].reshape(2, k, 3)
    if n_px > 1 and bool((rays[1:, 0] <= rays[:-1, 0]).any()):
        return None, rays, ends
    return pick, rays, ends


def laser_near(frames: Sequence[tuple[LaserPoints, StagePosition]],
               calibration: Calibration, stage_led: StagePosition) -> LaserPoints:
    """The laser points of several laser frames, each given with its stage position,
    moved into the camera frame of an LED frame at ``stage_led`` and merged.

    Parameters
    ----------
    frames : sequence of (LaserPoints, StagePosition)
        Each laser frame's points (its own camera frame, mm) and the stage position at
        its exposure (mm, world frame).
    calibration : Calibration
        ``T_world_camera`` (the hand-eye) that turns a stage displacement into the
        camera frame.
    stage_led : StagePosition
        The stage position of the LED frame (mm).

    Returns
    -------
    LaserPoints
        Every frame's points in the LED frame's camera frame (N, 3) mm, with their planes
        and pixels.
    """
    return LaserPoints.concat([motion_compensate(points, calibration, stage, stage_led)
                               for points, stage in frames])


def to_workpiece(points_cam: NDArray, normals_cam: NDArray, calibration: Calibration,
                 stage: StagePosition) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Map camera-frame points and normals of a frame at ``stage`` into the workpiece
    frame: ``P_work = T_world_camera · P_C − s``.

    Parameters
    ----------
    points_cam : (N, 3) float
        Points in the frame's camera frame, mm.
    normals_cam : (N, 3) float
        Unit normals in the camera frame.
    calibration : Calibration
        ``T_world_camera`` (4×4, mm).
    stage : StagePosition
        The stage position of the frame (mm).

    Returns
    -------
    (N, 3) float, (N, 3) float
        The points (mm) and the unit normals in the workpiece frame.
    """
    s = stage_xyz(stage)
    T = calibration.T_world_camera
    return transforms.apply(T, points_cam) - s, transforms.rotate(T, normals_cam)
