"""The motion a program makes: which targets, where the robot stops, where it blends.

A controller moves between two targets on a straight line with the orientation
interpolated between them (``"slerp"``: ABB MoveL, FANUC L, Yaskawa MOVL, URScript
movel; ``"swivel"``: KUKA LIN with ``$ORI_TYPE = #VAR``, which swivels the tool's working
direction — the torch axis — on a great circle and turns the tool about it, both in
proportion), or — a 5-axis gantry — with its rotary axes
interpolated linearly (``"axes"``: A and B of :func:`tool_angles`), or only the position
matters (``"position"``: a 3-axis gantry). :func:`plan_motion` keeps a path point out
only if that interpolation between the kept targets stays within the tolerances of it
(half of each tolerance; the other half is the blends' budget; a tolerance of 0 keeps
every point and blends within :data:`DEFAULT_TOLERANCE_MM`):

- **Sharp corners** (:func:`core.export.poses.find_corners`): the robot stops exactly on
  the corner with the incoming leg's torch frame, turns on the spot to the outgoing leg's
  frame (a second target at the same position), and goes on.
- **Blends** on smooth stretches: at every other inner target a blend radius of at most
  0.4× the distance to either neighbour (blends never overlap) and small enough that a
  blend anywhere inside the corner it rounds — the triangle of the target and the two
  points at that distance — stays within half the tolerance of the two segments, in
  position and in orientation.
- **Approach and retract** along the tool axis: ``approach_mm`` back from the first and
  the last target.

Arrays: positions N×3 in mm, rotations tool into the plan's frame (the workpiece frame,
or the machine frame of a gantry).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core.export._errors import ExportError
from core.export.poses import TorchFrames

Interpolation = Literal["slerp", "swivel", "axes", "position"]

#: set by :func:`core.export.export_path`: planning asks it now and then and stops with
#: :class:`ExportCancelled` when it answers True (the client has gone)
CANCEL: ContextVar[Callable[[], bool] | None] = ContextVar("seamteach_export_cancel",
                                                          default=None)


class ExportCancelled(ExportError):
    """The export was cancelled (its client has gone)."""


def _check_cancel() -> None:
    cancel = CANCEL.get()
    if cancel is not None and cancel():
        raise ExportCancelled("the export was cancelled")
#: the blends' budget (half of it) when the tolerance is 0 (every point kept)
DEFAULT_TOLERANCE_MM = 0.05


def tool_angles(v: NDArray) -> NDArray[np.float64]:
    """(A, B) in degrees (N×2) of a 5-axis head whose tool direction (into the material)
    is v = R_x(A)·R_y(B)·(0, 0, −1) (N×3 unit, machine frame)."""
    v = np.atleast_2d(v)
    b = np.degrees(np.arcsin(np.clip(-v[:, 0], -1.0, 1.0)))
    a = np.degrees(np.arctan2(v[:, 1], -v[:, 2]))
    return np.column_stack([a, b])


def axis_from_angles(ab_deg: NDArray) -> NDArray[np.float64]:
    """The tool direction (N×3) of (A, B) in degrees (N×2), the inverse of
    :func:`tool_angles`."""
    a, b = np.radians(np.atleast_2d(ab_deg)).T
    return np.column_stack([-np.sin(b), np.sin(a) * np.cos(b), -np.cos(a) * np.cos(b)])


@dataclass(frozen=True)
class MotionPlan:
    """Targets in order (M): ``p`` M×3 (mm), ``R`` (M rotations), ``index`` M (the path
    point), ``stop`` M (exact stop: FINE / fine / PL=0 / r=0), ``blend_mm`` M (blend
    radius at the target, 0 at stops), ``reorient`` M (an orientation-only move: the
    corner turn, same position as the target before). ``approach`` / ``retract``: the
    poses ``approach_mm`` back along the tool axis from the first / last target
    (positions 3, rotations), equal to them when ``approach_mm`` is 0. ``ab_deg`` M×2:
    the unwrapped rotary axes of a 5-axis gantry (interpolation ``"axes"`` only).
    ``T_frame_workpiece`` (4×4, mm): the frame the targets are in (identity: the workpiece
    frame; a gantry's machine frame for G-code)."""

    p: NDArray[np.float64]
    R: Rotation
    index: NDArray[np.intp]
    stop: NDArray[np.bool_]
    blend_mm: NDArray[np.float64]
    reorient: NDArray[np.bool_]
    approach_p: NDArray[np.float64]
    retract_p: NDArray[np.float64]
    approach_mm: float
    tolerance_mm: float
    orientation_tolerance_deg: float
    interpolation: Interpolation
    ab_deg: NDArray[np.float64] | None = None
    T_frame_workpiece: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))

    def __len__(self) -> int:
        return len(self.p)

    def in_workpiece(self) -> tuple[NDArray[np.float64], Rotation]:
        """The targets in the workpiece frame: positions M×3 (mm) and rotations (the
        scene shows them there whatever frame the program is written in)."""
        T = self.T_frame_workpiece
        return (self.p - T[:3, 3]) @ T[:3, :3], \
            Rotation.from_matrix(T[:3, :3]).inv() * self.R

    @property
    def approach_R(self) -> Rotation:
        return self.R[0]

    @property
    def retract_R(self) -> Rotation:
        return self.R[len(self) - 1]

    @property
    def length_mm(self) -> float:
        return float(np.linalg.norm(np.diff(self.p, axis=0), axis=1).sum())

    def summary(self, speed_mm_s: float, reorient_speed_deg_s: float) -> dict[str, float]:
        """Targets, exact stops, blends, corner turns, weld length (mm) and the duration
        at the weld speed plus the corner turns at the reorientation speed (s)."""
        turns = [float(np.degrees((self.R[k - 1].inv() * self.R[k]).magnitude()))
                 for k in np.flatnonzero(self.reorient)]
        return {"targets": len(self), "exact_stops": int(self.stop.sum()),
                "blends": int((self.blend_mm > 0).sum()), "corner_turns": len(turns),
                "length_mm": round(self.length_mm, 3),
                "duration_s": round(self.length_mm / speed_mm_s
                                    + sum(turns) / reorient_speed_deg_s, 2)}


def summary_sentence(s: Mapping[str, float]) -> str:
    """``MotionPlan.summary``'s counts as the one sentence every entry point shows."""
    return (f"{int(s['targets'])} targets, {int(s['exact_stops'])} exact stops, "
            f"{int(s['blends'])} blends, {int(s['corner_turns'])} corner turns")


def _dot(a: NDArray, b: NDArray) -> float:
    """a·b of two 3-vectors without BLAS: BLAS calls release and retake the GIL so often
    that the server's event loop thread starves while an export plans (measured: 1 s)."""
    return float(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


# -- interpolation between two targets (numpy quaternions, scalar first) ---------------
def _qmul(a: NDArray, b: NDArray) -> NDArray[np.float64]:
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _qconj(q: NDArray) -> NDArray[np.float64]:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _qexp(v: NDArray) -> NDArray[np.float64]:
    """Quaternions of rotation vectors (…×3, rad)."""
    th = np.linalg.norm(v, axis=-1, keepdims=True)
    k = np.where(th > 1e-15, np.sin(th / 2) / np.where(th > 1e-15, th, 1.0), 0.5)
    return np.concatenate([np.cos(th / 2), v * k], axis=-1)


def _qlog(q: NDArray) -> NDArray[np.float64]:
    """Rotation vectors (…×3, rad, the short way) of quaternions."""
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    th = 2.0 * np.arctan2(s, q[..., :1])
    return v * np.where(s > 1e-15, th / np.where(s > 1e-15, s, 1.0), 2.0)


def _qangle_deg(q: NDArray) -> NDArray[np.float64]:
    """Rotation angles (degrees) of quaternions."""
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1),
                                       np.abs(q[..., 0])))


def _zaxis(q: NDArray) -> NDArray[np.float64]:
    """The tool z axis (third column of the rotation) of quaternions."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], -1)


def interpolate(qa: NDArray, qb: NDArray, u: NDArray, model: Interpolation = "slerp"
                ) -> NDArray[np.float64]:
    """K×4 quaternions from qa to qb (4, scalar first) at the fractions u (K) by the
    controller's model (``"slerp"`` or ``"swivel"``, see the module)."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)[:, None]
    if model != "swivel":
        return _qmul(qa, _qexp(u * _qlog(_qmul(_qconj(qa), qb))))
    za, zb = _zaxis(qa), _zaxis(qb)
    axis = np.cross(za, zb)
    s = math.hypot(*axis)
    swing = axis / s * np.arctan2(s, _dot(za, zb)) if s > 1e-12 else np.zeros(3)
    twist = _qlog(_qmul(_qconj(_qmul(_qexp(swing), qa)), qb))
    return _qmul(_qmul(_qexp(u * swing), qa), _qexp(u * twist))


def interpolate_pairs(qa: NDArray, qb: NDArray, u: NDArray, model: Interpolation = "slerp"
                      ) -> NDArray[np.float64]:
    """:func:`interpolate` of K pairs at once: K×4 quaternions from ``qa[k]`` to
    ``qb[k]`` (K×4 each) at the fractions ``u[k]`` (K)."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)[:, None]
    qa, qb = np.asarray(qa, float), np.asarray(qb, float)
    if model != "swivel":
        return _qmul(qa, _qexp(u * _qlog(_qmul(_qconj(qa), qb))))
    za, zb = _zaxis(qa), _zaxis(qb)
    axis = np.cross(za, zb)
    s = np.linalg.norm(axis, axis=1, keepdims=True)
    ang = np.arctan2(s, np.einsum("ki,ki->k", za, zb)[:, None])
    swing = np.where(s > 1e-12, axis / np.where(s > 1e-12, s, 1.0) * ang, 0.0)
    twist = _qlog(_qmul(_qconj(_qmul(_qexp(swing), qa)), qb))
    return _qmul(_qmul(_qexp(u * swing), qa), _qexp(u * twist))


def _ori_error_deg(model: Interpolation, qa: NDArray, qb: NDArray, ab_a: NDArray,
                   ab_b: NDArray, u: NDArray, q_true: NDArray, ab_true: NDArray
                   ) -> NDArray[np.float64]:
    if model == "position":
        return np.zeros(len(u))
    if model == "axes":  # the rotary axes move linearly: compare the tool axes
        ab = ab_a + np.clip(u, 0, 1)[:, None] * (ab_b - ab_a)
        v, v0 = axis_from_angles(ab), axis_from_angles(ab_true)
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", v, v0), -1.0, 1.0)))
    return _qangle_deg(_qmul(_qconj(interpolate(qa, qb, u, model)), q_true))


class _Leg:
    """One leg of the seam between stops: its points, rotations and rotary axes."""

    def __init__(self, p: NDArray, q: NDArray, ab: NDArray, model: Interpolation) -> None:
        self.p, self.q, self.ab, self.model = p, q, ab, model

    def fits(self, a: int, b: int, tol_mm: float, tol_deg: float) -> bool:
        """Does the move a → b pass within the tolerances of every point between?"""
        if b - a < 2:
            return True
        pa, pb = self.p[a], self.p[b]
        mid = self.p[a + 1:b]
        ab = pb - pa
        L2 = _dot(ab, ab)
        u = np.clip(np.einsum("ij,j->i", mid - pa, ab) / L2, 0, 1) if L2 > 0 \
            else np.zeros(len(mid))
        if np.linalg.norm(mid - (pa + u[:, None] * ab), axis=1).max() > tol_mm:
            return False
        if L2 == 0:  # no travel: the orientation goes by the turn alone
            u = np.linspace(0, 1, b - a + 1)[1:-1]
        err = _ori_error_deg(self.model, self.q[a], self.q[b], self.ab[a], self.ab[b], u,
                             self.q[a + 1:b], self.ab[a + 1:b])
        return bool(err.max() <= tol_deg)

    def decimate(self, tol_mm: float, tol_deg: float) -> list[int]:
        """Greedy: from each kept point the farthest next point that fits (searched by
        doubling, then bisection: O(N log N) checks on long straight legs)."""
        n = len(self.p)
        if tol_mm <= 0:
            return list(range(n))
        keep, a = [0], 0
        while a < n - 1:
            if len(keep) % 64 == 0:
                _check_cancel()
            step, good = 1, a + 1
            while a + step * 2 <= n - 1 and self.fits(a, a + step * 2, tol_mm, tol_deg):
                step *= 2
                good = a + step
            lo, hi = good, min(a + step * 2, n - 1)  # good fits; search (good, hi]
            if hi > lo and self.fits(a, hi, tol_mm, tol_deg):
                lo = hi
            else:
                while hi - lo > 1:
                    m = (lo + hi) // 2
                    if self.fits(a, m, tol_mm, tol_deg):
                        lo = m
                    else:
                        hi = m
            keep.append(lo)
            a = lo
        return keep


def _blend_radius(p_prev: NDArray, p: NDArray, p_next: NDArray, q_prev: NDArray,
                  q: NDArray, q_next: NDArray, ab_prev: NDArray, ab: NDArray,
                  ab_next: NDArray, model: Interpolation, tol_mm: float, tol_deg: float
                  ) -> float:
    """The largest radius r ≤ 0.4·min(|p − p_prev|, |p_next − p|) for which any blend
    inside the triangle (p − r·u1, p, p + r·u2) stays within ``tol_mm`` of the two
    segments (the target's distance to the chord, r·sin(θ/2)) and the orientation
    blended from the zone's entry to its exit within ``tol_deg`` of the target's."""
    L1, L2 = math.hypot(*(p - p_prev)), math.hypot(*(p_next - p))
    r = 0.4 * min(L1, L2)
    if r <= 0:
        return 0.0
    u1, u2 = (p - p_prev) / L1, (p_next - p) / L2
    half = 0.5 * math.acos(min(1.0, max(-1.0, _dot(u1, u2))))  # θ/2, θ the turn
    if np.sin(half) * r > tol_mm:
        r = tol_mm / np.sin(half)
    for _ in range(8):  # shrink until the orientation through the zone fits
        f1, f2 = 1.0 - r / L1, r / L2
        if model in ("slerp", "swivel"):
            q_entry = interpolate(q_prev, q, np.array([f1]), model)[0]
            q_exit = interpolate(q, q_next, np.array([f2]), model)[0]
            mid = interpolate(q_entry, q_exit, np.array([0.5]), model)
            err = float(_qangle_deg(_qmul(_qconj(mid), q))[0])
        elif model == "axes":
            e1 = ab_prev + f1 * (ab - ab_prev)
            e2 = ab + f2 * (ab_next - ab)
            v = axis_from_angles((e1 + e2) / 2)[0]
            err = math.degrees(math.acos(min(1.0, max(-1.0, _dot(v, axis_from_angles(ab)[0])))))
        else:
            err = 0.0
        if err <= tol_deg:
            return float(r)
        r *= 0.5 * tol_deg / err if err > 2 * tol_deg else 0.7
    return 0.0


def plan_motion(frames: TorchFrames, *, tolerance_mm: float = 0.05,
                orientation_tolerance_deg: float = 0.5, approach_mm: float = 20.0,
                interpolation: Interpolation = "slerp",
                T_frame_workpiece: NDArray | None = None) -> MotionPlan:
    """The targets of a program for the torch ``frames`` (see the module).

    Parameters
    ----------
    frames : TorchFrames
        The torch frames along the taught seam: ``p`` (N, 3) mm in the workpiece frame,
        the tool's rotations arriving at and leaving each point (tool into workpiece),
        ``corner`` (N,) bool.
    tolerance_mm : float
        How far the controller's motion between the kept targets may leave the seam, mm
        (0: every point kept).
    orientation_tolerance_deg : float
        … and how far its orientation may turn from it, degrees.
    approach_mm : float
        Approach and retract along the tool axis, mm.
    interpolation : {"slerp", "swivel", "axes", "position"}
        How the controller interpolates the orientation between two targets (see the
        module): slerp (ABB, FANUC, Yaskawa, URScript), swivel (KUKA's #VAR), the rotary
        axes linearly (a 5-axis gantry), none (a 3-axis gantry: position only).
    T_frame_workpiece : (4, 4) float, optional
        Expresses the plan in another frame (a gantry's machine frame, where its rotary
        axes are defined), mm; default: the workpiece frame.

    Returns
    -------
    MotionPlan
        The kept targets (positions mm, orientations) with their exact stops and blend
        zones, in the frame asked for.
    """
    T = np.eye(4) if T_frame_workpiece is None else np.asarray(T_frame_workpiece, float)
    R_T = Rotation.from_matrix(T[:3, :3])
    p = frames.p @ T[:3, :3].T + T[:3, 3]
    R_in, R_out = R_T * frames.R_in, R_T * frames.R_out
    n = len(p)

    def axes(R: Rotation) -> NDArray[np.float64]:
        return tool_angles(R.as_matrix()[:, :, 2]) if interpolation == "axes" \
            else np.zeros((len(R), 2))

    ab_in, ab_out = axes(R_in), axes(R_out)
    q_in, q_out = R_in.as_quat(scalar_first=True), R_out.as_quat(scalar_first=True)
    stops = sorted({0, n - 1, *np.flatnonzero(frames.corner).tolist()})
    tol_mm, tol_deg = tolerance_mm / 2, orientation_tolerance_deg / 2
    blend_mm = tol_mm if tolerance_mm > 0 else DEFAULT_TOLERANCE_MM / 2
    idx: list[int] = []
    quats: list[NDArray] = []
    ab_list: list[NDArray] = []
    stop: list[bool] = []
    reorient: list[bool] = []
    for leg, (a, b) in enumerate(itertools.pairwise(stops)):
        # within a leg: depart from a with R_out, arrive at b with R_in
        q_leg = np.vstack([q_out[a], q_in[a + 1:b], q_in[b]])
        ab_leg = np.vstack([ab_out[a], ab_in[a + 1:b], ab_in[b]])
        kept = _Leg(p[a:b + 1], q_leg, _unwrap(ab_leg), interpolation).decimate(tol_mm,
                                                                               tol_deg)
        for j, k in enumerate(kept):
            if leg > 0 and j == 0:  # the corner: arrived with the last leg, turn here
                turn = _qangle_deg(_qmul(_qconj(q_in[a]), q_out[a])) > 1e-7
                if not turn:
                    continue
                reorient.append(True)
            else:
                reorient.append(False)
            idx.append(a + k)
            quats.append(q_leg[k])
            ab_list.append(ab_leg[k])
            stop.append(j == 0 or j == len(kept) - 1)
    Q = np.array(quats)
    R = Rotation.from_quat(Q, scalar_first=True)
    P = p[np.array(idx)]
    ab_all = _unwrap(np.array(ab_list))
    blend = np.zeros(len(P))
    for k in range(1, len(P) - 1):
        if k % 256 == 0:
            _check_cancel()
        if stop[k] or reorient[k] or reorient[k + 1]:
            continue
        blend[k] = _blend_radius(P[k - 1], P[k], P[k + 1], Q[k - 1], Q[k], Q[k + 1],
                                 ab_all[k - 1], ab_all[k], ab_all[k + 1], interpolation,
                                 blend_mm, tol_deg)
    blend = _ladder(blend)
    stop_arr = np.array(stop, bool) | (blend <= 0)
    z_first, z_last = R[0].as_matrix()[:, 2], R[len(R) - 1].as_matrix()[:, 2]
    return MotionPlan(
        p=P, R=R, index=np.array(idx, np.intp), stop=stop_arr, blend_mm=blend,
        reorient=np.array(reorient, bool), approach_p=P[0] - approach_mm * z_first,
        retract_p=P[-1] - approach_mm * z_last, approach_mm=approach_mm,
        tolerance_mm=tolerance_mm, orientation_tolerance_deg=orientation_tolerance_deg,
        interpolation=interpolation, ab_deg=ab_all if interpolation == "axes" else None,
        T_frame_workpiece=T)


#: blend radii are rounded down onto this ladder (mm), so that programs declare few zones
BLEND_LADDER_MM = np.array([0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0,
                            1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0])


def _ladder(r: NDArray) -> NDArray[np.float64]:
    k = np.searchsorted(BLEND_LADDER_MM, r + 1e-12, side="right") - 1
    return np.where(k >= 0, BLEND_LADDER_MM[np.clip(k, 0, None)], 0.0)


def _unwrap(ab_deg: NDArray) -> NDArray[np.float64]:
    return np.degrees(np.unwrap(np.radians(ab_deg), axis=0))
