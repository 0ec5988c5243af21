"""Named worlds: the robot cell's variants, chosen by name (`--world NAME`), as presets are.

A named world fixes how the simulated cell touches and sees a held object: the pads' contact
model, noslip while the jaws close, camera 2's views and, with them, the rule y is taught by
(one count over camera 2's image, or one per stacked picture). Everything else (the object,
its design, sizes, the networks) is set apart from it. Two questions, two answers each:

- contact: "soft" pads (grasp theory's soft-finger contact, MuJoCo's condim 4, with a noslip
  that converges while the jaws close, so a squeezed object keeps a skew as Coulomb friction
  would) or "point" contacts (condim 3, noslip during lift and hold only: a skewed cylinder
  touching each pad at one point turns freely about the line through the two points);
- views: "two_views" (camera 2 along the closing axis and from above, stacked, y per picture)
  or "one_view" (along the closing axis only, the paper's one side camera, y one count).

`in_world` lays a world over any config holding a `world` (WorldConfig) and / or an `sn`
(SiameseConfig) part, or over one of those itself. The values are checked where they are
defined (`sim/config.py`, `models/siamese.py`) when the overlaid config is built. This module
imports nothing heavy, so the command line can name the worlds without loading MuJoCo.
"""

import dataclasses
from dataclasses import dataclass

from siamgrasp.config_checks import one_of

# noslip iterations at which a held skew stops changing (100 give the same;
# benchmarks/investigations/bench_skew_hold.py).
CONVERGED_NOSLIP_ITERATIONS = 30


@dataclass(frozen=True)
class NamedWorld:
    """One variant of the cell: the settings it lays over a config."""

    description: str  # one line for --help and the docs
    pad_contact: str  # GripperConfig.pad_contact
    noslip_iterations: int  # PhysicsConfig.noslip_iterations
    noslip_while_closing: bool  # PhysicsConfig.noslip_while_closing
    side_view: str  # SceneConfig.side_view
    teaching_rule: str  # SiameseConfig.teaching_rule

    def overlay_world(self, world):
        """`world` (a WorldConfig) with this variant's contact, physics and views."""
        return dataclasses.replace(
            world,
            gripper=dataclasses.replace(world.gripper, pad_contact=self.pad_contact),
            physics=dataclasses.replace(
                world.physics,
                noslip_iterations=self.noslip_iterations,
                noslip_while_closing=self.noslip_while_closing,
            ),
            scene=dataclasses.replace(world.scene, side_view=self.side_view),
        )

    def overlay_sn(self, sn):
        """`sn` (a SiameseConfig) with the teaching rule of this variant's views."""
        return dataclasses.replace(sn, teaching_rule=self.teaching_rule)


_SOFT = {
    "pad_contact": "soft_finger",
    "noslip_iterations": CONVERGED_NOSLIP_ITERATIONS,
    "noslip_while_closing": True,
}
_POINT = {"pad_contact": "point", "noslip_iterations": 3, "noslip_while_closing": False}
_TWO_VIEWS = {"side_view": "closing_axis_and_above", "teaching_rule": "per_picture"}
_ONE_VIEW = {"side_view": "closing_axis", "teaching_rule": "one_count"}

WORLDS = {
    "soft_two_views": NamedWorld(
        "soft-finger pads, converged noslip, camera 2 along the closing axis and from above, "
        "y per picture",
        **_SOFT,
        **_TWO_VIEWS,
    ),
    "soft_one_view": NamedWorld(
        "soft-finger pads, converged noslip, camera 2 along the closing axis only",
        **_SOFT,
        **_ONE_VIEW,
    ),
    "point_two_views": NamedWorld(
        "point contacts, camera 2 along the closing axis and from above, y per picture",
        **_POINT,
        **_TWO_VIEWS,
    ),
    "point_one_view": NamedWorld(
        "point contacts, camera 2 along the closing axis only (the config classes' defaults)",
        **_POINT,
        **_ONE_VIEW,
    ),
}
WORLD_NAMES = tuple(WORLDS)
# The world `run`, `compare`, `make run` and every stage command use when none is named.
DEFAULT_WORLD = "soft_two_views"


def in_world[T](config: T, name: str) -> T:
    """`config` in world `name`: its `world` and `sn` parts (or itself, when it is one)
    overlaid; a config with neither is returned as it is."""
    one_of("world", "name", name, WORLDS)
    return _overlay(config, WORLDS[name])


def _overlay(config, world: NamedWorld):
    kind = type(config).__name__
    if kind == "WorldConfig":
        return world.overlay_world(config)
    if kind == "SiameseConfig":
        return world.overlay_sn(config)
    parts = {
        name: _overlay(getattr(config, name), world)
        for name in ("world", "sn")
        if dataclasses.is_dataclass(getattr(config, name, None))
    }
    return dataclasses.replace(config, **parts) if parts else config
