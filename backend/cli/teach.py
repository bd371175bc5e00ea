"""``seamteach teach`` (closed loop on the twin) and ``seamteach replay`` (a recording)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from pydantic import ValidationError
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from backend.cli._console import console
from backend.schemas import StartTeaching, option_error
from core.errors import FormatError
from core.sim.workpieces import WORKPIECES
from core.teach.sources import FRAME_RATE_FPS, TRAVEL_SPEED_MM_MIN
from core.teach.tracking import TrackingParams


def _watch(session, total: int, what: str):
    """Start ``session`` and show its progress until it ends; the final state."""
    bar = Progress(TextColumn(what), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                   TextColumn("{task.fields[info]}"), console=console)
    with bar:
        task = bar.add_task(what, total=total, info="")
        session.start()
        try:
            while session.alive:
                st = session.snapshot()
                bar.update(task, completed=min(st.frames, total),
                           info=f"{len(st.raw_points)} points")
                time.sleep(0.1)
        except KeyboardInterrupt:
            console.print("stopping…")
            session.stop(5.0)
        session.join()
        st = session.snapshot()
        bar.update(task, completed=min(st.frames, total))
    return st


def _summary(st, out: Path) -> None:
    path = st.path
    table = Table(title=f"{st.source}: {st.state} ({st.reason})")
    table.add_column("")
    table.add_column("", justify="right")
    errors = np.array([e for _, e in st.tracking]) if st.tracking else np.zeros(0)
    rows = [("frames (LED / laser / dropped)",
             f"{st.frames} ({st.led_frames} / {st.laser_frames} / {st.dropped})"),
            ("path points", str(len(path) if path is not None else 0)),
            ("raw points", str(len(st.raw_points))),
            ("path length", f"{path.length_mm:.1f} mm" if path is not None else "-"),
            ("mean |tracking error|", f"{np.mean(np.abs(errors)):.3f} mm" if errors.size
             else "-"),
            ("frames / s", f"{st.fps:.1f}")]
    rows += [(f"{k} (ms)", f"{v:.2f}") for k, v in st.timings_ms.items()]
    for r in rows:
        table.add_row(*r)
    console.print(table)
    if st.last_problem:
        console.print(f"[yellow]last problem:[/] {st.last_problem}")
    console.print(f"wrote {out}")


def _write(session, st, out: Path) -> None:
    from core.formats.pathfile import save_path
    from core.teach.session import result_document

    # (the detections streamed from the session's log: a long run's would not fit)
    save_path(result_document(session, st, detections=False), out, session.detections)


#: the start model's fields as this command's options
OPTIONS = {"source.workpiece": "--workpiece", "source.seed": "--seed", "speed_mm_min": "--speed",
            "fps": "--fps", "kp": "--kp", "ki": "--ki"}


def teach(
    out: Annotated[Path, typer.Option("--out", "-o", help="Path file to write.")],
    workpiece: Annotated[str, typer.Option(help=f"One of {', '.join(WORKPIECES)}.")]
    = "saddle",
    speed: Annotated[float, typer.Option(help="Travel speed, mm/min.")] = TRAVEL_SPEED_MM_MIN,
    fps: Annotated[float, typer.Option(help="Frame rate, 1/s.")] = FRAME_RATE_FPS,
    seed: Annotated[int, typer.Option(help="Seed of defects, texture and noise.")] = 0,
    kp: Annotated[float, typer.Option(help="PI gain, (mm/min)/mm.")] = TrackingParams.kp,
    ki: Annotated[float, typer.Option(help="PI gain, (mm/min)/(mm·update).")]
    = TrackingParams.ki,
    record: Annotated[Path | None, typer.Option(help="Also record the run to this "
                                                "folder.")] = None,
    realtime: Annotated[bool, typer.Option(help="Pace frames at the frame rate.")] = False,
) -> None:
    """A closed-loop teaching run on the simulated sensor and stage (headless). The
    options are checked by the start model of ``POST /api/teach/start`` (same ranges) and
    the source is opened as REST and the console open it (``backend.services.teaching.sources``)."""
    from backend.services.teaching.sources import SourcePlace, open_source, teach_params
    from core.formats.recording import RecordingWriter
    from core.sim.openloop import frames_for_range
    from core.teach.session import TeachingSession

    try:
        req = StartTeaching.model_validate({
            "source": {"kind": "simulated", "workpiece": workpiece, "seed": seed,
                       "realtime": realtime},
            "speed_mm_min": speed, "fps": fps, "kp": kp, "ki": ki})
    except ValidationError as exc:
        raise typer.BadParameter(option_error(exc, OPTIONS)) from None
    if record is not None and record.exists():
        console.print(f"[red]error:[/] {record} already exists")
        raise typer.Exit(2)
    here = Path.cwd()
    opening = open_source(req, SourcePlace(data_dir=here,
                                           calibration_file=here / "calibration.json"))
    assert opening.workpiece is not None  # (a simulated source)
    src = opening.opened()  # the sensor's process started here: the CLI waits anyway
    recorder = RecordingWriter(record, src.calibration, req.fps, {
        "speed_mm_min": req.speed_mm_min, "source": "seamteach teach (simulator, closed loop)"}) \
        if record is not None else None
    session = TeachingSession(src, teach_params(req), recorder=recorder)
    step_mm = req.speed_mm_min / 60.0 / req.fps
    total = frames_for_range(opening.workpiece, req.speed_mm_min, req.fps) + int(12.0 / step_mm)
    st = _watch(session, total, "teaching")
    if st.state == "error":
        console.print(f"[red]error:[/] {st.reason}")
        raise typer.Exit(1)
    _write(session, st, out)
    _summary(st, out)


def replay(
    recording: Annotated[Path, typer.Argument(help="Recording folder.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Path file to write.")],
) -> None:
    """Teach from a recording, as fast as possible; writes the path with one detection
    per LED frame."""
    from core.teach.session import TeachingSession
    from core.teach.sources import RecordingSource

    try:
        src = RecordingSource(recording)
    except FormatError as exc:
        console.print(f"[red]invalid recording:[/] {exc}")
        raise typer.Exit(1) from None
    session = TeachingSession(src)
    st = _watch(session, len(src), "replay")
    if st.state == "error":
        console.print(f"[red]error:[/] {st.reason}")
        raise typer.Exit(1)
    _write(session, st, out)
    _summary(st, out)
