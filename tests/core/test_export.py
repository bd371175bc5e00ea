"""Robot program export, checked as the robot would run it.

Every format is read back by an independent parser (``export_readers``); the motion it
commands — the targets *and* the controller's interpolation between them (linear
position, slerp orientation or linear rotary axes, blends anywhere inside the corner they
round) — is sampled densely and compared with the analytic seam and with torch frames
built here from its analytic tangent and normal by the README's convention
(``R_tool = [x y z]·R_y(travel)·R_x(work)``, z = −n, x = t on the surface): within
0.05 mm and 0.5° everywhere the robot moves on the seam, exact stops and a turn on the
spot at sharp corners, blends never over 0.4× a neighbour distance, approach and retract
along the tool axis, the cell setup's tool and work object. Mutations (a flipped angle, a
dropped corner stop, an overlapping blend) must fail the same checks.
"""

from __future__ import annotations

import io
import itertools
import re
import zipfile
from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp

from core.export import (
    FORMATS,
    CellSetup,
    ExportError,
    ExportOptions,
    Tool,
    WorkObject,
    export_path,
)
from core.formats.pathfile import path_from_document
from tests.core import export_readers as rd

TOL_MM, TOL_DEG = 0.05, 0.5


# -- the seams: analytic positions, tangents and normals ------------------------------
@dataclass
class Seam:
    p: np.ndarray  # dense truth, K×3 (workpiece frame, mm)
    t: np.ndarray  # unit tangents K×3
    n: np.ndarray  # unit normals K×3
    doc: dict  # the taught path document (sampled)
    corner: np.ndarray | None = None  # the corner's position


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _document(p, n) -> dict:
    return {"format": "seamteach-path/1", "points": [
        {"p": list(map(float, a)), "n": list(map(float, b))} for a, b in zip(p, n,
                                                                             strict=True)]}


def _line(y, n_of_y, reverse=False):
    p = np.column_stack([np.zeros_like(y), y, np.zeros_like(y)])
    t = np.tile([0.0, -1.0 if reverse else 1.0, 0.0], (len(y), 1))
    return p, t, n_of_y(y)


def seam_down() -> Seam:  # torch straight down (W = 180°)
    up = lambda y: np.tile([0.0, 0.0, 1.0], (len(y), 1))  # noqa: E731
    p, t, n = _line(np.linspace(0, 30, 20001), up)
    ps, _, ns = _line(np.linspace(0, 30, 31), up)
    return Seam(p, t, n, _document(ps, ns))


def seam_reversed() -> Seam:  # travel towards −y
    up = lambda y: np.tile([0.0, 0.0, 1.0], (len(y), 1))  # noqa: E731
    p, t, n = _line(np.linspace(30, 0, 20001), up, reverse=True)
    ps, _, ns = _line(np.linspace(30, 0, 31), up, reverse=True)
    return Seam(p, t, n, _document(ps, ns))


def seam_tilted() -> Seam:  # a plate tilted 30° about the travel axis, seam gently curved
    R = Rotation.from_euler("y", 30, degrees=True)

    def at(y):
        p = R.apply(np.column_stack([0.5 * np.sin(y / 10), y, np.zeros_like(y)]))
        t = _unit(R.apply(np.column_stack([0.05 * np.cos(y / 10), np.ones_like(y),
                                           np.zeros_like(y)])))
        return p, t, np.tile(R.apply([0.0, 0.0, 1.0]), (len(y), 1))

    p, t, n = at(np.linspace(0, 40, 20001))
    ps, _, ns = at(np.linspace(0, 40, 41))
    return Seam(p, t, n, _document(ps, ns))


def seam_corner() -> Seam:  # L-shaped: 50 mm along +y, a sharp 90° corner, 50 mm along +x
    s = np.linspace(0, 50, 10001)
    leg1 = np.column_stack([np.zeros_like(s), s, np.zeros_like(s)])
    leg2 = np.column_stack([s, np.full_like(s, 50.0), np.zeros_like(s)])
    p = np.vstack([leg1, leg2])
    t = np.vstack([np.tile([0.0, 1, 0], (len(s), 1)), np.tile([1.0, 0, 0], (len(s), 1))])
    n = np.tile([0.0, 0, 1], (len(p), 1))
    k = np.arange(51.0)
    ps = np.vstack([np.column_stack([0 * k, k, 0 * k]),
                    np.column_stack([k[1:], np.full(50, 50.0), 0 * k[1:]])])
    return Seam(p, t, n, _document(ps, np.tile([0.0, 0, 1], (len(ps), 1))),
                corner=np.array([0.0, 50.0, 0.0]))


def seam_kinks() -> Seam:  # a polyline with two 25° kinks (the simulator's corner part)
    vertices = np.array([[0.0, 0, 0], [0, 40, 0], [30 * np.tan(np.radians(25)), 70, 0],
                         [30 * np.tan(np.radians(25)), 100, 0]])
    ps, ts = [], []
    for a, b in itertools.pairwise(vertices):
        u = np.linspace(0, 1, 8001)[:, None]
        ps.append(a + u * (b - a))
        ts.append(np.tile(_unit(b - a), (len(u), 1)))
    taught = [vertices[0]]
    for a, b in itertools.pairwise(vertices):
        k = max(1, round(np.linalg.norm(b - a)))
        taught += [a + (b - a) * j / k for j in range(1, k + 1)]
    p = np.vstack(ps)
    return Seam(p, np.vstack(ts), np.tile([0.0, 0, 1], (len(p), 1)),
                _document(np.array(taught), np.tile([0.0, 0, 1], (len(taught), 1))),
                corner=vertices[1])


def seam_helix() -> Seam:  # 1000 points on a cylinder of radius 20, 10 mm per turn
    r, h = 20.0, 10.0 / (2 * np.pi)

    def at(u):
        p = np.column_stack([r * np.cos(u), r * np.sin(u), h * u])
        t = _unit(np.column_stack([-r * np.sin(u), r * np.cos(u), np.full_like(u, h)]))
        return p, t, np.column_stack([np.cos(u), np.sin(u), np.zeros_like(u)])

    p, t, n = at(np.linspace(0, 4 * np.pi, 60001))
    ps, _, ns = at(np.linspace(0, 4 * np.pi, 1000))
    return Seam(p, t, n, _document(ps, ns))


def seam_twist() -> Seam:  # a straight seam on a plate whose normal twists ±5° about it
    def normal(y):
        return Rotation.from_euler("y", 5 * np.sin(2 * np.pi * y / 50)[:, None],
                                   degrees=True).apply([0.0, 0.0, 1.0])

    p, t, n = _line(np.linspace(0, 100, 20001), normal)
    ps, _, ns = _line(np.linspace(0, 100, 101), normal)
    return Seam(p, t, n, _document(ps, ns))


SEAMS = {"down": seam_down, "reversed": seam_reversed, "tilted": seam_tilted,
         "corner": seam_corner, "kinks": seam_kinks, "helix": seam_helix,
         "twist": seam_twist}
_cache: dict[str, Seam] = {}


def seam(case: str) -> Seam:
    if case not in _cache:
        _cache[case] = SEAMS[case]()
    return _cache[case]


T_BASE_WORK = rd.make_T(Rotation.from_euler("zyx", [35, 5, -3], degrees=True),
                        [800.0, -150.0, 420.0])
T_TCP = rd.make_T(Rotation.from_euler("y", 20, degrees=True), [12.0, 0.0, 380.0])
CELL = CellSetup(tool=Tool(T_flange_tcp=T_TCP, mass_kg=4.2, number=3),
                 work_object=WorkObject(T_base_workpiece=T_BASE_WORK, number=2),
                 home_joints_deg=(0.0, -30.0, 60.0, 0.0, 60.0, 0.0))
OPTIONS = {"down": ExportOptions(name="down", travel_deg=0.0),
           "reversed": ExportOptions(name="reversed", work_deg=5.0, cell=CELL),
           "tilted": ExportOptions(name="tilted", work_deg=-8.0, travel_deg=12.0, cell=CELL),
           "corner": ExportOptions(name="corner", cell=CELL),
           "kinks": ExportOptions(name="kinks", work_deg=3.0, cell=CELL),
           "helix": ExportOptions(name="helix", work_deg=4.0, cell=CELL),
           "twist": ExportOptions(name="twist", cell=CELL)}


# -- the expected torch frames, built here -------------------------------------------
def expected_frames(t, n, work_deg, travel_deg, T_base_work) -> Rotation:
    """Tool into base: [x y z] of the seam (z = −n, x = t on the surface) times
    R_y(travel) times R_x(work)."""
    x = _unit(t - np.einsum("ij,ij->i", t, n)[:, None] * n)
    z = -n
    y = np.cross(z, x)
    M = np.stack([x, y, z], axis=2)
    c, s = np.cos(np.radians(travel_deg)), np.sin(np.radians(travel_deg))
    Ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    c, s = np.cos(np.radians(work_deg)), np.sin(np.radians(work_deg))
    Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return Rotation.from_matrix(T_base_work[:3, :3] @ M @ Ry @ Rx)


# -- the controller's motion, sampled -------------------------------------------------
@dataclass
class Samples:
    p: np.ndarray  # S×3 base frame
    R: Rotation | None
    axis: np.ndarray | None  # S×3 (5-axis)


def _slerp(Ra, Rb, u):
    return Slerp([0, 1], Rotation.concatenate([Ra, Rb]))(u)


def blend_radii(moves: list[rd.Move], blend_bound: float | None) -> list[float]:
    """The blend radius at each seam target: the program's, or — where the controller
    decides (FANUC CNT, Yaskawa PL) — the bound the program states, at most 0.4× the
    neighbour distances."""
    p = np.array([m.p for m in moves])
    n = len(p)
    L = np.linalg.norm(np.diff(p, axis=0), axis=1)
    radii = []
    for k, m in enumerate(moves):
        if m.exact or k in (0, n - 1):
            radii.append(0.0)
        elif m.blend_mm is not None:
            radii.append(m.blend_mm)
        else:  # the controller decides; the program states the bound
            radii.append(min(blend_bound or 0.0, 0.4 * min(L[k - 1], L[k])))
    return radii


def sample_motion(moves: list[rd.Move], radii: list[float], step: float = 0.05,
                  orientation: str = "slerp") -> Samples:
    """Positions and orientations the robot passes on the seam moves: linear segments
    with slerp (or linear tool axis) outside the blend zones; in a zone of radius r at
    target k both a parabolic blend from p_k − r·u1 to p_k + r·u2 and the straight cut
    between them (the farthest any blend inside the corner can go), the orientation
    slerped from the zone's entry to its exit."""
    p = np.array([m.p for m in moves])
    n = len(p)
    L = np.linalg.norm(np.diff(p, axis=0), axis=1)
    five = moves[0].R is None and moves[0].axis is not None
    ori = moves[0].R is not None

    def ori_at(k, u):  # orientation on segment k → k+1 at fractions u
        if ori and orientation == "swivel":
            return rd.swivel(moves[k].R, moves[k + 1].R, u)
        if ori:
            return _slerp(moves[k].R, moves[k + 1].R, u)
        if five:
            return _unit(moves[k].axis + np.asarray(u)[:, None] * (moves[k + 1].axis
                                                                 - moves[k].axis))
        return None

    ps, Rs, axes = [], [], []

    def add(pp, oo):
        ps.append(pp)
        if ori:
            Rs.append(oo)
        elif five:
            axes.append(oo)

    for k in range(n - 1):
        if L[k] < 1e-9:
            continue  # the turn on the spot at a corner: checked at its ends
        a, b = radii[k] / L[k], 1.0 - radii[k + 1] / L[k]
        u = np.linspace(a, b, max(2, int((b - a) * L[k] / step) + 2))
        add(p[k] + u[:, None] * (p[k + 1] - p[k]), ori_at(k, u))
    for k in range(1, n - 1):
        r = radii[k]
        if r <= 0:
            continue
        u1, u2 = (p[k] - p[k - 1]) / L[k - 1], (p[k + 1] - p[k]) / L[k]
        entry, exit_ = p[k] - r * u1, p[k] + r * u2
        w = np.linspace(0, 1, 21)[:, None]
        bezier = (1 - w) ** 2 * entry + 2 * w * (1 - w) * p[k] + w ** 2 * exit_
        chord = entry + w * (exit_ - entry)
        o_in, o_out = ori_at(k - 1, np.array([1 - r / L[k - 1]])), ori_at(k, np.array(
            [r / L[k]]))
        if ori:
            o = (rd.swivel if orientation == "swivel" else _slerp)(o_in[0], o_out[0], w[:, 0])
            add(bezier, o)
            add(chord, o)
        elif five:
            o = _unit(o_in + w * (o_out - o_in))
            add(bezier, o)
            add(chord, o)
        else:
            add(bezier, None)
            add(chord, None)
    P = np.vstack(ps)
    return Samples(P, Rotation.concatenate(Rs) if ori else None,
                   np.vstack(axes) if five else None)


def seam_moves(prog: rd.Program) -> tuple[rd.Move, list[rd.Move], rd.Move]:
    """(approach, the moves on the seam, retract): checks their kinds and order."""
    moves = [m for m in prog.moves if m.kind != "home"]
    assert prog.moves[0].kind in ("home", "joint") and moves[0].kind == "joint"
    assert all(m.kind == "linear" for m in moves[1:])
    return moves[0], moves[1:-1], moves[-1]


def check_program(prog: rd.Program, s: Seam, o: ExportOptions, fmt: str) -> None:
    """Everything the robot does, against the seam (AssertionError naming the failure)."""
    T = o.cell.work_object.T_base_workpiece
    assert np.allclose(prog.T_base_work, T, atol=1e-4), "not the cell's work object"
    if prog.T_flange_tcp is not None:
        assert np.allclose(prog.T_flange_tcp, o.cell.tool.T_flange_tcp, atol=1e-4), \
            "not the cell's tool"
    approach, seam_m, retract = seam_moves(prog)
    truth_p = s.p @ T[:3, :3].T + T[:3, 3]
    truth_R = expected_frames(s.t, s.n, o.work_deg, o.travel_deg, T)
    truth_axis = truth_R.as_matrix()[:, :, 2]
    tree = cKDTree(truth_p)
    first, last = seam_m[0], seam_m[-1]
    assert first.exact and last.exact, "the seam must start and end with an exact stop"
    # approach and retract along the tool axis
    for pose, target, what in ((approach, first, "approach"), (retract, last, "retract")):
        if fmt == "gcode":
            axis = np.array([0.0, 0.0, -1.0])
        else:
            axis = target.axis if target.R is None else target.R.as_matrix()[:, 2]
        assert np.abs(pose.p - (target.p - o.approach_mm * axis)).max() < 0.01, \
            f"{what} not along the tool axis"
        if target.R is not None:
            assert np.degrees((pose.R.inv() * target.R).magnitude()) < 0.01, what
    radii = blend_radii(seam_m, prog.blend_bound_mm)
    p = np.array([m.p for m in seam_m])
    L = np.linalg.norm(np.diff(p, axis=0), axis=1)
    for k in range(1, len(p) - 1):  # no overlapping blends
        assert radii[k] <= 0.4 * min(L[k - 1], L[k]) + 1e-6, f"blend {k} overlaps"
    samples = sample_motion(seam_m, radii, orientation=prog.orientation)
    extra = prog.blend_bound_mm if fmt.startswith("gcode") else 0.0
    d, _nearest = tree.query(samples.p)
    assert d.max() + extra <= TOL_MM, f"position off the seam by {d.max() + extra:.4f} mm"
    if fmt == "gcode":
        return
    near = tree.query_ball_point(samples.p, d + 0.01)
    worst = 0.0
    for i, idx in enumerate(near):
        if samples.R is not None:
            err = np.degrees((truth_R[idx].inv() * samples.R[i]).magnitude()).min()
        else:
            err = np.degrees(np.arccos(np.clip(truth_axis[idx] @ samples.axis[i], -1,
                                               1))).min()
        worst = max(worst, err)
    assert worst <= TOL_DEG, f"torch off by {worst:.3f}°"
    if s.corner is not None:  # stop on the corner, turn there, leave with the next leg
        c = s.corner @ T[:3, :3].T + T[:3, 3]
        at = [k for k, m in enumerate(seam_m) if np.linalg.norm(m.p - c) < 1e-3]
        assert at, "no target on the corner"
        assert all(seam_m[k].exact for k in at), "no exact stop at the corner"
        i1 = np.argmin(np.linalg.norm(truth_p[: len(truth_p) // 2] - c, axis=1))
        i2 = len(truth_p) // 2 + np.argmin(np.linalg.norm(truth_p[len(truth_p) // 2:] - c,
                                                           axis=1))
        if fmt != "gcode5":
            arrive, leave = seam_m[at[0]].R, seam_m[at[-1]].R
            assert np.degrees((arrive.inv() * truth_R[i1]).magnitude()) < 0.05, \
                "does not arrive with the incoming leg's torch frame"
            assert np.degrees((leave.inv() * truth_R[i2]).magnitude()) < 0.05, \
                "does not leave with the outgoing leg's torch frame"


READERS = {
    "abb": lambda r: rd.read_abb(r.content.decode()),
    "kuka": lambda r: rd.read_kuka(r.content),
    "fanuc": lambda r: rd.read_fanuc(r.filename, r.content),
    "yaskawa": lambda r: rd.read_yaskawa(r.filename, r.content),
    "urscript": lambda r: rd.read_urscript(r.content.decode()),
    "gcode5": lambda r: rd.read_gcode(r.content.decode(), five=True),
    "gcode": lambda r: rd.read_gcode(r.content.decode(), five=False),
}
VARIANTS = {"kuka_z": ("kuka", {"kuka_tool_direction": "Z"})}


def _export(case: str, variant: str, **changes):
    fmt, cell_changes = VARIANTS.get(variant, (variant, {}))
    o = OPTIONS[case]
    if cell_changes:
        o = replace(o, cell=replace(o.cell, **cell_changes))
    if changes:
        o = replace(o, **changes)
    return fmt, o, export_path(seam(case).doc, fmt, o)


@pytest.mark.parametrize("case", sorted(SEAMS))
@pytest.mark.parametrize("variant", [*READERS, *VARIANTS])
def test_programs_keep_the_torch_on_the_seam_everywhere(variant, case):
    fmt, o, result = _export(case, variant)
    prog = READERS[fmt](result)
    check_program(prog, seam(case), o, fmt)
    assert not re.search(r"-0\.0+(?![\d.])", prog.text), "a negative zero is written"


@pytest.mark.parametrize("fmt", ["abb", "kuka", "fanuc", "urscript", "gcode5"])
def test_a_flipped_angle_fails_the_check(fmt):
    for changes in ({"work_deg": -5.0}, {"travel_deg": -10.0}):
        case = "reversed"
        _, _, result = _export(case, fmt, **changes)
        o = replace(OPTIONS[case], work_deg=5.0, travel_deg=10.0)
        with pytest.raises(AssertionError, match="torch off|approach|retract"):
            check_program(READERS[fmt](result), seam(case), o, fmt)


def test_a_dropped_corner_stop_or_an_overlapping_blend_fails_the_check():
    fmt, o, result = _export("corner", "abb")
    text = result.content.decode()
    check_program(rd.read_abb(text), seam("corner"), o, fmt)
    # the arrival at the corner blended instead of stopped
    arrive = re.findall(r"MoveL (p\d+), vWeld, fine", text)[0]
    zone = "zBig := [FALSE,5,5,5,1,5,1];"
    mutated = text.replace("  PROC", f"  CONST zonedata {zone}\n  PROC").replace(
        f"MoveL {arrive}, vWeld, fine", f"MoveL {arrive}, vWeld, zBig")
    with pytest.raises(AssertionError, match="overlaps|corner|off"):
        check_program(rd.read_abb(mutated), seam("corner"), o, fmt)
    # an overlapping blend on a smooth stretch
    fmt, o, result = _export("helix", "urscript")
    text = result.content.decode()
    blended = re.findall(r"r=(0\.000\d+)\)", text)
    assert blended, "the helix is blended"
    mutated = text.replace(f"r={blended[3]})", "r=0.01)", 1)
    with pytest.raises(AssertionError, match="overlaps"):
        check_program(rd.read_urscript(mutated), seam("helix"), o, fmt)


def test_sharp_corner_is_an_exact_stop_with_a_turn_on_the_spot_in_every_format():
    for variant in READERS:
        _fmt, o, result = _export("corner", variant)
        plan = result.plan
        assert plan.reorient.sum() == 1 and plan.stop[np.flatnonzero(plan.reorient)[0] - 1]
        s = plan.summary(o.speed_mm_s, o.cell.reorient_speed_deg_s)
        assert s["corner_turns"] == 1 and s["exact_stops"] >= 4, variant


def test_decimation_keeps_orientation_changes():
    # a straight seam whose normal twists ±5°: positions alone would keep 2 targets
    _, _, result = _export("twist", "abb")
    assert len(result.plan) > 6
    # a straight seam on a flat plate: 2 targets suffice
    _, _, result = _export("down", "abb")
    assert len(result.plan) == 2


def test_blends_on_dense_points_never_overlap_in_urscript():
    o = replace(OPTIONS["helix"], chord_tolerance_mm=0.0)  # every point a target
    _, _, result = _export("helix", "urscript", chord_tolerance_mm=0.0)
    prog = rd.read_urscript(result.content.decode())
    check_program(prog, seam("helix"), o, "urscript")
    _, moves, _ = seam_moves(prog)
    p = np.array([m.p for m in moves])
    L = np.linalg.norm(np.diff(p, axis=0), axis=1)
    r = np.array([m.blend_mm for m in moves])
    assert np.all(r[1:-1] <= 0.4 * np.minimum(L[:-1], L[1:]) + 1e-9)
    assert (r > 0).mean() > 0.9  # smooth: blended, not stopped


def test_fanuc_speed_is_written_exactly():
    for v, text in ((12.5, "75cm/min"), (8.0, "8mm/sec"), (10.0, "10mm/sec")):
        _, _, r = _export("down", "fanuc", speed_mm_s=v)
        assert f" {text} " in r.content.decode()
        assert not any("speed written" in n for n in r.notes)
    _, _, r = _export("down", "fanuc", speed_mm_s=12.34)
    assert "74cm/min" in r.content.decode() and any("12.3333" in n for n in r.notes)


def test_kuka_angles_stay_in_range_on_a_helix():
    _, _, r = _export("helix", "kuka")
    dat = zipfile.ZipFile(io.BytesIO(r.content)).read("helix.dat").decode()
    abc = np.array(re.findall(rf"[ABC] ({rd.NUM})", dat), float)
    assert abc.min() > -180 and abc.max() <= 180
    src = zipfile.ZipFile(io.BytesIO(r.content)).read("helix.src").decode()
    first_motion = re.search(r"^(PTP|LIN) ", src, re.M).group(1)
    assert first_motion == "PTP" and "$APO.CDIS" in src


def test_weld_on_uses_the_controllers_instructions_and_dry_run_is_the_default():
    markers = {"abb": ["ArcLStart", "ArcLEnd"], "fanuc": ["Arc Start[1]", "Arc End[1]"],
               "yaskawa": ["ARCON ASF#(1)", "ARCOF AEF#(1)"],
               "urscript": ["set_standard_digital_out(1, True)"],
               "kuka": ["$OUT[1] = TRUE", "$OUT[1] = FALSE"], "gcode": ["M3 (", "M5 ("]}
    for fmt, words in markers.items():
        dry = export_path(seam("corner").doc, fmt, ExportOptions())
        wet = export_path(seam("corner").doc, fmt, ExportOptions(weld=True))

        def text(r):
            if r.filename.endswith(".zip"):
                z = zipfile.ZipFile(io.BytesIO(r.content))
                return "\n".join(z.read(n).decode() for n in z.namelist())
            return r.content.decode()

        assert not any(w in text(dry) for w in words), fmt
        assert all(w in text(wet) for w in words), fmt
    abb = export_path(seam("corner").doc, "abb", ExportOptions(weld=True)).content.decode()
    assert "seamdata" not in abb and "welddata" not in abb  # the controller's, by name
    assert re.search(r"ArcL p\d+, vWeld, seam1, weld1, fine", abb)


@pytest.mark.parametrize("fmt", ["fanuc", "yaskawa"])
def test_long_programs_split_only_at_the_controllers_limit_and_say_they_stop(fmt):
    case = "helix"
    o = replace(OPTIONS[case], chord_tolerance_mm=0.0,
                cell=replace(CELL, max_points={fmt: 300}))
    result = export_path(seam(case).doc, fmt, o)
    assert result.filename.endswith(".zip")
    assert any("stops at the joins" in n for n in result.notes)
    check_program(READERS[fmt](result), seam(case), o, fmt)
    unsplit = export_path(seam(case).doc, fmt, replace(o, cell=CELL))
    assert not unsplit.filename.endswith(".zip")


def test_abb_proc_is_named_after_the_path_and_carries_the_tool_load():
    text = export_path(seam("corner").doc, "abb", OPTIONS["corner"]).content.decode()
    assert re.search(r"^\s*PROC corner\(\)", text, re.M)
    assert "[4.2,[0,0,120]" in text


@pytest.mark.parametrize("doc, match", [
    ({"format": "seamteach-path/1", "points": []}, "no points"),
    ({"format": "seamteach-path/1", "points": [{"p": [0, 0, 0], "n": [0, 0, 1]}]},
     "at least 2 points"),
    ({"format": "seamteach-path/1", "points": [{"p": [0, 0, 0], "n": [0, 0, 1]}] * 5},
     "no length"),
])
def test_bad_paths(doc, match):
    with pytest.raises(ExportError, match=match):
        export_path(doc, "abb")


@pytest.mark.parametrize("kwargs, field", [
    ({"speed_mm_s": 0.0}, "speed_mm_s"), ({"speed_mm_s": float("nan")}, "speed_mm_s"),
    ({"work_deg": float("nan")}, "work_deg"), ({"travel_deg": 90.0}, "travel_deg"),
    ({"chord_tolerance_mm": -1.0}, "chord_tolerance_mm"),
    ({"orientation_tolerance_deg": float("inf")}, "orientation_tolerance_deg"),
    ({"approach_mm": float("nan")}, "approach_mm")])
def test_bad_options_name_the_field(kwargs, field):
    with pytest.raises(ExportError, match=field):
        ExportOptions(**kwargs)


def test_bad_cell_setup_names_the_field():
    with pytest.raises(ExportError, match="tool.mass_kg"):
        Tool(mass_kg=0.0)
    with pytest.raises(ExportError, match="work_object.T_base_workpiece"):
        WorkObject(T_base_workpiece=np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(ExportError, match="home_joints_deg"):
        CellSetup(home_joints_deg=(0.0, 1.0))


def test_nan_and_non_unit_and_unknown_format():
    doc = seam_down().doc
    doc["points"][3]["p"][0] = float("nan")
    with pytest.raises((ExportError, ValueError), match="finite|NaN"):
        export_path(doc, "abb")
    doc = seam_down().doc
    doc["points"][2]["n"] = [0, 0, 1.5]
    with pytest.raises((ExportError, ValueError), match="unit"):
        export_path(doc, "kuka")
    with pytest.raises(ExportError, match="unknown export format 'pdf'"):
        export_path(seam_down().doc, "pdf")


def test_names_are_sanitized_per_controller_and_say_so():
    for fmt in FORMATS:
        r = export_path(seam_down().doc, fmt, ExportOptions(name="../9 weld seam!"))
        stem = r.filename.rsplit(".", 1)[0].split(".")[0]
        assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", stem), (fmt, r.filename)
        assert any("written as" in n for n in r.notes)
    long = export_path(seam_down().doc, "fanuc", ExportOptions(name="x" * 50)).filename
    assert len(long.split(".")[0]) == 36


def test_a_vertical_path_falls_back_to_a_valid_frame():
    z = np.linspace(0, 10, 11)  # the path runs along its own normal (a vertical wall edge)
    doc = _document(np.column_stack([np.zeros_like(z), np.zeros_like(z), z]),
                    np.tile([0.0, 0.0, 1.0], (len(z), 1)))
    r = export_path(doc, "abb", ExportOptions(chord_tolerance_mm=0.0))
    M = r.plan.R.as_matrix()
    assert np.all(np.isfinite(M))
    assert np.allclose(np.einsum("nij,nik->njk", M, M), np.eye(3), atol=1e-9)


def test_rotary_axes_are_unwrapped_along_the_path():
    # the surface turns over about the travel axis: A passes ±180°
    y = np.linspace(0, 20, 41)
    ang = np.radians(np.linspace(150, 210, len(y)))
    n = np.column_stack([np.zeros_like(y), -np.sin(ang), np.cos(ang)])
    doc = _document(np.column_stack([np.zeros_like(y), y, np.zeros_like(y)]), n)
    text = export_path(doc, "gcode5", ExportOptions(travel_deg=0.0, chord_tolerance_mm=0.0)
                       ).content.decode()
    a = np.array([float(re.search(rf" A({rd.NUM})", line).group(1))
                  for line in text.splitlines() if line.startswith(("G1 ", "G61 G1", "G64"))
                  and " A" in line])
    assert np.abs(np.diff(a)).max() < 5 and np.ptp(a) > 50  # through ±180 without a jump


def test_csv_and_json_round_trip():
    doc = seam_tilted().doc
    path = path_from_document(doc)
    rows = export_path(doc, "csv").content.decode().splitlines()
    assert rows[0].split(",")[:6] == ["x", "y", "z", "nx", "ny", "nz"]
    v = np.array([[float(x) for x in r.split(",")[:6]] for r in rows[1:]])
    assert np.abs(v[:, :3] - path.p).max() < 1e-5 and np.abs(v[:, 3:] - path.n).max() < 1e-5
    back = path_from_document(__import__("json").loads(export_path(doc, "json").content))
    assert np.array_equal(back.p, path.p)


GOLDEN = __import__("pathlib").Path(__file__).parents[1] / "data" / "export"


def _golden_outputs() -> dict[str, str]:
    import datetime as dt

    when = dt.datetime(2026, 12, 14, 12, 0, tzinfo=dt.UTC)
    runs = [(seam("corner").doc, ExportOptions(name="golden corner", cell=CELL, speed_mm_s=8.0,
                                               weld=True, cell_version=1, timestamp=when)),
            (seam("tilted").doc, ExportOptions(name="golden tilted", cell=CELL, work_deg=-8.0,
                                               timestamp=when))]
    out = {}
    for (doc, o), fmt in ((run, fmt) for run in runs for fmt in FORMATS):
        if fmt in ("json", "csv") and o.name != "golden corner":
            continue
        if fmt == "json":
            continue  # the document itself
        r = export_path(doc, fmt, o)
        if r.filename.endswith(".zip"):
            z = zipfile.ZipFile(io.BytesIO(r.content))
            for name in sorted(z.namelist()):
                out[f"{fmt}-{name}"] = z.read(name).decode()
        else:
            out[f"{fmt}-{r.filename}"] = r.content.decode()
    return out


def test_outputs_match_the_reviewed_golden_files():
    """A change in any format's output shows up here (and in review): regenerate with
    SEAMTEACH_GOLDEN=write after checking the new output by eye; that run fails (the new
    files are to be reviewed as a diff, never passed against themselves)."""
    import os

    outputs = _golden_outputs()
    if os.environ.get("SEAMTEACH_GOLDEN") == "write":
        for p in GOLDEN.iterdir():
            p.unlink()
        for name, text in outputs.items():
            (GOLDEN / name).write_text(text)
        pytest.fail(f"regenerated {len(outputs)} golden files in {GOLDEN}: review the diff "
                    "(git diff), commit it, and run the tests again without "
                    "SEAMTEACH_GOLDEN")
    kept = sorted(p.name for p in GOLDEN.iterdir())
    assert kept == sorted(outputs)
    for name, text in outputs.items():
        assert (GOLDEN / name).read_text() == text, name


def test_an_export_stops_when_cancelled():
    from core.export.motion import ExportCancelled

    calls = []

    def cancel() -> bool:
        calls.append(1)
        return len(calls) > 2

    dense = replace(OPTIONS["helix"], chord_tolerance_mm=0.0)  # 1000 targets
    with pytest.raises(ExportCancelled):
        export_path(seam("helix").doc, "abb", dense, cancel=cancel)
    r = export_path(seam("helix").doc, "abb", OPTIONS["helix"], cancel=lambda: False)
    assert r.filename.endswith(".mod")


@pytest.mark.parametrize("radius", [15.0, 40.0])
def test_the_end_tangents_follow_a_curving_seam(radius):
    """On an arc sampled every 2 mm the torch's travel direction at the first and last
    point is the arc's own (analytic) tangent within 0.3°: the ends are extrapolated to
    second order (the first segment's direction alone is half a segment's turn off: 3.8°
    at R 15 mm, 1.4° at R 40 mm)."""
    from core.export.poses import torch_frames

    step = 2.0 / radius  # rad between samples
    a = np.arange(0.0, 1.2, step)
    p = np.stack([radius * np.sin(a), radius * (1 - np.cos(a)), np.zeros_like(a)], axis=1)
    n = np.tile([0.0, 0.0, 1.0], (len(a), 1))
    frames = torch_frames(p, n, travel_deg=0.0, work_deg=0.0, kink_deg=None)
    truth = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    for k, R in ((0, frames.R_out[0]), (-1, frames.R_in[-1])):
        x = R.as_matrix()[:, 0]  # the tool's x: the travel direction
        err = np.degrees(np.arccos(np.clip(x @ truth[k], -1.0, 1.0)))
        assert err <= 0.3, (k, err)
        # (the test tells them apart: first order is off by more than the tolerance)
        first_order = _unit(p[1] - p[0]) if k == 0 else _unit(p[-1] - p[-2])
        assert np.degrees(np.arccos(np.clip(first_order @ truth[k], -1, 1))) > 1.0
