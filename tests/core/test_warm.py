"""The warm-up loads every kernel a teaching frame needs: after it, the twin's LED and
laser frames and their fusion compile nothing more (a fresh process, so that no other
test has loaded them before)."""

import json
import subprocess
import sys

SCRIPT = r"""
import json, numba
import numpy as np
from numba.core.registry import CPUDispatcher
import core.geometry._lens, core.vision._chain_kernels, core.vision._fits
import core.vision._fusion_kernels, core.vision._profile_kernels, core.vision.columns
import core.vision._stripe_kernels
MODULES = [core.geometry._lens, core.vision._chain_kernels, core.vision._fits,
           core.vision._fusion_kernels, core.vision._profile_kernels, core.vision.columns,
           core.vision._stripe_kernels]

def compiled():
    return {f"{m.__name__}.{k}": len(v.signatures) for m in MODULES
            for k, v in vars(m).items() if isinstance(v, CPUDispatcher)}

from core.vision.warm import warm_kernels
warm_kernels()
after_warm = compiled()
from core.sim.openloop import open_loop_run
from core.sim.rig import default_rig
from core.sim.workpieces import make_workpiece
from core.vision.fusion import fuse, laser_near
from core.vision.groove import detect_groove
from core.vision.laser import extract_stripes, triangulate
cal = default_rig().calibration()
frames = list(open_loop_run(make_workpiece("flat"), seed=3))[:12]
led = [f for f in frames if f.light == "led"]
laser = [f for f in frames if f.light == "laser"]
pts = [(triangulate(extract_stripes(f.image, cal), cal), f.stage) for f in laser]
valid = 0
for f in led:
    sp = fuse(detect_groove(f.image), laser_near(pts[:4], cal, f.stage), cal)
    valid += sp.valid
after_frames = compiled()
print(json.dumps({"warm": after_warm, "frames": after_frames, "valid": valid}))
"""


def test_after_the_warm_up_real_frames_compile_nothing():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         timeout=600, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["valid"] >= 4  # (the frames were fused: the kernels ran)
    new = {k: v for k, v in result["frames"].items() if v > result["warm"][k]}
    assert not new, f"compiled only when the first real frames came: {new}"
    # the stages' kernels are among those the warm-up loaded
    warm = {k for k, v in result["warm"].items() if v}
    for name in ("core.vision._profile_kernels.profiles", "core.vision.columns._stripe_peaks",
                 "core.vision._fusion_kernels.fuse_rays",
                 "core.vision._stripe_kernels.plane_stripe", "core.geometry._lens.undistort"):
        assert name in warm
