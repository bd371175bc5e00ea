"""Loading the compiled kernels ahead of use: the first frame of a session (or of a batch
worker) then does not wait for them."""

from __future__ import annotations

import numpy as np


def warm_kernels() -> None:
    """Run the groove detector once on a synthetic frame, so that its compiled kernels are
    loaded from their cache (or compiled) now."""
    from core.vision.groove import detect_groove

    img = np.full((1200, 1600), 200, np.uint8)
    img[598:603] = 20
    try:
        detect_groove(img)
    except Exception:  # warming only
        pass
