"""The built-in workpieces of the digital twin: geometry, pose, material and defects.

A :class:`Workpiece` places a :class:`~core.sim.parts.Part` in the workpiece frame
(``T_work_part``) and adds what the camera sees on it: the material, the gap width,
scratches and tack welds. Defects are drawn from the seed, so a workpiece is fully
determined by ``(name, seed, options)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core import transforms
from core.sim.parts import FlatPart, Part, PolylinePart, SaddlePart, SCurvePart

MATERIALS = ("stainless", "aluminium")


@dataclass(frozen=True)
class Scratch:
    """A short dark line on the surface, part frame: from ``a`` to ``b`` (x, y), mm."""

    a: tuple[float, float]
    b: tuple[float, float]
    width: float  # mm
    darkness: float  # 0..1, fraction of the light removed at its centre


@dataclass(frozen=True)
class TackWeld:
    """A tack weld centred on the seam at part-frame ``y``: the gap is filled over
    ``length`` mm and a bright rippled bead ``width`` mm wide covers it."""

    y: float
    length: float
    width: float


@dataclass(frozen=True)
class Workpiece:
    """One simulated workpiece.

    ``y_range``: the part-frame y interval to teach (inside ``part.seam_span``);
    ``T_work_part``: part frame into workpiece frame (4×4, mm); ``gap``: gap width (mm).
    """

    name: str
    part: Part
    y_range: tuple[float, float]
    T_work_part: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    material: str = "stainless"
    roughness_um: float = 1.6
    gap: float = 0.06
    scratches: tuple[Scratch, ...] = ()
    tacks: tuple[TackWeld, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        if self.material not in MATERIALS:
            raise ValueError(f"unknown material {self.material!r}; choose from {MATERIALS}")
        if not 0.01 <= self.gap <= 0.5:
            raise ValueError(f"gap width {self.gap} mm outside 0.01–0.5 mm")
        if not 0.1 <= self.roughness_um <= 25:
            raise ValueError(f"roughness {self.roughness_um} µm outside 0.1–25 µm")

    # -- ground truth ---------------------------------------------------------------
    def seam_truth(self, spacing: float = 0.02) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The true seam over its whole span as a dense polyline in the workpiece frame.

        Returns (points N×3 mm, unit normals N×3), vertices ``spacing`` mm apart in y.
        """
        y0, y1 = self.part.seam_span
        y = np.arange(y0, y1 + 0.5 * spacing, spacing)
        p_part = self.part.seam_points(y)
        n_part = self.part.normal(p_part[:, 0], p_part[:, 1])
        return (transforms.apply(self.T_work_part, p_part),
                transforms.rotate(self.T_work_part, n_part))

    def surface_mesh(self, half_width: float = 12.0, step: float = 1.0
                     ) -> tuple[NDArray[np.float32], NDArray[np.uint32]]:
        """The true surface along the seam as a triangle mesh (workpiece frame, mm):
        vertices V×3 on a grid of ``step`` mm over the seam's span and ``half_width`` mm
        either side of the seam, faces F×3 (counter-clockwise seen from outside)."""
        y0, y1 = self.part.seam_span
        ys = np.linspace(y0, y1, max(2, int(np.ceil((y1 - y0) / step)) + 1))
        offs = np.linspace(-half_width, half_width,
                           max(2, int(np.ceil(2 * half_width / step)) + 1))
        Y, off = np.meshgrid(ys, offs, indexing="ij")
        X = self.part.seam_x(Y) + off
        p_part = np.stack([X, Y, self.part.height(X, Y)], axis=-1).reshape(-1, 3)
        verts = transforms.apply(self.T_work_part, p_part).astype(np.float32)
        ny, no = len(ys), len(offs)
        i = (np.arange(ny - 1)[:, None] * no + np.arange(no - 1)[None, :]).ravel()
        # i → i+1 steps along x, i → i+no along y: both triangles turn about +z
        faces = np.concatenate([np.stack([i, i + 1, i + no], axis=1),
                                np.stack([i + 1, i + no + 1, i + no], axis=1)])
        return verts, faces.astype(np.uint32)

    def tack_fill(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        """Fraction (0..1) of the gap filled by tack welds at part-frame y."""
        fill = np.zeros_like(y)
        for t in self.tacks:
            edge = 0.5 * t.length - np.abs(y - t.y)
            fill = np.maximum(fill, np.clip(edge / 0.15 + 0.5, 0.0, 1.0))
        return fill

    def describe(self) -> dict:
        """JSON-ready description of the workpiece for ground-truth files."""
        return {
            "workpiece": self.name, "material": self.material,
            "roughness_um": self.roughness_um, "groove_width": self.gap, "seed": self.seed,
            "T_work_part": self.T_work_part.tolist(),
            "y_range": list(self.y_range),
            "tacks": [{"y": t.y, "length": t.length, "width": t.width,
                       "p": transforms.apply(self.T_work_part,
                                             self.part.seam_points(np.array([t.y]))[0]).tolist()}
                      for t in self.tacks],
            "scratches": [{"a": list(s.a), "b": list(s.b), "width": s.width,
                           "darkness": s.darkness} for s in self.scratches],
        }


def _random_defects(part: Part, y_range: tuple[float, float], rng: np.random.Generator,
                    scratches: bool, tacks: bool
                    ) -> tuple[tuple[Scratch, ...], tuple[TackWeld, ...]]:
    """Scratches all over the visible plate, tack welds on the seam inside ``y_range``."""
    y0, y1 = part.seam_span
    out_s: list[Scratch] = []
    if scratches:
        n = int(round((y1 - y0) * 0.25))  # about one every 4 mm of plate
        while len(out_s) < n:
            yc = rng.uniform(y0, y1)
            seam = float(part.seam_x(np.array(yc)))
            near_parallel = rng.random() < 0.35
            if near_parallel:  # long-ish, nearly parallel to the seam, close to it
                angle = np.arctan(float(part.seam_slope(np.array(yc)))) + np.radians(
                    rng.uniform(-6, 6))
                length = rng.uniform(2.0, 7.0)
                offset = rng.choice([-1, 1]) * rng.uniform(0.35, 4.0)
            else:
                angle = rng.uniform(-np.pi / 2, np.pi / 2)
                length = rng.uniform(0.8, 6.0)
                offset = rng.uniform(-8.0, 8.0)
            xc = seam + offset
            # direction in (x, y): angle measured from the y axis
            dxy = 0.5 * length * np.array([np.sin(angle), np.cos(angle)])
            a = (xc - dxy[0], yc - dxy[1])
            b = (xc + dxy[0], yc + dxy[1])
            ts = np.linspace(0, 1, 40)
            sx = a[0] + ts * (b[0] - a[0])
            sy = a[1] + ts * (b[1] - a[1])
            d = part.seam_distance(sx, sy)
            crossing = np.any(d > 0) and np.any(d < 0)
            if crossing:
                # a scratch may cross the seam, but only steeply (never run along it)
                seam_angle = np.arctan(float(part.seam_slope(np.array(yc))))
                if abs(np.sin(angle - seam_angle)) < np.sin(np.radians(45)):
                    continue
            elif np.min(np.abs(d)) < 0.3:
                continue
            out_s.append(Scratch(a=(float(a[0]), float(a[1])), b=(float(b[0]), float(b[1])),
                                 width=float(rng.uniform(0.012, 0.035)),
                                 darkness=float(rng.uniform(0.3, 0.65))))
    out_t: list[TackWeld] = []
    if tacks:
        t0, t1 = y_range
        span = t1 - t0
        count = max(1, int(span // 35))
        for k in range(count):
            y = t0 + span * (k + 0.5 + rng.uniform(-0.15, 0.15)) / count
            out_t.append(TackWeld(y=float(y), length=float(rng.uniform(2.0, 3.5)),
                                  width=float(rng.uniform(1.2, 2.0))))
    return tuple(out_s), tuple(out_t)


def _lifted_pose(length: float = 120.0, lift: float = 5.0, yaw_deg: float = 2.0) -> np.ndarray:
    """The flat plate with its far end (y = ``length``) raised by ``lift`` mm and turned
    by ``yaw_deg`` about z: the paper's assembly-error experiment."""
    pitch = np.arcsin(lift / length)
    rot = Rotation.from_euler("z", yaw_deg, degrees=True) * Rotation.from_euler("x", pitch)
    return transforms.make_transform(rot)


_BUILDERS: dict[str, Callable[[], tuple[Part, tuple[float, float], np.ndarray, str]]] = {
    "flat": lambda: (FlatPart(), (0.0, 120.0), np.eye(4), "stainless"),
    "s_curve": lambda: (SCurvePart(), (0.0, 90.0), np.eye(4), "aluminium"),
    "corner": lambda: (PolylinePart(), (0.0, 110.0), np.eye(4), "stainless"),
    "saddle": lambda: (SaddlePart(), (0.0, 60.0), np.eye(4), "stainless"),
    "lifted": lambda: (FlatPart(), (0.0, 120.0), _lifted_pose(), "stainless"),
}
WORKPIECES: tuple[str, ...] = tuple(_BUILDERS)
DESCRIPTIONS = {
    "flat": "flat plate, straight seam",
    "s_curve": "flat plate, S-curve seam (amplitude 3 mm, wavelength 60 mm)",
    "corner": "flat plate, polyline seam with two 25° corners",
    "saddle": "cylindrical surface (R 80 mm, 22° tilt, 5.8 mm sag), seam on a second cylinder",
    "lifted": "the flat plate with its far end raised 5 mm and turned 2° about z",
}


def canonical_name(name: str) -> str:
    """Accept ``s-curve`` / ``S_Curve`` spellings; raise ValueError for unknown names."""
    key = name.strip().lower().replace("-", "_")
    if key not in _BUILDERS:
        raise ValueError(f"unknown workpiece {name!r}; choose from {', '.join(WORKPIECES)}")
    return key


def make_workpiece(name: str, seed: int = 0, *, gap: float = 0.06, material: str | None = None,
                   roughness_um: float | None = None, scratches: bool = True,
                   tacks: bool = True) -> Workpiece:
    """Build a built-in workpiece; defects are drawn from ``seed``.

    The ``lifted`` workpiece shares the flat plate's part (and, for the same seed, its
    defects), so the two can be compared as in the paper's assembly-error experiment.
    """
    key = canonical_name(name)
    part, y_range, pose, default_material = _BUILDERS[key]()
    material = material or default_material
    rough = roughness_um if roughness_um is not None else (1.6 if material == "stainless" else 3.2)
    rng_key = "flat" if key == "lifted" else key
    rng = np.random.default_rng([seed, sum(map(ord, rng_key))])
    s, t = _random_defects(part, y_range, rng, scratches, tacks)
    return Workpiece(name=key, part=part, y_range=y_range, T_work_part=pose, material=material,
                     roughness_um=rough, gap=gap, scratches=s, tacks=t, seed=seed)
