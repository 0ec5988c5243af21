"""PickingWorld: the simulated robot cell (MuJoCo), implementing `GraspingRobot`.

A trial: the hand appears above (x, y) at the descent start with the pads `opening` apart,
descends top-down to the fixed approach height, closes with a force limit, lifts, holds
for a fixed number of steps and judges success from the pad gap, as the paper does. A
held object is shown to camera 2, then taken out of the scene.

theta is the yaw of the closing axis (finger to finger) in the table frame, radians,
counter-clockwise from +x; grasps are symmetric modulo pi.

A mixed scene (`WorldConfig.object` = "ladle,rice_paddle") has `max_objects` slots of each
kind; at reset each object draws its kind, and everything measured of an object (its optimum,
offsets, condition (1)) is against its own kind's design. Sizes (`WorldConfig.sizes`) are
further blocks of slots, one per kind and size: each object draws its size too, and is
measured against its kind's design at that size.
"""

import contextlib
import dataclasses
import math
from collections.abc import Iterator

import cv2
import mujoco
import numpy as np

from siamgrasp.errors import ConfigError, PhysicsFault
from siamgrasp.robot.camera import TopCamera, picture_rows, wrap_half_turn
from siamgrasp.robot.conditions import STRICT_ANGLE_DEG, STRICT_POSITION_CM
from siamgrasp.robot.interface import GraspOutcome, GraspPose, Observation
from siamgrasp.sim.config import (
    SIDE_VIEW_ELEVATIONS_DEG,
    WorldConfig,
    first_slot_of_group,
    kind_of_slot,
    size_of_slot,
    slot_objects,
)
from siamgrasp.sim.objects import GraspDesign
from siamgrasp.sim.sampling import Placement, sample_placements
from siamgrasp.sim.scene_xml import (
    HIDDEN_GROUP,
    TABLE_GROUP,
    build_scene_xml,
    side_camera_names,
)

_HAND_PARK = (0.6, 0.0, 0.3)  # hand position out of camera 1's view between trials (m)
_REST_DROP = 0.0005  # objects start this far above the table (m)
_SETTLE_DRIFT = 0.02  # a placement that moves farther while settling is redrawn (m)
_LIFTED_FRACTION = 0.5  # an object higher than this fraction of the lift counts as held
_KIND_STREAM = 0x6B696E64  # with the reset seed, seeds a mixed scene's draw of kinds ("kind")
_SIZE_STREAM = 0x73697A65  # with the reset seed, seeds the draw of sizes ("size")


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _parked(i: int) -> tuple[float, float, float]:
    """Where unused object slot i waits (m): far below the table, out of every view."""
    return (3.0 + i, 0.0, -50.0)


def _draw(seed: int, stream: int, values: tuple, n: int) -> list:
    """`n` of `values` drawn uniformly from the generator of (seed, stream); with one value,
    that value n times and nothing drawn."""
    if len(values) == 1:
        return [values[0]] * n
    draws = np.random.default_rng([seed, stream]).integers(len(values), size=n)
    return [values[k] for k in draws.tolist()]


def _smoothstep(k: int, n: int) -> float:
    s = (k + 1) / n
    return s * s * (3 - 2 * s)


class PickingWorld:
    """The simulated cell; see the module docstring. Not thread-safe (one MjData)."""

    def __init__(self, config: WorldConfig) -> None:
        self.config = config
        # Each slot's object: its kind at its size, designs included.
        self._objects = slot_objects(config)
        self.model = mujoco.MjModel.from_xml_string(build_scene_xml(config))
        self.data = mujoco.MjData(self.model)
        self._renderer = mujoco.Renderer(self.model, config.image_size, config.image_size)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._side_option = None  # camera 2's drawing options: the default's, or looking down
        self._side_cameras = side_camera_names(config.scene)
        if max(SIDE_VIEW_ELEVATIONS_DEG[config.scene.side_view]) > 0:  # no table (TABLE_GROUP)
            self._side_option = mujoco.MjvOption()
            self._side_option.geomgroup[TABLE_GROUP] = 0
        self._camera = TopCamera(
            image_size=config.image_size,
            extent=config.scene.view_extent,
            opening=config.gripper.opening,
            finger_width=config.gripper.finger_width,
        )
        self._index_model()
        self._active: list[int] = []  # object slots on the table, in reset order
        self._steps = 0  # physics steps taken since the last reset (for the benchmark)

    # ----------------------------------------------------------------- model indices
    def _index_model(self) -> None:
        m = self.model

        def qadr(joint: str) -> int:
            return int(m.jnt_qposadr[m.joint(joint).id])

        def dadr(joint: str) -> int:
            return int(m.jnt_dofadr[m.joint(joint).id])

        hand = ("hand_x", "hand_y", "hand_z", "hand_yaw", "finger_l", "finger_r", "pad_l", "pad_r")
        self._hand_q = np.array([qadr(j) for j in hand])
        self._hand_d = np.array([dadr(j) for j in hand])
        self._act = {a: m.actuator(a).id for a in ("act_x", "act_y", "act_z", "act_yaw")}
        self._act_grip = m.actuator("act_grip").id
        self._pad_geoms = (m.geom("pad_l").id, m.geom("pad_r").id)
        n = self.config.n_slots
        self._obj_body = [m.body(f"obj{i}").id for i in range(n)]
        self._obj_q = [qadr(f"obj{i}_free") for i in range(n)]
        self._obj_d = [dadr(f"obj{i}_free") for i in range(n)]
        # Each slot's geoms and their collision masks, to switch collisions off while parked.
        self._obj_geoms = [np.flatnonzero(m.geom_bodyid == b) for b in self._obj_body]
        self._obj_collide = [
            (m.geom_contype[g].copy(), m.geom_conaffinity[g].copy()) for g in self._obj_geoms
        ]

    # ----------------------------------------------------------------- public API
    @property
    def camera(self) -> TopCamera:
        return self._camera

    @property
    def workspace(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of random object centres (m)."""
        h = self.config.scene.workspace_half
        return (-h, h, -h, h)

    @property
    def design(self) -> GraspDesign:
        """The designed optimum grasp in the object's own frame (a cell of one kind and size)."""
        if len(self.config.kinds) * len(self.config.scales) > 1:
            raise ConfigError(
                "a cell of several kinds or sizes has a design per object: use "
                "design_of(object_index)"
            )
        return self.design_of(0)

    def design_of(self, object_index: int) -> GraspDesign:
        """The designed optimum grasp of the object in slot `object_index` (its kind at its
        size, in its own frame)."""
        return self._objects[object_index].design(self.config.optimum)

    @property
    def n_objects_left(self) -> int:
        return len(self._active)

    @property
    def object_indices_left(self) -> list[int]:
        """Scene indices of the objects on the table, in the order of optimum_grasps()."""
        return list(self._active)

    @property
    def steps_taken(self) -> int:
        """Physics steps since the last reset began (reset's own settling included)."""
        return self._steps

    def reset(self, seed: int, n_objects: int) -> Observation:
        """A new scene of `n_objects` objects at random poses from default_rng(seed), settled."""
        if not isinstance(n_objects, int) or not 1 <= n_objects <= self.config.max_objects:
            raise ConfigError(
                f"n_objects must be an int in [1, {self.config.max_objects}], got {n_objects!r}"
            )
        return self._reset_slots(seed, self._draw_slots(seed, n_objects))

    @property
    def n_design_groups(self) -> int:
        """How many designed optima the cell has (one per kind and size; `group_of_slot`)."""
        return self.config.n_design_groups

    def reset_group(self, seed: int, group: int) -> Observation:
        """A new scene of one object of design group `group`, at a random pose from
        default_rng(seed), settled: what a person does to show that group's optimum. With one
        group this is `reset(seed, 1)`."""
        return self._reset_slots(seed, [first_slot_of_group(self.config, group)])

    def _reset_slots(self, seed: int, slots: list[int]) -> Observation:
        """The objects of `slots` at random poses from default_rng(seed), settled."""
        rng = np.random.default_rng(seed)
        self._steps = 0
        n_objects = len(slots)
        optimum = self.config.optimum
        objects = [(self._objects[i], self._objects[i].design_name(optimum)) for i in slots]
        for _attempt in range(self.config.physics.settle_retries + 1):
            placements = sample_placements(rng, objects, self.config)
            self._load(slots, placements)
            if self._settle(placements):
                return self.observe()
        raise PhysicsFault(
            f"scene (seed {seed}, {n_objects} objects) did not settle after "
            f"{self.config.physics.settle_retries + 1} placements"
        )

    def observe(self) -> Observation:
        """Camera 1 now."""
        return Observation(top=self._render("top"), n_objects=len(self._active))

    def observe_side(self) -> np.ndarray:
        """Camera 2 now, (H, W, 3) uint8 (grasp() takes it while the object is held)."""
        return self._render_side(-1)

    def scene_mjcf(self) -> str:
        """This scene as a self-contained MJCF file, for `python -m mujoco.viewer`.

        The model with a keyframe "scene" holding the current state (objects where reset
        settled them, the hand parked). Unused object slots keep their parking place with no
        collisions and no gravity, so that pressing play leaves them be."""
        spec = mujoco.MjSpec.from_string(build_scene_xml(self.config))
        qpos = self.data.qpos.copy()
        for i in range(self.config.n_slots):
            if i not in self._active:
                body = spec.body(f"obj{i}")
                body.gravcomp = 1.0
                for geom in body.geoms:
                    geom.contype, geom.conaffinity = 0, 0
                q = self._obj_q[i]
                qpos[q : q + 7] = [*_parked(i), *_yaw_quat(0.0)]
        key = spec.add_key()
        key.name = "scene"
        key.qpos = qpos.tolist()
        key.ctrl = self.data.ctrl.tolist()
        spec.compile()
        return spec.to_xml()

    def optimum_grasps(self) -> list[GraspPose]:
        """The designed optimum grasp of every object on the table (object_indices_left order)."""
        return [self._optimum_of(i) for i in self._active]

    def offset_from_design(self, x: float, y: float) -> list[tuple[float, float]]:
        """A table point in each object's own frame, less the design point (cm; +x toward the
        marked end), in object_indices_left order: which side of the optimum a grasp lies on,
        which the wrapped optimum pose cannot tell."""
        offsets = []
        for i in self._active:
            b, d = self._obj_body[i], self.design_of(i)
            rot = self.data.xmat[b].reshape(3, 3)[:2, :2]
            local = rot.T @ (np.array([x, y]) - self.data.xpos[b][:2])
            offsets.append((100.0 * (local[0] - d.x), 100.0 * (local[1] - d.y)))
        return offsets

    def grasp(self, x: float, y: float, theta: float) -> GraspOutcome:
        """One trial at (x, y, theta): descend, close, lift, judge, show camera 2, remove."""
        g = self.config.gripper
        p = self.config.physics
        theta = wrap_half_turn(float(theta))
        optima = {i: self._optimum_of(i) for i in self._active}
        self._close_at(float(x), float(y), theta)
        self._lift_and_hold()
        width = float(self.data.qpos[self._hand_q[4]] + self.data.qpos[self._hand_q[5]])
        success = width > g.success_width
        held = [i for i in self._active if self._object_z(i) > _LIFTED_FRACTION * g.lift_height]
        picked = self._nearest(held, optima, x, y) if success and held else -1
        side = self._render_side(picked) if success else None
        tilt = self._tilt_deg(picked) if picked >= 0 else float("nan")
        held_errors = self._held_errors(picked) if picked >= 0 else (float("nan"),) * 2
        target = picked if picked >= 0 else self._nearest(self._active, optima, x, y)
        if success:
            for i in held:
                self._park_object(i)
        else:
            self.data.ctrl[self._act_grip] = g.opening
            self._run(p.release_steps, "release")
        self._park_hand()
        outcome = self._outcome(success, width, side, target, optima, GraspPose(x, y, theta))
        return dataclasses.replace(
            outcome,
            tilt_deg=tilt,
            held_position_error_cm=held_errors[0],
            held_angle_error_deg=held_errors[1],
        )

    def _close_at(self, x: float, y: float, theta: float) -> None:
        """A trial's table-bound half: descend open at (x, y, theta), close the jaws."""
        g = self.config.gripper
        p = self.config.physics
        self._place_hand(x, y, g.descent_start, theta, g.opening)
        self._ramp_z(g.descent_start, g.approach_height, p.descend_steps, "descent")
        self.data.ctrl[self._act_grip] = 0.0
        # noslip only while something may hang in the pads: it stops slow creep there and
        # is most of a step's cost, so the table-bound phases run without it (unless the
        # config asks for it while closing: PhysicsConfig.noslip_while_closing).
        if p.noslip_while_closing:
            self.model.opt.noslip_iterations = p.noslip_iterations
        self._run(p.close_steps, "closing")

    def _lift_and_hold(self) -> None:
        """A trial's second half: lift the closed jaws and hold them, noslip on."""
        g = self.config.gripper
        p = self.config.physics
        self.model.opt.noslip_iterations = p.noslip_iterations
        self._ramp_z(g.approach_height, g.lift_height, p.lift_steps, "lift")
        self._run(p.hold_steps, "hold")
        self.model.opt.noslip_iterations = 0

    # ----------------------------------------------------------------- scene set-up
    def _draw_slots(self, seed: int, n_objects: int) -> list[int]:
        """The slots of a new scene's objects, in placement order. One kind and size: slots
        0..n-1. Otherwise each object's kind and its size are drawn uniformly, each from a
        generator of its own seeded from the reset seed (the placements' generator draws as
        with one kind and size; one kind draws no kinds, one size no sizes), then the next
        free slot of that kind and size."""
        kinds, scales = self.config.kinds, self.config.scales
        if len(kinds) == 1 and len(scales) == 1:
            return list(range(n_objects))
        drawn_kinds = _draw(seed, _KIND_STREAM, kinds, n_objects)
        drawn_scales = _draw(seed, _SIZE_STREAM, scales, n_objects)
        free: dict[tuple, list[int]] = {}
        for i in range(self.config.n_slots):
            block = (kind_of_slot(self.config, i), size_of_slot(self.config, i))
            free.setdefault(block, []).append(i)
        return [free[block].pop(0) for block in zip(drawn_kinds, drawn_scales, strict=True)]

    def _load(self, slots: list[int], placements: list[Placement]) -> None:
        """Full state reset, then the objects of `slots` at their placements, every other slot
        parked and the hand parked."""
        mujoco.mj_resetData(self.model, self.data)
        self.model.opt.noslip_iterations = 0
        self._active = list(slots)
        placed = dict(zip(slots, placements, strict=True))
        for i in range(self.config.n_slots):
            if i in placed:
                pl = placed[i]
                self._set_object(i, (pl.x, pl.y, _REST_DROP), _yaw_quat(pl.yaw), gravity=True)
            else:
                self._park_object(i)
        self._park_hand()

    def _settle(self, placements: list[Placement]) -> bool:
        """Run the settle steps; True if every object stayed near its placement and is at rest."""
        p = self.config.physics
        try:
            self._run(p.settle_steps, "settling")
        except PhysicsFault:
            return False
        for i, pl in zip(self._active, placements, strict=True):
            pos = self.data.xpos[self._obj_body[i]]
            if math.hypot(pos[0] - pl.x, pos[1] - pl.y) > _SETTLE_DRIFT:
                return False
            d = self._obj_d[i]
            if np.abs(self.data.qvel[d : d + 6]).max() > p.settle_speed:
                return False
        return True

    def _set_object(
        self, i: int, pos: tuple[float, float, float], quat: np.ndarray, gravity: bool
    ) -> None:
        q, d = self._obj_q[i], self._obj_d[i]
        self.data.qpos[q : q + 3] = pos
        self.data.qpos[q + 3 : q + 7] = quat
        self.data.qvel[d : d + 6] = 0.0
        # A parked object floats (gravity compensated, collisions off) far below the table, out
        # of all views: it takes no part in the physics of the scene above.
        self.model.body_gravcomp[self._obj_body[i]] = 0.0 if gravity else 1.0
        geoms, (contype, conaffinity) = self._obj_geoms[i], self._obj_collide[i]
        self.model.geom_contype[geoms] = contype if gravity else 0
        self.model.geom_conaffinity[geoms] = conaffinity if gravity else 0

    def _park_object(self, i: int) -> None:
        self._set_object(i, _parked(i), _yaw_quat(0.0), gravity=False)
        if i in self._active:
            self._active.remove(i)
        mujoco.mj_forward(self.model, self.data)

    def _place_hand(self, x: float, y: float, z: float, yaw: float, gap: float) -> None:
        """Put the hand (and its servo targets) at a pose, at rest, pads `gap` apart."""
        values = (x, y, z, yaw, gap / 2, gap / 2, 0.0, 0.0)
        self.data.qpos[self._hand_q] = values
        self.data.qvel[self._hand_d] = 0.0
        for name, v in zip(self._act, values[:4], strict=True):
            self.data.ctrl[self._act[name]] = v
        self.data.ctrl[self._act_grip] = gap
        mujoco.mj_forward(self.model, self.data)

    def _park_hand(self) -> None:
        self._place_hand(*_HAND_PARK, 0.0, self.config.gripper.opening)

    # ----------------------------------------------------------------- stepping
    def _ramp_z(self, z0: float, z1: float, steps: int, phase: str) -> None:
        act = self._act["act_z"]
        for k in range(steps):
            self.data.ctrl[act] = z0 + (z1 - z0) * _smoothstep(k, steps)
            mujoco.mj_step(self.model, self.data)
        self._steps += steps
        self._check(phase)

    def _run(self, steps: int, phase: str) -> None:
        for _ in range(steps):
            mujoco.mj_step(self.model, self.data)
        self._steps += steps
        self._check(phase)

    def _check(self, phase: str) -> None:
        """Raise PhysicsFault on a diverged state or an object that left the table."""
        d = self.data
        unstable = (
            d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
            + d.warning[mujoco.mjtWarning.mjWARN_BADQPOS].number
            + d.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number
        )
        if unstable or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise PhysicsFault(f"simulation diverged during {phase} (NaN or unstable state)")
        half = self.config.scene.table_half
        lifted = _LIFTED_FRACTION * self.config.gripper.lift_height
        for i in self._active:
            x, y, z = d.xpos[self._obj_body[i]]
            if abs(x) > half or abs(y) > half or z < -0.01 or z > lifted + 0.2:
                raise PhysicsFault(
                    f"object {i} left the table during {phase} at ({x:.3f}, {y:.3f})"
                )

    # ----------------------------------------------------------------- ground truth
    def _object_z(self, i: int) -> float:
        return float(self.data.xpos[self._obj_body[i]][2])

    def _tilt_deg(self, i: int) -> float:
        """How far object i's long (x) axis points away from level (deg)."""
        x_axis_z = self.data.xmat[self._obj_body[i]][6]
        return math.degrees(math.asin(min(1.0, abs(float(x_axis_z)))))

    def _held_errors(self, i: int) -> tuple[float, float]:
        """(cm, deg): object i as the pads hold it, against its designed grasp.

        The pads' closing line (through both pad centres) in the object's frame: its point
        against the designed point in the object's x-y plane, and its direction in that plane
        against the designed closing axis (the in-hand yaw). A droop turns the object about
        that line, so neither moves. A turn of the object about its own long axis in the pads
        (a roll) tilts the line out of that plane: for a round object that is no misalignment
        at all (a cylinder grasped skewed at an end design hangs turned into line and rolled;
        tests/sim/test_sim_camera2_view.py), so the direction is compared in the plane only.
        """
        left, right = (self.data.geom_xpos[g] for g in self._pad_geoms)
        b = self._obj_body[i]
        rot = self.data.xmat[b].reshape(3, 3)
        mid = rot.T @ ((left + right) / 2.0 - self.data.xpos[b])
        axis = rot.T @ (left - right)
        d = self.design_of(i)
        position_cm = 100.0 * math.hypot(mid[0] - d.x, mid[1] - d.y)
        design_axis = np.array([math.cos(d.axis_yaw), math.sin(d.axis_yaw), 0.0])
        in_plane = float(np.linalg.norm(axis[:2]))
        cosine = abs(float(axis @ design_axis)) / max(in_plane, 1e-12)
        return position_cm, math.degrees(math.acos(min(1.0, cosine)))

    def _optimum_of(self, i: int) -> GraspPose:
        """Object i's designed optimum grasp in the table frame, from its current pose."""
        b = self._obj_body[i]
        pos, rot = self.data.xpos[b], self.data.xmat[b].reshape(3, 3)
        d = self.design_of(i)
        x = pos[0] + rot[0, 0] * d.x + rot[0, 1] * d.y
        y = pos[1] + rot[1, 0] * d.x + rot[1, 1] * d.y
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        return GraspPose(float(x), float(y), wrap_half_turn(yaw + d.axis_yaw))

    @staticmethod
    def _nearest(candidates: list[int], optima: dict[int, GraspPose], x: float, y: float) -> int:
        if not candidates:
            return -1
        return min(candidates, key=lambda i: math.hypot(optima[i].x - x, optima[i].y - y))

    def _outcome(
        self,
        success: bool,
        width: float,
        side: np.ndarray | None,
        target: int,
        optima: dict[int, GraspPose],
        tried: GraspPose,
    ) -> GraspOutcome:
        if target < 0:
            nan = float("nan")
            return GraspOutcome(success, width, side, False, nan, nan, -1, GraspPose(nan, nan, nan))
        opt = optima[target]
        pos_cm = 100.0 * math.hypot(tried.x - opt.x, tried.y - opt.y)
        ang_deg = math.degrees(abs(wrap_half_turn(tried.theta - opt.theta)))
        strict = success and pos_cm <= STRICT_POSITION_CM and ang_deg <= STRICT_ANGLE_DEG
        return GraspOutcome(success, width, side, strict, pos_cm, ang_deg, target, opt)

    # ----------------------------------------------------------------- rendering
    def _render(self, camera: str) -> np.ndarray:
        option = self._side_option if camera in self._side_cameras else None
        self._renderer.update_scene(self.data, camera=camera, scene_option=option)
        return self._renderer.render().copy()

    def _render_side(self, held: int) -> np.ndarray:
        """Camera 2 of a held object in its canonical presentation: +x (marked) end on the right.

        The gripper is symmetric under a half turn, so the same grasp can leave an object's
        marked end on either side of camera 2 depending on its yaw on the table; a robot shows
        it the same way every time (a half turn of the wrist before the picture when needed).
        Seen from the other side of the pads the cell is this image mirrored (hand, pads,
        lights and a hanging object are symmetric about the pads' mid-plane), so the half
        turn is a horizontal flip. Measured: without it, two grasps at the same point of a
        cylinder differ by up to ~1,000 pixels (the cap swaps ends), and the cylinder's left
        optimum seen from one side differs from its right one seen from the other by
        little more: the pixel teaching signal of Section III-D could not tell them apart.
        A view of several cameras stacks their pictures top to bottom, each squeezed to its
        share of the rows (pixel averaging), in one picture of the same size: a hanging end
        reaches the edge of a frame, so none is cropped.
        """
        with self._only_held_object_drawn(held):
            images = [
                self._presented(self._render(name), name, held) for name in self._side_cameras
            ]
        if len(images) == 1:
            return images[0]
        rows = picture_rows(self.config.image_size, len(images))
        return np.concatenate(
            [
                cv2.resize(image, (self.config.image_size, n), interpolation=cv2.INTER_AREA)
                for image, n in zip(images, rows, strict=True)
            ]
        )

    @contextlib.contextmanager
    def _only_held_object_drawn(self, held: int) -> Iterator[None]:
        """Looking down (no table in camera 2's picture, TABLE_GROUP), every other object slot
        is left undrawn as well while the block runs: the objects lying on the table would be
        behind the held one, in another place in every scene, where a plain backdrop under a
        real presentation pose shows nothing. Before, the same grasp in a 5-object scene
        changed thousands of the picture's pixels against the same grasp alone
        (bench_teaching_pictures.py `clutter`). The groups are visual only: no physics."""
        if self._side_option is None:
            yield
            return
        others = [g for k, geoms in enumerate(self._obj_geoms) if k != held for g in geoms]
        groups = self.model.geom_group[others].copy()
        self.model.geom_group[others] = HIDDEN_GROUP
        try:
            yield
        finally:
            self.model.geom_group[others] = groups

    def _presented(self, image: np.ndarray, camera: str, held: int) -> np.ndarray:
        """`image` of `camera` half-turned (flipped) so that the held object's +x is right."""
        if held < 0:
            return image
        image_right = self.data.cam_xmat[self.model.camera(camera).id].reshape(3, 3)[:, 0]
        object_x = self.data.xmat[self._obj_body[held]].reshape(3, 3)[:, 0]
        return image if float(image_right @ object_x) >= 0.0 else image[:, ::-1].copy()
