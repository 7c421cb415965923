"""sweep_to_dustpan: grasp the broom and sweep the dirt into the dustpan (RLBench `sweep_to_dustpan`).

A broom (a 1.1 x 1.1 x 60 cm handle on a level 26 x 3.8 x 3.8 cm head, 0.45 kg, graspable 25 cm
up its handle) floats with its head 3 mm above the table and its handle leaning 45 degrees
towards the dustpan; five 1 cm dirt cubes (5 g) lie in a 12 x 8 cm patch just ahead of its head;
a dustpan (22 x 27 x 9 cm, visual only) stands 22 cm from the patch's centre along the task's
-y axis. The layout is placed at a random spot, with the sweep (the task's -y) pointing within
+-60 degrees of straight away from the robot, and kept so that every hand pose lies in a
workspace that the pitched hand reaches (x 0.05-0.37 m, |y| < 0.2 m). One variation. Success:
all five dirt cubes lie in the 25 x 15 x 5 cm region over the dustpan's floor.

The expert reaches for the handle with the hand pitched 45 degrees down along the sweep (square
to the handle, 5 cm short of it), grasps it (the broom is welded to the hand) and, without
turning the hand, drags the broom 27.5 cm along the sweep in three straight macro steps, its
head sliding just above the table and shoving the dirt ahead of it onto the dustpan's floor.
Differences from RLBench: MJX-JAX has no particles; the dirt is five free cubes that collide only
with the table and the broom's head (the handle touches only the finger pads), so the scene adds
few contact pairs; they start square to the sweep, since a head meeting a tiny cube edge-on can
flip it over the head. The broom floats in place until grasped (gravity compensation on its body
and damping on its free joint stand in for RLBench's holder block, which is left out), its head
never touches the table, and it starts right behind the dirt, so the expert sweeps straight
instead of lifting the broom over to the dirt first; the dustpan is visual, so the dirt ends
on the table inside its footprint; the layout's yaw is limited as above (RLBench: +-180
degrees) so that the pitched grasp stays reachable along the whole sweep.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, TASK_PAIR, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

WORKSPACE_LOW, WORKSPACE_HIGH = (0.05, -0.2), (0.37, 0.2)
MAX_HEADING = np.pi / 3                       # the sweep's direction within +-60 degrees of straight ahead
HEAD_HALF = np.array([0.13, 0.019, 0.019])   # long along the broom's x, across the sweep
HANDLE_HALF_WIDTH, HANDLE_HALF_LENGTH = 0.0055, 0.30
HEAD_GAP = 0.003                              # between the head and the table: it never touches it
GRASP_ALONG = 0.25                            # grasp point up the handle from the head's centre
PITCH = np.pi / 4                             # the handle's lean from vertical, towards the sweep
DIRT_COUNT = 5
DIRT_HALF = 0.005
DIRT_SPREAD = np.array([0.06, 0.04])          # dirt centres within this half extent of the task origin
BROOM_START = 0.08                            # head centre along the task's y at reset
SWEEP_END = -0.195                            # head centre after the sweep: the dirt ahead ends at the pan's centre
DUSTPAN_Y = -0.22                             # dustpan centre along the task's y; the sweep runs along -y
DUSTPAN_HALF = np.array([0.135, 0.11, 0.045])
REGION_HALF = np.array([0.125, 0.075, 0.025])  # success region over the dustpan's floor
PRE_GRASP = 0.05                              # the hand stops this far short of the handle first
SWEEP_STEPS = 3                               # the sweep is split: slow enough that the light dirt is not flung ahead
# Task frame (the sweep runs along -y): the handle rises from the head leaning towards the sweep,
# in the plane across the head, and the hand grips it pitched 45 degrees down along the sweep.
HANDLE_AXIS = np.array([0.0, -np.sin(PITCH), np.cos(PITCH)])
GRASP_OFFSET = GRASP_ALONG * HANDLE_AXIS
BROOM_TILT = np.array([np.cos(PITCH / 2), np.sin(PITCH / 2), 0.0, 0.0])  # broom z (handle) onto HANDLE_AXIS
HEAD_LEVEL = np.array([np.cos(PITCH / 2), -np.sin(PITCH / 2), 0.0, 0.0])  # keeps the head level in the broom frame
APPROACH = np.array([0.0, -np.cos(PITCH), -np.sin(PITCH)])             # the hand's axis, square to the handle


@struct.dataclass
class SweepState:
  origin: jax.Array   # (3,) task origin on the table (centre of the dirt patch)
  yaw: jax.Array      # () task yaw


def _task_point(s: SweepState, p):
  return transforms.from_yaw_frame(s.origin, s.yaw, jnp.asarray(p, jnp.float32))


def _head_center(y):
  return np.array([0.0, y, HEAD_HALF[2] + HEAD_GAP])


@register
class SweepToDustpan(Task):
  name = "sweep_to_dustpan"
  variation_count = 1
  max_steps = 6

  def objects(self):
    handle_attrs = f'contype="0" conaffinity="{CONTYPE["gripper"]}"'
    head_attrs = f'contype="0" conaffinity="{TASK_PAIR}"'
    hx, hy, hz = HEAD_HALF
    broom = (f'<body name="broom" pos="0 0 {TABLE_Z + hz + HEAD_GAP}" gravcomp="1">'
             '<joint name="broom" type="free" damping="0.5"/>'
             f'<geom name="broom_head" type="box" size="{hx} {hy} {hz}" quat="{" ".join(map(str, HEAD_LEVEL))}" '
             f'mass="0.3" rgba="0.2 0.35 0.75 1" {head_attrs}/>'
             f'<geom name="broom_handle" type="box" size="{HANDLE_HALF_WIDTH} {HANDLE_HALF_WIDTH} {HANDLE_HALF_LENGTH}" '
             f'pos="0 0 {hz + HANDLE_HALF_LENGTH}" mass="0.15" rgba="0.75 0.6 0.35 1" {handle_attrs}/>'
             f'<site name="broom_grasp" pos="0 0 {GRASP_ALONG}" size="0.004" rgba="0 0 0 0" group="4"/></body>')
    # The dirt touches the table and the broom's head only: the task's own pair bit, which the head
    # accepts, with the table's type bit in the dirt's affinity.
    dirt = "".join(
        f'<body name="dirt{k}" pos="{0.02 * k} 0 {TABLE_Z + DIRT_HALF}"><freejoint name="dirt{k}"/>'
        f'<geom name="dirt{k}" type="box" size="{DIRT_HALF} {DIRT_HALF} {DIRT_HALF}" mass="0.005" '
        f'rgba="0.35 0.22 0.1 1" contype="{TASK_PAIR}" conaffinity="{CONTYPE["world"]}"/></body>'
        for k in range(DIRT_COUNT))
    px, py, pz = DUSTPAN_HALF
    visual = collision_attrs("visual")
    # Floor, a back wall on the far side and two side walls; open towards the dirt.
    dustpan = (f'<body name="dustpan" pos="0 0 {TABLE_Z}">'
               f'<geom name="dustpan_floor" type="box" size="{px} {py} 0.001" pos="0 0 0.001" '
               f'rgba="0.15 0.15 0.15 1" {visual}/>'
               f'<geom type="box" size="{px} 0.004 {pz}" pos="0 {-py} {pz}" rgba="0.15 0.15 0.15 1" {visual}/>'
               + "".join(f'<geom type="box" size="0.004 {py} {pz / 2}" pos="{sx * px} 0 {pz / 2}" '
                         f'rgba="0.15 0.15 0.15 1" {visual}/>' for sx in (-1, 1))
               + '</body>')
    return SceneObjects(worldbody=broom + dirt + dustpan,
                        graspables=(Graspable("broom", "broom_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._broom_qpos = scene.joint_qpos("broom")
    self._dirt_qpos = np.array([scene.joint_qpos(f"dirt{k}") for k in range(DIRT_COUNT)])
    self._dirt_bodies = np.array([scene.body_id(f"dirt{k}") for k in range(DIRT_COUNT)])
    self._dustpan = scene.body_id("dustpan")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("sweep dirt to dustpan",
            "sweep the dirt up",
            "use the broom to brush the dirt into the dustpan",
            "clean up the dirt",
            "pick up the brush and clean up the table",
            "grasping the broom by its handle, clear way the dirt from the table",
            "leave the table clean")

  def sample(self, rng, variation, init):
    rng_yaw, rng_xy, rng_dirt = jax.random.split(rng, 3)
    # The task's -y (the sweep) points within MAX_HEADING of the world's +x, away from the robot.
    yaw = jnp.pi / 2 + jax.random.uniform(rng_yaw, (), minval=-MAX_HEADING, maxval=MAX_HEADING)
    quat = transforms.yaw_quat(yaw)
    # The task origin is drawn so that every hand pose (the pre-grasp included) lies in the workspace.
    hand = jnp.asarray(np.stack([_head_center(BROOM_START) + GRASP_OFFSET - PRE_GRASP * APPROACH,
                                 _head_center(SWEEP_END) + GRASP_OFFSET]))
    hand_xy = transforms.quat_rotate(quat[None], hand)[:, :2]
    low = jnp.asarray(WORKSPACE_LOW) - jnp.min(hand_xy, axis=0)
    high = jnp.asarray(WORKSPACE_HIGH) - jnp.max(hand_xy, axis=0)
    origin = jnp.append(jax.random.uniform(rng_xy, (2,), minval=low, maxval=high), TABLE_Z)
    s = SweepState(origin=origin, yaw=yaw)

    qpos = set_free_pose(init.qpos, self._broom_qpos, _task_point(s, _head_center(BROOM_START)),
                         transforms.quat_mul(quat, jnp.asarray(BROOM_TILT, jnp.float32)))
    dirt_xy = jax.random.uniform(rng_dirt, (DIRT_COUNT, 2), minval=-DIRT_SPREAD, maxval=DIRT_SPREAD)
    # Square to the sweep, so the head meets each cube face to face (an edge-on hit can flip it over the head).
    for k in range(DIRT_COUNT):
      qpos = set_free_pose(qpos, int(self._dirt_qpos[k]), _task_point(s, jnp.append(dirt_xy[k], DIRT_HALF)), quat)
    episode = place_body(init.replace(qpos=qpos), self._dustpan, _task_point(s, [0.0, DUSTPAN_Y, 0.0]), quat)
    return episode.replace(task=s)

  def evaluate(self, d, episode):
    s = episode.task
    region = jnp.asarray([0.0, DUSTPAN_Y, REGION_HALF[2]], jnp.float32)
    local = transforms.to_yaw_frame(s.origin, s.yaw, d.xpos[self._dirt_bodies]) - region
    in_pan = jnp.all(jnp.abs(local) <= jnp.asarray(REGION_HALF, jnp.float32), axis=-1)
    return jnp.all(in_pan), episode

  def expert(self, episode):
    return pad_plan(sweep_actions(episode.task), self.max_steps)


def sweep_actions(s: SweepState, grasp: float = 0.0, sweep_end: float = SWEEP_END):
  """The expert's macro steps; `grasp` is the gripper command from the grasp on, `sweep_end` where the head stops."""
  world = lambda v: transforms.quat_rotate(transforms.yaw_quat(s.yaw), jnp.asarray(v, jnp.float32))
  quat = fixtures.hand_quat(world(APPROACH), world([1.0, 0.0, 0.0]))
  grasp_point = _task_point(s, _head_center(BROOM_START) + GRASP_OFFSET)
  pre_grasp = grasp_point - PRE_GRASP * world(APPROACH)
  sweep = [action(_task_point(s, _head_center(BROOM_START + (sweep_end - BROOM_START) * (k + 1) / SWEEP_STEPS)
                              + GRASP_OFFSET), grasp, quat=quat) for k in range(SWEEP_STEPS)]
  return [action(pre_grasp, 1.0, quat=quat), action(grasp_point, grasp, quat=quat)] + sweep
