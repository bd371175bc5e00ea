"""Can the robot run the program? The controller's motion (:mod:`core.robots.sampling`)
through joint space, with what stops a robot at the cell.

Each sample's torch pose goes to the flange in the robot base (``T_base_workpiece`` ·
pose · ``T_flange_tcp``⁻¹), and the arm follows it the way a controller does: from a
joint solution at the approach, at every sample the solution nearest the last one (all
analytic solutions for a UR, the numeric solver seeded with the last for the others).
Every starting branch is followed and the one with the fewest problems is reported. Per
sample (flags):

- ``unreachable``: no joint solution;
- ``joint_limit``: a joint closer than the margin to its limit (or past it);
- ``singular``: the wrist axes 4 and 6 within the margin of parallel (wrist), the elbow
  within it of stretched, the wrist point within the shoulder margin of the plane where
  axis 1's two solutions meet (shoulder) — each distance reported;
- ``configuration_change``: the arm's flags (shoulder front/back, elbow up/down, wrist
  side of axis 5) differ from the sample before (the arm passes a singularity, or the
  nearest solution is another branch);
- ``joint_speed``: a joint faster than its maximum at the programmed Cartesian speed.

A verdict per target (the move that arrives at it) and per stretch (runs of one flag,
from–to mm along the seam), the worst margin of each kind, the cycle time (a trapezoid
per stretch between exact stops at the cell's Cartesian acceleration, slowed where a
joint saturates), and the configurations of the targets for the controllers that take
them (:mod:`core.export.configuration`). :mod:`core.robots.suggest` searches a placement
that removes what a placement can remove.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.export.cell import CellSetup, RobotSetup
from core.export.configuration import ArmConfiguration, ProgramConfigurations
from core.export.motion import MotionPlan
from core.robots.kinematics import URArm
from core.robots.models import RobotModel
from core.robots.sampling import SEAM, TURN, MotionSamples, sample_motion

FLAGS = ("unreachable", "joint_limit", "singular", "configuration_change", "joint_speed")
UNREACHABLE, JOINT_LIMIT, SINGULAR, CONFIG_CHANGE, JOINT_SPEED = (1 << i for i in range(5))


def flag_names(bits: int) -> tuple[str, ...]:
    return tuple(name for i, name in enumerate(FLAGS) if bits & (1 << i))


@dataclass(frozen=True)
class Margins:
    """The worst of each kind over the motion: the closest any joint came to its limit
    (``joint_limit_deg``, negative past it; ``joint_limit_joint`` 1–6), the wrist, elbow
    and shoulder distances to their singularities (deg, deg, mm), the largest joint speed
    as a fraction of its maximum (``joint_speed_ratio``, > 1 flagged; joint 1–6), the
    samples out of reach and the configuration changes."""

    joint_limit_deg: float
    joint_limit_joint: int
    wrist_deg: float
    elbow_deg: float
    shoulder_mm: float
    joint_speed_ratio: float
    joint_speed_joint: int
    unreachable_samples: int
    configuration_changes: int


@dataclass(frozen=True)
class TargetVerdict:
    """Target ``index`` of the plan: its joint solution (6, degrees; None out of reach)
    and the flags of the move arriving at it (the first target: the approach's)."""

    index: int
    joints_deg: tuple[float, ...] | None
    flags: tuple[str, ...]


@dataclass(frozen=True)
class Stretch:
    """A run of samples with ``flag``: from–to mm along the seam, the targets of the moves
    it spans, and its worst value (``worst`` in ``unit``)."""

    flag: str
    from_mm: float
    to_mm: float
    first_target: int
    last_target: int
    worst: float
    unit: str


@dataclass(frozen=True)
class Suggestion:
    """Turn the work object by ``rotation_deg`` about the vertical (base z) through the
    seam's middle: ``T_base_workpiece`` (4×4, mm) is the new placement; ``removes``: the
    flags it clears, ``flags_left`` the ones still there, with its ``margins``."""

    rotation_deg: float
    T_base_workpiece: NDArray[np.float64]
    removes: tuple[str, ...]
    flags_left: tuple[str, ...]
    margins: Margins


@dataclass(frozen=True)
class ProgramCheck:
    """The check of one program on one robot (see the module). ``samples``: the motion;
    ``q_deg`` N×6 (NaN out of reach) and ``sample_flags`` N (bits of :data:`FLAGS`)
    along it, with ``wrist_deg``/``elbow_deg``/``shoulder_mm`` N; ``targets`` per plan
    target; ``approach_deg``/``retract_deg`` the joints there."""

    robot: str
    title: str
    samples: MotionSamples
    q_deg: NDArray[np.float64]
    sample_flags: NDArray[np.int64]
    wrist_deg: NDArray[np.float64]
    elbow_deg: NDArray[np.float64]
    shoulder_mm: NDArray[np.float64]
    targets: tuple[TargetVerdict, ...]
    stretches: tuple[Stretch, ...]
    margins: Margins
    cycle_time_s: float
    weld_time_s: float
    configurations: ProgramConfigurations | None
    suggestion: Suggestion | None = None
    #: the motion plan checked (its targets ``plan.p`` in the workpiece frame)
    plan: MotionPlan | None = None

    @property
    def ok(self) -> bool:
        return not self.sample_flags.any()

    @property
    def flags(self) -> tuple[str, ...]:
        return flag_names(int(np.bitwise_or.reduce(self.sample_flags)) if len(
            self.sample_flags) else 0)


# -- geometry of joint positions (vectorized over N) ---------------------------------------
def _dot(u: NDArray, v: NDArray) -> NDArray[np.float64]:
    return np.einsum("ni,ni->n", u, v)


def _closest_on_b(pa: NDArray, da: NDArray, pb: NDArray, db: NDArray) -> NDArray:
    """The points of lines b (pb + t·db) closest to lines a (pa + s·da), N×3 each."""
    w = pa - pb
    a, b, c = _dot(da, da), _dot(da, db), _dot(db, db)
    d, e = _dot(da, w), _dot(db, w)
    den = a * c - b * b
    t = np.where(den > 1e-12, (a * e - b * d) / np.where(den > 1e-12, den, 1.0), 0.0)
    return pb + t[:, None] * db


@dataclass(frozen=True)
class _Poses:
    """The arm's flags and singularity distances at N joint positions (NaN / False where
    out of reach): ``front`` (the wrist point in front of axis 1), the signed elbow angle
    from stretched and wrist angle from axes 4 ∥ 6 (deg), the shoulder distance (mm)."""

    front: NDArray[np.bool_]
    elbow_signed_deg: NDArray[np.float64]
    wrist_signed_deg: NDArray[np.float64]
    shoulder_mm: NDArray[np.float64]

    def key(self) -> NDArray[np.int64]:
        """The configuration as one number per position (shoulder, elbow, wrist sides)."""
        return (self.front.astype(np.int64) + 2 * (self.elbow_signed_deg > 0)
                + 4 * (self.wrist_signed_deg > 0))


def _poses(model: RobotModel, Q: NDArray) -> _Poses:
    """The geometry of the joint positions ``Q`` (N×6, rad; NaN rows out of reach)."""
    Q = np.atleast_2d(Q)
    ok = np.all(np.isfinite(Q), axis=1)
    ax = model.arm.joint_axes(np.where(ok[:, None], Q, 0.0))
    o, a = ax.origins_mm, ax.axes
    W = _closest_on_b(o[:, 3], a[:, 3], o[:, 4], a[:, 4])  # where axes 4 and 5 meet
    S = _closest_on_b(o[:, 5], a[:, 5], o[:, 4], a[:, 4])  # where axes 5 and 6 meet
    x1 = np.einsum("nij,ni->nj", ax.R_base_link1, S - o[:, 0])[:, 0]
    n = a[:, 1] / np.linalg.norm(a[:, 1], axis=1, keepdims=True)

    def flat(v: NDArray) -> NDArray:
        return v - _dot(v, n)[:, None] * n

    v1, v2 = flat(o[:, 2] - o[:, 1]), flat(W - o[:, 2])
    elbow = np.degrees(np.arctan2(_dot(np.cross(v1, v2), n), _dot(v1, v2)))
    c = np.cross(a[:, 3], a[:, 5])
    wrist = np.degrees(np.arcsin(np.clip(np.linalg.norm(c, axis=1), 0.0, 1.0)))
    wrist = np.where(_dot(c, a[:, 4]) < 0, -wrist, wrist)  # the side of axis 5's zero
    nan = np.where(ok, 1.0, np.nan)
    return _Poses(front=ok & (x1 > 0), elbow_signed_deg=elbow * nan,
                  wrist_signed_deg=wrist * nan, shoulder_mm=np.abs(x1) * nan)


# -- following the motion -----------------------------------------------------------------
def _nearest(q_prev: NDArray, sols: list[NDArray], lo: NDArray, hi: NDArray
             ) -> NDArray | None:
    """The solution nearest ``q_prev`` (rad; the largest joint move), each joint shifted
    by whole turns to the value nearest its last one, and back inside its range by a
    whole turn where that is enough."""
    if not sols:
        return None
    Q = np.asarray(sols)
    Q = Q + 2 * np.pi * np.round((q_prev - Q) / (2 * np.pi))
    Q = np.where((Q > hi) & (Q - 2 * np.pi >= lo), Q - 2 * np.pi, Q)
    Q = np.where((Q < lo) & (Q + 2 * np.pi <= hi), Q + 2 * np.pi, Q)
    return Q[int(np.argmin(np.abs(Q - q_prev).max(axis=1)))]


def _start(q: NDArray, lo: NDArray, hi: NDArray) -> NDArray:
    """A starting solution with each joint at the whole turn nearest its range's middle."""
    mid = (lo + hi) / 2
    return q + 2 * np.pi * np.round((mid - q) / (2 * np.pi))


@dataclass
class _Run:
    q: NDArray  # N×6 rad (NaN out of reach)
    flags: NDArray
    poses: _Poses
    score: tuple = ()


def _follow(model: RobotModel, T: NDArray, start: NDArray,
            solutions: Callable[[int, NDArray | None], list[NDArray]]) -> NDArray:
    lo, hi = np.radians(model.limits_deg[:, 0]), np.radians(model.limits_deg[:, 1])
    n = len(T)
    q = np.full((n, 6), np.nan)
    prev = start
    for i in range(n):
        sols = solutions(i, prev)
        if not sols and not model.arm.analytic:
            sols = solutions(i, None)  # lost: every seed
        nxt = _nearest(prev, sols, lo, hi) if sols else None
        if nxt is not None:
            q[i] = prev = nxt
    return q


def _follow_all(model: RobotModel, starts: NDArray, table: list[list[NDArray]]) -> NDArray:
    """:func:`_follow` of B starting solutions (B×6, rad) at once through the analytic
    ``table`` (every solution of each sample): N×B×6 (NaN out of reach)."""
    lo, hi = np.radians(model.limits_deg[:, 0]), np.radians(model.limits_deg[:, 1])
    n, b = len(table), len(starts)
    q = np.full((n, b, 6), np.nan)
    prev = np.array(starts, float)
    for i, sols in enumerate(table):
        if not sols:
            continue
        S = np.asarray(sols)[None]  # 1×K×6 against B×1×6
        Q = S + 2 * np.pi * np.round((prev[:, None] - S) / (2 * np.pi))
        Q = np.where((Q > hi) & (Q - 2 * np.pi >= lo), Q - 2 * np.pi, Q)
        Q = np.where((Q < lo) & (Q + 2 * np.pi <= hi), Q + 2 * np.pi, Q)
        pick = np.argmin(np.abs(Q - prev[:, None]).max(axis=2), axis=1)
        prev = Q[np.arange(b), pick]
        q[i] = prev
    return q


def _evaluate(model: RobotModel, cell: CellSetup, samples: MotionSamples, q: NDArray,
              home: _Poses) -> _Run:
    setup = cell.robot
    n = len(q)
    flags = np.zeros(n, np.int64)
    qd = np.degrees(q)
    reach = np.all(np.isfinite(q), axis=1)
    flags[~reach] |= UNREACHABLE
    room = _room(qd, model)
    flags[reach & (room.min(axis=1) < setup.limit_margin_deg)] |= JOINT_LIMIT
    p = _poses(model, q)
    with np.errstate(invalid="ignore"):
        singular = reach & ((np.abs(p.wrist_signed_deg) < setup.singularity_margin_deg)
                            | (np.abs(p.elbow_signed_deg) < setup.singularity_margin_deg)
                            | (p.shoulder_mm < setup.shoulder_margin_mm))
    flags[singular] |= SINGULAR
    key = p.key()
    seen = np.flatnonzero(reach)
    changed = seen[1:][key[seen[1:]] != key[seen[:-1]]]  # against the last reached sample
    flags[changed] |= CONFIG_CHANGE
    ratio = _speed_ratio(qd, samples, model).max(axis=1)
    flags[ratio > 1.0] |= JOINT_SPEED
    run = _Run(q, flags, p)
    counts = [int(np.count_nonzero(flags & b)) for b in
              (UNREACHABLE, CONFIG_CHANGE, JOINT_LIMIT, SINGULAR, JOINT_SPEED)]
    # then the branch like the model's home (shoulder and elbow), then the widest margin
    unlike = 0
    if len(seen):
        i = seen[0]
        unlike = int(p.front[i] != home.front[0]) + int(
            (p.elbow_signed_deg[i] > 0) != (home.elbow_signed_deg[0] > 0))
    worst = float(min(np.nanmin(np.abs(p.wrist_signed_deg[seen])),
                      np.nanmin(np.abs(p.elbow_signed_deg[seen])), room.min())) \
        if len(seen) else 0.0
    run.score = (*counts, unlike, -worst)
    return run


def _flange_poses(samples: MotionSamples, cell: CellSetup) -> NDArray[np.float64]:
    n = len(samples)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = samples.R.as_matrix()
    T[:, :3, 3] = samples.p
    return cell.T_base_workpiece @ T @ np.linalg.inv(cell.T_flange_tcp)


def check_plan(plan: MotionPlan, model: RobotModel, *, cell: CellSetup, speed_mm_s: float,
               step_mm: float = 1.0, step_deg: float = 1.0) -> ProgramCheck:
    """Can ``model`` run ``plan`` in ``cell`` at the weld speed (see the module)?

    Parameters
    ----------
    plan : MotionPlan
        The program's motion in the workpiece frame (mm).
    model : RobotModel
        The robot: kinematics, joint limits (rad) and speeds (rad/s).
    cell : CellSetup
        Where the work object and the tool are (``T_base_workpiece``, ``T_flange_tcp``,
        4×4 mm) and the robot's margins.
    speed_mm_s : float
        The weld speed, mm/s.
    step_mm : float
        The motion is sampled at least every this many mm …
    step_deg : float
        … and degrees of reorientation.

    Returns
    -------
    ProgramCheck
        Per target its joint solution (rad) and flags (unreachable, joint_limit,
        singular, configuration_change, joint_speed), the flagged stretches by arc
        length (mm), the worst margin of each kind, the cycle time (s).
    """
    samples = sample_motion(plan, speed_mm_s=speed_mm_s,
                            approach_speed_mm_s=cell.approach_speed_mm_s,
                            reorient_speed_deg_s=cell.reorient_speed_deg_s,
                            step_mm=step_mm, step_deg=step_deg)
    T = _flange_poses(samples, cell)
    lo, hi = np.radians(model.limits_deg[:, 0]), np.radians(model.limits_deg[:, 1])
    home = _poses(model, np.radians(model.home_deg)[None])
    arm = model.arm
    if isinstance(arm, URArm):  # every branch of every sample, checked in one batch
        table = arm.solve_many(T)

        def solutions(i: int, seed: NDArray | None) -> list[NDArray]:
            return table[i]
    else:  # seeded; the solver's residual while tracking, one check at the end
        def solutions(i: int, seed: NDArray | None) -> list[NDArray]:
            return arm.solve(T[i], seed, verify=False)  # type: ignore[call-arg]

    first = next((i for i in range(len(T)) if solutions(i, None)), None)
    runs: list[_Run] = []
    if first is not None and isinstance(arm, URArm):
        starts = np.array([_start(q0, lo, hi) for q0 in table[first]])
        tracked = _follow_all(model, starts, table)
        runs = [_evaluate(model, cell, samples, tracked[:, j], home) for j in range(len(starts))]
    elif first is not None:
        for q0 in solutions(first, None):
            q = _follow(model, T, _start(q0, lo, hi), solutions)
            q[~arm.reproduces(q, T)] = np.nan
            runs.append(_evaluate(model, cell, samples, q, home))
    if not runs:
        runs.append(_evaluate(model, cell, samples, np.full((len(T), 6), np.nan), home))
    best = min(runs, key=lambda r: r.score)
    return _report(plan, model, cell, samples, best, home)


def _target_solutions(plan: MotionPlan, model: RobotModel, cell: CellSetup,
                      samples: MotionSamples, run: _Run) -> NDArray[np.float64]:
    """The joints at the exact targets (a blend passes beside them; M×6 rad, NaN out of
    reach): the solution nearest the motion's sample closest to each."""
    M = len(plan)
    lo, hi = np.radians(model.limits_deg[:, 0]), np.radians(model.limits_deg[:, 1])
    T_targets = _flange_poses(MotionSamples(
        p=plan.p, R=plan.R, target=np.arange(M), kind=np.full(M, SEAM),
        s_mm=np.zeros(M), dt_s=np.zeros(M)), cell)
    seeds = np.full((M, 6), np.nan)
    for k in range(M):
        if k == 0:  # the approach ends on the first target
            idx = np.flatnonzero(samples.target == -1)[-1:]
        else:
            idx = np.flatnonzero(samples.target == k)
            idx = idx[np.argmin(np.linalg.norm(samples.p[idx] - plan.p[k], axis=1))][None] \
                if len(idx) else idx
        if len(idx):
            seeds[k] = run.q[idx[0]]
    arm = model.arm
    table = arm.solve_many(T_targets) if isinstance(arm, URArm) else None
    out = np.full((M, 6), np.nan)
    for k in np.flatnonzero(np.all(np.isfinite(seeds), axis=1)).tolist():
        sols = table[k] if table is not None else arm.solve(T_targets[k], seeds[k])
        q = _nearest(seeds[k], sols, lo, hi)
        if q is not None:
            out[k] = q
    return out


def _report(plan: MotionPlan, model: RobotModel, cell: CellSetup, samples: MotionSamples,
            run: _Run, home: _Poses) -> ProgramCheck:
    n = len(samples)
    q_deg = np.degrees(run.q)
    wrist, elbow = np.abs(run.poses.wrist_signed_deg), np.abs(run.poses.elbow_signed_deg)
    shoulder = run.poses.shoulder_mm
    M = len(plan)
    room, ratio = _room(q_deg, model), _speed_ratio(q_deg, samples, model)
    q_targets = _target_solutions(plan, model, cell, samples, run)
    ends = np.vstack([q_targets, run.q[[0, n - 1]]])
    configs = _configurations(model, ends, home)
    verdicts = []
    for k in range(M):
        bits = int(np.bitwise_or.reduce(run.flags[samples.target == (k if k else -1)]))
        q = q_targets[k]
        if not np.all(np.isfinite(q)):
            bits |= UNREACHABLE
        verdicts.append(TargetVerdict(k, tuple(np.round(np.degrees(q), 6).tolist())
                                      if configs[k] is not None else None, flag_names(bits)))
    configurations = None
    if all(c is not None for c in configs):
        configurations = ProgramConfigurations(
            robot=model.key, approach=configs[M], targets=tuple(configs[:M]),  # type: ignore
            retract=configs[M + 1])  # type: ignore[arg-type]
    return ProgramCheck(
        robot=model.key, title=model.title, samples=samples, q_deg=q_deg,
        sample_flags=run.flags, wrist_deg=wrist, elbow_deg=elbow, shoulder_mm=shoulder,
        targets=tuple(verdicts), stretches=_stretches(
            samples, run.flags, wrist, elbow, shoulder, room, ratio, cell.robot, M),
        margins=_margins(run.flags, room, ratio, wrist, elbow, shoulder),
        cycle_time_s=_cycle_time(plan, samples, ratio, cell),
        weld_time_s=float(samples.dt_s[(samples.kind == SEAM) | (samples.kind == TURN)].sum()),
        configurations=configurations, plan=plan)


def _configurations(model: RobotModel, Q: NDArray, home: _Poses
                    ) -> list[ArmConfiguration | None]:
    """The controller's flags of the joint positions ``Q`` (N×6 rad; None where NaN):
    "front" geometric (x of the wrist point in axis 1's frame, as ABB and KUKA define
    it), "up" the elbow's side at the model's home."""
    p = _poses(model, Q)
    up = (p.elbow_signed_deg > 0) == (home.elbow_signed_deg[0] > 0)
    return [ArmConfiguration(joints_deg=tuple(np.degrees(q).tolist()),
                             front=bool(p.front[i]), up=bool(up[i]))
            if np.all(np.isfinite(q)) else None for i, q in enumerate(Q)]


def _room(q_deg: NDArray, model: RobotModel) -> NDArray[np.float64]:
    """Each joint's distance to its nearer limit (N×6, degrees; negative past it, inf
    out of reach)."""
    lim = model.limits_deg
    room = np.minimum(q_deg - lim[:, 0], lim[:, 1] - q_deg)
    return np.where(np.isfinite(room), room, np.inf)


def _speed_ratio(q_deg: NDArray, samples: MotionSamples, model: RobotModel) -> NDArray:
    """Each joint's speed from the sample before as a fraction of its maximum (N×6)."""
    dt = samples.dt_s[1:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(dt > 0, np.abs(np.diff(q_deg, axis=0)) / np.maximum(dt, 1e-12)
                     / model.speeds_deg_s, 0.0)
    return np.vstack([np.zeros((1, 6)), np.nan_to_num(r, nan=0.0)])


def _margins(flags: NDArray, room: NDArray, ratio: NDArray, wrist: NDArray, elbow: NDArray,
             shoulder: NDArray) -> Margins:
    """The worst of each kind (``room``: :func:`_room`, ``ratio``: :func:`_speed_ratio`)."""
    j_lim = np.unravel_index(int(np.argmin(room)), room.shape)[1] if np.isfinite(
        room).any() else 0
    j_speed = np.unravel_index(int(np.argmax(ratio)), ratio.shape)[1]

    def low(a: NDArray) -> float:
        return float(np.nanmin(a)) if np.isfinite(a).any() else math.nan

    return Margins(joint_limit_deg=float(room.min()) if np.isfinite(room).any() else math.nan,
                   joint_limit_joint=int(j_lim) + 1, wrist_deg=low(wrist),
                   elbow_deg=low(elbow), shoulder_mm=low(shoulder),
                   joint_speed_ratio=float(ratio.max()), joint_speed_joint=int(j_speed) + 1,
                   unreachable_samples=int(np.count_nonzero(flags & UNREACHABLE)),
                   configuration_changes=int(np.count_nonzero(flags & CONFIG_CHANGE)))


def _stretches(samples: MotionSamples, flags: NDArray, wrist: NDArray, elbow: NDArray,
               shoulder: NDArray, room_joints: NDArray, ratio_joints: NDArray,
               setup: RobotSetup, targets: int) -> tuple[Stretch, ...]:
    ratio, room = ratio_joints.max(axis=1), room_joints.min(axis=1)
    # a singular stretch's worst: the distance closest to its margin, in its own unit
    deg, mm = max(setup.singularity_margin_deg, 1e-9), max(setup.shoulder_margin_mm, 1e-9)
    kinds = np.vstack([wrist / deg, elbow / deg, shoulder / mm])
    kinds = np.where(np.isfinite(kinds), kinds, np.inf)
    which = np.argmin(kinds, axis=0)
    dist = np.choose(which, [wrist, elbow, shoulder])
    worst: dict[int, tuple[NDArray, str, Callable]] = {
        UNREACHABLE: (np.ones(len(flags)), "samples", np.sum),
        JOINT_LIMIT: (room, "deg", np.min), SINGULAR: (dist, "", np.nanmin),
        CONFIG_CHANGE: (np.ones(len(flags)), "changes", np.sum),
        JOINT_SPEED: (ratio, "x max", np.max)}
    out = []
    for bit, (values, unit, reduce) in worst.items():
        on = (flags & bit) != 0
        if not on.any():
            continue
        edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if bit == SINGULAR:
                i = a + int(np.argmin(np.min(kinds[:, a:b], axis=0)))
                unit = ("deg (wrist)", "deg (elbow)", "mm (shoulder)")[int(which[i])]
            with np.errstate(all="ignore"):
                w = float(reduce(values[a:b])) if bit != SINGULAR else float(dist[i])
            out.append(Stretch(FLAGS[bit.bit_length() - 1], round(float(samples.s_mm[a]), 3),
                               round(float(samples.s_mm[b - 1]), 3),
                               int(np.clip(samples.target[a], 0, targets - 1)),
                               int(np.clip(samples.target[b - 1], 0, targets - 1)),
                               round(w, 4) if math.isfinite(w) else w, unit))
    return tuple(sorted(out, key=lambda s: (s.from_mm, s.flag)))


def _cycle_time(plan: MotionPlan, samples: MotionSamples, ratio_joints: NDArray,
                cell: CellSetup) -> float:
    """Trapezoids between exact stops at the programmed speeds and the cell's Cartesian
    acceleration, plus the time a saturated joint adds (s)."""
    a = cell.robot.acceleration_mm_s2
    ratio = ratio_joints.max(axis=1)
    dt = samples.dt_s
    slow = float((dt * np.maximum(ratio, 1.0) - dt).sum())
    stop_targets = set(np.flatnonzero(plan.stop).tolist())
    total = 0.0
    seg_len, seg_t = 0.0, 0.0
    step = np.r_[0.0, np.linalg.norm(np.diff(samples.p, axis=0), axis=1)]
    for i in range(1, len(samples)):
        seg_len += step[i]
        seg_t += dt[i]
        end = i == len(samples) - 1 or samples.kind[i + 1] != samples.kind[i] or (
            samples.target[i + 1] != samples.target[i] and samples.target[i] in stop_targets)
        if end:
            if seg_len > 0 and seg_t > 0:
                v = seg_len / seg_t
                total += seg_t + v / a if seg_len >= v * v / a else 2 * math.sqrt(seg_len / a)
            else:
                total += seg_t
            seg_len, seg_t = 0.0, 0.0
    return round(total + slow, 3)
