"""The SSD grasp detector of Section III-A: default boxes, box coder and matcher, heads, the
feedback loss of Eq. 1-2, post-processing, augmentation, training and checkpoints.

Modules (each tested alone): `config`, `geometry` (pixel box transforms), `anchors`,
`box_coder`, `backbones`, `heads`, `network`, `loss`, `postprocess`, `augment`, `training`,
`inference`, `checkpoint`. The names below are the public API.
"""

from siamgrasp.models.ssd.checkpoint import load_ssd, save_ssd
from siamgrasp.models.ssd.config import AugmentConfig, SSDConfig
from siamgrasp.models.ssd.inference import predict
from siamgrasp.models.ssd.loss import SSDTargets, ssd_loss
from siamgrasp.models.ssd.network import GraspSSD, SSDOutput, build_ssd
from siamgrasp.models.ssd.postprocess import Candidate, Detections, detect
from siamgrasp.models.ssd.training import GraspSample, SSDTrainer, train_ssd

__all__ = [
    "AugmentConfig",
    "Candidate",
    "Detections",
    "GraspSSD",
    "GraspSample",
    "SSDConfig",
    "SSDOutput",
    "SSDTargets",
    "SSDTrainer",
    "build_ssd",
    "detect",
    "load_ssd",
    "predict",
    "save_ssd",
    "ssd_loss",
    "train_ssd",
]
