"""``seamteach calibrate …``: intrinsics, laser planes and hand-eye from images into
``calibration.json``, and a synthetic image set to try the whole flow."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn
from rich.table import Table

from backend.cli._console import console
from calibration.board import Chessboard, find_corners
from calibration.errors import CalibrationError
from core.errors import FormatError

app = typer.Typer(help="Calibrate the sensor: intrinsics, laser planes, hand-eye.",
                  no_args_is_help=True)

CalOption = Annotated[Path, typer.Option("--calibration", "-c",
                                         help="calibration.json to update.")]


def _bar(total: int, what: str):
    progress = Progress(TextColumn(what), BarColumn(), MofNCompleteColumn(),
                        TextColumn("{task.fields[name]}"), console=console)
    task = progress.add_task(what, total=total, name="")
    return progress, lambda name: progress.update(task, advance=1, name=Path(name).name)


def _fail(exc: Exception) -> typer.Exit:
    console.print(f"[red]error:[/] {exc}")
    return typer.Exit(2)


def _notes(notes: list[str], warnings: tuple[str, ...] | list[str] = ()) -> None:
    for w in warnings:
        console.print(f"[yellow]warning:[/] {w}")
    for n in notes:
        console.print(f"[yellow]note:[/] {n}")


@app.command()
def intrinsics(
    images: Annotated[list[Path], typer.Argument(help="Board images (grey or colour).")],
    board: Annotated[str, typer.Option(help="Inner corners, COLSxROWS.")] = "9x6",
    square: Annotated[float, typer.Option(help="Square size, mm.")] = 1.0,
    out: Annotated[Path, typer.Option("--out", "-o", help="calibration.json to write "
                                      "or update.")] = Path("calibration.json"),
    opencv_sample_settings: Annotated[bool, typer.Option(
        help="cornerSubPix (5,5), 30/0.1, no rejection: OpenCV's own sample test.")] = False,
    check: Annotated[bool, typer.Option(
        help="Also the half-split check: even and odd views calibrated apart, their "
        "difference against the predicted uncertainty.")] = False,
) -> None:
    """Camera intrinsics (Zhang's method) from chessboard images, with their uncertainty."""
    from calibration.intrinsics import IntrinsicsParams, calibrate_intrinsics
    from calibration.sets import load_images
    from calibration.store import update_calibration
    from calibration.uncertainty import SEAM_REGION, uncertainty_document

    try:
        chess = Chessboard.parse(board, square)
        views = load_images(images)
        opts = IntrinsicsParams.opencv_sample_test() if opencv_sample_settings else None
        progress, step = _bar(len(views), "corners")
        with progress:
            result = calibrate_intrinsics(views, chess, opts, progress=step)
        quality: dict[str, object] = {"reprojection_rms_px": round(result.rms_px, 5),
                                      "intrinsics_views": len(result.views)}
        if result.covariance is not None and result.projection is not None:
            quality.update(uncertainty_document(result.covariance, result.projection))
        cal, notes = update_calibration(out, camera=result.camera, quality=quality)
    except (CalibrationError, FormatError, ValueError) as exc:
        raise _fail(exc) from None
    table = Table(title=f"intrinsics: RMS {result.rms_px:.4f} px over {len(result.views)} "
                  "views")
    table.add_column("view")
    table.add_column("RMS px", justify="right")
    for v in result.views:
        table.add_row(Path(v.name).name, f"{v.rms_px:.4f}")
    for name, why in result.rejected.items():
        table.add_row(Path(name).name, f"[red]rejected[/]: {why}")
    console.print(table)
    c = cal.camera
    console.print(f"fx {c.fx:.3f}  fy {c.fy:.3f}  cx {c.cx:.3f}  cy {c.cy:.3f}  dist "
                  f"{np.array2string(c.dist, precision=5)}")
    if result.covariance is not None and result.projection is not None:
        cv, pu = result.covariance, result.projection
        w, h = c.image_size
        console.print("1σ: " + "  ".join(f"{n} ±{cv.of(n):.4g}" for n in ("fx", "fy", "cx",
                                                                          "cy", "k1", "k2")))
        console.print(f"projection 1σ: centre {pu.at(w / 2, h / 2):.3f} px, where the seam "
                      f"is imaged ≤ {pu.worst_in(SEAM_REGION, (w, h)):.3f} px, worst in the "
                      f"image {float(pu.sigma_px.max()):.3f} px")
    if check:
        from calibration.intrinsics import half_split
        try:
            split = half_split(views, chess, opts)
        except CalibrationError as exc:
            raise _fail(exc) from None
        console.print(f"half-split check: fx differs by {split.fx_sigmas:.2f}σ, fy by "
                      f"{split.fy_sigmas:.2f}σ; projections by at most {split.ratio_max:.2f}× "
                      f"(median {split.ratio_median:.2f}×) the predicted 1σ: "
                      + ("[green]consistent[/]" if split.consistent else
                         "[red]not consistent[/] (the views disagree more than their "
                         "uncertainty says: check the board and the images)"))
    _notes(notes, result.warnings)
    console.print(f"wrote {out}")


@app.command()
def laser(
    manifest: Annotated[Path, typer.Argument(help="laser.json of a laser set.")],
    calibration: CalOption = Path("calibration.json"),
    planes: Annotated[int, typer.Option(min=1, max=4, help="Laser lines.")] = 2,
) -> None:
    """Laser light planes from board + laser image pairs (≥ 3 poses)."""
    from calibration.laser_planes import calibrate_laser_planes
    from calibration.sets import read_laser_set
    from calibration.store import read_existing, update_calibration

    try:
        cam = read_existing(calibration).camera
        chess, poses = read_laser_set(manifest)
        progress, step = _bar(len(poses), "poses")
        with progress:
            result = calibrate_laser_planes(poses, chess, cam, n_planes=planes, progress=step)
        quality: dict[str, object] = {
            "laser_plane_rms_mm": [round(f.rms_mm, 6) for f in result.planes]}
        if all(f.uncertainty is not None for f in result.planes):
            quality["laser_plane_uncertainty"] = [
                {k: round(float(v), 6) for k, v in vars(f.uncertainty).items()}
                for f in result.planes]
        _cal, notes = update_calibration(
            calibration, laser_planes=tuple(f.plane for f in result.planes), quality=quality)
    except (CalibrationError, FormatError, ValueError) as exc:
        raise _fail(exc) from None
    table = Table(title="laser planes (camera frame)")
    for col in ("plane", "normal", "d mm", "RMS mm", "points", "rejected", "poses",
                "1σ point mm"):
        table.add_column(col)
    for k, f in enumerate(result.planes):
        u = f.uncertainty
        table.add_row(str(k), np.array2string(f.plane.normal, precision=5), f"{f.plane.d:.4f}",
                      f"{f.rms_mm:.5f}", str(f.points), str(f.rejected), str(f.poses),
                      "-" if u is None else f"{u.point_mm:.5f} at {u.distance_mm:.0f} mm")
    console.print(table)
    for name, why in result.skipped.items():
        console.print(f"[yellow]skipped[/] {name}: {why}")
    _notes(notes, result.warnings)
    console.print(f"wrote {calibration}")


def _poses(views, chess: Chessboard, cam, step) -> list[np.ndarray]:
    from calibration.laser_planes import board_pose

    out, missing = [], []
    for name, image in views:
        corners = find_corners(image, chess)
        step(name)
        if corners.found:
            out.append(board_pose(corners.uv, chess, cam))
        else:
            missing.append(name)
    if missing:
        raise CalibrationError(f"no {chess.cols}×{chess.rows} board in: {', '.join(missing)}")
    return out


@app.command("hand-eye")
def hand_eye(
    manifest: Annotated[Path, typer.Argument(help="handeye.json of a hand-eye set.")],
    calibration: CalOption = Path("calibration.json"),
) -> None:
    """T_world_camera of the paper's rig: rotation from board views at several stage
    positions, translation from the tool-point step."""
    from calibration.hand_eye import stage_hand_eye
    from calibration.sets import read_handeye_set
    from calibration.store import read_existing, update_calibration

    try:
        cam = read_existing(calibration).camera
        s = read_handeye_set(manifest)
        if s.tool_point is None:
            raise CalibrationError(f"{manifest}: no 'tool_point': board views at stage "
                                   "positions give the rotation only (see the docs)")
        point, touch, vname, vstage, vimage = s.tool_point
        progress, step = _bar(len(s.views) + 1, "views")
        with progress:
            poses = _poses([(n, img) for n, _, img in s.views], s.board, cam, step)
            [view_pose] = _poses([(vname, vimage)], s.board, cam, step)
        result = stage_hand_eye([st for _, st, _ in s.views], poses, point, touch, vstage,
                                view_pose)
        _cal, notes = update_calibration(calibration, T_world_camera=result.T_world_camera,
                                         quality={"hand_eye_displacement_rms_mm":
                                                  round(result.displacement_rms_mm, 6)})
    except (CalibrationError, FormatError, ValueError) as exc:
        raise _fail(exc) from None
    console.print("T_world_camera:\n" + np.array2string(result.T_world_camera, precision=5,
                                                       suppress_small=True))
    console.print(f"stage vs board displacements: {result.displacement_rms_mm:.4f} mm RMS; "
                  f"board turned at most {result.board_rotation_deg:.3f}°")
    _notes(notes, result.warnings)
    console.print(f"wrote {calibration}")


@app.command("hand-eye-robot")
def hand_eye_robot(
    manifest: Annotated[Path, typer.Argument(help="robot set: board images with flange "
                                             "poses.")],
    calibration: CalOption = Path("calibration.json"),
    method: Annotated[str | None, typer.Option(help="tsai, park, horaud, andreff, "
                                               "daniilidis (default: the set's, or park).")]
    = None,
) -> None:
    """T_flange_camera of a sensor carried by a robot (cv2.calibrateHandEye), stored as
    T_world_camera (the world frame then moves with the flange)."""
    from calibration.hand_eye import robot_hand_eye
    from calibration.sets import read_robot_set
    from calibration.store import read_existing, update_calibration

    try:
        cam = read_existing(calibration).camera
        chess, views, set_method = read_robot_set(manifest)
        progress, step = _bar(len(views), "views")
        with progress:
            poses = _poses([(n, img) for n, _, img in views], chess, cam, step)
        T = robot_hand_eye([T for _, T, _ in views], poses, method or set_method)
        update_calibration(calibration, T_world_camera=T,
                           quality={"hand_eye": f"robot flange ({method or set_method})"})
    except (CalibrationError, FormatError, ValueError) as exc:
        raise _fail(exc) from None
    console.print("T_flange_camera:\n" + np.array2string(T, precision=5, suppress_small=True))
    console.print(f"wrote {calibration}")


@app.command()
def simulate(
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder to create.")],
    seed: Annotated[int, typer.Option(help="Seed of poses and noise.")] = 0,
) -> None:
    """Render a complete synthetic calibration set from the digital twin (intrinsics,
    laser and hand-eye images, with the true calibration beside them)."""
    from core.sim.calibset import write_calibration_set

    if out.exists():
        raise _fail(FileExistsError(f"{out} already exists"))
    progress, step = _bar(14 + 12 + 10, "rendering")
    with progress:
        write_calibration_set(out, seed=seed, progress=step)
    console.print(f"wrote {out}; try:\n"
                  f"  seamteach calibrate intrinsics {out}/intrinsics/*.png --board 9x6 "
                  f"--square 1.0 -o {out}/calibration.json\n"
                  f"  seamteach calibrate laser {out}/laser/laser.json -c {out}/calibration.json\n"
                  f"  seamteach calibrate hand-eye {out}/handeye/handeye.json -c "
                  f"{out}/calibration.json")
