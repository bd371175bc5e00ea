"""``seamteach batch …``: re-teach an archive of recordings on Dask, and the regression
report between two runs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from backend.cli._console import console

app = typer.Typer(help="Re-teach archived recordings on a Dask cluster, and compare runs.",
                  no_args_is_help=True)


def _overrides(settings: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in settings:
        name, eq, value = item.partition("=")
        if not eq or not name.strip():
            raise typer.BadParameter(f"{item!r}: give NAME=VALUE, e.g. groove.window=6",
                                     param_hint="--set")
        out[name.strip()] = value.strip()
    from core.archive.reteach import apply_overrides
    from core.teach.session import TeachParams

    try:
        apply_overrides(TeachParams(), out)
    except ValueError as exc:
        raise typer.BadParameter(str(exc).removeprefix("--set "), param_hint="--set") from None
    return out


@app.command()
def replay(
    archive: Annotated[Path, typer.Argument(help="Folder with recordings (searched below).",
                                            exists=True, file_okay=False)],
    out: Annotated[Path, typer.Option("--out", "-o", help="Results folder (created; a "
                                      "rerun skips what is done).")],
    scheduler: Annotated[str | None, typer.Option(help="An existing cluster's scheduler, "
                                                  "e.g. tcp://host:8786 (default: a local "
                                                  "cluster on this machine).")] = None,
    workers: Annotated[int | None, typer.Option(min=1, max=256, help="Worker processes of "
                                                "the local cluster (default: one per "
                                                "core).")] = None,
    connect_timeout: Annotated[float, typer.Option(min=0.1, max=600.0, help="Seconds to "
                                                   "reach --scheduler.")] = 30.0,
    settings: Annotated[list[str] | None, typer.Option(
        "--set", help="A teaching setting, e.g. groove.window=6 (repeatable).")] = None,
    spec: Annotated[Path | None, typer.Option(
        help="A joint specification (JSON as POST /api/specs): the summary gets each "
        "recording's verdict, worst gap and worst step.", exists=True,
        dir_okay=False)] = None,
) -> None:
    """Re-teach every recording under ARCHIVE; paths, summary.json and summary.csv in OUT."""
    from backend.services.batch import BatchRun, dask_problem, run_batch

    overrides = _overrides(settings or [])
    judged = None
    if spec is not None:
        from pydantic import ValidationError

        from backend.schemas import first_error
        from backend.schemas.inspection import JointSpecModel
        try:
            judged = JointSpecModel.model_validate_json(spec.read_bytes()).to_core()
        except ValidationError as exc:
            raise typer.BadParameter(f"--spec: {first_error(exc)}") from None
    problem = dask_problem()
    if problem is not None:
        console.print(f"[red]error:[/] {problem}")
        raise typer.Exit(2)
    progress = Progress(TextColumn("re-teaching"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                        console=console)
    state: dict[str, Any] = {}

    def started(run: BatchRun, todo: int) -> None:
        if run.dashboard:
            console.print(f"Dask dashboard: {run.dashboard}")
        console.print(f"{run.recordings} recordings, {run.skipped} done before with these "
                      f"settings, {todo} to re-teach")
        import time

        state["t0"] = time.perf_counter()
        state["task"] = progress.add_task("re-teaching", total=todo, rate="")
        progress.start()

    def finished(row: dict[str, Any], run: BatchRun) -> None:
        import time

        rate = run.frames / max(time.perf_counter() - state["t0"], 1e-9)
        progress.update(state["task"], advance=1, rate=f"{rate:.0f} frames/s")
        if row.get("status") != "ok":
            progress.console.print(f"[yellow]{escape(str(row['recording']))}:[/] "
                                   f"{escape(str(row.get('reason')))}")

    try:
        run = run_batch(archive, out, overrides=overrides, scheduler=scheduler,
                        workers=workers, connect_timeout_s=connect_timeout,
                        on_start=started, on_row=finished, spec=judged)
    except OSError as exc:  # no scheduler there, or the results folder cannot be written
        console.print(f"[red]error:[/] {escape(str(exc))}")
        raise typer.Exit(1) from None
    finally:
        progress.stop()
    console.print(f"re-taught {run.taught}, failed {run.failed}, skipped {run.skipped} of "
                  f"{run.recordings} in {run.seconds:.1f} s"
                  + (f" ({run.frames / run.seconds:.0f} frames/s)" if run.seconds > 0 and
                     run.frames else "")
                  + f"; summary in {out / 'summary.csv'}")
    if judged is not None:
        verdicts = [r.get("verdict") for r in run.rows]
        console.print(f"against {escape(judged.name)}: {verdicts.count('go')} go, "
                      f"{verdicts.count('no-go')} no-go")


@app.command()
def compare(
    results_a: Annotated[Path, typer.Argument(help="Results of the earlier run.",
                                              exists=True, file_okay=False)],
    results_b: Annotated[Path, typer.Argument(help="Results of the later run.",
                                              exists=True, file_okay=False)],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Also write the report "
                                             "(.csv or .json).")] = None,
    top: Annotated[int, typer.Option(min=1, help="Rows shown.")] = 30,
) -> None:
    """Per recording, how far run B's path lies from run A's: worst first."""
    from core.archive.results import ResultsFolder, regression, regression_csv
    from core.formats.atomic import atomic_write_text

    rows = regression(ResultsFolder(results_a), ResultsFolder(results_b))
    if not rows:
        console.print("[red]error:[/] no results in either folder")
        raise typer.Exit(1)
    table = Table(title=f"{results_b} against {results_a} (worst first)")
    for column in ("recording", "status", "max mm", "rms mm", "points A", "points B"):
        table.add_column(column)
    for r in rows[:top]:
        table.add_row(escape(r["recording"]), escape(r["status"]), _num(r["max_mm"]),
                      _num(r["rms_mm"]), _num(r["points_a"]), _num(r["points_b"]))
    Console().print(table)
    if len(rows) > top:
        console.print(f"(+{len(rows) - top} more; --out writes them all)")
    if out is not None:
        text = json.dumps(rows, indent=1) if out.suffix == ".json" else regression_csv(rows)
        atomic_write_text(out, text)
        console.print(f"wrote {out}")


def _num(v: Any) -> str:
    return "" if v is None else str(v)
