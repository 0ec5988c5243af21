"""Camera 1 geometry: the one place that maps table coordinates to image pixels and back.

Camera 1 is an orthographic camera straight above the table centre, so the mapping is an
exact similarity: image columns run along +x, image rows along -y.

Pixel convention (OpenCV's): integer (u, v) is the centre of column u, row v; the image
spans [-0.5, W - 0.5] x [-0.5, H - 0.5]. Angles: table theta is counter-clockwise from +x
(seen from above); image theta is measured from +u toward +v (OpenCV's rotated-rectangle
sense), so theta_img = -theta. Grasps are symmetric modulo pi, so both wrap to [-pi/2, pi/2).

Camera 2 may be several cameras: their pictures are stacked top to bottom in one square image,
`picture_rows` rows each, which is how the teaching signal finds each picture again.
"""

from dataclasses import dataclass

from siamgrasp.config_checks import positive, require
from siamgrasp.robot.geometry import GraspPose, wrap_half_turn


def picture_rows(size: int, pictures: int) -> list[int]:
    """Rows of each of `pictures` pictures stacked top to bottom in a `size`-row image: equal
    shares, the first ones a row taller where `size` does not divide."""
    return [size // pictures + (k < size % pictures) for k in range(pictures)]


@dataclass(frozen=True)
class TopCamera:
    """Camera 1: `image_size` square pixels over a `extent` x `extent` m patch of the table."""

    image_size: int  # pixels per side
    extent: float  # side of the table patch seen (m), centred on the table origin
    opening: float  # gripper opening (m): the w of a grasp box
    finger_width: float  # pad width across the closing axis (m): the h of a grasp box

    def __post_init__(self) -> None:
        require(
            isinstance(self.image_size, int) and self.image_size > 0,
            f"TopCamera.image_size must be a positive int, got {self.image_size!r}",
        )
        for name in ("extent", "opening", "finger_width"):
            positive("TopCamera", name, getattr(self, name))

    @property
    def metres_per_pixel(self) -> float:
        return self.extent / self.image_size

    def table_to_pixel(self, x: float, y: float) -> tuple[float, float]:
        """Table (x, y) in m -> image (u, v) in px (u = column, v = row)."""
        half = self.extent / 2
        return (x + half) / self.metres_per_pixel - 0.5, (half - y) / self.metres_per_pixel - 0.5

    def pixel_to_table(self, u: float, v: float) -> tuple[float, float]:
        """Image (u, v) in px -> table (x, y) in m; inverse of table_to_pixel."""
        half = self.extent / 2
        return (u + 0.5) * self.metres_per_pixel - half, half - (v + 0.5) * self.metres_per_pixel

    @staticmethod
    def theta_table_to_image(theta: float) -> float:
        return wrap_half_turn(-theta)

    @staticmethod
    def theta_image_to_table(theta_img: float) -> float:
        return wrap_half_turn(-theta_img)

    def grasp_box(self, pose: GraspPose) -> tuple[float, float, float, float, float]:
        """Grasp pose on the table -> box (cx, cy, w, h, theta_img) in px / rad.

        w is the opening along the closing axis, h the pad width across it.
        """
        cx, cy = self.table_to_pixel(pose.x, pose.y)
        mpp = self.metres_per_pixel
        return (
            cx,
            cy,
            self.opening / mpp,
            self.finger_width / mpp,
            self.theta_table_to_image(pose.theta),
        )

    def pose_from_box(self, box: tuple[float, float, float, float, float]) -> GraspPose:
        """Box (cx, cy, w, h, theta_img) -> grasp pose; w and h are ignored (fixed gripper)."""
        cx, cy, _w, _h, theta_img = box
        x, y = self.pixel_to_table(cx, cy)
        return GraspPose(x, y, self.theta_image_to_table(theta_img))
