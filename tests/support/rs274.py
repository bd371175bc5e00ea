"""A G-code program run through LinuxCNC's interpreter (``rs274 -g`` from Debian's
``linuxcnc-uspace``): its canonical calls, after checking it raised no error."""

from __future__ import annotations

import re
import shutil
import subprocess

from tests.needs import missing

RS274 = shutil.which("rs274") or "/usr/bin/rs274"
CALL = re.compile(r"^\s*\d+\s+N\.+\s+([A-Z0-9_]+)\((.*)\)\s*$")


def run_rs274(program: bytes, tmp_path) -> list[tuple[str, str]]:
    """The canonical calls (name, arguments) of ``program``, run in a file in ``tmp_path``;
    fails the test on any interpreter error or message."""
    if not shutil.which("rs274"):
        missing("rs274 (Debian's linuxcnc-uspace): LinuxCNC's G-code interpreter")
    f = tmp_path / "program.ngc"
    f.write_bytes(program)
    done = subprocess.run([RS274, "-g", str(f)], capture_output=True, text=True, timeout=60,
                          stdin=subprocess.DEVNULL)
    calls = [(m.group(1), m.group(2)) for m in map(CALL.match, done.stdout.splitlines()) if m]
    lines = done.stdout.splitlines()
    # rs274 prints its errors between the calls and stops there
    errors = [ln for ln in lines if ln.strip() and not CALL.match(ln)
              and ln.strip() != "executing"]
    said = [ln for ln in done.stderr.splitlines() if ln.strip() not in ("", "executing")]
    assert done.returncode == 0 and not errors and not said, (done.returncode, errors[:5],
                                                               said[:5])
    assert calls and calls[-1][0] in ("ON_RESET", "PROGRAM_END"), calls[-3:]
    assert "PROGRAM_END" in [c for c, _ in calls]
    return calls


