"""A ``seamteach serve`` process the test started, ended politely (SIGTERM, then SIGKILL)."""

from __future__ import annotations

import subprocess


def stop_server(proc: subprocess.Popen, timeout_s: float = 30.0) -> str:
    """End ``proc`` (terminate; kill after ``timeout_s``) and return what it printed
    ("" when its output was not captured)."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.stdout.read().decode(errors="replace") if proc.stdout else ""
