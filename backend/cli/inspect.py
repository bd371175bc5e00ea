"""``seamteach inspect``: is a taught path's seam weldable as fitted up? The verdict and
the report file, with the same specification (``JointSpecModel``) and options
(``InspectionRequest``) as REST."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from pydantic import ValidationError
from rich.table import Table

from backend.cli._console import console
from backend.errors import Invalid
from backend.reports import render
from backend.schemas import first_error
from backend.schemas.inspection import InspectionRequest, JointSpecModel
from backend.services import inspection
from core.errors import FormatError
from core.formats.pathfile import load_path

FORMATS = ("pdf", "html", "csv", "json")


def _read(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        console.print(f"[red]error:[/] {what} {path}: {exc}")
        raise typer.Exit(2) from None


def inspect(
    path: Annotated[Path, typer.Argument(help="A seamteach-path/1 file.", exists=True,
                                         dir_okay=False)],
    spec: Annotated[Path | None, typer.Option(
        help="The joint specification (JSON as POST /api/specs).", exists=True,
        dir_okay=False)] = None,
    preset: Annotated[str | None, typer.Option(help="iso5817 or laser (instead of "
                                               "--spec).")] = None,
    thickness: Annotated[float | None, typer.Option(help="Sheet thickness t, mm (with a "
                                                    "preset or the --*-max limits).")] = None,
    level: Annotated[str, typer.Option(help="ISO 5817 quality level B, C or D.")] = "B",
    spot: Annotated[float | None, typer.Option(help="Laser spot diameter, mm.")] = None,
    gap_max: Annotated[float | None, typer.Option(help="Custom gap limit, mm.")] = None,
    step_max: Annotated[float | None, typer.Option(help="Custom high-low limit, mm.")] = None,
    offset_max: Annotated[float | None, typer.Option(help="Custom offset limit, mm.")] = None,
    reference: Annotated[Path | None, typer.Option(
        help="A reference seamteach-path/1 file (the offset and straightness).",
        exists=True, dir_okay=False)] = None,
    risk: Annotated[float, typer.Option(help="Pass only where P(exceed) ≤ risk.")] = 0.05,
    operator: Annotated[str, typer.Option(help="Operator's text for the report.")] = "",
    out: Annotated[Path | None, typer.Option("--out", "-o", help="The report: .pdf, .html, "
                                             ".csv or .json by its suffix.")] = None,
) -> None:
    """The seam's verdict against a joint specification: go / no-go, the stretches out of
    window, coverage and statistics; the report written by --out's suffix. Exit code 0:
    go, 3: no-go, 2: a bad file or option."""
    fmt = None
    if out is not None:
        fmt = out.suffix.lower().lstrip(".")
        if fmt not in FORMATS:
            raise typer.BadParameter(f"--out: a .pdf, .html, .csv or .json file, got '{out}'")
    try:
        req = InspectionRequest(preset=preset, thickness_mm=thickness, level=level,
                                spot_diameter_mm=spot, gap_max_mm=gap_max,
                                step_max_mm=step_max, offset_max_mm=offset_max, risk=risk,
                                operator=operator)
        stored = JointSpecModel.model_validate(_read(spec, "specification")) if spec else None
    except ValidationError as exc:
        raise typer.BadParameter(first_error(exc)) from None
    inline = req.inline_spec()
    if stored is not None and inline is not None:
        raise typer.BadParameter("--spec: give a specification file or a preset / --*-max "
                                 "limits, not both")
    judged = stored.to_core() if stored is not None else inline
    if judged is None:
        raise typer.BadParameter("--spec: give a specification file, a --preset or --gap-max"
                                 " / --step-max / --offset-max with --thickness")
    document = _read(path, "path")
    try:
        ref = load_path(reference).p if reference is not None else None
        report = inspection.inspect_document(document, judged, req, reference=ref,
                                             name=path.stem, seam=path.stem)
    except (Invalid, FormatError) as exc:
        console.print(f"[red]error:[/] {path}: {exc}")
        raise typer.Exit(2) from None
    table = Table(title=f"{path.name} against {judged.name}")
    for col in ("quantity", "limit (mm)", "min", "median", "p95", "max"):
        table.add_column(col)
    for q, lim in report.limits_mm.items():
        s = report.stats.get(q)
        table.add_row(q, f"{lim:.4f}", *(("-",) * 4 if s is None else (
            f"{s.min_mm:.4f}", f"{s.median_mm:.4f}", f"{s.p95_mm:.4f}", f"{s.max_mm:.4f}")))
    console.print(table)
    console.print(f"coverage {report.coverage_pct:.1f} % measured")
    for w in report.stretches:
        console.print(f"[red]{w.quantity}[/] out of window {w.from_mm:.2f}–{w.to_mm:.2f} mm: "
                      f"worst {w.worst_mm:.4f} mm (limit {w.limit_mm:.4f})")
    if out is not None and fmt is not None:
        out.write_bytes(render(report, fmt).content)  # type: ignore[arg-type]
        console.print(f"wrote {out}")
    console.print(("[green]GO[/]: " if report.go else "[red]NO-GO[/]: ") + report.reason)
    console.print(f"[dim]{report.disclaimer}[/]")
    raise typer.Exit(0 if report.go else 3)
