"""``seamteach export`` and ``seamteach check``: a taught path file into a robot program,
and whether the cell's robot can run it, with the same options
(``backend.schemas.ExportRequest``) and cell setup (``CellSetupModel``) as REST."""

from __future__ import annotations

import functools
import inspect
import json
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from pydantic import ValidationError
from rich.table import Table

from backend.cli._console import console
from backend.errors import Invalid, Unavailable
from backend.schemas import CellSetupModel, CheckRequest, ExportRequest, first_error
from backend.services import library
from core.errors import FormatError
from core.export.motion import ExportCancelled, summary_sentence

#: the motion options of ``export`` and ``check``: ExportRequest's field → the option
#: (defaults, ranges and help from the one declaration, core.export.ExportOptions; the
#: ranges are checked by ExportRequest, BadParameter naming the option)
MOTION_OPTIONS = {"speed_mm_s": "--speed", "work_deg": "--work", "travel_deg": "--travel",
                  "approach_mm": "--approach", "chord_tolerance_mm": "--tolerance",
                  "orientation_tolerance_deg": "--orientation-tolerance"}


def motion_options(*, weld: bool) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """A command with the export's motion options (:data:`MOTION_OPTIONS`, and ``--weld``
    when ``weld``) added to its own; it gets them as one ``motion`` dict of
    ExportRequest's fields."""
    names = dict(MOTION_OPTIONS, **({"weld": "--weld"} if weld else {}))

    def decorate(command: Callable[..., None]) -> Callable[..., None]:
        hints = typing.get_type_hints(command, include_extras=True)
        own = [p.replace(annotation=hints[p.name])
               for p in inspect.signature(command).parameters.values() if p.name != "motion"]
        added = []
        for field, flag in names.items():
            info = ExportRequest.model_fields[field]
            kind = bool if isinstance(info.default, bool) else float
            help_text = (info.description or field)[:1].upper() + (info.description or "")[1:]
            if kind is bool:
                flag = f"{flag}/--no-{flag.removeprefix('--')}"
            added.append(inspect.Parameter(
                field, inspect.Parameter.KEYWORD_ONLY, default=info.default,
                annotation=Annotated[kind, typer.Option(flag, help=help_text + ".")]))

        @functools.wraps(command)
        def run(**kwargs: Any) -> None:
            motion = {f: kwargs.pop(f) for f in names}
            command(**kwargs, motion=motion)

        params = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in own] + added
        run.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
        run.__annotations__ = {p.name: p.annotation for p in params}
        del run.__wrapped__  # typer reads this signature, not the command's
        return run

    return decorate


PathArg = Annotated[Path, typer.Argument(help="A seamteach-path/1 file.", exists=True,
                                         dir_okay=False)]
CheckArg = Annotated[Path, typer.Argument(
    help="A seamteach-path/1 file (the program check) or a recording folder (validated, "
    "every frame decoded).", exists=True)]
CellOpt = Annotated[Path | None, typer.Option(help="The cell setup (JSON as GET /api/cell's "
                                              "'setup'); default: the built-in one.",
                                              exists=True, dir_okay=False)]
NameOpt = Annotated[str | None, typer.Option(help="Program name (default: the file's).")]
UrdfOpt = Annotated[Path | None, typer.Option(
    "--robot-urdf", help="The URDF of robot model 'urdf' (as the server's "
    "SEAMTEACH_ROBOT_URDF).", exists=True, dir_okay=False)]


def _inputs(model: type[ExportRequest], path: Path, cell: Path | None, fields: dict[str, Any]
            ) -> tuple[Any, ExportRequest, CellSetupModel]:
    """The document, the request (``model`` of ``fields``) and the cell setup; a bad
    option or cell file is a BadParameter naming it, a bad path file exit 2."""
    try:
        req = model(**fields)
        setup = CellSetupModel.model_validate_json(cell.read_text()) if cell else \
            CellSetupModel()
    except ValidationError as exc:
        raise typer.BadParameter(first_error(exc)) from None
    try:
        return json.loads(path.read_text()), req, setup
    except json.JSONDecodeError as exc:
        console.print(f"[red]error:[/] {path}: {exc}")
        raise typer.Exit(2) from None


@motion_options(weld=True)
def export(
    path: PathArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Program file to write (a "
                                      "folder: the program's own file name in it).")],
    format: Annotated[str, typer.Option("--format", "-f", help="abb, kuka, fanuc, yaskawa, "
                                        "urscript, gcode, gcode5, csv or json.")] = "abb",
    cell: CellOpt = None,
    name: NameOpt = None,
    robot_urdf: UrdfOpt = None,
    motion: dict[str, Any] | None = None,
) -> None:
    """Write a robot program for a taught path (prints its summary). With a robot in the
    cell setup the program is checked on it and written with the checked configuration."""
    document, req, setup = _inputs(ExportRequest, path, cell, dict(
        format=format, name=name or path.stem, **(motion or {})))
    try:
        result, checked = library.program(document, req.format, req.options(
            path.stem, setup.to_core()), robot_urdf=robot_urdf)
    except (Invalid, FormatError, ExportCancelled) as exc:
        console.print(f"[red]error:[/] {path}: {exc}")
        raise typer.Exit(2) from None
    target = out / result.filename if out.is_dir() else out
    target.write_bytes(result.content)
    if result.plan is not None:
        s = result.plan.summary(req.speed_mm_s, setup.reorient_speed_deg_s)
        console.print(f"{summary_sentence(s)}; {s['length_mm']:.1f} mm in "
                      f"{s['duration_s']:.1f} s")
    if checked is not None:
        console.print(f"checked on {checked.title}: " + (
            "no flag" if checked.ok else "flags " + ", ".join(checked.flags)))
    for note in result.notes:
        console.print(f"[yellow]note:[/] {note}")
    console.print(f"wrote {target}")


@motion_options(weld=False)
def check(
    path: CheckArg,
    robot: Annotated[str | None, typer.Option(help="ur5e, ur10e, kr16_2, irb140 or urdf "
                                              "(default: the cell setup's robot).")] = None,
    format: Annotated[str, typer.Option("--format", "-f", help="abb, kuka, fanuc, yaskawa "
                                        "or urscript.")] = "urscript",
    cell: CellOpt = None,
    robot_urdf: UrdfOpt = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write the report as JSON "
                                             "(GET /api/paths/{id}/export/check's).")] = None,
    motion: dict[str, Any] | None = None,
) -> None:
    """Can the robot run the program? Per target and stretch: reach, joint limits,
    singularities, configuration changes, joint speeds; the cycle time; a placement that
    removes what the placement causes. Exit code 0: no flag, 3: flagged. A recording
    folder instead: validated, every frame decoded (exit 1 when invalid)."""
    if path.is_dir():
        from backend.cli.recording import check_recording

        check_recording(path)
        return
    document, req, setup = _inputs(CheckRequest, path, cell, dict(
        format=format, robot=robot, name=path.stem, **(motion or {})))
    assert isinstance(req, CheckRequest)
    try:
        checked = library.check_document(document, path.stem, req, setup.to_core(),
                                         robot_urdf=robot_urdf)
    except (Invalid, Unavailable, FormatError) as exc:
        console.print(f"[red]error:[/] {path}: {exc}")
        raise typer.Exit(2) from None
    report = checked.report()
    if out is not None:
        out.write_text(report.model_dump_json(indent=1))
    w = report.worst
    table = Table(title=f"{report.title}: {report.format} program of {path.name}")
    table.add_column("check")
    table.add_column("worst")
    table.add_row("reach", f"{w.unreachable_samples} of {report.samples} samples out of reach")
    table.add_row("joint limits", "-" if w.joint_limit_deg is None else
                  f"{w.joint_limit_deg:.1f} deg from a limit (joint {w.joint_limit_joint})")
    table.add_row("singularities", "-" if w.wrist_deg is None else
                  f"wrist {w.wrist_deg:.1f} deg, elbow {w.elbow_deg:.1f} deg, "
                  f"shoulder {w.shoulder_mm:.0f} mm")
    table.add_row("configuration", f"{w.configuration_changes} changes")
    table.add_row("joint speed", f"{100 * w.joint_speed_ratio:.0f} % of joint "
                  f"{w.joint_speed_joint}'s maximum")
    table.add_row("cycle time", f"{report.cycle_time_s:.1f} s (weld {report.weld_time_s:.1f} s)")
    console.print(table)
    for s in report.stretches:
        console.print(f"[red]{s.flag}[/] {s.from_mm:.1f}–{s.to_mm:.1f} mm (targets "
                      f"{s.first_target}–{s.last_target}): worst {s.worst:g} {s.unit}")
    if report.suggestion is not None:
        g = report.suggestion
        console.print(f"suggestion: turn the work object {g.rotation_deg:+g} deg about the "
                      f"vertical through the seam (work_object.pose position "
                      f"{g.work_object_pose.position_mm} mm, rpy {g.work_object_pose.rpy_deg}"
                      f" deg): removes {', '.join(g.removes)}")
    console.print("[green]ok[/]: the robot can run it" if report.ok else
                  "[red]flagged[/]: " + ", ".join(report.flags))
    raise typer.Exit(0 if report.ok else 3)
