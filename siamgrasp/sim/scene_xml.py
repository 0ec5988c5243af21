"""The MJCF of the picking cell: table, `max_objects` object slots per kind and size, gripper,
two cameras.

Names used by the world: bodies `obj{i}` (free joints `obj{i}_free`; slot i holds
`slot_objects(config)[i]`: blocks of `max_objects` slots per kind and size), the hand joints
`hand_x`, `hand_y`, `hand_z` (fingertip height), `hand_yaw`, finger joints `finger_l` and
`finger_r` (each the distance of its pad from the hand axis), the tendon `grip` (their sum:
the pad gap), actuators `act_x`, `act_y`, `act_z`, `act_yaw`, `act_grip`, cameras `top`
and `side` (camera 2 rides on the hand, looking along the closing axis at the pads or down
on them, `SceneConfig.side_view`, which is how a fixed camera sees an object the arm always
presents in the same pose; a view of two cameras adds `side1`, `side_camera_names`).
"""

import math

from siamgrasp.sim.config import (
    PAD_CONTACT_CONDIM,
    SIDE_VIEW_ELEVATIONS_DEG,
    SceneConfig,
    WorldConfig,
    side_view_pictures,
    slot_objects,
)
from siamgrasp.sim.objects import TABLE_RGBA, ObjectKind, Part

# Contact bits: the table and objects collide with everything; the gripper's parts collide
# with the table and objects but not with each other.
_SCENE_BITS = 'contype="1" conaffinity="1"'
# The table's visual group: drawn by default (groups 0-2), left out of camera 2's picture
# from above (world.py), where its edge would move behind the held object with every grasp's
# place and yaw on the table, as a plain backdrop under a real presentation pose does not.
TABLE_GROUP = 2
# A visual group MuJoCo leaves undrawn by default (groups 3-5): invisible parts, and in camera
# 2's picture from above every object but the held one (world.py), for the same reason as the
# table: the objects lying on it would move behind the held object with every scene.
HIDDEN_GROUP = 3
# Damping on each object's free joint (N s/m and N m s/rad alike): negligible for linear
# motion (a 72 g object's time constant is 36 s) but it stops a pushed cylinder rolling in a
# few centimetres, as a real table's rolling resistance does.
_ROLLING_DAMPING = 0.002
_GRIPPER_BITS = 'contype="2" conaffinity="1"'
_OBJECT_FRICTION = "0.8 0.00001 0.00001"
# The pads' torsional and rolling coefficients (m): MuJoCo's defaults. A contact takes the
# larger of its two geoms' coefficients, so the pads' set those of a pad contact; the
# torsional one acts only with the soft-finger contact (GripperConfig.pad_contact), the
# rolling one only with condim 6, which nothing here uses.
_PAD_TORSION_AND_ROLLING = "0.005 0.0001"


def _fmt(values: tuple[float, ...] | list[float]) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _mesh_name(prefix: str, index: int) -> str:
    """The mesh asset of an object's part `index` (a "hull"), shared by the slots of its kind
    and size; `prefix` tells the kinds and sizes apart ("" with one of each: names as ever)."""
    return f"{prefix}hull{index}"


def _mesh_prefix(config: WorldConfig, kind: ObjectKind) -> str:
    name = "" if len(config.kinds) == 1 else f"{kind.name}_"
    size = "" if len(config.scales) == 1 else f"size{config.scales.index(kind.scale)}_"
    return name + size


def _meshes_xml(kind: ObjectKind, prefix: str) -> str:
    """The mesh assets of the kind's hull parts (inline vertices: the scene file stands alone)."""
    meshes = []
    for j, part in enumerate(kind.parts):
        if part.kind == "hull":
            vertex = _fmt([c for point in part.vertices for c in point])
            meshes.append(f'\n    <mesh name="{_mesh_name(prefix, j)}" vertex="{vertex}"/>')
    return "".join(meshes)


def _part_xml(part: Part, index: int, prefix: str) -> str:
    rgba = f'rgba="{_fmt(part.rgba)}"' if part.visible else f'rgba="0 0 0 0" group="{HIDDEN_GROUP}"'
    if part.collides:
        physics = f'density="{part.density:.6g}" friction="{_OBJECT_FRICTION}" {_SCENE_BITS}'
    else:
        physics = 'contype="0" conaffinity="0" mass="0" density="0"'
    if part.kind == "box":
        shape = f'type="box" size="{_fmt(part.size)}" pos="{_fmt(part.pos)}"'
    elif part.kind == "cylinder_x":
        r, x0, x1 = part.size
        _, y, z = part.pos
        shape = f'type="cylinder" size="{r:.6g}" fromto="{_fmt((x0, y, z, x1, y, z))}"'
    elif part.kind == "disc":
        shape = f'type="cylinder" size="{_fmt(part.size)}" pos="{_fmt(part.pos)}"'
    elif part.kind == "hull":
        shape = f'type="mesh" mesh="{_mesh_name(prefix, index)}" pos="{_fmt(part.pos)}"'
    else:
        raise ValueError(f"unknown part kind {part.kind!r}")
    return f"<geom {shape} {rgba} {physics}/>"


def _object_xml(kind: ObjectKind, index: int, prefix: str) -> str:
    geoms = "\n      ".join(_part_xml(p, j, prefix) for j, p in enumerate(kind.parts))
    # Parked far below the table until reset places it.
    return f"""
    <body name="obj{index}" pos="{3 + index} 0 -50">
      <joint name="obj{index}_free" type="free" damping="{_ROLLING_DAMPING}"/>
      {geoms}
    </body>"""


def _gripper_xml(config: WorldConfig) -> str:
    g = config.gripper
    s = config.scene
    half_open = g.opening / 2
    t = g.finger_thickness / 2
    w = g.finger_width / 2
    h = g.finger_length / 2
    pad = f'friction="{g.pad_friction:.6g} {_PAD_TORSION_AND_ROLLING}" solref="0.004 1"'
    condim = PAD_CONTACT_CONDIM[g.pad_contact]
    if condim != PAD_CONTACT_CONDIM["point"]:  # MuJoCo's default: the cell's XML as ever
        pad += f' condim="{condim}"'
    # The lower 60 % of each finger is a compliant pad on a hinge about the closing axis:
    # a held object's weight turns it by torque / stiffness, so an off-centre hold droops to
    # a stable, offset-dependent angle (the camera-2 cue) instead of creeping by slippage.
    pad_h = 0.6 * h
    recess = 0.003  # the rigid upper finger sits back from the pad face: only pads touch
    pivot_z = pad_h
    pad_dz = 0.0
    pad_joint = (
        f'type="hinge" axis="1 0 0" stiffness="{g.pad_stiffness:.6g}" '
        f'damping="{g.pad_damping:.6g}" range="-1.4 1.4" limited="true"'
    )
    palm_half = (half_open + g.finger_thickness + 0.005, 0.015, 0.01)
    # Camera 2 looks along +x of the hand at the pads' lower part, where objects are held.
    cam_z = min(0.015, g.finger_length / 2)

    def finger(side: str, sign: int) -> str:
        """One finger, closing along -sign * x: its rigid upper part and its hinged pad."""
        rigid_x, pad_x = sign * (t + recess), sign * t
        return f"""      <body name="finger_{side}" gravcomp="1">
        <joint name="finger_{side}" type="slide" axis="{sign} 0 0" range="0 {half_open:.6g}"
               limited="true" damping="60"/>
        <geom type="box" size="{_fmt((t, w, 0.4 * h))}" pos="{rigid_x:.6g} 0 {1.6 * h:.6g}"
              mass="0.05" rgba="0.3 0.3 0.32 1" {_GRIPPER_BITS}/>
        <body name="pad_{side}" pos="0 0 {pivot_z:.6g}" gravcomp="1">
          <joint name="pad_{side}" {pad_joint}/>
          <geom name="pad_{side}" type="box" size="{_fmt((t, w, pad_h))}"
                pos="{pad_x:.6g} 0 {pad_dz:.6g}" mass="0.02" rgba="0.15 0.15 0.16 1"
                {pad} {_GRIPPER_BITS}/>
        </body>
      </body>
"""

    return f"""
    <body name="hand" pos="0 0 0" gravcomp="1">
      <joint name="hand_x" type="slide" axis="1 0 0" damping="400"/>
      <joint name="hand_y" type="slide" axis="0 1 0" damping="400"/>
      <joint name="hand_z" type="slide" axis="0 0 1" damping="2"/>
      <joint name="hand_yaw" type="hinge" axis="0 0 1" damping="20"/>
      <geom name="palm" type="box" size="{_fmt(palm_half)}"
            pos="0 0 {g.finger_length + palm_half[2]:.6g}" mass="{g.hand_mass:.6g}"
            rgba="0.25 0.25 0.28 1" {_GRIPPER_BITS}/>
      {_side_cameras(s, cam_z)}
{finger("l", -1)}{finger("r", 1)}    </body>"""


def side_camera_names(s: SceneConfig) -> tuple[str, ...]:
    """Camera 2's cameras, top to bottom of its picture: `side`, then `side1`, ..."""
    count = side_view_pictures(s.side_view)
    return ("side", *(f"side{k}" for k in range(1, count)))


def _side_cameras(s: SceneConfig, held_z: float) -> str:
    """Camera 2 on the hand, `side_distance` from where the pads hold an object, looking at it
    from behind the closing axis (-x) and down by each of the view's elevations, image right
    along -y of the hand (the held object's length) in every view (world.py's half turn)."""
    names = side_camera_names(s)
    return "\n      ".join(
        _side_camera(name, e, s, held_z)
        for name, e in zip(names, SIDE_VIEW_ELEVATIONS_DEG[s.side_view], strict=True)
    )


def _side_camera(name: str, elevation_deg: float, s: SceneConfig, held_z: float) -> str:
    e = math.radians(elevation_deg)
    # Rounded so that the exact views (0 and 90 deg) carry no 1e-17 residues of cos and sin.
    back, up = round(math.cos(e), 12), round(math.sin(e), 12)
    d = s.side_distance
    pos = _fmt((0.0 - d * back, 0.0, held_z + d * up))  # 0.0 - : above gives 0, not -0
    axes = _fmt((0.0, -1.0, 0.0, up, 0.0, back))  # image up: z turned toward +x by e
    return f'<camera name="{name}" pos="{pos}" xyaxes="{axes}" fovy="{s.side_fovy_deg:.6g}"/>'


def _actuators_xml(config: WorldConfig) -> str:
    g = config.gripper
    # Stiff position servos for the arm; the z servo is force-limited so a finger landing
    # on an object stops instead of crushing it. The grip servo acts on the pad gap with a
    # per-finger force limit: its target is 0 (closed), so it squeezes with max_force.
    return f"""
    <position name="act_x" joint="hand_x" kp="40000"/>
    <position name="act_y" joint="hand_y" kp="40000"/>
    <position name="act_z" joint="hand_z" kp="8000" kv="140" forcelimited="true"
              forcerange="{-g.max_push:.6g} {g.max_push:.6g}"/>
    <position name="act_yaw" joint="hand_yaw" kp="400"/>
    <position name="act_grip" tendon="grip" kp="3000" ctrlrange="0 {g.opening:.6g}"
              ctrllimited="true" forcelimited="true"
              forcerange="{-g.max_force:.6g} {g.max_force:.6g}"/>"""


def build_scene_xml(config: WorldConfig) -> str:
    """The complete MJCF document of the cell for `config`, with `max_objects` object slots
    of each of its kinds at each of its sizes (one of each: exactly the cell of that kind alone)."""
    s = config.scene
    p = config.physics
    n = config.image_size
    slots = slot_objects(config)
    objects = "".join(
        _object_xml(kind, i, _mesh_prefix(config, kind)) for i, kind in enumerate(slots)
    )
    # One set of meshes per kind and size, in slot order (dict keys keep their first order).
    blocks = list({(kind.name, kind.scale): kind for kind in slots}.values())
    meshes = "".join(_meshes_xml(kind, _mesh_prefix(config, kind)) for kind in blocks)
    top_z = s.top_camera_height
    return f"""<mujoco model="siamgrasp_cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{p.timestep:.6g}" cone="elliptic" impratio="{p.impratio:.6g}"
          noslip_iterations="0" integrator="implicitfast"/>
  <visual>
    <global offwidth="{max(n, 640)}" offheight="{max(n, 480)}"/>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
    <map znear="0.01" zfar="{max(20.0, 4 * top_z):.6g}"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="flat" rgb1="0.86 0.88 0.9" rgb2="0.86 0.88 0.9"
             width="8" height="8"/>{meshes}
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 2" dir="0 0 -1" castshadow="false"
           diffuse="0.4 0.4 0.4" specular="0 0 0"/>
    <geom name="table" type="plane" size="{s.table_half:.6g} {s.table_half:.6g} 0.01"
          rgba="{_fmt(TABLE_RGBA)}" friction="0.6 0.00001 0.00001" group="{TABLE_GROUP}"
          {_SCENE_BITS}/>
    <camera name="top" pos="0 0 {top_z:.6g}" projection="orthographic" fovy="{s.view_extent:.6g}"/>
    {_gripper_xml(config)}
    {objects}
  </worldbody>
  <tendon>
    <fixed name="grip">
      <joint joint="finger_l" coef="1"/>
      <joint joint="finger_r" coef="1"/>
    </fixed>
  </tendon>
  <equality>
    <joint joint1="finger_l" joint2="finger_r" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>{_actuators_xml(config)}
  </actuator>
</mujoco>"""
