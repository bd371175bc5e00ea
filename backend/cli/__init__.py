"""The ``seamteach`` command line."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

from backend.cli._console import console, progress
from core.teach.sources import (
    FRAME_RATE_BOUNDS,
    FRAME_RATE_FPS,
    TRAVEL_SPEED_BOUNDS,
    TRAVEL_SPEED_MM_MIN,
)
from core.version import package_version

app = typer.Typer(help="seamteach: vision-aided 3D path teaching for narrow butt joints.",
                  no_args_is_help=True, add_completion=False)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"seamteach {package_version()}")
        raise typer.Exit()


@app.callback()
def _main(
    version_: Annotated[bool, typer.Option("--version", callback=_version_callback,
                                           is_eager=True, help="Print the version and exit.")]
    = False,
) -> None:
    """seamteach: vision-aided 3D path teaching for narrow butt joints."""


@app.command()
def record(
    out: Annotated[Path, typer.Option("--out", help="Recording folder to create.")],
    workpiece: Annotated[str, typer.Option(help="flat, s_curve, corner, saddle or lifted.")]
    = "saddle",
    frames: Annotated[int | None, typer.Option(min=1, help="Frames to record "
                                               "(default: the whole seam).")] = None,
    seed: Annotated[int, typer.Option(help="Seed of defects, texture and noise.")] = 0,
    speed: Annotated[float, typer.Option(min=TRAVEL_SPEED_BOUNDS.lo, max=TRAVEL_SPEED_BOUNDS.hi,
                                         help="Travel speed, mm/min.")]
    = TRAVEL_SPEED_MM_MIN,
    fps: Annotated[float, typer.Option(min=FRAME_RATE_BOUNDS.lo, max=FRAME_RATE_BOUNDS.hi,
                                       help="Frame rate, 1/s.")] = FRAME_RATE_FPS,
    gap: Annotated[float, typer.Option(min=0.01, max=0.5, help="Gap width, mm.")] = 0.06,
    material: Annotated[str | None, typer.Option(help="stainless or aluminium "
                                                 "(default: the workpiece's).")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing folder.")] = False,
) -> None:
    """Record a simulated open-loop teaching run (with ground_truth.json)."""
    from core.sim.openloop import frames_for_range
    from core.sim.record import record as record_run
    from core.sim.workpieces import make_workpiece

    try:
        wp = make_workpiece(workpiece, seed=seed, gap=gap, material=material)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    if out.exists() and not overwrite:
        console.print(f"[red]error:[/] {out} already exists (use --overwrite to replace it)")
        raise typer.Exit(2)
    total = frames or frames_for_range(wp, speed, fps)
    needed = frames_for_range(wp, speed, fps)
    if total > needed:
        console.print(f"[yellow]note:[/] the teaching range of '{wp.name}' is covered in "
                      f"{needed} frames; the last {total - needed} look past it")
    with progress() as bar:
        task = bar.add_task(f"recording {wp.name}", total=total)
        summary = record_run(wp, out, total, speed, fps, seed, overwrite=overwrite,
                             progress=lambda done, _n: bar.update(task, completed=done))
    console.print(f"wrote {summary.frames} frames ({summary.led_frames} LED, seam visible in "
                  f"{summary.seam_frames}) covering {summary.seconds:.2f} s to {summary.out}")


@app.command()
def cameras(
    emulation: Annotated[bool, typer.Option(help="Also list pylon's camera emulation.")]
    = False,
) -> None:
    """The Basler cameras pylon enumerates (serial, model), as GET /api/cameras lists them."""
    import os

    from rich.table import Table

    from backend.runtime.cameras import cameras as camera_list

    if emulation:
        os.environ.setdefault("PYLON_CAMEMU", "1")
    found = camera_list()
    if not found.available:
        console.print(f"[red]no camera SDK:[/] {found.reason}")
        raise typer.Exit(1)
    table = Table(title="Basler cameras")
    for column in ("serial", "model", "name", "interface"):
        table.add_column(column)
    for c in found.cameras:
        table.add_row(c.serial, c.model, c.name, c.device_class)
    Console().print(table)
    if not found.cameras:
        console.print("no camera found (connected, powered, not open in another program?)")


@app.command()
def serve(
    host: Annotated[str | None, typer.Option(help="Address to bind (default 127.0.0.1).")]
    = None,
    api_port: Annotated[int | None, typer.Option("--port", "--api-port",
                                                 help="REST API port (default 8000).")] = None,
    viser_port: Annotated[int | None, typer.Option(help="The viser server's internal port on "
                                                    "the loopback (default: any free one; "
                                                    "browsers use /console/).")] = None,
    data: Annotated[Path | None, typer.Option("--data", help="Data folder (taught paths, "
                                              "calibration, recordings; default ./data).")]
    = None,
    workpiece: Annotated[str | None, typer.Option(help="Simulated workpiece.")] = None,
    stage: Annotated[str | None, typer.Option(help="sim-plc: start the simulated PLC as a "
                                              "process beside the console and use its stage "
                                              "over OPC UA (Sign & Encrypt, its certificate "
                                              "trusted: this command started it).")] = None,
) -> None:
    """Start the console (REST API + viser scene) on the simulated sensor."""
    import uvicorn

    from backend.app import create_app
    from backend.settings import Settings
    from core.sim.workpieces import canonical_name

    overrides: dict[str, Any] = {k: v for k, v in {
        "host": host, "api_port": api_port, "viser_port": viser_port, "workpiece": workpiece,
        "data_dir": data}.items() if v is not None}
    from pydantic import ValidationError

    from backend.schemas import first_error

    try:
        settings = Settings(**overrides)
    except ValidationError as exc:  # beyond the loopback without a token, an empty token
        console.print(f"[red]error:[/] {first_error(exc)}")  # one line, never a dump
        raise typer.Exit(2) from None
    try:
        canonical_name(settings.workpiece)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    if stage not in (None, "sim-plc"):
        raise typer.BadParameter("sim-plc (or leave it out)", param_hint="--stage")
    plc = None
    if stage == "sim-plc":
        from backend.cli.simplc import SimPlcProcess

        try:
            plc = SimPlcProcess.start(settings)
        except RuntimeError as exc:
            console.print(f"[red]error:[/] {exc}")
            raise typer.Exit(1) from None
        settings = Settings(**{**overrides, **plc.settings()})
    from backend.db.engine import DatabaseFileError, open_database

    try:  # before the server: a bad database or a full disk is one line, not a traceback
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        open_database(settings.database).dispose()
    except DatabaseFileError as exc:
        console.print(f"[red]error:[/] {exc}")
        raise typer.Exit(1) from None
    except OSError as exc:
        console.print(f"[red]error:[/] {settings.data_dir}: {exc.strerror or exc}")
        raise typer.Exit(1) from None
    console.print(f"seamteach {package_version()}: API on "
                  f"http://{settings.host}:{settings.api_port}, "
                  f"console on http://{settings.host}:{settings.api_port}/console/ "
                  f"(simulated sensor, workpiece '{settings.workpiece}')"
                  + (f"; the simulated PLC on {settings.stage_endpoint}" if plc else ""))
    # SIGTERM: open streams (server-sent events) are cut after GRACEFUL_S, so the server
    # always ends within a few seconds
    web = create_app(settings)

    class Server(uvicorn.Server):
        def handle_exit(self, sig: int, frame: Any) -> None:
            web.state.stopping.set()  # the event streams end now, not at the timeout
            super().handle_exit(sig, frame)

    try:
        Server(uvicorn.Config(web, host=settings.host, port=settings.api_port,
                              log_level="info", timeout_graceful_shutdown=GRACEFUL_S)).run()
    finally:  # (uvicorn ends a SIGTERM'd process by the signal: then the PLC ends itself,
        if plc is not None:  # --exit-with-parent)
            plc.stop()


#: seconds that open requests get to finish after SIGTERM
GRACEFUL_S = 2


@app.command("prepare-kernels")
def prepare_kernels() -> None:
    """Compile the vision kernels into their cache now (at install: an image build, a
    fresh clone) so that no server waits for them; where ``NUMBA_CACHE_DIR`` points, else
    beside the sources. The server does the same at start when they are missing."""
    from core.sim.kernels import KernelPreparation

    prep = KernelPreparation().start()
    with progress() as bar:
        task = bar.add_task("preparing the vision kernels", total=None)
        while not prep.wait(0.2):
            p = prep.progress
            bar.update(task, completed=p.done, total=p.total or None)
        p = prep.progress
        bar.update(task, completed=p.total, total=p.total)
    if p.state != "ready":
        console.print(f"[red]error:[/] {p.reason}")
        raise typer.Exit(1)
    console.print(f"{p.total} kernels ready ({p.compiled} compiled now, the rest from the "
                  "cache)" + (f"; note: {p.reason}" if p.reason else ""))


from backend.cli.batch import app as _batch_app  # noqa: E402
from backend.cli.calibrate import app as _calibrate_app  # noqa: E402
from backend.cli.export import check, export  # noqa: E402
from backend.cli.inspect import inspect  # noqa: E402
from backend.cli.parameters import parameters  # noqa: E402
from backend.cli.simplc import sim_plc  # noqa: E402
from backend.cli.teach import replay, teach  # noqa: E402

app.add_typer(_calibrate_app, name="calibrate")
app.add_typer(_batch_app, name="batch")
app.command()(teach)
app.command()(replay)
app.command()(export)
app.command()(check)
app.command()(inspect)
app.command()(parameters)
app.command("sim-plc")(sim_plc)


def main() -> None:
    app()

