"""Every G-code program run through a real controller's interpreter: LinuxCNC's rs274ngc
(``rs274 -g`` from Debian's ``linuxcnc-uspace``, installed by ``.ci/run``). No
interpreter error, and its canonical moves — ``STRAIGHT_TRAVERSE`` / ``STRAIGHT_FEED`` with
their X Y Z (A B), ``SET_FEED_RATE``, exact path at the stops and continuous within the
tolerance between — equal to the planned motion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from core.export import CellSetup, ExportOptions, WorkObject, export_path
from tests.core.test_export import SEAMS
from tests.support.rs274 import run_rs274 as _run


def _numbers(args: str) -> np.ndarray:
    return np.array([float(v) for v in args.split(",")])


def _cell() -> CellSetup:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    T[:3, 3] = [400.0, -120.0, 35.0]
    return CellSetup(work_object=WorkObject(T))


@pytest.mark.parametrize("seam", sorted(SEAMS))
@pytest.mark.parametrize("fmt", ["gcode", "gcode5"])
def test_every_gcode_program_runs_in_linuxcnc_as_planned(fmt, seam, tmp_path):
    o = ExportOptions(cell=_cell(), weld=True, speed_mm_s=12.5)
    result = export_path(SEAMS[seam]().doc, fmt, o)
    calls = _run(result.content, tmp_path)
    plan = result.plan
    five = fmt == "gcode5"
    ab = plan.ab_deg if five else np.zeros((len(plan), 2))
    # the motion planned, built from the plan (machine frame): (kind, x y z a b, feed)
    up = np.array([0.0, 0.0, o.approach_mm])
    app = plan.approach_p if five else plan.p[0] + up
    ret = plan.retract_p if five else plan.p[-1] + up
    f_weld, f_app = o.speed_mm_s * 60, o.cell.approach_speed_mm_s * 60
    f_turn = o.cell.reorient_speed_deg_s * 60
    want = [("STRAIGHT_TRAVERSE", [*app, *ab[0]], None, True),
            ("STRAIGHT_FEED", [*plan.p[0], *ab[0]], f_app, True)]
    for k in range(1, len(plan)):
        if plan.reorient[k] and not five:
            continue  # a 3-axis torch does not turn
        want.append(("STRAIGHT_FEED", [*plan.p[k], *ab[k]],
                     f_turn if plan.reorient[k] else f_weld, bool(plan.stop[k])))
    want.append(("STRAIGHT_FEED", [*ret, *ab[-1]], f_app, True))
    # what the interpreter made of it: each move with the feed and the mode it runs in
    got, feed, exact = [], None, None
    tol = None
    for name, args in calls:
        if name == "SET_FEED_RATE":
            feed = float(args)
        elif name == "SET_MOTION_CONTROL_MODE":
            exact = args.startswith("CANON_EXACT_PATH")
            if not exact:
                tol = float(args.split(",")[1])
        elif name in ("STRAIGHT_FEED", "STRAIGHT_TRAVERSE"):
            got.append((name, _numbers(args), feed, exact))
        elif name in ("ARC_FEED", "STRAIGHT_PROBE"):
            pytest.fail(f"unexpected {name}")
    assert [g[0] for g in got] == [w[0] for w in want]
    for k, (g, w) in enumerate(zip(got, want, strict=True)):
        xyzab = np.r_[g[1][:3], g[1][3:5]]
        assert np.allclose(xyzab, w[1], atol=6e-5), (k, xyzab, w[1])
        if not five:
            assert np.allclose(g[1][3:], 0.0)
        if w[2] is not None:
            assert g[2] == pytest.approx(w[2], abs=0.051), k  # F written with 0.1
        if w[0] == "STRAIGHT_FEED" and k > 1:
            # the block runs exact path where the plan stops, blended elsewhere
            assert g[3] == w[3] or (k == len(want) - 1 and g[3]), (k, g[3], w[3])
    assert tol == pytest.approx(plan.tolerance_mm / 2)
    names = [c for c, _ in calls]
    assert "START_SPINDLE_CLOCKWISE" in names and "STOP_SPINDLE_TURNING" in names  # the arc


def test_a_broken_program_is_an_interpreter_error(tmp_path):
    """The check can fail: a word LinuxCNC does not know stops the interpreter."""
    result = export_path(SEAMS["down"]().doc, "gcode", ExportOptions(cell=_cell()))
    broken = result.content.replace(b"G1 ", b"G1 Q7 ", 1)
    with pytest.raises(AssertionError, match="Q word"):
        _run(broken, tmp_path)
