"""scoop_with_spatula: slide the spatula's blade under the cube and lift it (RLBench `scoop_with_spatula`).

A spatula (a 10 x 11 cm blade 2 mm thick with a 1.2 cm lip along its heel, and an 18 cm handle
rising backwards from the heel at 20 degrees: 27 x 11 x 7 cm in all, 0.1 kg, graspable 13 cm up
its handle) floats with its blade 1 mm above the table; a free 2 cm cube (20 g) sits 11 cm ahead
of the blade's centre, square to the spatula. The layout is placed at a random spot with the
blade pointing within +-90 degrees of straight away from the robot, kept so that every hand pose
lies in the workspace. One variation. Success: the cube's centre is in the 20 x 20 x 5 cm region
12-17 cm above the table over the blade's final centre, and the spatula is grasped.

The expert grasps the handle top-down (the spatula is welded to the hand), pitches the blade 6
degrees tip-down so that its tip sinks 1.5 mm below the table top, slides it 12.5 cm along the
table in two straight steps (the cube's lower edge meets the blade's top face, which wedges under
the cube and lifts it off the table), then levels the blade and lifts it 13 cm.
Differences from RLBench: the blade touches only the cube and the handle only the gripper, so the
spatula floats in place until grasped (gravity compensation and damping on its free joint; RLBench
lets it lie on the table) and its blade may pass under the table top: a blade whose front face
meets the cube's lower edge would shove the cube (MJX's box-box contact) instead of passing under
it. The slide is 12.5 cm (RLBench: 20 cm) and the blade pointing is limited as above (RLBench:
+-180 degrees) to keep the low grasp reachable.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, TASK_PAIR
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.base import TOP_DOWN, Task, action, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register

WORKSPACE_LOW, WORKSPACE_HIGH = (0.0, -0.27), (0.4, 0.27)
MAX_HEADING = np.pi / 2                  # the blade points within +-90 degrees of straight away from the robot
# Spatula frame: origin at the blade's centre, x towards the tip, z up.
BLADE_HALF = np.array([0.05, 0.055, 0.001])
LIP_HALF = np.array([0.003, 0.055, 0.006])
HANDLE_RISE = np.radians(20.0)
HANDLE_LENGTH, HANDLE_HALF_WIDTH = 0.18, 0.008
GRASP_ALONG = 0.13                       # grasp point up the handle from the heel
HEEL = np.array([-BLADE_HALF[0], 0.0, 0.0])
HANDLE_AXIS = np.array([-np.cos(HANDLE_RISE), 0.0, np.sin(HANDLE_RISE)])
GRASP_POINT = HEEL + GRASP_ALONG * HANDLE_AXIS   # spatula frame
REST_HEIGHT = BLADE_HALF[2] + 0.001      # blade centre above the table at reset: it floats 1 mm up
CUBE_HALF = 0.01
CUBE_AHEAD = 0.11                        # cube centre ahead of the blade's centre at reset
PITCH = np.radians(6.0)                  # the blade's tip-down pitch during the slide
TIP_DEPTH = 0.0015                       # the pitched blade's top face at its tip, below the table top
SLIDE = 0.125                            # the blade's run along the table
SLIDE_STEPS = 2                          # the slide is split, so the cube is not flung off the wedge
# The pitched blade's centre height that puts its tip's top face TIP_DEPTH below the table.
SLIDE_HEIGHT = -TIP_DEPTH + BLADE_HALF[0] * np.sin(PITCH) - BLADE_HALF[2] * np.cos(PITCH)
LIFT_HEIGHT = 0.133                      # the levelled blade's centre: the cube on it sits 14.5 cm up
PRE_GRASP = 0.08
REGION_HALF = np.array([0.1, 0.1, 0.025])
REGION_HEIGHT = 0.145                    # the success region's centre above the table


@struct.dataclass
class ScoopState:
  origin: jax.Array   # (3,) the blade's centre at reset, on the table
  yaw: jax.Array      # () the spatula's heading


def _task_point(s: ScoopState, p):
  return transforms.from_yaw_frame(s.origin, s.yaw, jnp.asarray(p, jnp.float32))


def _spatula_pose(s: ScoopState, along, height, pitch):
  """World pose (position, quaternion) of the spatula with its blade centre `along` the heading, `height` above the
  table and its tip pitched down by `pitch`."""
  quat = transforms.quat_mul(transforms.yaw_quat(s.yaw), transforms.quat_from_axis_angle(jnp.array([0.0, 1.0, 0.0]),
                                                                                         pitch))
  return _task_point(s, [along, 0.0, height]), quat


@register
class ScoopWithSpatula(Task):
  name = "scoop_with_spatula"
  variation_count = 1
  max_steps = 8

  def objects(self):
    # The blade and lip touch only the cube (the task's pair bit); the handle only the gripper.
    blade_attrs = f'contype="0" conaffinity="{TASK_PAIR}"'
    handle_attrs = f'contype="0" conaffinity="{CONTYPE["gripper"]}"'
    handle_center = HEEL + 0.5 * HANDLE_LENGTH * HANDLE_AXIS
    steel, wood = "0.7 0.72 0.75 1", "0.2 0.2 0.22 1"
    spatula = (f'<body name="spatula" pos="0 0 {TABLE_Z + REST_HEIGHT}" gravcomp="1">'
               '<joint name="spatula" type="free" damping="0.5"/>'
               f'<geom name="spatula_blade" type="box" size="{hinged.mjcf_values(BLADE_HALF)}" mass="0.05" '
               f'friction="1 0.01 0.001" rgba="{steel}" {blade_attrs}/>'
               f'<geom name="spatula_lip" type="box" size="{hinged.mjcf_values(LIP_HALF)}" '
               f'pos="{hinged.mjcf_values(HEEL + [LIP_HALF[0], 0, LIP_HALF[2] - BLADE_HALF[2]])}" mass="0.01" '
               f'rgba="{steel}" {blade_attrs}/>'
               f'<geom name="spatula_handle" type="box" '
               f'size="{HANDLE_LENGTH / 2} {HANDLE_HALF_WIDTH} {HANDLE_HALF_WIDTH}" '
               f'pos="{hinged.mjcf_values(handle_center)}" euler="0 {HANDLE_RISE:.6f} 0" mass="0.04" '
               f'rgba="{wood}" {handle_attrs}/>'
               f'{hinged.site_xml("spatula_grasp", GRASP_POINT)}</body>')
    # The cube touches the table (its affinity has the table's type bit) and the blade (its type is the pair bit).
    cube = (f'<body name="cube" pos="{CUBE_AHEAD} 0 {TABLE_Z + CUBE_HALF}"><freejoint name="cube"/>'
            f'<geom name="cube" type="box" size="{CUBE_HALF} {CUBE_HALF} {CUBE_HALF}" mass="0.02" '
            f'friction="1 0.01 0.001" rgba="0.85 0.1 0.1 1" contype="{TASK_PAIR}" conaffinity="{CONTYPE["world"]}"/>'
            '</body>')
    return SceneObjects(worldbody=spatula + cube, graspables=(Graspable("spatula", "spatula_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._spatula = scene.body_id("spatula")
    self._spatula_qpos = scene.joint_qpos("spatula")
    self._cube = scene.body_id("cube")
    self._cube_qpos = scene.joint_qpos("cube")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("scoop up the cube and lift it with the spatula",
            "scoop up the block and lift it with the spatula",
            "use the spatula to scoop the cube and lift it",
            "use the spatula to scoop the block and lift it",
            "pick up the cube using the spatula",
            "pick up the block using the spatula")

  def sample(self, rng, variation, init):
    rng_yaw, rng_xy = jax.random.split(rng)
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_HEADING, maxval=MAX_HEADING)
    quat = transforms.yaw_quat(yaw)
    # The blade's spot is drawn so that the hand's poses (at the grasp, after the slide) lie in the workspace.
    hand = jnp.asarray(np.stack([GRASP_POINT, GRASP_POINT + [SLIDE, 0.0, 0.0]]), jnp.float32)
    hand_xy = transforms.quat_rotate(quat[None], hand)[:, :2]
    low = jnp.asarray(WORKSPACE_LOW) - jnp.min(hand_xy, axis=0)
    high = jnp.asarray(WORKSPACE_HIGH) - jnp.max(hand_xy, axis=0)
    s = ScoopState(origin=jnp.append(jax.random.uniform(rng_xy, (2,), minval=low, maxval=high), TABLE_Z), yaw=yaw)
    qpos = set_free_pose(init.qpos, self._spatula_qpos, _task_point(s, [0.0, 0.0, REST_HEIGHT]), quat)
    qpos = set_free_pose(qpos, self._cube_qpos, _task_point(s, [CUBE_AHEAD, 0.0, CUBE_HALF]), quat)
    return init.replace(qpos=qpos, task=s)

  def evaluate(self, d, episode):
    s = episode.task
    region = jnp.asarray([SLIDE, 0.0, REGION_HEIGHT], jnp.float32)
    local = transforms.to_yaw_frame(s.origin, s.yaw, d.xpos[self._cube]) - region
    lifted = jnp.all(jnp.abs(local) <= jnp.asarray(REGION_HALF, jnp.float32))
    return lifted & (self.attached_body(d) == self._spatula), episode

  def expert(self, episode):
    return pad_plan(scoop_actions(episode.task), self.max_steps)


def scoop_actions(s: ScoopState, grasp: float = 0.0, slide: float = SLIDE, lift: bool = True):
  """The expert's macro steps; `grasp` is the gripper command from the grasp on, `slide` the blade's run along the
  table, and without `lift` the plan ends after the slide."""
  # The fingers close across the handle, along the spatula's y axis (a top-down hand yawed by the spatula's
  # heading); the gripper is symmetric, so that yaw is folded into [-pi/2, pi/2].
  hand_yaw = jnp.mod(s.yaw + jnp.pi / 2, jnp.pi) - jnp.pi / 2
  grasp_quat = transforms.quat_mul(transforms.yaw_quat(hand_yaw), jnp.asarray(TOP_DOWN))
  rest_pos, rest_quat = _spatula_pose(s, 0.0, REST_HEIGHT, 0.0)
  hand_in_spatula = transforms.quat_mul(transforms.quat_conj(rest_quat), grasp_quat)

  def holding(along, height, pitch):
    """The hand's action that holds the spatula at that pose."""
    pos, quat = _spatula_pose(s, along, height, pitch)
    return action(pos + transforms.quat_rotate(quat, jnp.asarray(GRASP_POINT, jnp.float32)), grasp,
                  quat=transforms.quat_mul(quat, hand_in_spatula))

  grasp_point = rest_pos + transforms.quat_rotate(rest_quat, jnp.asarray(GRASP_POINT, jnp.float32))
  plan = [action(grasp_point + jnp.array([0.0, 0.0, PRE_GRASP]), 1.0, quat=grasp_quat),
          action(grasp_point, grasp, quat=grasp_quat),
          holding(0.0, SLIDE_HEIGHT, PITCH)]
  plan += [holding(slide * (k + 1) / SLIDE_STEPS, SLIDE_HEIGHT, PITCH) for k in range(SLIDE_STEPS)]
  if lift:
    plan.append(holding(slide, LIFT_HEIGHT, 0.0))
  return plan
