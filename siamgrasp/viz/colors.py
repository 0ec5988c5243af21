"""The colours of the recording and the figures (RGB uint8), in one place."""

import cv2
import numpy as np

SUCCESS = (40, 180, 60)  # a successful grasp (and a trial's ground-truth box)
FAILURE = (220, 40, 40)  # a failed grasp
CANDIDATE = (255, 200, 0)  # SSD candidate boxes
OPTIMUM = (30, 90, 220)  # optimum pre-samples
SUBOPTIMUM = (240, 130, 20)  # sub-optimum pre-samples
NEAR = (40, 170, 60)  # trials near the optimum (Fig. 6)
LEFT = (150, 60, 200)  # trials on the negative side of the optimum along the object
RIGHT = (0, 170, 200)  # trials on the positive side
UNKNOWN = (150, 150, 150)  # trials without simulator truth
BLACK = (0, 0, 0)
GRAY = (120, 120, 120)
LIGHT = (225, 225, 225)
WHITE = (255, 255, 255)
SERIES = ((30, 90, 220), (220, 60, 40), (40, 160, 60), (150, 60, 200))  # plot lines, in order


def score_colors(score: np.ndarray) -> np.ndarray:
    """(N,) S in [0, 1] -> (N, 3) uint8 RGB on the viridis scale (dark purple 0, yellow 1)."""
    levels = np.clip(np.asarray(score, dtype=np.float64), 0.0, 1.0) * 255.0
    lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_VIRIDIS)
    return lut[np.round(levels).astype(np.int64), 0, ::-1].copy()  # BGR -> RGB
