"""Configuration of the simulated picking cell: gripper, scene geometry, physics, world.

Every physical or camera constant of the world lives in exactly one of these frozen
dataclasses and is handed around from there; nothing in `siamgrasp.sim` retypes them.
Lengths are metres, forces newtons, angles radians, durations physics steps.
"""

from dataclasses import dataclass, field
from typing import Literal, get_args

from siamgrasp.config_checks import (
    OMIT_IF_DEFAULT,
    in_range,
    int_fields_at_least,
    one_of,
    positive,
    positive_fields,
    require,
)
from siamgrasp.errors import ConfigError
from siamgrasp.sim import objects  # the objects' geometry: their designs, what fits the cell

# The kinds an object can be; `WorldConfig.object` names one, or a comma list of several
# placed together (a mixed scene).
ObjectKind = Literal[
    "cylinder",
    "pen",
    "scissors",
    "ladle",
    "rice_paddle",
    "ycb_marker",
    "ycb_spoon",
    "ycb_scissors",
    "ycb_banana",
]
OBJECT_KINDS = get_args(ObjectKind)
# Every design name of any kind (objects.py says which kind has which); "center" is also
# accepted for every kind: it names that kind's default design.
Design = Literal["center", "left", "right", "default"]
SideView = Literal[
    "closing_axis", "oblique", "above", "closing_axis_and_above", "oblique_and_above"
]
# The contact model of the pads (GripperConfig.pad_contact): MuJoCo's condim for them.
PadContact = Literal["point", "soft_finger"]
PAD_CONTACT_CONDIM = {"point": 3, "soft_finger": 4}
# How far each view's cameras look down from the pads' closing axis (deg), top to bottom of
# camera 2's picture: on the arc from the closing axis (a droop turns the object in the image
# plane) to straight above (a yaw does); halfway, both show; two cameras, both, apart.
SIDE_VIEW_ELEVATIONS_DEG = {
    "closing_axis": (0,),
    "oblique": (45,),
    "above": (90,),
    "closing_axis_and_above": (0, 90),
    "oblique_and_above": (45, 90),
}
DEFAULT_SIDE_VIEW: SideView = "closing_axis"
DEFAULT_DESIGN = "center"
KIND_SEPARATOR = ","  # between the kinds of a mixed scene in `WorldConfig.object`
SIZE_SEPARATOR = ","  # between the scale factors of `WorldConfig.sizes`


def side_view_pictures(view: str) -> int:
    """How many pictures (cameras) camera 2's image stacks in side view `view`."""
    return len(SIDE_VIEW_ELEVATIONS_DEG[view])


def recorded_cell_shape(world: dict) -> tuple[int, int]:
    """(kinds, sizes) of a world as a stage's record holds it (`config_dict`, which leaves the
    default sizes out); counted, not re-validated: the record was valid with its own gripper."""
    kinds = world.get("object", WorldConfig.object).split(KIND_SEPARATOR)
    sizes = world.get("sizes", WorldConfig.sizes).split(SIZE_SEPARATOR)
    return len(kinds), len(sizes)


def recorded_pictures(world: dict) -> int:
    """`side_view_pictures` of a world as a stage's record holds it (`config_dict`, which
    leaves a default side view out)."""
    return side_view_pictures(world.get("scene", {}).get("side_view", DEFAULT_SIDE_VIEW))


@dataclass(frozen=True)
class GripperConfig:
    """A parallel-jaw gripper: two flat finger pads on a top-down hand."""

    opening: float = 0.08  # fixed opening width before closing: gap between the pads (m)
    finger_width: float = 0.02  # pad size across the closing axis (m); h of the grasp box
    finger_thickness: float = 0.01  # pad thickness along the closing axis (m)
    finger_length: float = 0.05  # pad height from fingertip to palm (m)
    approach_height: float = 0.002  # fingertip height above the table where the approach stops
    descent_start: float = 0.06  # fingertip height above the table where the descent starts (m)
    max_force: float = 15.0  # closing force limit, per finger (N)
    max_push: float = 20.0  # force limit of the vertical axis (N): a finger landing on an
    # object presses this hard at most
    lift_height: float = 0.3  # fingertip height above the table after the lift (m)
    success_width: float = 0.003  # success iff the pad gap after the lift exceeds this (m)
    pad_friction: float = 1.0  # sliding friction coefficient of the pads
    # Torsional stiffness of each compliant pad about the closing axis (N m/rad): a held
    # object droops until its weight's torque is balanced, so an off-centre grasp tilts.
    pad_stiffness: float = 0.019
    pad_damping: float = 0.003  # damping of the pad hinge (N m s/rad)
    # How a pad touches an object. "point" (the cell's own, MuJoCo's condim 3): friction
    # against sliding only, so an object touching each pad at one point (a skewed cylinder
    # meets the pads at opposite edges) turns freely about the line through the two points,
    # and a hanging one swings there. "soft_finger" (condim 4), grasp theory's soft-finger
    # contact: a deformable pad's contact patch also resists spinning about its normal, up to
    # the torsional coefficient times the normal force (scene_xml's, MuJoCo's default).
    pad_contact: PadContact = field(default="point", metadata=OMIT_IF_DEFAULT)
    hand_mass: float = 0.5  # mass of the palm (kg); gravity-compensated like a real arm

    def __post_init__(self) -> None:
        owner = "GripperConfig"
        lengths = ("opening", "finger_width", "finger_thickness", "finger_length", "lift_height")
        dynamics = ("pad_friction", "pad_stiffness", "pad_damping", "hand_mass")
        positive_fields(self, (*lengths, "success_width", "max_force", "max_push", *dynamics))
        in_range(owner, "approach_height", self.approach_height, 0.0, 0.05)
        one_of(owner, "pad_contact", self.pad_contact, get_args(PadContact))
        require(
            self.descent_start > self.approach_height,
            f"{owner}.descent_start must exceed approach_height, got {self.descent_start!r}",
        )
        require(
            self.success_width < self.opening,
            f"{owner}.success_width must be < opening, got {self.success_width!r}",
        )


@dataclass(frozen=True)
class SceneConfig:
    """Table, workspace and camera geometry."""

    table_half: float = 0.3  # half side of the square table top (m); its top is z = 0
    workspace_half: float = 0.17  # object centres are drawn in [-this, this]^2 (m)
    view_extent: float = 0.5  # side of the square table area camera 1 sees (m)
    view_margin: float = 0.01  # objects and finger clearances stay this far inside the view (m)
    spacing: float = 0.012  # minimum gap between objects (and others' finger clearances) (m)
    top_camera_height: float = 1.0  # height of the orthographic top camera (m)
    side_distance: float = 0.8  # camera 2: distance from the held object (m)
    side_fovy_deg: float = 20.0  # camera 2: vertical field of view (deg)
    # Where camera 2 looks at the held object from (the paper: "affixed beside the robot", no
    # direction). "closing_axis": along the pads' closing axis, so a droop turns the object
    # in the image plane and an in-hand yaw only toward the camera (sub-pixel at the SN's
    # input); "above": down on the held object from the same distance, so a yaw turns it in
    # the image plane (the palm hides its middle); "oblique": halfway between, looking down
    # the closing axis by 45 deg, so both turn it; "closing_axis_and_above": the first two
    # pictures stacked, each squeezed to half the rows (a second camera, or a mirror, beside
    # the first), so the droop and the yaw show apart; "oblique_and_above": the oblique
    # picture over the one from above, so the yaw shows in both halves. Looking down, the
    # table is left out of the picture.
    # benchmarks/investigations/bench_skew_hold.py measures what each shows of a skewed grasp.
    side_view: SideView = field(default=DEFAULT_SIDE_VIEW, metadata=OMIT_IF_DEFAULT)

    def __post_init__(self) -> None:
        owner = "SceneConfig"
        table = ("table_half", "workspace_half", "view_extent", "spacing")
        positive_fields(self, (*table, "top_camera_height", "side_distance"))
        in_range(owner, "side_fovy_deg", self.side_fovy_deg, 5.0, 120.0)
        one_of(owner, "side_view", self.side_view, get_args(SideView))
        require(
            self.view_extent / 2 <= self.table_half,
            f"{owner}.view_extent must fit on the table, got {self.view_extent!r}",
        )
        require(
            self.workspace_half < self.view_limit,
            f"{owner}.workspace_half must lie inside the view, got {self.workspace_half!r}",
        )

    @property
    def view_limit(self) -> float:
        """How far from the table's centre objects and finger clearances may reach (m)."""
        return self.view_extent / 2 - self.view_margin


@dataclass(frozen=True)
class PhysicsConfig:
    """Integrator settings and the step counts of every phase (timeouts are steps)."""

    timestep: float = 0.002  # physics step (s)
    noslip_iterations: int = 3  # during lift and hold: stops a held object creeping (droop)
    # noslip while the jaws close too. MuJoCo's soft friction lets a squeezed object creep
    # under a tangential load below mu * N, which Coulomb friction would hold: closing on a
    # skewed cylinder, that creep turns it into line. Without it (the default) the table-bound
    # closing runs faster; with it and a noslip that converges (tens of iterations) the pads
    # keep most of a skew, as two rigid Coulomb contacts would
    # (benchmarks/investigations/bench_skew_hold.py).
    noslip_while_closing: bool = field(default=False, metadata=OMIT_IF_DEFAULT)
    impratio: float = 10.0  # elliptic-cone impedance ratio; stiffens friction on thin objects
    settle_steps: int = 150  # steps for a new scene to come to rest
    settle_speed: float = 0.02  # a scene is settled when no object moves faster (m/s, rad/s)
    settle_retries: int = 5  # fresh placements drawn from the same rng before PhysicsFault
    descend_steps: int = 80  # steps of the top-down approach from descent_start
    close_steps: int = 100  # steps of force-limited closing
    lift_steps: int = 250  # steps to raise the hand to lift_height
    hold_steps: int = 200  # steps held at lift_height before camera 2 takes its picture
    release_steps: int = 150  # steps for the scene to settle after a failed grasp

    def __post_init__(self) -> None:
        owner = "PhysicsConfig"
        in_range(owner, "timestep", self.timestep, 1e-4, 0.01)
        positive(owner, "settle_speed", self.settle_speed)
        phases = ("descend_steps", "close_steps", "lift_steps", "hold_steps", "release_steps")
        int_fields_at_least(self, 1, ("settle_steps", *phases))
        int_fields_at_least(self, 0, ("noslip_iterations", "settle_retries"))
        positive(owner, "impratio", self.impratio)
        require(
            isinstance(self.noslip_while_closing, bool),
            f"{owner}.noslip_while_closing must be a bool, got {self.noslip_while_closing!r}",
        )


@dataclass(frozen=True)
class WorldConfig:
    """The simulated picking cell.

    `object` is one kind, or a comma list of distinct kinds placed together (a mixed scene,
    e.g. "ladle,rice_paddle": each object's kind drawn at reset; see `kinds`, `kind_of_slot`).
    `optimum` names the designed optimum grasp: the cylinder offers "center", "left" (5 cm
    toward the unmarked end) and "right" (5 cm toward the red-capped end); the other kinds have
    one design, "default". "center" is accepted for every kind and means its default design;
    a mixed scene takes only "center" (each object is measured against its own kind's).
    `sizes` is a comma list of distinct scale factors (e.g. "0.7,1,1.3"): each object draws
    one at reset and is its kind at that size, designs included (objects.py's `scaled`); every
    size of every kind must fit the open gripper and camera 1's view.
    """

    # object kind, or a comma list of kinds on the table together (e.g. ladle,rice_paddle)
    object: str = "cylinder"
    optimum: Design = DEFAULT_DESIGN  # designed optimum grasp of that kind (see above)
    # scale factors of the objects' sizes, a comma list (e.g. 0.7,1,1.3): each object draws one
    sizes: str = field(default="1", metadata=OMIT_IF_DEFAULT)
    image_size: int = 300  # side of camera 1 and camera 2 images (px), as in the paper
    gripper: GripperConfig = field(default_factory=GripperConfig)  # the parallel-jaw gripper
    scene: SceneConfig = field(default_factory=SceneConfig)  # table, workspace, cameras
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)  # integrator and step counts
    max_objects: int = 5  # N_obj of Algorithm 1: most objects in one scene

    def __post_init__(self) -> None:
        owner = "WorldConfig"
        names = self.object.split(KIND_SEPARATOR) if isinstance(self.object, str) else [None]
        require(
            all(name in OBJECT_KINDS for name in names) and len(set(names)) == len(names),
            f"{owner}.object must be one of {list(OBJECT_KINDS)} or a comma list of distinct "
            f"ones, got {self.object!r}",
        )
        if len(names) == 1:
            one_of(
                owner, "optimum", self.optimum, (DEFAULT_DESIGN, *objects.design_names(self.object))
            )
        else:
            require(
                self.optimum == DEFAULT_DESIGN,
                f"{owner}.optimum must be {DEFAULT_DESIGN!r} (each kind's default design) for "
                f"a mix of kinds, got {self.optimum!r}",
            )
        require(
            isinstance(self.image_size, int) and 32 <= self.image_size <= 1024,
            f"{owner}.image_size must be an int in [32, 1024], got {self.image_size!r}",
        )
        require(
            _scale_list(self.sizes) is not None,
            f"{owner}.sizes must be a comma list of distinct scale factors > 0 (e.g. 0.7,1,1.3), "
            f"got {self.sizes!r}",
        )
        require(
            isinstance(self.max_objects, int) and 1 <= self.max_objects <= 8,
            f"{owner}.max_objects must be an int in [1, 8], got {self.max_objects!r}",
        )
        for name, cls in (  # nested configs must be the dataclasses, not dicts
            ("gripper", GripperConfig),
            ("scene", SceneConfig),
            ("physics", PhysicsConfig),
        ):
            value = getattr(self, name)
            require(
                isinstance(value, cls),
                f"{owner}.{name} must be a {cls.__name__}, got {type(value).__name__}",
            )
        self._require_graspable_sizes(owner)

    def _require_graspable_sizes(self, owner: str) -> None:
        """Every kind at every size must be one the gripper can pick and camera 1 see whole."""
        for kind in self.kinds:
            for scale in self.scales:
                problem = objects.size_problem(
                    objects.sized(kind, scale), self.optimum, self.gripper, self.scene.view_limit
                )
                require(problem is None, f"{owner}.sizes: the {kind} at {scale:g} {problem}")

    @property
    def kinds(self) -> tuple[str, ...]:
        """The kinds on the table, in the listed order (one for a single-kind scene)."""
        return tuple(self.object.split(KIND_SEPARATOR))

    @property
    def scales(self) -> tuple[float, ...]:
        """The scale factors `sizes` lists, in the listed order ((1.0,): every object as built)."""
        scales = _scale_list(self.sizes)
        assert scales is not None  # __post_init__ refused anything else
        return scales

    @property
    def n_design_groups(self) -> int:
        """How many designed optima the cell has: one per kind and size (see `group_of_slot`)."""
        return len(self.kinds) * len(self.scales)

    @property
    def n_slots(self) -> int:
        """Object slots of the cell: `max_objects` per kind and size (see `kind_of_slot`)."""
        return self.n_design_groups * self.max_objects

    def require_room(self, owner: str, name: str, n_objects: int) -> None:
        """Refuse a scene size the cell has no slots for (`owner.name` says whose it is)."""
        require(
            n_objects <= self.max_objects,
            f"{owner}.{name} must be <= world.max_objects = {self.max_objects}, got {n_objects}",
        )


def _scale_list(sizes: object) -> tuple[float, ...] | None:
    """The scale factors of a `sizes` text; None unless they are distinct finite numbers > 0."""
    if not isinstance(sizes, str):
        return None
    try:
        scales = tuple(float(text) for text in sizes.split(SIZE_SEPARATOR))
    except ValueError:
        return None
    finite = all(0.0 < scale < float("inf") for scale in scales)  # NaN fails too
    return scales if finite and len(set(scales)) == len(scales) else None


def group_of_slot(world: WorldConfig, object_index: int) -> int | None:
    """The design group of object slot `object_index`: slots come in blocks of `max_objects`,
    one block per kind and size (each with its own designed optimum), kind by kind in the
    `kinds` order, each kind's sizes in the `scales` order (one size: a block per kind). None
    for -1 (no object)."""
    if object_index < 0:
        return None
    if object_index >= world.n_slots:
        raise ValueError(f"object index {object_index} outside the {world.n_slots} slots")
    return object_index // world.max_objects


def first_slot_of_group(world: WorldConfig, group: int) -> int:
    """The first object slot of design group `group` (`group_of_slot`'s inverse)."""
    n = world.n_design_groups
    if not isinstance(group, int) or isinstance(group, bool) or not 0 <= group < n:
        raise ConfigError(f"design group must be an int in [0, {n}), got {group!r}")
    return group * world.max_objects


def group_label(world: WorldConfig, group: int) -> str:
    """A design group's name for people: its kind, and its size where the cell has several."""
    slot = first_slot_of_group(world, group)
    kind, scale = kind_of_slot(world, slot), size_of_slot(world, slot)
    return kind if len(world.scales) == 1 else f"{kind} x{scale:g}"


def kind_of_slot(world: WorldConfig, object_index: int) -> str | None:
    """The kind of object slot `object_index` (a trial's `sim.object_index`; see
    `group_of_slot` for the layout). None for -1 (no object)."""
    block = group_of_slot(world, object_index)
    return None if block is None else world.kinds[block // len(world.scales)]


def size_of_slot(world: WorldConfig, object_index: int) -> float | None:
    """The scale factor of object slot `object_index`'s size. None for -1 (no object)."""
    block = group_of_slot(world, object_index)
    return None if block is None else world.scales[block % len(world.scales)]


def object_of_slot(world: WorldConfig, object_index: int) -> objects.ObjectKind | None:
    """The object in slot `object_index` (a trial's `sim.object_index`): its slot's kind at its
    slot's size; its designs are what that object is measured against. None for -1."""
    kind = kind_of_slot(world, object_index)
    return None if kind is None else objects.sized(kind, size_of_slot(world, object_index))


def slot_objects(world: WorldConfig) -> list[objects.ObjectKind]:
    """The object of every slot of the cell, in slot order."""
    placed = [object_of_slot(world, i) for i in range(world.n_slots)]
    assert None not in placed  # only -1 names no slot
    return placed  # type: ignore[return-value]
