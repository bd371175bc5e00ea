"""Robot program export: every format read back by a small independent parser into
poses that match the source within 0.01 mm and 0.01°, on paths with the torch straight
down (the 180° case), a tilted surface and a corner; continuity; bad input."""

from __future__ import annotations

import io
import re
import zipfile

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from core import transforms
from core.export import FORMATS, ExportError, ExportOptions, export_path
from core.export.poses import TorchOptions, poses_for, torch_poses
from core.path import path_from_document

NUM = r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?"


def _document(p: np.ndarray, n: np.ndarray) -> dict:
    return {"format": "seamteach-path/1", "points": [
        {"p": list(map(float, a)), "n": list(map(float, b / np.linalg.norm(b)))}
        for a, b in zip(p, n, strict=True)]}


def _flat(n: int = 30) -> dict:  # torch straight down: tool z = −world z
    y = np.linspace(0, 29, n)
    p = np.column_stack([np.zeros(n), y, np.zeros(n)])
    return _document(p, np.tile([0.0, 0.0, 1.0], (n, 1)))


def _tilted() -> dict:  # a plate tilted 30° about the travel axis, seam gently curved
    y = np.linspace(0, 40, 41)
    R = Rotation.from_euler("y", 30, degrees=True)
    p = R.apply(np.column_stack([0.5 * np.sin(y / 10), y, np.zeros_like(y)]))
    return _document(p, np.tile(R.apply([0.0, 0.0, 1.0]), (len(y), 1)))


def _corner() -> dict:
    y = np.linspace(0, 40, 81)
    x = np.where(y < 20, 0.0, (y - 20) * np.tan(np.radians(25)))
    p = np.column_stack([x, y, np.zeros_like(y)])
    return _document(p, np.tile([0.0, 0.0, 1.0], (len(y), 1)))


PATHS = {"down": _flat, "tilted": _tilted, "corner": _corner}
T_BASE_WORK = transforms.make_transform(Rotation.from_euler("zyx", [35, 5, -3], degrees=True),
                                        [800.0, -150.0, 420.0])
OPTIONS = {"down": ExportOptions(name="down", travel_deg=0.0),
           "tilted": ExportOptions(name="tilted", work_deg=5.0, T_base_workpiece=T_BASE_WORK),
           "corner": ExportOptions(name="corner 1", T_base_workpiece=T_BASE_WORK)}


def _expected(doc: dict, o: ExportOptions) -> tuple[np.ndarray, Rotation]:
    path = path_from_document(doc)
    poses = poses_for(path.p, path.n, o)
    T = o.T_base_workpiece
    return poses.p @ T[:3, :3].T + T[:3, 3], Rotation.from_matrix(T[:3, :3]) * poses.R


# -- independent readers: text in, base-frame poses out ----------------------------------
def _frame_abb(text: str, name: str) -> np.ndarray:
    m = re.search(rf"{name} := \[(?:\w+,)+(?:\"\",)?\[\[({NUM}),({NUM}),({NUM})\],"
                  rf"\[({NUM}),({NUM}),({NUM}),({NUM})\]\]", text)
    v = np.array(m.groups(), float)
    return transforms.make_transform(Rotation.from_quat(v[3:], scalar_first=True), v[:3])


def read_abb(text: str) -> tuple[np.ndarray, Rotation]:
    uframe = _frame_abb(text, "wSeam")
    rows = re.findall(rf"robtarget p\d+ := \[\[({NUM}),({NUM}),({NUM})\],\[({NUM}),({NUM}),"
                      rf"({NUM}),({NUM})\],\[0,0,0,0\],\[9E9(?:,9E9){{5}}\]\];", text)
    v = np.array(rows, float)
    assert np.all(v[:, 3] >= 0)  # q1 ≥ 0
    assert np.allclose(np.linalg.norm(v[:, 3:], axis=1), 1.0, atol=1e-7)
    R = Rotation.from_quat(v[:, 3:], scalar_first=True)
    order = [int(k) for k in re.findall(r"(?:MoveL|ArcL|ArcLStart|ArcLEnd) p(\d+), vWeld",
                                        text)]
    assert order == list(range(len(v)))
    return v[:, :3] @ uframe[:3, :3].T + uframe[:3, 3], \
        Rotation.from_matrix(uframe[:3, :3]) * R


def _ur_pose(s: str) -> tuple[np.ndarray, Rotation]:
    v = np.array(re.findall(NUM, s), float)
    return 1000.0 * v[:3], Rotation.from_rotvec(v[3:])


def read_urscript(text: str) -> tuple[np.ndarray, Rotation]:
    t_u, R_u = _ur_pose(re.search(r"uframe = p\[([^\]]*)\]", text).group(1))
    moves = re.findall(r"movel\(pose_trans\(uframe, p\[([^\]]*)\]\), a=[\d.]+, v=([\d.]+)", text)
    ps, Rs = zip(*(_ur_pose(m[0]) for m in moves), strict=True)
    assert all(float(m[1]) > 0 for m in moves)
    return np.array(ps) @ R_u.as_matrix().T + t_u, R_u * Rotation.concatenate(Rs)


def read_kuka(blob: bytes) -> tuple[np.ndarray, Rotation]:
    z = zipfile.ZipFile(io.BytesIO(blob))
    names = sorted(z.namelist())
    assert [n.rsplit(".", 1)[1] for n in names] == ["dat", "src"]
    src = z.read(names[1]).decode()
    dat = z.read(names[0]).decode()
    assert src.startswith("DEF ") and src.rstrip().endswith("END")
    assert float(re.search(rf"\$VEL.CP = ({NUM})", src).group(1)) > 0
    b = re.search(rf"\$BASE = \{{X ({NUM}),Y ({NUM}),Z ({NUM}),A ({NUM}),B ({NUM}),"
                  rf"C ({NUM})\}}", src).groups()
    b = np.array(b, float)
    R_b = Rotation.from_euler("ZYX", b[3:], degrees=True)
    rows = np.array(re.findall(rf"DECL E6POS XP\d+=\{{X ({NUM}),Y ({NUM}),Z ({NUM}),A ({NUM}),"
                               rf"B ({NUM}),C ({NUM}),", dat), float)
    abc = rows[:, 3:]
    assert np.abs(np.diff(abc, axis=0)).max() < 90  # unwrapped: no turn between points
    R = Rotation.from_euler("ZYX", abc, degrees=True)
    return rows[:, :3] @ R_b.as_matrix().T + b[:3], R_b * R


def read_gcode(text: str, five: bool) -> tuple[np.ndarray, np.ndarray | None]:
    assert text.splitlines()[1].split() == ["G21", "G90", "G17"]
    g1 = [line for line in text.splitlines() if line.startswith("G1 ")]
    assert re.search(r"F[\d.]+$", g1[0])
    xyz = np.array([[float(re.search(rf"{a}({NUM})", line).group(1)) for a in "XYZ"]
                    for line in g1])
    if not five:
        assert not any("A" in line.split("F")[0][1:] for line in g1)
        return xyz, None
    ab = np.radians([[float(re.search(rf" {a}({NUM})", line).group(1)) for a in "AB"]
                     for line in g1])
    a, b = ab[:, 0], ab[:, 1]
    v = np.column_stack([-np.sin(b), np.sin(a) * np.cos(b), -np.cos(a) * np.cos(b)])
    return xyz, v


def _angle_deg(R1: Rotation, R2: Rotation) -> np.ndarray:
    return np.degrees((R1.inv() * R2).magnitude())


@pytest.mark.parametrize("case", sorted(PATHS))
@pytest.mark.parametrize("fmt", ["abb", "abb_arc", "urscript", "kuka"])
def test_robot_formats_round_trip(fmt, case):
    doc, o = PATHS[case](), OPTIONS[case]
    result = export_path(doc, fmt, o)
    p0, R0 = _expected(doc, o)
    reader = {"abb": lambda r: read_abb(r.content.decode()),
              "abb_arc": lambda r: read_abb(r.content.decode()),
              "urscript": lambda r: read_urscript(r.content.decode()),
              "kuka": lambda r: read_kuka(r.content)}[fmt]
    p, R = reader(result)
    assert len(p) == len(p0)
    assert np.abs(p - p0).max() < 0.01
    assert _angle_deg(R, R0).max() < 0.01
    # the torch points into the material: tool z against the surface normal
    n = path_from_document(doc).n[0] @ o.T_base_workpiece[:3, :3].T
    assert R[0].as_matrix()[:, 2] @ n < -0.9


@pytest.mark.parametrize("case", sorted(PATHS))
@pytest.mark.parametrize("fmt", ["gcode", "gcode5"])
def test_gcode_round_trip(fmt, case):
    doc, o = PATHS[case](), OPTIONS[case]
    p, v = read_gcode(export_path(doc, fmt, o).content.decode(), fmt == "gcode5")
    p0, R0 = _expected(doc, o)
    assert np.abs(p - p0).max() < 0.01
    if v is not None:  # 5 axes: the tool axis (its own rotation is not a machine axis)
        z0 = R0.as_matrix()[:, :, 2]
        ang = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", v, z0), -1, 1)))
        assert ang.max() < 0.01


def test_straight_down_keeps_quaternions_and_angles_continuous():
    doc = _corner()
    o = ExportOptions(travel_deg=0.0, chord_tolerance_mm=0.0)
    path = path_from_document(doc)
    poses = torch_poses(path.p, path.n, TorchOptions(travel_deg=0.0, chord_tolerance_mm=0.0))
    q = poses.quat_wxyz
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0.99)  # no sign flips
    _, R = read_kuka(export_path(doc, "kuka", o).content)
    steps = _angle_deg(R[1:], R[:-1])
    assert steps.max() < 26  # the corner turns 25°; nothing flips by 180°


def test_decimation_keeps_the_corner_and_drops_the_straight_points():
    doc = _corner()
    path = path_from_document(doc)
    poses = torch_poses(path.p, path.n, TorchOptions(chord_tolerance_mm=0.05))
    assert len(poses) == 3  # start, corner, end
    assert np.allclose(poses.p[1], path.p[40])


@pytest.mark.parametrize("doc, match", [
    ({"format": "seamteach-path/1", "points": []}, "no points"),
    ({"format": "seamteach-path/1", "points": [{"p": [0, 0, 0], "n": [0, 0, 1]}]},
     "at least 2 points"),
])
def test_bad_paths(doc, match):
    with pytest.raises(ExportError, match=match):
        export_path(doc, "abb")


def test_nan_and_non_unit_and_unknown_format():
    doc = _flat()
    doc["points"][3]["p"][0] = float("nan")
    with pytest.raises((ExportError, ValueError), match="finite|NaN"):
        export_path(doc, "abb")
    doc = _flat()
    doc["points"][2]["n"] = [0, 0, 1.5]
    with pytest.raises((ExportError, ValueError), match="unit"):
        export_path(doc, "kuka")
    with pytest.raises(ExportError, match="unknown export format 'pdf'"):
        export_path(_flat(), "pdf")
    with pytest.raises(ExportError, match="speed"):
        ExportOptions(speed_mm_s=0.0)


def test_names_are_sanitized_per_controller_and_say_so():
    for fmt in FORMATS:
        r = export_path(_flat(), fmt, ExportOptions(name="../9 weld seam!"))
        stem = r.filename.rsplit(".", 1)[0].split(".")[0]
        assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", stem), (fmt, r.filename)
        assert any("written as" in n for n in r.notes)
    long = export_path(_flat(), "fanuc", ExportOptions(name="x" * 50)).filename
    assert len(long.split(".")[0]) == 36


def test_a_vertical_path_falls_back_to_a_valid_frame():
    z = np.linspace(0, 10, 11)  # the path runs along its own normal (a vertical wall edge)
    doc = _document(np.column_stack([np.zeros_like(z), np.zeros_like(z), z]),
                    np.tile([0.0, 0.0, 1.0], (len(z), 1)))
    path = path_from_document(doc)
    poses = torch_poses(path.p, path.n, TorchOptions(chord_tolerance_mm=0.0))
    M = poses.R.as_matrix()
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
    a = np.array([float(re.search(rf" A({NUM})", line).group(1))
                  for line in text.splitlines() if line.startswith("G1 ")])
    assert np.abs(np.diff(a)).max() < 5 and np.ptp(a) > 50  # through ±180 without a jump


def _read_fanuc_program(text: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    assert text.startswith("/PROG") and "/ATTR" in text and "/MN" in text
    assert text.rstrip().endswith("/END")
    name = text.split()[1]
    assert len(name) <= 36 and name == name.upper()
    blocks = re.findall(rf"X =\s*({NUM})\s*mm,\s*Y =\s*({NUM})\s*mm,\s*Z =\s*({NUM})\s*mm,\s*"
                        rf"W =\s*({NUM}) deg,\s*P =\s*({NUM}) deg,\s*R =\s*({NUM}) deg", text)
    moves = re.findall(r"L P\[(\d+)\] (\d+)mm/sec (FINE|CNT\d+)", text)
    return np.array(blocks, float).reshape(-1, 6), np.array(moves), re.findall(
        r"CALL (\w+)", text)


def _fanuc_uframe(text: str) -> np.ndarray:
    v = np.array(re.search(rf"UFRAME\[1\] = X ({NUM}) Y ({NUM}) Z ({NUM}) W ({NUM}) "
                           rf"P ({NUM}) R ({NUM})", text).groups(), float)
    return transforms.make_transform(Rotation.from_euler("xyz", v[3:], degrees=True), v[:3])


def read_fanuc(result) -> tuple[np.ndarray, Rotation]:
    if result.filename.endswith(".zip"):
        z = zipfile.ZipFile(io.BytesIO(result.content))
        main = z.read(result.filename.replace(".zip", ".ls")).decode()
        texts = [z.read(f"{c}.ls").decode() for c in _read_fanuc_program(main)[2]]
    else:
        texts = [result.content.decode()]
    ps, Rs = [], []
    for k, text in enumerate(texts):
        v, moves, _ = _read_fanuc_program(text)
        assert [int(m[0]) for m in moves] == list(range(1, len(v) + 1))
        assert moves[0][2] == "FINE" and moves[-1][2] == "FINE"
        uf = _fanuc_uframe(text)
        skip = 1 if k > 0 else 0  # parts share their boundary point
        ps.append(v[skip:, :3] @ uf[:3, :3].T + uf[:3, 3])
        Rs.append(Rotation.from_matrix(uf[:3, :3]) * Rotation.from_euler(
            "xyz", v[skip:, 3:], degrees=True))
    return np.vstack(ps), Rotation.concatenate(Rs)


def read_yaskawa(result, uframe: np.ndarray) -> tuple[np.ndarray, Rotation]:
    def one(text: str) -> tuple[np.ndarray, list[str]]:
        assert text.startswith("/JOB\n//NAME ") and "//INST" in text
        assert text.rstrip().endswith("END")
        rows = re.findall(rf"C(\d{{5}})=({NUM}),({NUM}),({NUM}),({NUM}),({NUM}),({NUM})", text)
        n = int(re.search(r"///NPOS (\d+),", text).group(1))
        assert n == len(rows)
        moves = re.findall(r"MOVL C(\d{5}) V=([\d.]+) PL=(\d)", text)
        assert [int(m[0]) for m in moves] == [int(r[0]) for r in rows]
        return np.array([r[1:] for r in rows], float).reshape(-1, 6), re.findall(
            r"CALL JOB:(\w+)", text)

    if result.filename.endswith(".zip"):
        z = zipfile.ZipFile(io.BytesIO(result.content))
        _, calls = one(z.read(result.filename.replace(".zip", ".JBI")).decode())
        parts = [one(z.read(f"{c}.JBI").decode())[0] for c in calls]
        v = np.vstack([parts[0]] + [p[1:] for p in parts[1:]])
    else:
        v = one(result.content.decode())[0]
    R_u = Rotation.from_matrix(uframe[:3, :3])
    return v[:, :3] @ uframe[:3, :3].T + uframe[:3, 3], R_u * Rotation.from_euler(
        "xyz", v[:, 3:], degrees=True)


@pytest.mark.parametrize("case", sorted(PATHS))
@pytest.mark.parametrize("fmt", ["fanuc", "yaskawa"])
def test_fanuc_and_yaskawa_round_trip(fmt, case):
    doc, o = PATHS[case](), OPTIONS[case]
    result = export_path(doc, fmt, o)
    p0, R0 = _expected(doc, o)
    p, R = read_fanuc(result) if fmt == "fanuc" else read_yaskawa(result, o.T_base_workpiece)
    assert np.abs(p - p0).max() < 0.01
    assert _angle_deg(R, R0).max() < 0.01


@pytest.mark.parametrize("fmt", ["fanuc", "yaskawa"])
def test_long_paths_are_split_into_called_parts(fmt):
    y = np.linspace(0, 2500, 2501)
    doc = _document(np.column_stack([3 * np.sin(y / 40), y, np.zeros_like(y)]),
                    np.tile([0.0, 0.0, 1.0], (len(y), 1)))
    o = ExportOptions(name="long", chord_tolerance_mm=0.0)
    result = export_path(doc, fmt, o)
    assert result.filename.endswith(".zip") and any("split" in n for n in result.notes)
    p0, R0 = _expected(doc, o)
    p, R = read_fanuc(result) if fmt == "fanuc" else read_yaskawa(result, np.eye(4))
    assert len(p) == len(p0) == 2501
    assert np.abs(p - p0).max() < 0.01 and _angle_deg(R, R0).max() < 0.01


def test_euler_angles_keep_one_branch():
    text = export_path(_flat(), "fanuc", ExportOptions(travel_deg=0.0,
                                                      chord_tolerance_mm=0.0)).content.decode()
    v, _, _ = _read_fanuc_program(text)
    assert np.all(v[:, 3] == 180.0)  # W of the torch straight down: never −180 between
    assert np.abs(np.diff(v[:, 3:], axis=0)).max() < 1e-6


def test_csv_and_json_round_trip():
    doc = _tilted()
    path = path_from_document(doc)
    rows = export_path(doc, "csv").content.decode().splitlines()
    assert rows[0].split(",")[:6] == ["x", "y", "z", "nx", "ny", "nz"]
    v = np.array([[float(x) for x in r.split(",")[:6]] for r in rows[1:]])
    assert np.abs(v[:, :3] - path.p).max() < 1e-5 and np.abs(v[:, 3:] - path.n).max() < 1e-5
    back = path_from_document(__import__("json").loads(export_path(doc, "json").content))
    assert np.array_equal(back.p, path.p)


def test_abb_arc_variant_uses_arc_instructions():
    text = export_path(_corner(), "abb_arc").content.decode()
    inst = re.findall(r"^\s+(ArcLStart|ArcL|ArcLEnd|MoveL) p", text, re.M)
    assert inst[0] == "ArcLStart" and inst[-1] == "ArcLEnd" and set(inst[1:-1]) <= {"ArcL"}


GOLDEN = __import__("pathlib").Path(__file__).parents[1] / "data" / "export"


def _golden_outputs() -> dict[str, str]:
    import datetime as dt

    o = ExportOptions(name="golden corner", T_base_workpiece=T_BASE_WORK, speed_mm_s=8.0,
                      timestamp=dt.datetime(2026, 12, 14, 12, 0, tzinfo=dt.UTC))
    out = {}
    for fmt in FORMATS:
        if fmt == "json":
            continue  # the document itself
        r = export_path(_corner(), fmt, o)
        if r.filename.endswith(".zip"):
            z = zipfile.ZipFile(io.BytesIO(r.content))
            for name in sorted(z.namelist()):
                out[f"{fmt}-{name}"] = z.read(name).decode()
        else:
            out[f"{fmt}-{r.filename}"] = r.content.decode()
    return out


def test_outputs_match_the_reviewed_golden_files():
    """A change in any format's output shows up here (and in review): regenerate with
    SEAMTEACH_GOLDEN=write after checking the new output by eye."""
    import os

    outputs = _golden_outputs()
    if os.environ.get("SEAMTEACH_GOLDEN") == "write":
        for name, text in outputs.items():
            (GOLDEN / name).write_text(text)
    kept = sorted(p.name for p in GOLDEN.iterdir())
    assert kept == sorted(outputs)
    for name, text in outputs.items():
        assert (GOLDEN / name).read_text() == text, name
