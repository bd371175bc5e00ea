"""Sampling an image column-wise, the access pattern of both frame detectors."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray


def sampled_columns(image: np.ndarray, cols: NDArray[np.intp], row_step: int = 2
                    ) -> np.ndarray:
    """The given columns of ``image`` (H×W), on every ``row_step``-th row, as contiguous
    rows: an n×ceil(H/row_step) array whose row j is column ``cols[j]`` sampled at rows
    0, row_step, 2·row_step, …

    For evenly spaced columns that divide the width, a nearest-neighbour resize (one
    pass, in OpenCV) picks exactly these samples; otherwise numpy indexing does.
    """
    h, w = image.shape
    step = int(cols[1] - cols[0]) if cols.size > 1 else 1
    if h % row_step == 0 and cols[0] == 0 and w == step * cols.size:
        sampled = cv2.resize(image, (cols.size, h // row_step),
                             interpolation=cv2.INTER_NEAREST)
    else:
        sampled = np.ascontiguousarray(image[::row_step][:, cols])
    return cv2.transpose(sampled)
