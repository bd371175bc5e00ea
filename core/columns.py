"""Sampling an image column-wise, the access pattern of both frame detectors."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray


def every_other_row(image: np.ndarray, cols: NDArray[np.intp]) -> np.ndarray:
    """The given columns of ``image`` (H×W), on every other row, as contiguous rows:
    an n×ceil(H/2) array whose row j is column ``cols[j]`` sampled at rows 0, 2, 4, …

    For evenly spaced columns that divide the width, a nearest-neighbour resize (one
    pass, in OpenCV) picks exactly these samples; otherwise numpy indexing does.
    """
    h, w = image.shape
    step = int(cols[1] - cols[0]) if cols.size > 1 else 1
    if h % 2 == 0 and cols[0] == 0 and w == step * cols.size:
        sampled = cv2.resize(image, (cols.size, h // 2), interpolation=cv2.INTER_NEAREST)
    else:
        sampled = np.ascontiguousarray(image[::2][:, cols])
    return cv2.transpose(sampled)
