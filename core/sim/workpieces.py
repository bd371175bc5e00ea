"""The built-in workpieces of the digital twin: geometry, pose, material and defects.

A :class:`Workpiece` places a :class:`~core.sim.parts.Part` in the workpiece frame
(``T_work_part``) and adds what the camera sees on it: the material, the gap width (constant
or narrowing), scratches, tack welds, a high-low step between the plates, saturated glare
bands and, optionally, plates that end inside the teaching range. Defects are drawn from
the seed, so a workpiece is fully determined by ``(name, seed, options)``.

The five *basic* workpieces are the paper's geometries; the *hard* ones (:data:`HARD`)
are flat plates, each carrying one of the surface conditions that break groove
detectors: long dark scratches crossing the seam on a rough, speckled plate
(``scratched``), a 0.3 mm high-low step (``high_low``), a gap narrowing to 0.01 mm and
back (``narrowing``), saturated glare bands crossing the seam (``glare``) and a seam that
starts and ends inside the field of view (``ends``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core.geometry import transforms
from core.sim.parts import FlatPart, Part, PolylinePart, SaddlePart, SCurvePart
from core.teach.truth import TruePart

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
class Narrowing:
    """The gap narrows smoothly (cos²) to ``min_gap`` mm at part-frame ``y`` and widens
    back over ``half_length`` mm on either side."""

    y: float
    half_length: float
    min_gap: float


@dataclass(frozen=True)
class Glare:
    """A specular glare band of the LED, fixed in the image (a flat polished plate
    mirrors the light to the same pixels whatever the stage position): a straight band
    at ``angle_deg`` to the image's u axis through the point ``offset_px`` from the image
    centre along its normal, Gaussian profile σ ``sigma_px``, the light multiplied by
    ``gain`` at its centre (> 1.1 saturates plain metal)."""

    angle_deg: float
    offset_px: float
    sigma_px: float
    gain: float


@dataclass(frozen=True)
class Workpiece:
    """One simulated workpiece.

    ``y_range``: the part-frame y interval to teach; ``T_work_part``: part frame into
    workpiece frame (4×4, mm); ``gap``: gap width (mm), reduced where ``narrowing`` says;
    ``step``: high-low misalignment (mm), the plate on the part's +x side of the seam is
    raised by it (the seam point is the gap centre at the mean height of the two edges);
    ``plate_edges``: the plates end where the seam does (``part.seam_span``), a dark
    fixture beyond; ``tack_rim``: darkness of the heat tint around each tack weld.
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
    step: float = 0.0
    narrowing: tuple[Narrowing, ...] = ()
    glare: tuple[Glare, ...] = ()
    plate_edges: bool = False
    speckle: float = 0.0  # dark specks per mm² on the surface
    tack_rim: float = 0.3

    def __post_init__(self) -> None:
        if not 0.0 <= self.step <= 1.0:
            raise ValueError(f"high-low step {self.step} mm outside 0–1 mm")
        if self.material not in MATERIALS:
            raise ValueError(f"unknown material {self.material!r}; choose from {MATERIALS}")
        if not 0.01 <= self.gap <= 0.5:
            raise ValueError(f"gap width {self.gap} mm outside 0.01–0.5 mm")
        if not 0.1 <= self.roughness_um <= 25:
            raise ValueError(f"roughness {self.roughness_um} µm outside 0.1–25 µm")

    def gap_at(self, y: NDArray[np.float64]) -> NDArray[np.float64]:
        """Gap width (mm) at part-frame y."""
        y = np.asarray(y, dtype=np.float64)
        g = np.full(y.shape, self.gap)
        for nw in self.narrowing:
            t = np.clip(np.abs(y - nw.y) / nw.half_length, 0.0, 1.0)
            g = np.minimum(g, nw.min_gap + (self.gap - nw.min_gap) * np.sin(0.5 * np.pi * t) ** 2)
        return g

    # -- ground truth ---------------------------------------------------------------
    def seam_truth(self, spacing: float = 0.02) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The true seam over its whole span as a dense polyline in the workpiece frame.

        Returns (points N×3 mm, unit normals N×3), vertices ``spacing`` mm apart in y.
        """
        y0, y1 = self.part.seam_span
        y = np.arange(y0, y1 + 0.5 * spacing, spacing)
        p_part = self.part.seam_points(y)
        n_part = self.part.normal(p_part[:, 0], p_part[:, 1])
        p_part[:, 2] += 0.5 * self.step  # the mean height of the two edges
        return (transforms.apply(self.T_work_part, p_part),
                transforms.rotate(self.T_work_part, n_part))

    @cached_property
    def true_part(self) -> TruePart:
        """The part's true surface (grid of 1 mm, 12 mm either side of the seam) and seam
        (vertices 0.5 mm apart) as data for displays (computed once per workpiece)."""
        verts, _ = self.surface_mesh(half_width=12.0, step=1.0)
        seam, _ = self.seam_truth(spacing=0.5)
        key = f"{self.name}/{self.seed}/{hashlib.sha1(self.T_work_part.tobytes()).hexdigest()}"
        return TruePart(self.name, key, verts, seam)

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
        Z = self.part.height(X, Y) + np.where(off > 0, self.step, 0.0)
        p_part = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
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
            "step_mm": self.step, "plate_edges": self.plate_edges, "speckle": self.speckle,
            "narrowing": [{"y": nw.y, "half_length": nw.half_length, "min_gap": nw.min_gap}
                          for nw in self.narrowing],
            "glare": [{"angle_deg": g.angle_deg, "offset_px": g.offset_px,
                       "sigma_px": g.sigma_px, "gain": g.gain} for g in self.glare],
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


def _crossing_scratches(part: Part, y_range: tuple[float, float], rng: np.random.Generator
                        ) -> tuple[Scratch, ...]:
    """Long dark scratches across the seam, about one per 8 mm: 4–14 mm long, crossing at
    15°–90° to it, 0.02–0.2 mm wide and as dark as the gap."""
    y0, y1 = y_range
    out: list[Scratch] = []
    for yc in np.arange(y0 + rng.uniform(2.0, 8.0), y1, 8.0):
        yc = float(yc + rng.uniform(-2.0, 2.0))
        seam_angle = float(np.arctan(float(part.seam_slope(np.array(yc)))))
        cross = np.radians(rng.uniform(15.0, 90.0)) * rng.choice([-1.0, 1.0])
        angle = seam_angle + cross  # from the y axis, in (x, y)
        length = rng.uniform(4.0, 14.0)
        before = rng.uniform(0.25, 0.75) * length  # where along it the seam is crossed
        xc = float(part.seam_x(np.array(yc)))
        d = np.array([np.sin(angle), np.cos(angle)])
        a = (xc - before * d[0], yc - before * d[1])
        b = (xc + (length - before) * d[0], yc + (length - before) * d[1])
        out.append(Scratch(a=(float(a[0]), float(a[1])), b=(float(b[0]), float(b[1])),
                           width=float(rng.uniform(0.02, 0.2)),
                           darkness=float(rng.uniform(0.85, 0.95))))
    return tuple(out)


def _glare_bands(rng: np.random.Generator) -> tuple[Glare, ...]:
    """Two saturated glare bands crossing the seam (steep in the image)."""
    return tuple(Glare(angle_deg=float(rng.uniform(50.0, 130.0)),
                       offset_px=float(rng.uniform(-500.0, 500.0)),
                       sigma_px=float(rng.uniform(30.0, 90.0)),
                       gain=float(rng.uniform(1.4, 2.2))) for _ in range(2))


@dataclass(frozen=True)
class _Build:
    """What a built-in workpiece is made of, before its seeded defects."""

    part: Part
    y_range: tuple[float, float]
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    material: str = "stainless"
    extras: dict = field(default_factory=dict)  # Workpiece fields: step, narrowing, …
    long_scratches: bool = False
    glare: bool = False


_BUILDERS: dict[str, Callable[[], _Build]] = {
    "flat": lambda: _Build(FlatPart(), (0.0, 120.0)),
    "s_curve": lambda: _Build(SCurvePart(), (0.0, 90.0), material="aluminium"),
    "corner": lambda: _Build(PolylinePart(), (0.0, 110.0)),
    "saddle": lambda: _Build(SaddlePart(), (0.0, 60.0)),
    "lifted": lambda: _Build(FlatPart(), (0.0, 120.0), _lifted_pose()),
    "scratched": lambda: _Build(FlatPart(), (0.0, 100.0), material="aluminium",
                                extras={"roughness_um": 6.3, "speckle": 30.0, "tack_rim": 0.65},
                                long_scratches=True),
    "high_low": lambda: _Build(FlatPart(), (0.0, 100.0), extras={"step": 0.3}),
    "narrowing": lambda: _Build(FlatPart(), (0.0, 100.0), extras={"narrowing": (
        Narrowing(30.0, 15.0, 0.01), Narrowing(75.0, 12.0, 0.01))}),
    "glare": lambda: _Build(FlatPart(), (0.0, 100.0), glare=True),
    "ends": lambda: _Build(FlatPart(seam_span=(8.0, 92.0)), (0.0, 100.0),
                           extras={"plate_edges": True}),
}
WORKPIECES: tuple[str, ...] = tuple(_BUILDERS)
#: the workpieces with hard surface conditions (flat plates)
HARD: tuple[str, ...] = ("scratched", "high_low", "narrowing", "glare", "ends")
#: the paper's geometries
BASIC: tuple[str, ...] = tuple(k for k in WORKPIECES if k not in HARD)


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
    ``scratches=False`` leaves out every scratch (long crossing ones included).
    """
    key = canonical_name(name)
    b = _BUILDERS[key]()
    extras = dict(b.extras)
    material = material or b.material
    rough = extras.pop("roughness_um", 1.6 if material == "stainless" else 3.2)
    if roughness_um is not None:
        rough = roughness_um
    rng_key = "flat" if key == "lifted" else key
    rng = np.random.default_rng([seed, sum(map(ord, rng_key))])
    lo, hi = b.part.seam_span
    tack_range = (max(b.y_range[0], lo + 3.0), min(b.y_range[1], hi - 3.0))
    s, t = _random_defects(b.part, tack_range, rng, scratches, tacks)
    if b.long_scratches and scratches:
        s = s + _crossing_scratches(b.part, tack_range, rng)
    if b.glare:
        extras["glare"] = _glare_bands(rng)
    return Workpiece(name=key, part=b.part, y_range=b.y_range, T_work_part=b.pose,
                     material=material, roughness_um=rough, gap=gap, scratches=s, tacks=t,
                     seed=seed, **extras)
