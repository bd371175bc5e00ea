"""The kinematics of a 6-axis arm: forward kinematics, inverse kinematics, the joint
axes.

Two kinds: :class:`URArm` — Universal Robots e-series by UR's published DH table, every
inverse solution analytic (``ur-analytic-ik``: "no solution" means out of reach) — and
:class:`URDFArm` — a chain read from a URDF file (KUKA, ABB, a user's own) with
roboticstoolbox's numeric inverse kinematics (``ik_LM``, seeded, tight tolerance, every
solution checked by the forward kinematics: its default tolerance lets a "success" sit
1.4 mm off). roboticstoolbox is the ``robots`` extra: only :class:`URDFArm` imports it.

Frames and units: ``T_base_flange`` 4×4 in mm, the controller's base and flange frames
(flange z out of the mounting flange); joint angles in radians in the controller's zero
and signs.
"""

from __future__ import annotations

import importlib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

#: a solution is taken when its forward kinematics is this close to the target (mm, rad)
SOLUTION_TOLERANCE_MM = 1e-4
SOLUTION_TOLERANCE_RAD = 1e-6


@dataclass(frozen=True)
class JointAxes:
    """The joint axes at N joint positions, base frame: ``origins_mm`` N×6×3 (a point on
    each axis), ``axes`` N×6×3 (unit directions, positive rotation by the right hand),
    ``R_base_link1`` N×3×3 (axis 1's frame: x where the arm points at zero) and
    ``points_mm`` N×8×3 (the arm as a polyline for drawing: the base, the joints, the
    flange)."""

    origins_mm: NDArray[np.float64]
    axes: NDArray[np.float64]
    R_base_link1: NDArray[np.float64]
    points_mm: NDArray[np.float64]


def _rot(axis: NDArray, q: NDArray) -> NDArray[np.float64]:
    """Rotations about the unit ``axis`` (3) by the angles ``q`` (N, rad): N×4×4."""
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    T = np.tile(np.eye(4), (len(q), 1, 1))
    T[:, :3, :3] = np.eye(3) + s * K + (1 - c) * (K @ K)
    return T


@dataclass(frozen=True)
class Chain:
    """A serial chain of 6 revolute joints, vectorized over joint positions: joint i turns
    about ``axes[i]`` (unit, in its frame) after the fixed ``T_pre[i]`` (4×4, mm) from the
    frame before; ``T_post`` (4×4, mm) from the last joint's frame to the flange."""

    T_pre: NDArray[np.float64]
    axes: NDArray[np.float64]
    T_post: NDArray[np.float64]

    def forward(self, Q: NDArray) -> tuple[NDArray[np.float64], JointAxes]:
        """``T_base_flange`` (N×4×4, mm) and the joint axes of the joint positions ``Q``
        (N×6, rad)."""
        Q = np.atleast_2d(np.asarray(Q, float))
        n = len(Q)
        T = np.tile(np.eye(4), (n, 1, 1))
        origins, axes = np.zeros((n, 6, 3)), np.zeros((n, 6, 3))
        R1 = np.zeros((n, 3, 3))
        for i in range(6):
            T = T @ self.T_pre[i]
            origins[:, i], axes[:, i] = T[:, :3, 3], T[:, :3, :3] @ self.axes[i]
            T = T @ _rot(self.axes[i], Q[:, i])
            if i == 0:
                R1 = T[:, :3, :3].copy()
        T = T @ self.T_post
        points = np.concatenate([np.zeros((n, 1, 3)), origins, T[:, None, :3, 3]], axis=1)
        return T, JointAxes(origins, axes, R1, points)


class _ChainArm:
    """Forward kinematics and joint axes by a :class:`Chain` (one joint position or N)."""

    chain: Chain

    def fk(self, q: NDArray) -> NDArray[np.float64]:
        return self.chain.forward(q)[0][0]

    def fk_batch(self, Q: NDArray) -> NDArray[np.float64]:
        return self.chain.forward(Q)[0]

    def joint_axes(self, Q: NDArray) -> JointAxes:
        return self.chain.forward(Q)[1]

    def points(self, q: NDArray) -> NDArray[np.float64]:
        return self.chain.forward(q)[1].points_mm[0]

    def reproduces(self, Q: NDArray, T_goal: NDArray) -> NDArray[np.bool_]:
        """Which joint positions ``Q`` (N×6, rad; NaN rows allowed) reproduce their poses
        ``T_goal`` (N×4×4, or one 4×4) within the tolerances (one batch)."""
        Q = np.atleast_2d(np.asarray(Q, float))
        ok = np.all(np.isfinite(Q), axis=1)
        if not ok.any():
            return ok
        T = self.fk_batch(np.where(ok[:, None], Q, 0.0))
        G = np.broadcast_to(T_goal, T.shape)
        dp = np.linalg.norm(T[:, :3, 3] - G[:, :3, 3], axis=1)
        c = (np.einsum("nij,nij->n", T[:, :3, :3], G[:, :3, :3]) - 1.0) / 2.0
        dr = np.arccos(np.clip(c, -1.0, 1.0))
        return ok & (dp <= SOLUTION_TOLERANCE_MM) & (dr <= SOLUTION_TOLERANCE_RAD)

    def _checked(self, sols: list[NDArray], T_goal: NDArray) -> list[NDArray[np.float64]]:
        """The solutions whose forward kinematics reproduces ``T_goal`` (one batch)."""
        if not sols:
            return []
        Q = np.asarray(sols, float)
        return [Q[i] for i in np.flatnonzero(self.reproduces(Q, T_goal))]


class Arm(Protocol):
    """What the check needs of an arm (see the module)."""

    analytic: bool

    def fk(self, q: NDArray) -> NDArray[np.float64]:
        """``T_base_flange`` (4×4, mm) of the joint angles ``q`` (6, rad)."""
        ...

    def fk_batch(self, Q: NDArray) -> NDArray[np.float64]:
        """``T_base_flange`` (N×4×4, mm) of N joint positions (N×6, rad)."""
        ...

    def solve(self, T_base_flange: NDArray, seed: NDArray | None) -> list[NDArray[np.float64]]:
        """Joint solutions (each 6, rad) of ``T_base_flange`` (4×4, mm): every one
        (analytic), or the one reached from ``seed`` (numeric; several starts when None).
        Each reproduces the pose within the tolerances; [] when none is found."""
        ...

    def reproduces(self, Q: NDArray, T_goal: NDArray) -> NDArray[np.bool_]:
        """Which joint positions (N×6) reproduce their poses (N×4×4)."""
        ...

    def joint_axes(self, Q: NDArray) -> JointAxes:
        """The joint axes at N joint positions (N×6 rad, or 6)."""
        ...

    def points(self, q: NDArray) -> NDArray[np.float64]:
        """The arm as a polyline for drawing (8×3, mm, base frame): the base, a point on
        each joint axis, the flange."""
        ...


# -- Universal Robots -------------------------------------------------------------------
def _T(R: NDArray | None = None, t: NDArray | tuple = (0.0, 0.0, 0.0)) -> NDArray[np.float64]:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = t
    return T


def _rx(a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


@dataclass(frozen=True)
class DH:
    """A standard DH table (mm, rad): ``d``, ``a``, ``alpha`` (6 each)."""

    d: tuple[float, ...]
    a: tuple[float, ...]
    alpha: tuple[float, ...]

    def chain(self) -> Chain:
        """Joint i turns about z of frame i−1, then Tz(d)·Tx(a)·Rx(alpha) to frame i."""
        after = [_T(t=(0, 0, self.d[i])) @ _T(t=(self.a[i], 0, 0)) @ _T(_rx(self.alpha[i]))
                 for i in range(6)]
        return Chain(T_pre=np.array([np.eye(4), *after[:5]]),
                     axes=np.tile([0.0, 0.0, 1.0], (6, 1)), T_post=after[5])


class URArm(_ChainArm):
    """A UR e-series arm: ``dh`` as UR publishes it (its base and tool0 flange frames),
    inverse kinematics by ``ur-analytic-ik``'s ``module`` (metres)."""

    analytic = True

    def __init__(self, dh: DH, module: Any) -> None:
        self.dh, self.chain, self._ik = dh, dh.chain(), module.inverse_kinematics

    def solve(self, T_base_flange: NDArray, seed: NDArray | None = None
              ) -> list[NDArray[np.float64]]:
        return self.solve_many(np.asarray(T_base_flange, float)[None])[0]

    def solve_many(self, T_base_flange: NDArray) -> list[list[NDArray[np.float64]]]:
        """Every solution of each of N poses (N×4×4, mm), checked in one batch."""
        raw, owner = [], []
        for i, T in enumerate(T_base_flange):
            T_m = np.array(T, dtype=np.float64, order="C")
            T_m[:3, 3] /= 1000.0
            for q in self._ik(T_m):
                raw.append(np.asarray(q, float))
                owner.append(i)
        out: list[list[NDArray[np.float64]]] = [[] for _ in range(len(T_base_flange))]
        if raw:
            Q, idx = np.array(raw), np.array(owner)
            for j in np.flatnonzero(self.reproduces(Q, T_base_flange[idx])):
                out[idx[j]].append(Q[j])
        return out


# -- URDF chains -------------------------------------------------------------------------
def _rpy(r: float, p: float, y: float) -> NDArray[np.float64]:
    """URDF's fixed-axis roll, pitch, yaw: Rz(y)·Ry(p)·Rx(r)."""
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


@dataclass(frozen=True)
class URDFChain:
    """The serial chain of a URDF file to ``end_link``: its :class:`Chain` (mm), the
    joints' limits (6×2, degrees) and speeds (6, °/s; 180 where none is declared)."""

    chain: Chain
    limits_deg: NDArray[np.float64]
    speeds_deg_s: NDArray[np.float64]
    end_link: str


def read_urdf_chain(text: str, end_link: str | None = None,
                    T_end_flange: NDArray | None = None) -> URDFChain:
    """The chain from the URDF's root to ``end_link`` (default ``tool0`` if there is one,
    else the only leaf); ValueError naming what is wrong (not 6 revolute joints…).

    Plain XML, read as it is: no xacro (``$(env …)``, ``${…}`` are not evaluated, a value
    that is not a number is refused), no file read, and a document type declaration (its
    entities) refused before the parser sees it."""
    import xml.etree.ElementTree as ET

    if re.search(r"<!\s*(DOCTYPE|ENTITY)", text, flags=re.I):
        raise ValueError("a DOCTYPE or ENTITY declaration: not read (plain URDF only)")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"not XML: {exc}") from None
    links = [e.get("name") for e in root.findall("link")]
    joints = root.findall("joint")
    by_child = {j.find("child").get("link"): j for j in joints  # type: ignore[union-attr]
                if j.find("child") is not None and j.find("parent") is not None}
    parents = {j.find("parent").get("link") for j in by_child.values()}  # type: ignore[union-attr]
    if end_link is None:
        leaves = [n for n in links if n not in parents]
        end_link = "tool0" if "tool0" in links else (leaves[0] if len(leaves) == 1 else None)
        if end_link is None:
            raise ValueError("no end link: name one (several leaves, no tool0)")
    if end_link not in links:
        raise ValueError(f"no link {end_link!r}")
    path = []
    link = end_link
    while link in by_child:
        j = by_child[link]
        path.append(j)
        link = str(j.find("parent").get("link"))  # type: ignore[union-attr]
        if len(path) > 100:
            raise ValueError("the joints form a loop")
    path.reverse()
    pre, axes, lim, speeds = [], [], [], []
    T = np.eye(4)
    for j in path:
        o = j.find("origin")
        name = j.get("name")
        xyz = [v * 1000.0 for v in _numbers(o.get("xyz", "0 0 0") if o is not None
                                            else "0 0 0", 3, f"joint {name!r} origin xyz")]
        rpy = _numbers(o.get("rpy", "0 0 0") if o is not None else "0 0 0", 3,
                       f"joint {name!r} origin rpy")
        T = T @ _T(_rpy(*rpy), tuple(xyz))
        kind = j.get("type")
        if kind == "fixed":
            continue
        if kind not in ("revolute", "continuous"):
            raise ValueError(f"joint {j.get('name')!r} is {kind}: only revolute joints")
        a = j.find("axis")
        axis = np.array(_numbers(a.get("xyz", "1 0 0") if a is not None else "1 0 0", 3,
                                 f"joint {name!r} axis"))
        if not np.linalg.norm(axis) > 0:
            raise ValueError(f"joint {name!r}: its axis is zero")
        axes.append(axis / np.linalg.norm(axis))
        pre.append(T)
        T = np.eye(4)
        limit = j.find("limit")
        lo, hi, v = -np.pi, np.pi, 0.0
        if limit is not None:
            lo, hi, v = (_numbers(limit.get(k, str(d)), 1, f"joint {name!r} limit {k}")[0]
                         for k, d in (("lower", -np.pi), ("upper", np.pi), ("velocity", 0)))
        if kind == "continuous":
            lo, hi = -2 * np.pi, 2 * np.pi
        lim.append((math.degrees(lo), math.degrees(hi)))
        speeds.append(math.degrees(v) if v > 0 else 180.0)
    if len(axes) != 6:
        raise ValueError(f"{len(axes)} moving joints to {end_link!r}, not 6")
    post = T @ (np.eye(4) if T_end_flange is None else np.asarray(T_end_flange, float))
    return URDFChain(Chain(np.array(pre), np.array(axes), post), np.array(lim),
                     np.array(speeds), end_link)


def _numbers(text: str, n: int, what: str) -> list[float]:
    """``n`` finite numbers from a URDF attribute; ValueError naming ``what`` (xacro is
    never expanded: "${pi/2}" is not a number)."""
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what}: not {n} number(s) (a xacro file? give the URDF it "
                         "writes)")
    return values


def _without_geometry(text: str) -> str:
    """The URDF without its visual and collision elements (kinematics only: mesh
    packages need not resolve)."""
    return re.sub(r"<(visual|collision)\b.*?</\1>", "", text, flags=re.S)


def _z_to(axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """A rotation (4×4) that turns z onto the unit ``axis``."""
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(z, axis), float(np.dot(z, axis))
    A = np.eye(4)
    if np.linalg.norm(v) < 1e-12:
        if c < 0:
            A[:3, :3] = np.diag([1.0, -1.0, -1.0])  # (about x by 180°)
        return A
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    A[:3, :3] = np.eye(3) + K + K @ K / (1.0 + c)
    return A


def _solver(chain: Chain) -> Any:
    """The numeric inverse kinematics of ``chain`` (to its end: the URDF's end link), a
    roboticstoolbox robot built from our own reading of the file (:func:`read_urdf_chain`:
    plain XML, nothing expanded): per joint a constant transform, then a rotation about
    its z (each joint axis turned onto z and back), in metres."""
    rtb: Any = importlib.import_module("roboticstoolbox")

    def metres(T: NDArray[np.float64]) -> NDArray[np.float64]:
        T = np.array(T, dtype=np.float64)
        T[:3, 3] /= 1000.0
        return T

    ets, carry = [], np.eye(4)
    for T_pre, axis in zip(chain.T_pre, chain.axes, strict=True):
        A = _z_to(np.asarray(axis, float))
        ets += [rtb.ET.SE3(metres(carry @ T_pre @ A)), rtb.ET.Rz()]
        carry = A.T  # (a rotation: its inverse)
    ets.append(rtb.ET.SE3(metres(carry @ chain.T_post)))
    return rtb.Robot(rtb.ETS(ets))


class URDFArm(_ChainArm):
    """A 6-joint chain from the URDF file ``path`` up to ``end_link``, the controller's
    flange ``T_end_flange`` (4×4, mm) after it: forward kinematics of our own
    (:func:`read_urdf_chain`), numeric inverse kinematics by roboticstoolbox from
    ``seeds`` (K×6, rad) when no seed is given."""

    analytic = False

    def __init__(self, path: str | Path, end_link: str | None = None,
                 T_end_flange: NDArray | None = None, seeds: NDArray | None = None) -> None:
        read = read_urdf_chain(_without_geometry(Path(path).read_text()), end_link,
                               T_end_flange)
        self.urdf = read
        self.chain = read.chain
        self.end = read.end_link
        self.T_end_flange = np.eye(4) if T_end_flange is None else np.asarray(T_end_flange)
        self._T_flange_end_m = np.linalg.inv(self.T_end_flange)
        self._T_flange_end_m[:3, 3] /= 1000.0
        self.robot = _solver(Chain(read.chain.T_pre, read.chain.axes,
                                   read.chain.T_post @ np.linalg.inv(self.T_end_flange)))
        self.seeds = np.zeros((1, 6)) if seeds is None else np.atleast_2d(seeds)

    def _goal(self, T_base_flange: NDArray) -> NDArray[np.float64]:
        T = np.array(T_base_flange, dtype=np.float64)
        T[:3, 3] /= 1000.0
        return T @ self._T_flange_end_m

    #: the solver's own residual (½ eᵀe, e in m and rad) a tracked solution must reach;
    #: every solution reported is then checked by the forward kinematics
    #: (:meth:`reproduces`)
    RESIDUAL = 1e-18

    def solve(self, T_base_flange: NDArray, seed: NDArray | None = None, *,
              verify: bool = True) -> list[NDArray[np.float64]]:
        goal = self._goal(T_base_flange)
        starts = self.seeds if seed is None else np.atleast_2d(seed)
        found = []
        for q0 in starts:
            sol = self.robot.ik_LM(goal, q0=q0, ilimit=100, slimit=1,
                                   tol=1e-16, joint_limits=False)
            q = np.asarray(sol.q, dtype=np.float64)
            if verify or (sol.residual <= self.RESIDUAL and np.all(np.isfinite(q))):
                found.append(q)
        if verify:
            found = self._checked(found, np.asarray(T_base_flange, float))
        out: list[NDArray[np.float64]] = []
        for q in found:
            if not any(np.allclose(q, o, atol=1e-6) for o in out):
                out.append(q)
        return out
