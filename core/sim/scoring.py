"""The vision core scored on the twin's open-loop runs against its truth — the one loop
``bench/accuracy.py`` and the hard-case tests share: per LED frame with a long enough
true seam and a laser frame after it, the groove detected, fused with the laser points
(improved: the four laser frames around it, moved by the stage; paper: the next laser
frame, without motion compensation) and compared with the true seam."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from core.geometry import transforms
from core.geometry.polyline import polyline_distance
from core.sim.openloop import open_loop_run
from core.sim.rig import default_rig
from core.sim.workpieces import make_workpiece
from core.vision.fusion import FusionParams, fuse, laser_near, to_workpiece
from core.vision.groove import GrooveParams, detect_groove
from core.vision.laser import extract_stripes, triangulate

Mode = Literal["improved", "paper"]
#: an LED frame is scored when its true seam spans at least this many pixels
MIN_SEAM_PX = 400


@dataclass(frozen=True)
class VisionScore:
    """One workpiece and seed in one mode. Per measured groove point: ``e2_px`` its
    distance to the true seam in the image (px; ``e2_all_px`` bridged points included);
    ``frames_over_1_5px``: frames with a measured point more than 1.5 px off;
    ``invalid``: frames without a groove; ``end_px``: |u| error of each seam end found
    inside the image (px). Per fused seam point (workpiece frame): ``e3_mm`` its distance
    to the true seam, ``normal_deg`` its normal's angle to the true one, ``width_error_mm``
    the gap width's error (where measured), ``step_mm`` the high-low step measured
    (where measured); ``true_step_mm``: the workpiece's step (0: none)."""

    e2_px: NDArray[np.float64]
    e2_all_px: NDArray[np.float64]
    frames_over_1_5px: int
    invalid: int
    end_px: NDArray[np.float64]
    e3_mm: NDArray[np.float64]
    normal_deg: NDArray[np.float64]
    width_error_mm: NDArray[np.float64]
    step_mm: NDArray[np.float64]
    true_step_mm: float


def end_errors(g_px: NDArray[np.float64], truth: NDArray[np.float64], width: int
               ) -> list[float]:
    """|u| distance (px) between the detected (``g_px``, N×2) and the true (``truth``,
    M×2) seam's end, at each end of the true seam inside the image (more than 8 px from
    its left / right border; ``width`` px)."""
    out: list[float] = []
    if len(truth) < 2 or len(g_px) == 0:
        return out
    t_lo, t_hi = float(truth[:, 0].min()), float(truth[:, 0].max())
    if t_lo > 8:
        out.append(abs(float(g_px[0, 0]) - t_lo))
    if t_hi < width - 9:
        out.append(abs(float(g_px[-1, 0]) - t_hi))
    return out


def _joined(parts: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    return np.concatenate(parts) if parts else np.zeros(0)


def score_open_loop(name: str, seed: int, modes: Sequence[Mode] = ("improved", "paper")
                    ) -> dict[Mode, VisionScore]:
    """The workpiece ``name`` with ``seed`` (its defects and the run's noise) run open
    loop over its teaching range and scored in each of ``modes`` (see the module)."""
    cal = default_rig().calibration()
    wp = make_workpiece(name, seed=seed)
    seam, normals = wp.seam_truth()
    tree = cKDTree(seam)
    T_part_work = transforms.invert(wp.T_work_part)
    frames = list(open_loop_run(wp, seed=seed))
    width = frames[0].image.shape[1]
    laser = {f.index: triangulate(extract_stripes(f.image, cal), cal)
             for f in frames if f.light == "laser"}
    out: dict[Mode, VisionScore] = {}
    for mode in modes:
        gp = GrooveParams() if mode == "improved" else GrooveParams.paper()
        fp = FusionParams() if mode == "improved" else FusionParams.paper()
        e2, e2all, e3, ang, wid, steps = [], [], [], [], [], []
        ends: list[float] = []
        invalid = bad_frames = 0
        for f in frames:
            if f.light != "led" or len(f.truth.seam_px) < MIN_SEAM_PX or \
                    f.index + 1 not in laser:
                continue
            g = detect_groove(f.image, gp)
            if not g.valid:
                invalid += 1
                continue
            d2 = polyline_distance(g.pixels, f.truth.seam_px)
            e2all.append(d2)
            e2.append(d2[~g.interpolated])
            bad_frames += int(np.any(d2[~g.interpolated] > 1.5))
            ends += end_errors(g.pixels, f.truth.seam_px, width)
            if mode == "improved":
                pts = laser_near([(laser[k], frames[k].stage) for k in
                                  (f.index - 3, f.index - 1, f.index + 1, f.index + 3)
                                  if k in laser], cal, f.stage)
            else:
                pts = laser[f.index + 1]
            sp = fuse(g, pts, cal, fp)
            if not sp.valid:
                continue
            P, N = to_workpiece(sp.points_cam, sp.normals_cam, cal, f.stage)
            e3.append(polyline_distance(P, seam))
            _, k = tree.query(P)
            ang.append(np.degrees(np.arccos(np.clip(np.sum(N * normals[k], axis=1), -1, 1))))
            y_part = transforms.apply(T_part_work, P)[:, 1]
            ok = np.isfinite(sp.width_mm)
            wid.append(sp.width_mm[ok] - wp.gap_at(y_part[ok]))
            steps.append(sp.step_mm[np.isfinite(sp.step_mm)])
        out[mode] = VisionScore(_joined(e2), _joined(e2all), bad_frames, invalid,
                                np.array(ends), _joined(e3), _joined(ang), _joined(wid),
                                _joined(steps), float(wp.step))
    return out
