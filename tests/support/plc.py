"""The simulated PLC as its own process (``seamteach sim-plc``), as a cell's PLC is another
machine: the tests' sessions and the PLC do not share an interpreter. Faults are injected
and cleared by the PLC's methods, called over OPC UA as its HMI would."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from tests.support.wait import wait_until


@dataclass(frozen=True)
class PlcProcess:
    endpoint: str
    pki_dir: Path
    process: subprocess.Popen


@contextmanager
def sim_plc(folder: Path, *, security: str = "none", user: str | None = None,
            password: str = "", workpiece: str | None = None, watchdog_s: float = 5.0
            ) -> Iterator[PlcProcess]:
    """Serve the simulated PLC on a free loopback port until the block ends."""
    folder.mkdir(parents=True, exist_ok=True)
    ready = folder / "plc-endpoint"
    pki = folder / "plc-pki"
    args = [sys.executable, "-m", "backend.cli", "sim-plc", "--port", "0", "--security",
            security, "--pki", str(pki), "--ready-file", str(ready), "--watchdog",
            str(watchdog_s)]
    if user is not None:
        args += ["--user", user]
    if workpiece is not None:
        args += ["--workpiece", workpiece]
    env = {**os.environ, "SEAMTEACH_SIM_PLC_PASSWORD": password}
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        if not wait_until(lambda: ready.exists() or proc.poll() is not None, 120.0) \
                or not ready.exists():
            out = proc.stdout.read() if proc.poll() is not None and proc.stdout else ""
            raise AssertionError(f"the simulated PLC did not start: {out}")
        yield PlcProcess(ready.read_text(), pki, proc)
    finally:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def call(endpoint: str, method: str, *args: str, user: str | None = None,
         password: str = "") -> None:
    """Call a method of the PLC's ``Stage`` object (``InjectFault``, ``Reset``) over an
    unencrypted session (the PLC serves security ``none``)."""
    from asyncua import Client, ua

    from core.sim.plc import NAMESPACE_URI

    async def run() -> None:
        client = Client(endpoint, timeout=10)
        if user is not None:
            client.set_user(user)
            client.set_password(password)
        async with client:
            ns = await client.get_namespace_index(NAMESPACE_URI)
            stage = await client.nodes.objects.get_child([f"{ns}:Stage"])
            await stage.call_method(ua.QualifiedName(method, ns), *args)

    asyncio.run(run())
