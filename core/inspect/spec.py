"""The joint specification a seam is judged by: sheet thickness t, the process, and
limits written as ISO 5817 writes them — coefficient·t + constant, with a cap.

Presets (rules of thumb quoted from the standard and the literature; the user is
responsible for the limits):

- ISO 5817 linear misalignment (imperfection 5071), quality levels D, C, B:
  t = 0.5–3 mm: h ≤ 0.2 mm + 0.25 t (D), 0.2 + 0.15 t (C), 0.2 + 0.1 t (B);
  t > 3 mm: h ≤ 0.25 t max 5 mm (D), 0.15 t max 4 (C), 0.1 t max 3 (B).
- A laser butt-weld window: gap ≤ min(0.1 t, a fraction of the spot diameter),
  high-low ≤ 0.1 t, beam offset from the seam ≤ the focal radius.

Lengths in mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from core.bounds import Bounds

Quantity = Literal["gap", "step", "offset"]
#: what each limit bounds: the gap width, the high-low step, the seam's offset from the
#: reference path (the beam's)
QUANTITIES: tuple[Quantity, ...] = ("gap", "step", "offset")
Level = Literal["B", "C", "D"]
#: sheet thickness (mm): from a 0.05 mm foil to 200 mm plate
THICKNESS_BOUNDS = Bounds(0.05, 200.0)
#: the smallest limit a joint can be judged by, at the spec's thickness (mm): 1 µm, below
#: any measurement's resolution (a smaller one fails every point: it is a typing error)
LIMIT_MIN_MM = 0.001
#: a limit's coefficient of t, its constant and its cap (mm)
COEFFICIENT_BOUNDS = Bounds(0.0, 10.0)
CONSTANT_BOUNDS = Bounds(0.0, 100.0)
CAP_BOUNDS = Bounds(0.0, 100.0, lo_open=True)


class SpecError(ValueError):
    """A specification that cannot be used; the message names the field."""


@dataclass(frozen=True)
class Limit:
    """``coefficient``·t + ``constant_mm``, at most ``cap_mm`` (None: no cap)."""

    coefficient: float = 0.0
    constant_mm: float = 0.0
    cap_mm: float | None = None

    def __post_init__(self) -> None:
        COEFFICIENT_BOUNDS.check(self.coefficient, "coefficient", SpecError)
        CONSTANT_BOUNDS.check(self.constant_mm, "constant_mm", SpecError)
        if self.cap_mm is not None:
            CAP_BOUNDS.check(self.cap_mm, "cap_mm", SpecError)
        if self.coefficient == 0 and self.constant_mm == 0 and self.cap_mm is None:
            raise SpecError("a limit of 0 mm: give a coefficient, a constant or a cap")

    def value_mm(self, thickness_mm: float) -> float:
        v = self.coefficient * thickness_mm + self.constant_mm
        return v if self.cap_mm is None else min(v, self.cap_mm)


@dataclass(frozen=True)
class JointSpec:
    """``name``, sheet ``thickness_mm``, ``process`` (free text), and per quantity of
    :data:`QUANTITIES` its :class:`Limit` (``limits``; a quantity without one is not
    judged); ``source``: where the limits come from (a preset's reference, or
    "custom")."""

    name: str
    thickness_mm: float
    process: str = ""
    limits: dict[str, Limit] = field(default_factory=dict)
    source: str = "custom"

    def __post_init__(self) -> None:
        THICKNESS_BOUNDS.check(self.thickness_mm, "thickness_mm", SpecError)
        unknown = set(self.limits) - set(QUANTITIES)
        if unknown:
            raise SpecError(f"limits: unknown {', '.join(sorted(unknown))} (one of "
                            f"{', '.join(QUANTITIES)})")
        if not self.limits:
            raise SpecError("limits: at least one of " + ", ".join(QUANTITIES))
        for q, lim in self.limits.items():
            v = lim.value_mm(self.thickness_mm)
            if not v >= LIMIT_MIN_MM:
                raise SpecError(f"limits.{q}: {v:.3g} mm at a thickness of "
                                f"{self.thickness_mm:g} mm, below the smallest limit that "
                                f"can be judged ({LIMIT_MIN_MM:g} mm)")

    def limit_mm(self, quantity: str) -> float | None:
        """The limit on ``quantity`` at this thickness (mm), None when not judged."""
        lim = self.limits.get(quantity)
        return None if lim is None else lim.value_mm(self.thickness_mm)


def iso5817_misalignment(thickness_mm: float, level: Level = "B") -> JointSpec:
    """ISO 5817 linear misalignment (5071) for butt joints of sheet ``thickness_mm`` at
    quality ``level`` (see the module; below 0.5 mm the standard has no value)."""
    if level not in ("B", "C", "D"):
        raise SpecError("level: one of B, C, D")
    if not math.isfinite(thickness_mm) or thickness_mm < 0.5:
        raise SpecError(f"thickness_mm: ISO 5817 starts at 0.5 mm, got {thickness_mm}")
    if thickness_mm <= 3.0:
        k = {"D": 0.25, "C": 0.15, "B": 0.1}[level]
        limit = Limit(coefficient=k, constant_mm=0.2)
    else:
        k, cap = {"D": (0.25, 5.0), "C": (0.15, 4.0), "B": (0.1, 3.0)}[level]
        limit = Limit(coefficient=k, cap_mm=cap)
    return JointSpec(name=f"ISO 5817 {level} linear misalignment", thickness_mm=thickness_mm,
                     process="fusion welding", limits={"step": limit},
                     source="ISO 5817:2014, imperfection 5071 (rule of thumb)")


def laser_butt_window(thickness_mm: float, *, spot_diameter_mm: float,
                      gap_fraction_of_spot: float = 0.3,
                      focal_radius_mm: float | None = None) -> JointSpec:
    """A laser butt-weld window: gap ≤ min(0.1 t, ``gap_fraction_of_spot``·spot), high-low
    ≤ 0.1 t, offset ≤ the focal radius (half the spot when not given)."""
    if not math.isfinite(spot_diameter_mm) or spot_diameter_mm <= 0:
        raise SpecError(f"spot_diameter_mm: must be > 0, got {spot_diameter_mm}")
    if not 0 < gap_fraction_of_spot <= 1:
        raise SpecError("gap_fraction_of_spot: must be within (0, 1]")
    radius = spot_diameter_mm / 2 if focal_radius_mm is None else focal_radius_mm
    if not math.isfinite(radius) or radius <= 0:
        raise SpecError(f"focal_radius_mm: must be > 0, got {focal_radius_mm}")
    return JointSpec(
        name="laser butt-weld window", thickness_mm=thickness_mm, process="laser welding",
        limits={"gap": Limit(coefficient=0.1, cap_mm=gap_fraction_of_spot * spot_diameter_mm),
                "step": Limit(coefficient=0.1), "offset": Limit(constant_mm=radius)},
        source="laser butt welding fit-up rules of thumb (literature)")
