"""``seamteach export``: a taught path file into a robot program, with the same options
(``backend.schemas.ExportRequest``) and cell setup (``CellSetupModel``) as REST."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from pydantic import ValidationError
from rich.console import Console

from backend.schemas import CellSetupModel, ExportRequest, first_error
from core.errors import FormatError
from core.export import ExportError, export_path
from core.export.motion import summary_sentence

console = Console(stderr=True, soft_wrap=True)


#: the options' defaults: ExportRequest's (from core.export.ExportOptions); the ranges are
#: checked by ExportRequest (BadParameter naming the option)
_DEFAULTS: dict[str, float] = {k: f.default for k, f in ExportRequest.model_fields.items()
                               if isinstance(f.default, float)}


def export(
    path: Annotated[Path, typer.Argument(help="A seamteach-path/1 file.", exists=True,
                                         dir_okay=False)],
    out: Annotated[Path, typer.Option("--out", "-o", help="Program file to write (a "
                                      "folder: the program's own file name in it).")],
    format: Annotated[str, typer.Option("--format", "-f", help="abb, kuka, fanuc, yaskawa, "
                                        "urscript, gcode, gcode5, csv or json.")] = "abb",
    cell: Annotated[Path | None, typer.Option(help="The cell setup (JSON as GET /api/cell's "
                                              "'setup'); default: the built-in one.",
                                              exists=True, dir_okay=False)] = None,
    name: Annotated[str | None, typer.Option(help="Program name (default: the file's).")]
    = None,
    speed: Annotated[float, typer.Option(help="Weld speed, mm/s.")]
    = _DEFAULTS["speed_mm_s"],
    work: Annotated[float, typer.Option(help="Work angle, degrees.")] = _DEFAULTS["work_deg"],
    travel: Annotated[float, typer.Option(help="Travel angle, degrees (push > 0).")]
    = _DEFAULTS["travel_deg"],
    approach: Annotated[float, typer.Option(help="Approach/retract along the tool axis, "
                                            "mm.")] = _DEFAULTS["approach_mm"],
    tolerance: Annotated[float, typer.Option(help="Position tolerance of the motion, mm.")]
    = _DEFAULTS["chord_tolerance_mm"],
    orientation_tolerance: Annotated[float, typer.Option(help="Orientation tolerance, "
                                                         "degrees.")]
    = _DEFAULTS["orientation_tolerance_deg"],
    weld: Annotated[bool, typer.Option(help="Switch the arc on (default: a dry run).")]
    = False,
) -> None:
    """Write a robot program for a taught path (prints its summary)."""
    try:
        req = ExportRequest(format=format, name=name or path.stem, speed_mm_s=speed,
                            work_deg=work, travel_deg=travel, approach_mm=approach,
                            chord_tolerance_mm=tolerance,
                            orientation_tolerance_deg=orientation_tolerance, weld=weld)
        setup = CellSetupModel.model_validate_json(cell.read_text()) if cell else \
            CellSetupModel()
    except ValidationError as exc:
        raise typer.BadParameter(first_error(exc)) from None
    try:
        document = json.loads(path.read_text())
        result = export_path(document, req.format, req.options(path.stem, setup.to_core()))
    except (json.JSONDecodeError, FormatError, ExportError) as exc:
        console.print(f"[red]error:[/] {path}: {exc}")
        raise typer.Exit(2) from None
    target = out / result.filename if out.is_dir() else out
    target.write_bytes(result.content)
    if result.plan is not None:
        s = result.plan.summary(req.speed_mm_s, setup.reorient_speed_deg_s)
        console.print(f"{summary_sentence(s)}; {s['length_mm']:.1f} mm in "
                      f"{s['duration_s']:.1f} s")
    for note in result.notes:
        console.print(f"[yellow]note:[/] {note}")
    console.print(f"wrote {target}")
