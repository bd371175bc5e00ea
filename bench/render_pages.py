"""Write every generated block of the README and docs/ from the results already in
``bench/results/`` (after editing a page's layout or a bench's rendering; the benches
themselves write their block when they run).

    python bench/render_pages.py
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from _readme import RESULTS, write_block

HERE = Path(__file__).parent
#: bench → (its results, how it renders them, the indent of its block)
BENCHES = {"heavy_session": ("heavy_session", "paragraph", "  "),
           "soak": ("soak", "paragraph", "  "), "export": ("export", "table", ""),
           "vision": ("vision", "table", ""), "start": ("start", "table", ""),
           "api_heavy": ("api_heavy", "table", ""), "batch": ("batch", "table", ""),
           "console": ("console", "table", ""), "calibrate": ("calibrate", "table", ""),
           "readme_accuracy": ("accuracy", "paragraph", ""),
           "robot_check": ("robot_check", "table", ""),
           "inspection": ("inspection", "paragraph", ""),
           "guided_calibration": ("guided_calibration", "paragraph", ""),
           "camera": ("camera", "paragraph", ""), "throughput": ("throughput", "paragraph", ""),
           "fast_teaching": ("fast_teaching", "paragraph", ""),
           "memory": ("memory", "paragraph", ""),
           "heavy_limits": ("heavy_limits", "table", "  "),
           "first_run": ("first_run", "paragraph", ""),
           "plc": ("plc", "paragraph", "")}


def main() -> None:
    for name, (results, render, indent) in BENCHES.items():
        spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        doc = json.loads((RESULTS / f"{results}.json").read_text())
        write_block(module.BEGIN, module.END, getattr(module, render)(doc), indent)
        print(f"wrote {module.BEGIN}")


if __name__ == "__main__":
    main()
