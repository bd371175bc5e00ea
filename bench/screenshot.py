"""The README's picture of the console (docs/console.png): the operator test that teaches
a path and checks it is visible at the default view, run in Chromium with its screenshot
kept (the tests themselves write only to temporary folders).

    python bench/screenshot.py
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEST = "tests/e2e/test_console_operator.py::test_the_taught_path_is_visible_at_the_default_view"


def main() -> None:
    out = ROOT / "docs" / "console.png"
    env = {**os.environ, "SEAMTEACH_SCREENSHOT": str(out)}
    rc = subprocess.run([sys.executable, "-m", "pytest", "-q", TEST], cwd=ROOT, env=env).returncode
    if rc:
        raise SystemExit(f"the operator test failed (exit {rc}): {out} not written")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
