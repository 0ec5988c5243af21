"""Random grasps on the object pixels of camera 1 — plain image processing, as a real robot could.

No simulator ground truth is used: objects are the pixels whose colour differs from the
table's (the image's dominant colour). A grasp is a uniformly drawn object pixel; its angle is
drawn around the closing axis across the principal axis of that pixel's blob (what a robot gets
from image moments), spread uniformly by `angle_spread_deg` (90 = any angle).
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from siamgrasp.config_checks import in_range, positive
from siamgrasp.robot import GraspPose, TopCamera


@dataclass(frozen=True)
class RandomPolicyConfig:
    # An object pixel differs from the table colour by more than this (max over RGB, 0-255).
    colour_threshold: int = 40
    # Half-width of the uniform angle draw around the blob's cross axis (deg); 90 = uniform.
    angle_spread_deg: float = 45.0
    min_blob_pixels: int = 12  # smaller blobs are noise, not objects
    # Collection only: each SSD candidate is tried displaced by a uniform draw in +-this (cm)
    # along both table axes. 0 = Algorithm 1 as written; > 0 is an exploration ablation
    # outside the paper (a real arm's positioning error does the same): the SSD learns only
    # among grasps the loop tried, so an optimum outside their spread is never reached.
    candidate_jitter_cm: float = 0.0

    def __post_init__(self) -> None:
        in_range("RandomPolicyConfig", "colour_threshold", self.colour_threshold, 1, 254)
        in_range("RandomPolicyConfig", "angle_spread_deg", self.angle_spread_deg, 0.0, 90.0)
        positive("RandomPolicyConfig", "min_blob_pixels", self.min_blob_pixels)
        in_range("RandomPolicyConfig", "candidate_jitter_cm", self.candidate_jitter_cm, 0.0, 10.0)


def object_blobs(top: np.ndarray, config: RandomPolicyConfig) -> np.ndarray:
    """(H, W) int32 label image: 0 = table, 1.. = object blobs."""
    table_colour = np.median(top.reshape(-1, 3), axis=0).astype(np.int16)
    difference = np.abs(top.astype(np.int16) - table_colour).max(axis=2)
    mask = (difference > config.colour_threshold).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    _, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    small = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] < config.min_blob_pixels)
    labels[np.isin(labels, small[small > 0])] = 0
    return labels


def blob_cross_angle(labels: np.ndarray, label: int) -> float:
    """Image angle (rad) of the axis across the blob's principal axis, from second moments."""
    moments = cv2.moments((labels == label).astype(np.uint8), binaryImage=True)
    major = 0.5 * math.atan2(2 * moments["mu11"], moments["mu20"] - moments["mu02"])
    return major + math.pi / 2


def jittered(pose: GraspPose, rng: np.random.Generator, config: RandomPolicyConfig) -> GraspPose:
    """An SSD candidate displaced as `candidate_jitter_cm` says (the pose itself at 0, with no
    draw, so that runs without jitter keep their random streams)."""
    if config.candidate_jitter_cm == 0.0:
        return pose
    dx, dy = rng.uniform(-config.candidate_jitter_cm, config.candidate_jitter_cm, 2) / 100.0
    return GraspPose(pose.x + float(dx), pose.y + float(dy), pose.theta)


def random_grasp(
    top: np.ndarray,
    camera: TopCamera,
    workspace: tuple[float, float, float, float],
    rng: np.random.Generator,
    config: RandomPolicyConfig = RandomPolicyConfig(),
) -> GraspPose:
    """A grasp at a random object pixel (or anywhere in the workspace when none is seen)."""
    spread = math.radians(config.angle_spread_deg)
    labels = object_blobs(top, config)
    rows, cols = np.nonzero(labels)
    if len(rows) == 0:
        x_min, x_max, y_min, y_max = workspace
        theta = float(rng.uniform(-math.pi / 2, math.pi / 2))
        return GraspPose(float(rng.uniform(x_min, x_max)), float(rng.uniform(y_min, y_max)), theta)
    pick = int(rng.integers(len(rows)))
    theta_img = blob_cross_angle(labels, int(labels[rows[pick], cols[pick]]))
    theta_img += float(rng.uniform(-spread, spread))
    x, y = camera.pixel_to_table(float(cols[pick]), float(rows[pick]))  # integer = pixel centre
    return GraspPose(float(x), float(y), camera.theta_image_to_table(theta_img))
