"""Surface appearance attached to the workpiece: material texture, scratches, tack welds.

The albedo map is an 8-bit image over the part's xy-plane (rows along part y, columns
along part x, ``texel`` mm apart) holding reflectance × :data:`ALBEDO_SCALE`. The renderer
samples it through each frame's pixel→surface map, so the texture moves with the part.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import erf

from core.sim.workpieces import Scratch, TackWeld, Workpiece

#: albedo value / ALBEDO_SCALE = reflectance (1.0 = the plain metal).
ALBEDO_SCALE = 200.0
_TILE = 2048


@dataclass(frozen=True)
class AlbedoMap:
    """Reflectance texture in the part frame; texel (0, 0) is centred at (x0, y0) mm."""

    image: NDArray[np.uint8]
    x0: float
    y0: float
    texel: float

    def texel_coords(self, x: NDArray, y: NDArray
                     ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(column, row) texel coordinates of part points (x, y), float32 for cv2.remap."""
        return (((x - self.x0) / self.texel).astype(np.float32),
                ((y - self.y0) / self.texel).astype(np.float32))


def _filtered_noise(rng: np.random.Generator, n: int, corr_x: float, corr_y: float) -> np.ndarray:
    """Periodic n×n Gaussian noise, zero mean, unit std, correlation lengths in texels."""
    white = rng.standard_normal((n, n))
    spectrum = np.fft.rfft2(white)
    fy = np.fft.fftfreq(n)[:, None]
    fx = np.fft.rfftfreq(n)[None, :]
    spectrum *= np.exp(-2 * np.pi**2 * ((fx * corr_x) ** 2 + (fy * corr_y) ** 2))
    out = np.fft.irfft2(spectrum, s=(n, n))
    return (out - out.mean()) / out.std()


def material_tile(material: str, roughness_um: float, rng: np.random.Generator) -> np.ndarray:
    """Periodic reflectance variation (zero mean) of a machined surface, float32.

    Stainless: brushed, streaks along the part's y axis plus fine grain. Aluminium:
    isotropic grain with mottling. The contrast grows with the roughness Ra (0.8–12.5 µm).
    """
    contrast = 0.012 + 0.008 * roughness_um
    if material == "stainless":
        tex = (0.75 * _filtered_noise(rng, _TILE, 0.9, 80.0)
               + 0.55 * _filtered_noise(rng, _TILE, 1.3, 1.3))
    else:
        tex = (0.85 * _filtered_noise(rng, _TILE, 1.8, 1.8)
               + 0.45 * _filtered_noise(rng, _TILE, 20.0, 20.0))
    tex /= tex.std()
    return (contrast * tex).astype(np.float32)


def _draw_scratch(refl: np.ndarray, amap: AlbedoMap, s: Scratch) -> None:
    ax, ay = s.a
    bx, by = s.b
    pad = s.width + 0.05
    c0 = max(int((min(ax, bx) - pad - amap.x0) / amap.texel), 0)
    c1 = min(int((max(ax, bx) + pad - amap.x0) / amap.texel) + 2, refl.shape[1])
    r0 = max(int((min(ay, by) - pad - amap.y0) / amap.texel), 0)
    r1 = min(int((max(ay, by) + pad - amap.y0) / amap.texel) + 2, refl.shape[0])
    if c0 >= c1 or r0 >= r1:
        return
    x = amap.x0 + amap.texel * np.arange(c0, c1)[None, :]
    y = amap.y0 + amap.texel * np.arange(r0, r1)[:, None]
    dx, dy = bx - ax, by - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    dist = np.hypot(x - (ax + t * dx), y - (ay + t * dy))
    soft = 0.006
    depth = s.darkness * np.sin(np.pi * np.clip(t, 0.02, 0.98)) ** 0.3
    profile = 0.5 * (1 + erf((0.5 * s.width - dist) / (np.sqrt(2) * soft)))
    refl[r0:r1, c0:c1] *= (1.0 - depth * profile).astype(np.float32)


def _draw_tack(refl: np.ndarray, amap: AlbedoMap, wp: Workpiece, tack: TackWeld) -> None:
    xc = float(wp.part.seam_x(np.array(tack.y)))
    half_l, half_w = 0.5 * tack.length, 0.5 * tack.width
    pad = 0.3
    c0 = max(int((xc - half_w - pad - amap.x0) / amap.texel), 0)
    c1 = min(int((xc + half_w + pad - amap.x0) / amap.texel) + 2, refl.shape[1])
    r0 = max(int((tack.y - half_l - pad - amap.y0) / amap.texel), 0)
    r1 = min(int((tack.y + half_l + pad - amap.y0) / amap.texel) + 2, refl.shape[0])
    x = amap.x0 + amap.texel * np.arange(c0, c1)[None, :]
    y = amap.y0 + amap.texel * np.arange(r0, r1)[:, None]
    u = (x - wp.part.seam_x(y)) / half_w
    v = (y - tack.y) / half_l
    r = np.sqrt(u * u + v * v)  # 1 on the bead's outline
    edge = 0.1 / max(half_w, half_l)
    inside = np.clip((1.0 - r) / edge + 0.5, 0.0, 1.0)
    rim = np.clip(1.0 - np.abs(r - 1.08) / 0.08, 0.0, 1.0)  # heat-tinted ring outside
    ripple = np.sin(2 * np.pi * ((y - tack.y) + 0.6 * (x - xc) ** 2) / 0.35)
    bead = 1.18 + 0.07 * ripple
    block = refl[r0:r1, c0:c1]
    block[:] = (inside * bead + (1 - inside) * block * (1 - wp.tack_rim * rim)).astype(np.float32)


#: reflectance of the dark fixture beyond the plates' edges
FIXTURE_REFLECTANCE = 0.05


def _draw_specks(refl: np.ndarray, amap: AlbedoMap, density: float,
                 rng: np.random.Generator) -> None:
    """Dark pits of a speckled surface: ``density`` per mm², 10–40 µm radius, removing
    30–80 % of the light at their centre (a Gaussian spot each)."""
    rows, cols = refl.shape
    area = rows * cols * amap.texel**2
    n = int(rng.poisson(density * area))
    r = rng.integers(0, rows, n)
    c = rng.integers(0, cols, n)
    depth = rng.uniform(0.3, 0.8, n).astype(np.float32)
    radius = rng.uniform(0.010, 0.040, n) / amap.texel  # texels
    # three size classes, each an impulse image blurred to its spot size
    for lo, hi in ((0.0, 1.6), (1.6, 2.4), (2.4, np.inf)):
        sel = (radius >= lo) & (radius < hi)
        if not np.any(sel):
            continue
        sigma = float(np.median(radius[sel])) / 1.2
        imp = np.zeros_like(refl)
        np.add.at(imp, (r[sel], c[sel]), depth[sel] * np.float32(2 * np.pi * sigma**2))
        spots = cv2.GaussianBlur(imp, (0, 0), sigma)
        refl *= np.clip(1.0 - spots, 0.1, 1.0)


def _draw_plate_edges(refl: np.ndarray, amap: AlbedoMap, wp: Workpiece) -> None:
    """Beyond the seam's span the plates end: the dark fixture (soft 20 µm edge)."""
    y = amap.y0 + amap.texel * np.arange(refl.shape[0])
    lo, hi = wp.part.seam_span
    inside = np.clip(np.minimum(y - lo, hi - y) / 0.02 + 0.5, 0.0, 1.0).astype(np.float32)
    refl *= inside[:, None]
    refl += ((1.0 - inside) * FIXTURE_REFLECTANCE)[:, None]


def make_albedo(wp: Workpiece, texel: float = 0.0125, margin: float = 14.0) -> AlbedoMap:
    """Albedo map of ``wp`` covering its seam span with ``margin`` mm around it."""
    rng = np.random.default_rng([wp.seed, 7, sum(map(ord, wp.material))])
    ys = np.linspace(*wp.part.seam_span, 400)
    xs = wp.part.seam_x(ys)
    x0 = float(xs.min()) - margin
    x1 = float(xs.max()) + margin
    y0 = wp.part.seam_span[0] - margin
    y1 = wp.part.seam_span[1] + margin
    cols = int(np.ceil((x1 - x0) / texel)) + 1
    rows = int(np.ceil((y1 - y0) / texel)) + 1
    tile = material_tile(wp.material, wp.roughness_um, rng)
    reps = (rows // _TILE + 1, cols // _TILE + 1)
    refl = 1.0 + np.tile(tile, reps)[:rows, :cols]
    # large-scale mottling (≈ 3 mm), a few per cent
    coarse = rng.standard_normal((rows // 240 + 2, cols // 240 + 2)).astype(np.float32)
    refl += 0.02 * cv2.resize(coarse, (cols, rows), interpolation=cv2.INTER_CUBIC)
    np.clip(refl, 0.55, 1.22, out=refl)
    amap = AlbedoMap(np.empty((0, 0), np.uint8), x0, y0, texel)
    for s in wp.scratches:
        _draw_scratch(refl, amap, s)
    if wp.speckle > 0:
        _draw_specks(refl, amap, wp.speckle, rng)
    for t in wp.tacks:
        _draw_tack(refl, amap, wp, t)
    if wp.plate_edges:
        _draw_plate_edges(refl, amap, wp)
    image = np.clip(refl * ALBEDO_SCALE + 0.5, 0, 255).astype(np.uint8)
    return AlbedoMap(image, x0, y0, texel)
