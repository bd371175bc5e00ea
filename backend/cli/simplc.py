"""``seamteach sim-plc``: the simulated PLC (:mod:`core.sim.plc`) served on its own, as a
cell's PLC is another machine — a console (``seamteach serve --stage sim-plc`` starts one
beside it), the benches and docker-compose's ``sim-plc`` service connect to it over OPC UA."""

from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import typer

from backend.cli._console import console

if TYPE_CHECKING:
    from backend.settings import Settings

PASSWORD_ENV = "SEAMTEACH_SIM_PLC_PASSWORD"
#: the user the console logs in to its own simulated PLC with
SIM_USER = "seamteach"


@dataclass
class SimPlcProcess:
    """``seamteach sim-plc`` as a child of the console (``seamteach serve --stage
    sim-plc``): Sign & Encrypt with a password made for this run, its certificate trusted
    by the console (it started this PLC itself, so nothing is to be checked by hand)."""

    endpoint: str
    password: str
    process: subprocess.Popen[bytes]

    @classmethod
    def start(cls, settings: Settings, timeout_s: float = 60.0) -> SimPlcProcess:
        from core.sim.plc import APPLICATION_URI
        from core.stage.pki import application_certificate, trust_server

        pki = settings.pki_dir / "sim-plc"
        password = secrets.token_urlsafe(24)
        pki.mkdir(parents=True, exist_ok=True)
        log = (settings.data_dir / "sim-plc.log").open("ab")  # (the child's output)
        with tempfile.TemporaryDirectory() as tmp, log:
            ready = Path(tmp) / "endpoint"
            proc = subprocess.Popen(
                [sys.executable, "-m", "backend.cli", "sim-plc", "--port", "0", "--user",
                 SIM_USER, "--pki", str(pki), "--workpiece", settings.workpiece, "--seed",
                 str(settings.seed), "--ready-file", str(ready), "--exit-with-parent"],
                env={**os.environ, PASSWORD_ENV: password}, stdout=log,
                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            deadline = time.monotonic() + timeout_s
            while not ready.exists():  # (its imports: a few seconds)
                if proc.poll() is not None or time.monotonic() > deadline:
                    proc.kill()
                    raise RuntimeError("the simulated PLC did not start (see "
                                       f"{settings.data_dir / 'sim-plc.log'})")
                time.sleep(0.1)
            endpoint = ready.read_text()
        cert = application_certificate(pki, "sim-plc", APPLICATION_URI)
        trust_server(settings.pki_dir / "trusted", endpoint, cert.certificate.read_bytes())
        return cls(endpoint, password, proc)

    def settings(self) -> dict[str, Any]:
        """The console's settings for this PLC."""
        return {"stage_endpoint": self.endpoint, "stage_security": "sign_encrypt",
                "stage_user": SIM_USER, "stage_password": self.password}

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()


def sim_plc(
    host: Annotated[str, typer.Option(help="Address to bind.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=0, max=65535, help="OPC UA port (0: a free one; "
                                      "OPC UA's registered port is 4840).")] = 4840,
    security: Annotated[str, typer.Option(help="sign_encrypt (Basic256Sha256 Sign & Encrypt "
                                          "with user names) or none (anonymous, "
                                          "unencrypted: tests and demos only).")]
    = "sign_encrypt",
    user: Annotated[str | None, typer.Option(help="The user name seamteach logs in with "
                                             "(its password from $" + PASSWORD_ENV + ").")]
    = None,
    pki: Annotated[Path, typer.Option(help="Folder of the PLC's certificate (created).")]
    = Path("data/pki/sim-plc"),
    workpiece: Annotated[str | None, typer.Option(help="Start the axes where a run over "
                                                  "this simulated workpiece starts.")] = None,
    seed: Annotated[int, typer.Option(help="The workpiece's seed.")] = 0,
    watchdog: Annotated[float, typer.Option(min=0.01, max=60.0, help="Seamteach's heartbeat "
                                            "unchanged this long (s) stops the axes.")] = 0.5,
    ready_file: Annotated[Path | None, typer.Option(help="Written with the endpoint once "
                                                    "the server serves (for a parent "
                                                    "process).")] = None,
    cross_mode: Annotated[str, typer.Option(help="What CrossSetpoint is: velocity (mm/s) "
                                            "or position (mm; the cell setup's node map "
                                            "then says cross_mode position).")]
    = "velocity",
    exit_with_parent: Annotated[bool, typer.Option(help="End when the process that started "
                                                   "this one ends (however it ends).")]
    = False,
) -> None:
    """Serve the simulated PLC over OPC UA until interrupted (SIGINT, SIGTERM)."""
    from core.sim.plc import PlcParams, SimPlc

    if cross_mode not in ("velocity", "position"):
        raise typer.BadParameter("velocity or position", param_hint="--cross-mode")
    if security not in ("sign_encrypt", "none"):
        raise typer.BadParameter("sign_encrypt or none", param_hint="--security")
    mode: Literal["sign_encrypt", "none"] = "sign_encrypt" if security == "sign_encrypt" \
        else "none"
    users: dict[str, str] = {}
    if user is not None:
        password = os.environ.get(PASSWORD_ENV, "")
        if not password:
            raise typer.BadParameter(f"set ${PASSWORD_ENV} to the user's password",
                                     param_hint="--user")
        users[user] = password
    elif mode == "sign_encrypt":
        raise typer.BadParameter("Sign & Encrypt logs in with a user name: give --user "
                                 f"(and ${PASSWORD_ENV})", param_hint="--user")
    position = (0.0, 0.0)
    if workpiece is not None:
        from core.sim.plc_source import start_position
        from core.sim.workpieces import make_workpiece

        try:
            position = start_position(make_workpiece(workpiece, seed=seed))
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--workpiece") from None
    plc = SimPlc(params=PlcParams(watchdog_s=watchdog,
                                  cross_mode="position" if cross_mode == "position"
                                  else "velocity"), host=host, port=port, security=mode,
                 users=users, pki_dir=pki, position=position)
    try:
        endpoint = plc.start()
    except RuntimeError as exc:
        console.print(f"[red]error:[/] {exc}")
        raise typer.Exit(1) from None
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    if exit_with_parent:
        parent = os.getppid()

        def watch_parent() -> None:
            while not done.wait(0.5):
                if os.getppid() != parent:  # (re-parented: the parent has ended)
                    done.set()

        threading.Thread(target=watch_parent, name="parent-watch", daemon=True).start()
    thumb = ""
    if plc.certificate_der:
        from core.stage.pki import thumbprint

        thumb = f", certificate {thumbprint(plc.certificate_der)}"
    console.print(f"simulated PLC on {endpoint} ({mode}{thumb}); Ctrl-C ends it")
    if ready_file is not None:
        partial = ready_file.with_name(ready_file.name + ".partial")
        partial.write_text(endpoint)
        partial.replace(ready_file)  # (a reader sees the whole endpoint or nothing)
    done.wait()
    plc.stop()
