"""Rendering LED and laser frames of the digital twin, with their ground truth.

Speed comes from doing the geometry on a coarse pixel grid (ray–surface intersection
every ``grid_step`` px, interpolated bilinearly: the pixel→surface map is smooth), from
precomputed texture and noise banks, and from evaluating the narrow features (gap,
laser sheets) only in bands around their exactly projected centre lines.

Ground truth is computed exactly from the geometry, never from the picture: the seam
polyline of the workpiece and the intersection curves of the laser planes with the
surface, projected through the (distorted) camera.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import erfc

from core.bounds import bounded, check_bounds, param
from core.geometry import transforms
from core.sim.rig import SimRig
from core.sim.texture import ALBEDO_SCALE, AlbedoMap, make_albedo
from core.sim.workpieces import Workpiece

Light = Literal["led", "laser"]


@dataclass(frozen=True)
class RenderParams:
    """Appearance and sensor parameters of the twin (defaults: the paper's setup). Each
    field: default, unit, range and what it does, in its declaration."""

    grid_step: int = bounded(16, 1, 256, unit="px", doc="pixels between the exact "
                             "ray–surface intersections (interpolated between)")
    led_level: float = bounded(238.0, 0.0, 4095.0, unit="DN", doc="plain metal "
                               "(reflectance 1) at the image centre under the LED")
    vignetting: float = bounded(0.22, 0.0, 1.0, doc="relative brightness lost in the image "
                                "corners")
    led_exposure: float = bounded(0.3e-3, 0.0, 1.0, lo_open=True, unit="s", doc="the LED "
                                  "frames' exposure (motion blur at the travel speed)")
    laser_exposure: float = bounded(0.6e-3, 0.0, 1.0, lo_open=True, unit="s", doc="the "
                                    "laser frames' exposure")
    laser_peak: float = bounded(340.0, 0.0, 100000.0, unit="DN", doc="a stripe's centre "
                                "before clipping (above 255: it saturates)")
    laser_ambient: float = bounded(5.0, 0.0, 255.0, unit="DN", doc="plain metal in the "
                                   "laser frames")
    gap_darkness: float = bounded(0.95, 0.0, 1.0, doc="fraction of the light lost inside "
                                  "the gap")
    psf_sigma_px: float = bounded(0.5, 0.0, 20.0, unit="px", doc="the optics' blur, a "
                                  "Gaussian σ (the pixel's area adds 1/12 px²)")
    read_noise: float = bounded(1.5, 0.0, 100.0, unit="DN", doc="the sensor's read noise σ")
    electrons_per_dn: float = bounded(40.0, 0.0, 100000.0, lo_open=True, doc="shot noise: "
                                      "σ² = read² + I / electrons_per_dn")
    speckle_contrast: float = bounded(0.3, 0.0, 1.0, doc="the laser speckle's contrast")
    stray_probability: float = bounded(0.15, 0.0, 1.0, doc="chance of a stray laser "
                                       "reflection in a frame")
    noise: bool = param(True, doc="sensor noise and speckle (False: clean frames)")

    def __post_init__(self) -> None:
        check_bounds(self)


@dataclass(frozen=True)
class FrameTruth:
    """Exact image-space truth of one frame (pixel polylines, ``[u, v]``, ~1 px apart)."""

    seam_px: NDArray[np.float64]  # N×2, the groove centre line
    stripes_px: tuple[NDArray[np.float64], ...] = ()  # per laser plane, M×2
    stray: tuple[tuple[float, float, float, float], ...] = field(default=())


def resample_polyline(points: NDArray[np.float64], spacing: float = 1.0) -> NDArray[np.float64]:
    """Resample a polyline (N×2) at constant arc-length ``spacing``, keeping both ends."""
    if len(points) < 2:
        return points.copy()
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return points[:1].copy()
    n = max(int(np.ceil(s[-1] / spacing)), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(t, s, points[:, 0]), np.interp(t, s, points[:, 1])], axis=1)


def _inside_runs(uv: NDArray[np.float64], size: tuple[int, int]) -> list[NDArray[np.float64]]:
    """Split a projected polyline into the runs that lie inside the image."""
    w, h = size
    ok = (np.all(np.isfinite(uv), axis=1) & (uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5)
          & (uv[:, 1] >= -0.5) & (uv[:, 1] <= h - 0.5))
    runs: list[NDArray[np.float64]] = []
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return runs
    breaks = np.flatnonzero(np.diff(idx) > 1)
    lo, hi = np.array([-0.5, -0.5]), np.array([w - 0.5, h - 0.5])
    for part in np.split(idx, breaks + 1):
        if part.size < 2:
            continue
        run = [uv[part]]
        # extend the run to where the polyline crosses the image border
        for inner, outer, at_start in ((part[0], part[0] - 1, True),
                                       (part[-1], part[-1] + 1, False)):
            if 0 <= outer < len(uv) and np.all(np.isfinite(uv[outer])):
                a, b = uv[inner], uv[outer]
                d = b - a
                with np.errstate(divide="ignore", invalid="ignore"):
                    t_exit = np.where(d > 0, (hi - a) / d, np.where(d < 0, (lo - a) / d, np.inf))
                t = float(np.clip(np.min(t_exit), 0.0, 1.0))
                edge = (a + t * d)[None, :]
                run = [edge, *run] if at_start else [*run, edge]
        runs.append(np.concatenate(run))
    return runs


def _visible_polyline(uv: NDArray[np.float64], size: tuple[int, int]) -> NDArray[np.float64]:
    """Longest inside-the-image run of a projected polyline, resampled at ~1 px."""
    runs = _inside_runs(uv, size)
    if not runs:
        return np.zeros((0, 2))
    best = max(runs, key=lambda r: np.linalg.norm(np.diff(r, axis=0), axis=1).sum())
    return resample_polyline(best, 1.0)


def _motion_kernel(blur: NDArray[np.float64]) -> NDArray[np.float32] | None:
    """Normalised line kernel of image-space motion ``blur`` (du, dv) px, centred."""
    length = float(np.hypot(*blur))
    if length < 0.3:
        return None
    half = int(np.ceil(length / 2)) + 1
    k = np.zeros((2 * half + 1, 2 * half + 1), np.float64)
    for t in np.linspace(-0.5, 0.5, 33):
        x, y = half + t * blur[0], half + t * blur[1]
        x0, y0 = int(np.floor(x)), int(np.floor(y))
        fx, fy = x - x0, y - y0
        k[y0, x0] += (1 - fx) * (1 - fy)
        k[y0, x0 + 1] += fx * (1 - fy)
        k[y0 + 1, x0] += (1 - fx) * fy
        k[y0 + 1, x0 + 1] += fx * fy
    return (k / k.sum()).astype(np.float32)


class Renderer:
    """Renders frames of one workpiece seen by one rig.

    ``render(light, stage, velocity, rng)`` returns the 8-bit image (H×W) and its
    :class:`FrameTruth`; ``stage`` is the stage position [sx, sy(, sz)] (mm, world frame)
    at mid-exposure and ``velocity`` the stage velocity (mm/s) for motion blur.
    """

    def __init__(self, rig: SimRig, workpiece: Workpiece, config: RenderParams | None = None,
                 seed: int = 0, albedo: AlbedoMap | None = None) -> None:
        self.rig = rig
        self.wp = workpiece
        self.cfg = config or RenderParams()
        cam = rig.camera
        self.size = cam.image_size
        w, h = self.size
        g = self.cfg.grid_step
        if w % g or h % g:
            raise ValueError(f"grid_step {g} must divide the image size {w}×{h}")
        # padded coarse grid: node j sits at pixel g·(j−1) + (g−1)/2, one node beyond
        # each border, so that cv2.resize + crop interpolates exactly (bilinear)
        self._cw, self._ch = w // g + 2, h // g + 2
        uc = g * (np.arange(self._cw) - 1) + (g - 1) / 2
        vc = g * (np.arange(self._ch) - 1) + (g - 1) / 2
        uu, vv = np.meshgrid(uc, vc)
        self._rays_cam = cam.rays(np.stack([uu, vv], axis=-1))  # ch×cw×3, unit
        r = np.hypot((uu - cam.cx) / (w / 2), (vv - cam.cy) / (h / 2)) / np.sqrt(2)
        self._vignette = 1.0 - self.cfg.vignetting * r**2
        self.albedo = albedo if albedo is not None else make_albedo(workpiece)
        seam_work, _ = workpiece.seam_truth(spacing=0.02)
        self._seam_work = seam_work
        self._T_part_work = transforms.invert(workpiece.T_work_part)
        bank_rng = np.random.default_rng([seed, 99])
        pad = 64
        self._noise = [bank_rng.standard_normal((h + pad, w + pad), dtype=np.float32)
                       for _ in range(2)]
        speckle = bank_rng.exponential(1.0, (h + pad, w + pad)).astype(np.float32)
        speckle = cv2.GaussianBlur(speckle, (0, 0), 0.8)
        speckle = 1.0 + (speckle / speckle.mean() - 1.0) * (
            self.cfg.speckle_contrast / float(np.std(speckle / speckle.mean())))
        self._speckle = np.clip(speckle, 0.2, 3.0).astype(np.float32)
        self._pad = pad
        self._band_mask = np.zeros((h, w), np.uint8)
        self._glare: NDArray[np.float32] | None = None

    # -- geometry -------------------------------------------------------------------
    def T_part_camera(self, stage: NDArray[np.float64]) -> NDArray[np.float64]:
        """Camera frame into part frame at stage position ``stage`` (mm)."""
        T_work_world = transforms.translation(-np.asarray(stage, dtype=np.float64))
        return self._T_part_work @ T_work_world @ self.rig.T_world_camera

    def T_camera_work(self, stage: NDArray[np.float64]) -> NDArray[np.float64]:
        """Workpiece frame into camera frame at stage position ``stage``."""
        T_world_work = transforms.translation(np.asarray(stage, dtype=np.float64))
        return transforms.invert(self.rig.T_world_camera) @ T_world_work

    def intersect(self, origin: NDArray, dirs: NDArray, offset: float = 0.0
                  ) -> NDArray[np.float64]:
        """Points (…×3, part frame) where rays ``origin + t·dirs`` meet the surface
        (raised by ``offset`` mm: the high plate of a high-low step)."""
        part = self.wp.part
        o = np.asarray(origin, dtype=np.float64)
        t = (part.height(o[0], o[1]) + offset - o[2]) / dirs[..., 2]
        for _ in range(8):
            p = o + t[..., None] * dirs
            hx, hy = part.gradient(p[..., 0], p[..., 1])
            f = p[..., 2] - offset - part.height(p[..., 0], p[..., 1])
            t = t - f / (dirs[..., 2] - hx * dirs[..., 0] - hy * dirs[..., 1])
        return o + t[..., None] * dirs

    def _coarse_surface(self, T_part_cam: NDArray, offset: float = 0.0) -> NDArray[np.float64]:
        dirs = self._rays_cam @ T_part_cam[:3, :3].T
        return self.intersect(T_part_cam[:3, 3], dirs, offset)

    def _upsample(self, coarse: NDArray) -> NDArray[np.float32]:
        """Bilinear full-resolution field (H×W float32) from a padded coarse grid."""
        g = self.cfg.grid_step
        w, h = self.size
        big = cv2.resize(coarse.astype(np.float32), ((w // g + 2) * g, (h // g + 2) * g),
                         interpolation=cv2.INTER_LINEAR)
        return big[g:g + h, g:g + w]  # a view: cv2 and fancy indexing take it as is

    def seam_pixels(self, stage: NDArray[np.float64]) -> NDArray[np.float64]:
        """True groove centre line in the image at ``stage``: N×2 ``[u, v]``, ~1 px apart."""
        T_cw = self.T_camera_work(stage)
        centre_y = transforms.invert(T_cw)[1, 3]  # camera centre, workpiece y
        near = np.abs(self._seam_work[:, 1] - centre_y) < 40.0
        p_cam = transforms.apply(T_cw, self._seam_work[near])
        return _visible_polyline(self.rig.camera.project(p_cam), self.size)

    def stripe_pixels(self, stage: NDArray[np.float64], plane_index: int,
                      half_length: float = 16.0, step: float = 0.02) -> NDArray[np.float64]:
        """True centre line of laser stripe ``plane_index``: N×2 ``[u, v]``, ~1 px apart.

        The intersection of the light plane with the surface, solved exactly along
        the plane and projected through the camera.
        """
        T_pc = self.T_part_camera(stage)
        plane = self.rig.laser_planes[plane_index]
        n_p = T_pc[:3, :3] @ plane.normal
        d_p = plane.d + n_p @ T_pc[:3, 3]
        line_dir = np.cross(n_p, [0.0, 0.0, 1.0])
        line_dir /= np.linalg.norm(line_dir)
        m = np.cross(n_p, line_dir)  # in the plane, orthogonal to the line, mostly vertical
        if m[2] < 0:
            m = -m
        # anchor: where the optical axis meets the surface, pulled onto the plane
        centre = self.intersect(T_pc[:3, 3], T_pc[:3, :3] @ np.array([0.0, 0.0, 1.0]))
        anchor = centre - (n_p @ centre - d_p) * n_p
        s = np.arange(-half_length, half_length + step / 2, step)
        base = anchor + s[:, None] * line_dir
        part = self.wp.part

        def on_surface(offset: float) -> NDArray[np.float64]:
            t = np.zeros_like(s)
            for _ in range(10):
                p = base + t[:, None] * m
                hx, hy = part.gradient(p[:, 0], p[:, 1])
                f = p[:, 2] - offset - part.height(p[:, 0], p[:, 1])
                t -= f / (m[2] - hx * m[0] - hy * m[1])
            return base + t[:, None] * m

        p_part = on_surface(0.0)
        if self.wp.step:  # each plate's stripe on its own side of the seam: a jump
            p_high = on_surface(self.wp.step)
            high = part.seam_distance(p_high[:, 0], p_high[:, 1]) > 0
            low = part.seam_distance(p_part[:, 0], p_part[:, 1]) <= 0
            p_part = np.where(high[:, None], p_high, p_part)[high | low]
        p_cam = transforms.apply(transforms.invert(T_pc), p_part)
        uv = self.rig.camera.project(p_cam)
        return _visible_polyline(uv, self.size)

    def truth(self, light: Light, stage: NDArray[np.float64]) -> FrameTruth:
        """Exact image-space truth of a frame at ``stage`` (no rendering)."""
        seam = self.seam_pixels(stage)
        if light == "laser":
            return FrameTruth(seam, tuple(self.stripe_pixels(stage, i)
                                          for i in range(len(self.rig.laser_planes))))
        return FrameTruth(seam)

    # -- rendering ------------------------------------------------------------------
    def _band(self, polyline: NDArray[np.float64], halfwidth: int
              ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(rows, cols) of the pixels within about ``halfwidth`` px of a pixel polyline.

        Walks the polyline's main axis (one short run of pixels per column, or per row
        for steep lines); a polyline that folds back falls back to a rasterised mask.
        """
        w, h = self.size
        empty = np.zeros(0, np.intp)
        if len(polyline) < 2:
            return empty, empty
        span = np.abs(polyline[-1] - polyline[0])
        axis = 0 if span[0] >= span[1] else 1  # 0: walk along u
        a, b = polyline[:, axis], polyline[:, 1 - axis]
        if a[-1] < a[0]:
            a, b = a[::-1], b[::-1]
        if np.all(np.diff(a) > 0):
            grad = np.gradient(b, a) if len(a) > 2 else np.full(2, (b[-1] - b[0]) / (a[-1] - a[0]))
            slope = float(np.abs(grad).max())
            r = int(np.ceil(halfwidth * np.sqrt(1.0 + min(slope, 3.0) ** 2)))
            # the band reaches ``halfwidth`` beyond both ends (the line continues there)
            steps = np.arange(max(int(np.ceil(a[0])) - halfwidth, 0),
                              min(int(np.floor(a[-1])) + halfwidth, (w if axis == 0 else h) - 1)
                              + 1)
            if steps.size == 0:
                return empty, empty
            centre = np.interp(steps, a, b)
            centre = np.where(steps < a[0], b[0] + (steps - a[0]) * grad[0], centre)
            centre = np.where(steps > a[-1], b[-1] + (steps - a[-1]) * grad[-1], centre)
            across = np.rint(centre).astype(np.intp)[:, None] + np.arange(-r, r + 1)
            along = np.broadcast_to(steps[:, None], across.shape)
            ok = (across >= 0) & (across < (h if axis == 0 else w))
            across, along = across[ok], along[ok]
            return (across, along) if axis == 0 else (along, across)
        mask = self._band_mask
        mask[:] = 0
        pts = np.round(polyline * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(mask, [pts], False, 255, thickness=2 * halfwidth + 1,
                      lineType=cv2.LINE_8, shift=4)
        rows, cols = np.nonzero(mask)
        return rows.astype(np.intp), cols.astype(np.intp)

    def _groove_attenuation(self, low: tuple[NDArray, NDArray], high: tuple[NDArray, NDArray],
                            sigma_mm: float) -> NDArray:
        """Multiplicative light factor (0..1) of the gap at pixels that see the part
        points ``low`` (x, y) on the low plate's surface and ``high`` on the high one's
        (the same points without a step): light comes from the material on either side
        of the gap, each plate's edge blurred by ``sigma_mm``."""
        wp = self.wp
        x, y = low
        d_low = wp.part.seam_distance(x, y)
        d_high = wp.part.seam_distance(*high) if wp.step else d_low
        half = 0.5 * wp.gap_at(y)
        k = 1.0 / (np.sqrt(2.0) * sigma_mm)
        lit = 0.5 * (erfc((d_low + half) * k) + erfc((half - d_high) * k))
        profile = 1.0 - np.minimum(lit, 1.0)
        y0, y1 = wp.part.seam_span
        # the gap ends at the span end (half dark there, over a 20 µm soft edge)
        present = np.clip(np.minimum(y - y0, y1 - y) / 0.02 + 0.5, 0.0, 1.0)
        present *= 1.0 - wp.tack_fill(y)
        return 1.0 - self.cfg.gap_darkness * profile * present

    def render(self, light: Light, stage: NDArray[np.float64], velocity: NDArray[np.float64],
               rng: np.random.Generator) -> tuple[NDArray[np.uint8], FrameTruth]:
        """Render one frame (see class docstring). Stages: the surface seen and the
        motion blur, the light (the LED on the texture, or the laser sheets), the gap
        swallowing it, the sensor's noise."""
        cfg = self.cfg
        stage = np.asarray(stage, dtype=np.float64)
        T_pc = self.T_part_camera(stage)
        surf = self._coarse_surface(T_pc)  # ch×cw×3 part frame
        blur, px_mm = self._motion_blur(light, surf, T_pc, velocity)
        truth = self.truth(light, stage)
        maps = _SurfaceMaps.of(self, surf, T_pc)
        if light == "led":
            # (the gap below is darkened on the texels the LED image sampled: the high
            # plate's as the low plate's where a pixel sees the high plate)
            maps = maps.led_view()
            image = self._led_image(maps, surf, T_pc, blur)
        else:
            # laser frames: the ambient light is too dim for texture to show above the
            # noise, so only the sheets sample the albedo (in their bands)
            w, h = self.size
            image = np.full((h, w), cfg.laser_ambient, np.float32)
            self._add_stripes(image, surf, T_pc, maps.surface_at, truth, rng)
            stray = self._add_stray(image, rng) if cfg.noise else ()
            truth = FrameTruth(truth.seam_px, truth.stripes_px, stray)
        self._darken_gap(image, truth, maps, blur, px_mm)
        if cfg.noise:
            self._add_noise(image, rng)
        # round and saturate to 8 bit (values below 0 are rare read-noise dips near black)
        return cv2.convertScaleAbs(image), truth

    def _motion_blur(self, light: Light, surf: NDArray[np.float64], T_pc: NDArray[np.float64],
                     velocity: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
        """The image-space motion of workpiece features during the exposure (px, u and v)
        and the pixel's footprint on the surface at the image centre (mm)."""
        cam = self.rig.camera
        exposure = self.cfg.led_exposure if light == "led" else self.cfg.laser_exposure
        depth = float(transforms.apply(transforms.invert(T_pc),
                                       surf[self._ch // 2, self._cw // 2])[2])
        v_world = np.zeros(3)
        vel = np.asarray(velocity, dtype=np.float64).reshape(-1)
        v_world[: vel.size] = vel
        v_cam = self.rig.T_world_camera[:3, :3].T @ v_world
        blur = np.array([cam.fx * v_cam[0], cam.fy * v_cam[1]]) / depth * exposure
        return blur, depth / cam.fx

    def _led_image(self, maps: _SurfaceMaps, surf: NDArray[np.float64],
                   T_pc: NDArray[np.float64], blur: NDArray[np.float64]) -> NDArray[np.float32]:
        """The LED's light on the texture (H×W float32 DN): reflectance sampled where each
        pixel's ray meets the part (the high plate's texture where it sees that plate),
        blurred by the motion, lit by an area light close to the part."""
        cfg = self.cfg
        refl = cv2.remap(maps.amap.image, maps.map_x, maps.map_y, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REFLECT_101)
        kernel = _motion_kernel(blur)
        if kernel is not None:
            refl = cv2.filter2D(refl, -1, kernel, borderType=cv2.BORDER_REFLECT_101)
        n_part = self.wp.part.normal(surf[..., 0], surf[..., 1])
        view = -(self._rays_cam @ T_pc[:3, :3].T)
        cos_view = np.clip(np.sum(n_part * view, axis=-1), 0.05, 1.0)
        z_cam = (surf - T_pc[:3, 3]) @ T_pc[:3, :3][:, 2]  # depth along optical axis
        ref_depth = float(self.rig.T_world_camera[2, 3])
        # an area light close to the part: falls off with tilt and distance, mildly
        illum_c = (cfg.led_level / ALBEDO_SCALE) * self._vignette * cos_view * (
            ref_depth / z_cam)
        illum = self._upsample(illum_c)
        if self.wp.glare:
            illum = illum * self._glare_gain()
        return cv2.multiply(refl, illum, dtype=cv2.CV_32F)

    def _darken_gap(self, image: NDArray[np.float32], truth: FrameTruth, maps: _SurfaceMaps,
                    blur: NDArray[np.float64], px_mm: float) -> None:
        """In place: the gap swallows the light, whichever source — the gap's profile
        blurred by the optics, the pixel's area (a box of 1 px: σ² = 1/12) and the motion
        across the seam."""
        seam_dir = (np.diff(truth.seam_px[[0, -1]], axis=0)[0] if len(truth.seam_px) > 1
                    else np.array([1.0, 0.0]))
        seam_dir = seam_dir / max(np.linalg.norm(seam_dir), 1e-9)
        blur_perp = abs(blur[0] * seam_dir[1] - blur[1] * seam_dir[0])
        sigma_gap = px_mm * np.sqrt(self.cfg.psf_sigma_px**2 + (1.0 + blur_perp**2) / 12.0)
        step_mm = self.wp.step
        halfwidth = int(np.ceil((0.5 * self.wp.gap + 4 * sigma_gap) / px_mm + 3
                                + 2 * step_mm / px_mm * 0.35))
        rows, cols = self._band(truth.seam_px, halfwidth)
        if rows.size:
            low, high, _, _ = maps.surface_at(rows, cols)
            image[rows, cols] *= self._groove_attenuation(low, high, sigma_gap).astype(np.float32)

    def _add_noise(self, image: NDArray[np.float32], rng: np.random.Generator) -> None:
        """In place: shot + read noise, σ² = read² + I / electrons_per_dn (a window of a
        pre-drawn bank of unit normal noise at a random offset)."""
        cfg = self.cfg
        w, h = self.size
        off = rng.integers(0, self._pad, 2)
        bank = self._noise[int(rng.integers(0, len(self._noise)))]
        noise = bank[off[0]:off[0] + h, off[1]:off[1] + w]
        sigma = cv2.addWeighted(image, 1.0 / cfg.electrons_per_dn, image, 0.0,
                                cfg.read_noise**2)
        cv2.sqrt(sigma, sigma)
        cv2.multiply(sigma, noise, sigma)
        cv2.add(image, sigma, image)

    def _glare_gain(self) -> NDArray[np.float32]:
        """Light multiplier (H×W) of the workpiece's glare bands (fixed in the image)."""
        if self._glare is None:
            w, h = self.size
            uu, vv = np.meshgrid(np.arange(w, dtype=np.float32) - 0.5 * (w - 1),
                                 np.arange(h, dtype=np.float32) - 0.5 * (h - 1))
            gain = np.ones((h, w), np.float32)
            for g in self.wp.glare:
                a = np.radians(g.angle_deg)
                dist = -np.sin(a) * uu + np.cos(a) * vv - g.offset_px
                gain += (g.gain - 1.0) * np.exp(-0.5 * (dist / g.sigma_px) ** 2)
            self._glare = gain
        return self._glare

    def _add_stripes(self, image: NDArray[np.float32], surf: NDArray, T_pc: NDArray,
                     surface_at: Callable[[NDArray, NDArray], tuple], truth: FrameTruth,
                     rng: np.random.Generator) -> None:
        """Add the Gaussian light sheets of every laser plane to ``image`` (in place)."""
        cfg = self.cfg
        off = rng.integers(0, self._pad, 2)
        emitter = transforms.apply(T_pc, self.rig.emitter_cam)  # part frame
        to_emitter = emitter - surf
        to_emitter /= np.linalg.norm(to_emitter, axis=-1, keepdims=True)
        n_part = self.wp.part.normal(surf[..., 0], surf[..., 1])
        # laser_peak is reached at the rig's nominal incidence (cos ≈ 0.8)
        gain_c = cfg.laser_peak / 0.8 * np.clip(np.sum(n_part * to_emitter, axis=-1), 0.0, 1.0)
        for i, plane in enumerate(self.rig.laser_planes):
            n_p = T_pc[:3, :3] @ plane.normal  # the plane in the part frame
            d_p = plane.d + n_p @ T_pc[:3, 3]
            # plane distance per pixel (mm/px) on the coarse grid: converts the optics
            # blur into the sheet's distance units, and sizes the band
            gv, gu = np.gradient(surf @ n_p, cfg.grid_step)
            grad_c = np.hypot(gu, gv)
            sigma_px = np.hypot(self.rig.laser_sigma / float(np.median(grad_c)),
                                cfg.psf_sigma_px)
            rows, cols = self._band(truth.stripes_px[i], int(np.ceil(3.8 * sigma_px + 2)))
            if not rows.size:
                continue
            _, _, (x, y), z = surface_at(rows, cols)
            dist = x * n_p[0] + y * n_p[1] + z * n_p[2] - d_p
            node = self._nearest_node(rows, cols)
            sigma2 = self.rig.laser_sigma**2 + (cfg.psf_sigma_px**2 + 1 / 12) * grad_c[node] ** 2
            intensity = gain_c[node] * np.exp(-0.5 * dist * dist / sigma2)
            intensity *= self._sample_albedo(x, y)
            if cfg.noise:
                intensity *= self._speckle[rows + off[0], cols + off[1]]
            image[rows, cols] += intensity.astype(np.float32)

    def _sample_albedo(self, x: NDArray, y: NDArray) -> NDArray[np.float32]:
        """Reflectance (bilinear) at part points (x, y), any number of points."""
        tx, ty = self.albedo.texel_coords(x, y)
        n = tx.size
        width = 1024
        pad = (-n) % width
        tx = np.pad(tx, (0, pad)).reshape(-1, width)
        ty = np.pad(ty, (0, pad)).reshape(-1, width)
        out = cv2.remap(self.albedo.image, tx, ty, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REFLECT_101)
        return out.ravel()[:n] * np.float32(1.0 / ALBEDO_SCALE)

    def _nearest_node(self, rows: NDArray[np.intp], cols: NDArray[np.intp]
                      ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Indices into the padded coarse grid of the node nearest each pixel."""
        g = self.cfg.grid_step
        j = np.clip(np.rint((cols - (g - 1) / 2) / g).astype(np.intp) + 1, 0, self._cw - 1)
        i = np.clip(np.rint((rows - (g - 1) / 2) / g).astype(np.intp) + 1, 0, self._ch - 1)
        return i, j

    def _add_stray(self, image: NDArray[np.float32], rng: np.random.Generator
                   ) -> tuple[tuple[float, float, float, float], ...]:
        """A faint, wide stray reflection (a segment) with some probability."""
        if rng.random() >= self.cfg.stray_probability:
            return ()
        w, h = self.size
        u0, v0 = rng.uniform(0, w), rng.uniform(0, h)
        ang = rng.uniform(0, np.pi)
        length = rng.uniform(80, 300)
        u1, v1 = u0 + length * np.cos(ang), v0 + length * np.sin(ang)
        seg = np.array([[u0, v0], [u1, v1]])
        rows, cols = self._band(seg, 12)
        if rows.size:
            a = np.array([u0, v0])
            d = np.array([u1 - u0, v1 - v0])
            t = np.clip(((cols - a[0]) * d[0] + (rows - a[1]) * d[1]) / (d @ d), 0, 1)
            dist = np.hypot(cols - (a[0] + t * d[0]), rows - (a[1] + t * d[1]))
            peak = rng.uniform(0.12, 0.3) * self.cfg.laser_peak
            image[rows, cols] += (peak * np.exp(-0.5 * (dist / 4.0) ** 2)).astype(np.float32)
        return ((float(u0), float(v0), float(u1), float(v1)),)


@dataclass(frozen=True)
class _SurfaceMaps:
    """Per pixel (H×W float32), the albedo texel where its ray meets the low plate
    (``map_x``, ``map_y``) and, with a high-low step, the high plate (``map_xh``,
    ``map_yh``; ``d_high``: the high plate's signed distance from the seam there, > 0
    where that plate is seen)."""

    renderer: Renderer
    map_x: NDArray[np.float32]
    map_y: NDArray[np.float32]
    map_xh: NDArray[np.float32] | None = None
    map_yh: NDArray[np.float32] | None = None
    surf_hi: NDArray[np.float64] | None = None

    @classmethod
    def of(cls, r: Renderer, surf: NDArray[np.float64], T_pc: NDArray[np.float64]
           ) -> _SurfaceMaps:
        amap = r.albedo
        col_c, row_c = amap.texel_coords(surf[..., 0], surf[..., 1])
        map_x, map_y = r._upsample(col_c), r._upsample(row_c)
        if not r.wp.step:
            return cls(r, map_x, map_y)
        surf_hi = r._coarse_surface(T_pc, r.wp.step)  # the high plate's surface
        col_h, row_h = amap.texel_coords(surf_hi[..., 0], surf_hi[..., 1])
        return cls(r, map_x, map_y, r._upsample(col_h), r._upsample(row_h), surf_hi)

    @property
    def amap(self) -> AlbedoMap:
        return self.renderer.albedo

    def led_view(self) -> _SurfaceMaps:
        """The texels the LED image samples as ``map_x``, ``map_y``: the high plate's
        where a pixel sees it."""
        if self.surf_hi is None or self.map_xh is None or self.map_yh is None:
            return self
        part, r = self.renderer.wp.part, self.renderer
        on_high = r._upsample(part.seam_distance(self.surf_hi[..., 0],
                                                 self.surf_hi[..., 1])) > 0
        return replace(self, map_x=np.where(on_high, self.map_xh, self.map_x),
                       map_y=np.where(on_high, self.map_yh, self.map_y))

    def surface_at(self, rows: NDArray[np.intp], cols: NDArray[np.intp]
                   ) -> tuple[tuple[NDArray, NDArray], tuple[NDArray, NDArray], NDArray, NDArray]:
        """At pixels (rows, cols): part-frame (x, y) mm where the ray meets the low and
        the high plate's surfaces, then the visible point's (x, y) and its height z (mm)."""
        amap, wp = self.amap, self.renderer.wp
        low = (amap.x0 + amap.texel * self.map_x[rows, cols].astype(np.float64),
               amap.y0 + amap.texel * self.map_y[rows, cols].astype(np.float64))
        if self.map_xh is None or self.map_yh is None:
            return low, low, np.stack(low), wp.part.height(*low)
        high = (amap.x0 + amap.texel * self.map_xh[rows, cols].astype(np.float64),
                amap.y0 + amap.texel * self.map_yh[rows, cols].astype(np.float64))
        on_high = wp.part.seam_distance(*high) > 0
        xy = np.where(on_high, np.stack(high), np.stack(low))
        z = wp.part.height(xy[0], xy[1]) + np.where(on_high, wp.step, 0.0)
        return low, high, xy, z
