"""The sensor's images for the panel: downscaled to about 640 px wide, as RGB, with the
detections drawn on them (pixel coordinates scaled with the image; nothing measured)."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from core.vision.groove import GrooveDetection
from core.vision.laser import StripeSet

MEASURED = (60, 220, 60)  # the groove where it was measured
BRIDGED = (255, 60, 200)  # interpolated stretches
STRIPES = ((255, 70, 50), (60, 200, 255), (255, 210, 0))  # per light plane


def preview_rgb(image: NDArray, width: int = 640) -> tuple[NDArray[np.uint8], float]:
    """``image`` (H×W uint8/uint16 grey, or H×W×3) as an RGB uint8 image ``width`` px
    wide, and the scale factor from full-resolution pixels to it."""
    img = np.asarray(image)
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    h, w = img.shape[:2]
    scale = min(1.0, width / float(w))
    if scale < 1.0:
        img = cv2.resize(img, (round(w * scale), round(h * scale)),
                         interpolation=cv2.INTER_AREA)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    return np.ascontiguousarray(img), scale


def _points(uv: NDArray, scale: float) -> NDArray[np.int32]:
    # pixel centres at integers: the centre of full-res pixel u maps to (u + 0.5)·s − 0.5
    return np.round((np.asarray(uv, float) + 0.5) * scale - 0.5).astype(np.int32)


def led_view(image: NDArray, groove: GrooveDetection | None, width: int = 640
             ) -> NDArray[np.uint8]:
    """The LED frame with the detected groove: measured stretches green, interpolated
    ones magenta."""
    rgb, s = preview_rgb(image, width)
    if groove is None or not groove.valid or len(groove.pixels) < 2:
        return rgb
    pts = _points(groove.pixels, s)
    bridged = np.asarray(groove.interpolated, bool)
    # a segment is bridged when either end is
    seg_bridged = bridged[:-1] | bridged[1:]
    for flag, colour in ((False, MEASURED), (True, BRIDGED)):
        sel = np.flatnonzero(seg_bridged == flag)
        if sel.size:
            lines = np.stack([pts[sel], pts[sel + 1]], axis=1)
            cv2.polylines(rgb, list(lines), False, colour, 2, cv2.LINE_8)
    return rgb


def laser_view(image: NDArray, stripes: StripeSet | None, width: int = 640
               ) -> NDArray[np.uint8]:
    """The laser frame with each stripe's centres as dots, one colour per light plane."""
    rgb, s = preview_rgb(image, width)
    if stripes is None:
        return rgb
    h, w = rgb.shape[:2]
    for stripe in stripes.stripes:
        if not len(stripe.uv):
            continue
        pts = _points(stripe.uv[:: max(1, len(stripe.uv) // 400)], s)
        for du, dv in ((0, 0), (1, 0), (0, 1), (1, 1)):  # 2×2 dots
            u, v = pts[:, 0] + du, pts[:, 1] + dv
            ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
            rgb[v[ok], u[ok]] = STRIPES[stripe.plane % len(STRIPES)]
    return rgb
