"""take_frame_off_hanger: slide the picture frame off its peg and set it on the table (RLBench `take_frame_off_hanger`).

A static wall (60 x 40 cm, drawn only) with a horizontal peg (1 cm across, 15 cm long) sticking out
of it at 31 cm, placed at a random spot facing the robot (yaw +-20 degrees); a free 0.5 kg picture
frame (a 29 x 19 x 1.5 cm panel with a kickstand behind it, 10 cm deep in all) hangs on the peg by
a small bracket hook on its top edge, 9.5 cm out from the wall. One variation. Success: the hook
has left the peg region (the peg plus 1.5 cm round it), the frame's foot point (the middle of its
bottom edge) is in the 10 x 10 x 10 cm region on the table 14 cm in front of where it hung, and
nothing is grasped.

The expert comes at the frame's left edge (+y of the wall) level from the side, its fingers
closing across the panel, pulls the frame 14 cm straight out along the peg (and 5 mm up, so the
hook does not drag on it), lowers it until its bottom is 1 cm above the table and lets go: the
frame lands upright on its kickstand.
Differences from RLBench: the wall faces the robot (yaw +-20 degrees, RLBench +-180), so every pose
stays in reach; an approach pose before the grasp; the frame is lowered 10.5 cm (RLBench 12 cm) to
1 cm above the table. The peg collides as a box and only the hook's ceiling touches it (an extra
contact bit), so the frame hangs level without swinging; the panel touches the table and the
gripper, the kickstand's foot the table only. The frame's centre of mass is set directly under the hook, so it hangs
plumb and stands with 2 cm to spare over its front edge. The frame's bracket, kickstand and wall
are built here once; `hang_frame_on_hanger` imports them.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import TASK_PAIR, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

# The wall's frame: origin on the table at the foot of the peg, the room (and the robot) towards
# -x, +z up. The peg sticks out along -x.
PEG_Z, PEG_LENGTH, PEG_RADIUS = 0.31, 0.15, 0.005
WALL_HALF = (0.005, 0.30, 0.20)
# The frame's body frame: origin at the middle of the panel's bottom edge, axes as the wall's.
PANEL_HALF = (0.0075, 0.145, 0.095)
PANEL_OUT = 0.095                   # panel centre in front of the wall (the kickstand must clear it)
HOOK_BEHIND = 0.015                 # hook centre behind the panel centre (+x), above the centre of mass
HOOK_HALF = (0.01, 0.013, 0.003)    # the hook's ceiling, resting on the peg
HOOK_RISE = 0.205                   # hook ceiling's underside above the frame's bottom
FOOT = (0.0775, 0.005)              # kickstand foot centre behind the panel centre, and its half height
FRAME_MASS = 0.5
HANG_BOTTOM = PEG_Z + PEG_RADIUS - HOOK_RISE   # the hanging frame's bottom above the table: 0.11
GRASP_IN = 0.015                    # TCP inside the panel's left edge, at mid height
APPROACH = 0.05                     # approach pose beside the edge
PULL, PULL_LIFT = 0.14, 0.005
RELEASE_ABOVE_TABLE = 0.01
PEG_REGION_MARGIN = 0.015
TABLE_REGION_HALF = 0.05
YAW_RANGE = np.pi / 9
HANG_LOW, HANG_HIGH = (0.15, -0.22), (0.23, 0.02)   # hanging panel centre (x, y)


def wall_xml() -> str:
  """The static wall and its peg (body `frame_wall`); the peg collides as a box with the hook only."""
  vis = collision_attrs("visual")
  return (
      f'<body name="frame_wall" pos="0 0 {TABLE_Z}">'
      f'<geom type="box" size="{WALL_HALF[0]} {WALL_HALF[1]} {WALL_HALF[2]}" '
      f'pos="{WALL_HALF[0]} 0 {WALL_HALF[2]}" rgba="0.85 0.83 0.78 1" {vis}/>'
      f'<geom type="capsule" size="{PEG_RADIUS} {PEG_LENGTH / 2}" pos="{-PEG_LENGTH / 2} 0 {PEG_Z}" '
      f'euler="0 1.5708 0" rgba="0.55 0.4 0.25 1" {vis}/>'
      f'<geom type="box" size="{PEG_LENGTH / 2} {PEG_RADIUS} {PEG_RADIUS}" pos="{-PEG_LENGTH / 2} 0 {PEG_Z}" '
      f'rgba="0 0 0 0" group="3" contype="{TASK_PAIR}" conaffinity="0"/>'
      f'</body>')


def frame_xml() -> str:
  """The free picture frame (body and joint `frame`): panel, hook bracket on top, kickstand behind."""
  vis, obj = collision_attrs("visual"), collision_attrs("object")
  px, py, pz = PANEL_HALF
  hx, hy, hz = HOOK_HALF
  leg_half = (HOOK_RISE - 2 * pz) / 2
  wood, brass = "0.35 0.22 0.12 1", "0.75 0.62 0.3 1"
  legs = "".join(
      f'<geom type="box" size="{hx} 0.003 {leg_half:.4f}" pos="{HOOK_BEHIND} {sign * (hy - 0.003):.4f} '
      f'{2 * pz + leg_half:.4f}" rgba="{brass}" {vis}/>' for sign in (-1, 1))
  return (
      f'<body name="frame" pos="0 0 {TABLE_Z}"><freejoint name="frame"/>'
      # Set under the hook: the frame hangs plumb and stands 2.25 cm behind its front edge.
      f'<inertial pos="{HOOK_BEHIND} 0 {pz}" mass="{FRAME_MASS}" diaginertia="0.005 0.0015 0.0035"/>'
      f'<geom name="frame_panel" type="box" size="{px} {py} {pz}" pos="0 0 {pz}" rgba="{wood}" {obj}/>'
      f'<geom type="box" size="0.001 {py - 0.02} {pz - 0.02}" pos="{-px - 0.001} 0 {pz}" '
      f'rgba="0.55 0.75 0.9 1" {vis}/>'
      f'<geom name="frame_hook" type="box" size="{hx} {hy} {hz}" pos="{HOOK_BEHIND} 0 {HOOK_RISE + hz}" '
      f'rgba="{brass}" contype="0" conaffinity="{TASK_PAIR}"/>'
      f'{legs}'
      f'<geom type="capsule" size="0.004" fromto="{px} 0 {1.25 * pz:.4f} {FOOT[0]} 0 {FOOT[1]}" '
      f'rgba="{wood}" {vis}/>'
      # The kickstand's foot touches only the table (world), so it adds a single contact pair.
      f'<geom type="box" size="0.005 0.03 {FOOT[1]}" pos="{FOOT[0]} 0 {FOOT[1]}" rgba="{wood}" '
      f'contype="0" conaffinity="1"/>'
      f'<site name="frame_hook" pos="{HOOK_BEHIND} 0 {HOOK_RISE}" size="0.004" rgba="0 0 0 0" group="4"/>'
      f'<site name="frame_grasp" pos="0 {py - GRASP_IN} {pz}" size="0.005" rgba="0 0 0 0" group="4"/>'
      f'</body>')


def wall_vector(yaw, local) -> jax.Array:
  """A vector (3,) given in the frame of a wall turned by `yaw`, in world coordinates."""
  return transforms.quat_rotate(transforms.yaw_quat(yaw), jnp.asarray(local, jnp.float32))


def to_world(origin, yaw, local) -> jax.Array:
  """A point (3,) given in the wall's frame in world coordinates; `origin` is the wall's (3,) world position."""
  return origin + wall_vector(yaw, local)


def to_wall(origin, yaw, point) -> jax.Array:
  """A world point (3,) in the frame of the wall at `origin` (3,) turned by `yaw`."""
  return transforms.to_yaw_frame(origin, yaw, point)


def grasp_quat(yaw) -> jax.Array:
  """Level hand pointing along the wall's -y into the panel's left edge, fingers closing across the panel."""
  return fixtures.hand_quat(wall_vector(yaw, [0.0, -1.0, 0.0]), wall_vector(yaw, [1.0, 0.0, 0.0]))


def grasp_point(frame_origin, yaw) -> jax.Array:
  """The TCP on the panel's left edge, for the frame's bottom-centre `frame_origin` (3,)."""
  return frame_origin + wall_vector(yaw, [0.0, PANEL_HALF[1] - GRASP_IN, PANEL_HALF[2]])


def hanging_origin(wall, yaw) -> jax.Array:
  """The frame's bottom centre (3,) while it hangs on the peg of the wall at `wall` (3,)."""
  return to_world(wall, yaw, [-PANEL_OUT, 0.0, HANG_BOTTOM])


def hook_on_peg(hook_local) -> jax.Array:
  """Whether the hook point (3,), in the wall's frame, lies on the peg (within PEG_REGION_MARGIN of it)."""
  along = (hook_local[0] <= 0.0) & (hook_local[0] >= -PEG_LENGTH - PEG_REGION_MARGIN)
  across = jnp.linalg.norm(hook_local[1:] - jnp.array([0.0, PEG_Z])) <= PEG_RADIUS + PEG_REGION_MARGIN
  return along & across


@struct.dataclass
class FrameState:
  wall: jax.Array    # (3,) the wall's origin (foot of the peg, on the table)
  yaw: jax.Array     # () the wall's yaw
  frame: jax.Array   # (3,) the frame's bottom centre at reset


class FrameScene(Task):
  """The wall, its peg and the picture frame, shared with `hang_frame_on_hanger`."""

  def objects(self):
    return SceneObjects(worldbody=wall_xml() + frame_xml(), graspables=(Graspable("frame", "frame_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("frame")
    self._frame = scene.body_id("frame")
    self._hook = scene.site_id("frame_hook")

  def place(self, init, wall, yaw, frame_origin):
    """The episode with the wall at `wall` (3,), turned by `yaw`, and the frame upright at `frame_origin` (3,)."""
    quat = transforms.yaw_quat(yaw)
    episode = place_body(init, self.scene.body_id("frame_wall"), wall, quat)
    qpos = set_free_pose(episode.qpos, self._qpos, frame_origin, quat)
    return episode.replace(qpos=qpos, task=FrameState(wall=wall, yaw=yaw, frame=frame_origin))

  def hook_local(self, d, episode) -> jax.Array:
    s = episode.task
    return to_wall(s.wall, s.yaw, d.site_xpos[self._hook])


@register
class TakeFrameOffHanger(FrameScene):
  name = "take_frame_off_hanger"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    return ("take frame off hanger", "slide the photo off of the hanger and set it down on the table",
            "grab a hold of the frame, remove it from the hanger and put it down",
            "grasping the picture frame, take it off the wall and place iton the table top", "take the picture down",
            "remove the photo frame from the wall")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    yaw = jax.random.uniform(rng_yaw, (), minval=-YAW_RANGE, maxval=YAW_RANGE)
    panel = jax.random.uniform(rng_xy, (2,), minval=jnp.array(HANG_LOW), maxval=jnp.array(HANG_HIGH))
    wall = jnp.append(panel, TABLE_Z) - wall_vector(yaw, [-PANEL_OUT, 0.0, 0.0])
    return self.place(init, wall, yaw, hanging_origin(wall, yaw))

  def evaluate(self, d, episode):
    s = episode.task
    landing = to_world(s.wall, s.yaw, [-PANEL_OUT - PULL, 0.0, TABLE_REGION_HALF - RELEASE_ABOVE_TABLE])
    offset = to_wall(landing, s.yaw, d.xpos[self._frame])
    on_table = jnp.all(jnp.abs(offset) <= TABLE_REGION_HALF)
    return on_table & ~hook_on_peg(self.hook_local(d, episode)) & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    quat = grasp_quat(s.yaw)
    grasp = grasp_point(s.frame, s.yaw)
    approach = grasp + wall_vector(s.yaw, [0.0, APPROACH, 0.0])
    pulled = grasp + wall_vector(s.yaw, [-PULL, 0.0, PULL_LIFT])
    lowered = pulled - jnp.array([0.0, 0.0, HANG_BOTTOM + PULL_LIFT - RELEASE_ABOVE_TABLE])
    return pad_plan([action(approach, 1.0, quat=quat), action(grasp, 0.0, quat=quat),
                     action(pulled, 0.0, quat=quat), action(lowered, 1.0, quat=quat)], self.max_steps)
