"""Camera 1's pixel <-> table mapping, checked by hand and against the renderer."""

import math

import numpy as np
import pytest

from siamgrasp.robot import GraspPose, TopCamera
from siamgrasp.sim import PickingWorld, WorldConfig


@pytest.fixture(scope="module")
def camera() -> TopCamera:
    # 0.5 m over 300 px: 1/600 m per pixel; 8 cm opening = 48 px, 2 cm pads = 12 px.
    return TopCamera(image_size=300, extent=0.5, opening=0.08, finger_width=0.02)


def test_hand_computed_pixels(camera: TopCamera) -> None:
    assert camera.metres_per_pixel == pytest.approx(0.5 / 300)
    assert camera.table_to_pixel(0.0, 0.0) == pytest.approx((149.5, 149.5))
    half_px = camera.metres_per_pixel / 2
    # The centre of the top-left pixel (column 0, row 0) is at (-0.25 + half, 0.25 - half).
    assert camera.table_to_pixel(-0.25 + half_px, 0.25 - half_px) == pytest.approx((0.0, 0.0))
    assert camera.table_to_pixel(0.1, -0.05) == pytest.approx((209.5, 179.5))


def test_round_trips(camera: TopCamera) -> None:
    rng = np.random.default_rng(0)
    for x, y in rng.uniform(-0.25, 0.25, size=(50, 2)):
        u, v = camera.table_to_pixel(x, y)
        assert camera.pixel_to_table(u, v) == pytest.approx((x, y), abs=1e-12)
    for theta in rng.uniform(-math.pi / 2, math.pi / 2, size=20):
        pose = GraspPose(float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.2, 0.2)), theta)
        back = camera.pose_from_box(camera.grasp_box(pose))
        assert back.x == pytest.approx(pose.x, abs=1e-12)
        assert back.y == pytest.approx(pose.y, abs=1e-12)
        assert back.theta == pytest.approx(pose.theta, abs=1e-12)


def test_grasp_box_size_and_angle(camera: TopCamera) -> None:
    cx, cy, w, h, theta_img = camera.grasp_box(GraspPose(0.0, 0.0, math.radians(30)))
    assert (cx, cy) == pytest.approx((149.5, 149.5))
    assert (w, h) == pytest.approx((48.0, 12.0))
    # Counter-clockwise on the table is clockwise in the image (rows grow downward).
    assert theta_img == pytest.approx(math.radians(-30))
    # Symmetric modulo pi: 100 deg is the grasp at -80 deg.
    assert camera.theta_table_to_image(math.radians(100)) == pytest.approx(math.radians(80))


def test_rendered_object_lands_on_its_pixel() -> None:
    world = PickingWorld(WorldConfig(object="cylinder"))
    for seed in range(3):
        obs = world.reset(seed=seed, n_objects=1)
        table = np.median(obs.top.reshape(-1, 3), axis=0)
        mask = np.abs(obs.top.astype(int) - table).max(axis=2) > 40
        rows, cols = np.nonzero(mask)
        assert len(rows) > 500  # a 3 x 17 cm cylinder is ~18 x 102 px
        # The cylinder's centre of mass is its geometric centre and the body origin in xy.
        x, y = world.optimum_grasps()[0][:2]  # centre design = the object origin
        u, v = world.camera.table_to_pixel(x, y)
        assert cols.mean() == pytest.approx(u, abs=2.0)
        assert rows.mean() == pytest.approx(v, abs=2.0)
