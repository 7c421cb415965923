"""water_plants: pick up the watering can by its handle and tip it over the plant (RLBench `water_plants`).

RLBench ships no scene model for this task; this is a design from its definition. A watering can
("waterer", 0.4 kg) stands on the table: a 14 x 9 x 12 cm body, a 9 cm bar handle 4 cm above its
top running along the can (graspable at its middle), and a spout that rises from low on the front
face at 35 degrees to its tip ("head") 22 cm ahead of the body's centre, 13 cm up. A potted plant
(a 14 x 14 x 12 cm pot with its soil 10 cm up and a few leaves) stands 34 cm ahead of the can,
along the spout. The layout is placed at a random spot with the spout pointing within +-120 degrees
of straight towards the robot, kept so that every hand pose lies in the workspace. One
variation. Success: the can is grasped, tilted forward past 40 degrees (the spout then points
below the horizontal, so water would run out), and its spout tip is in the pour-point region, a
12 x 12 x 10 cm box 5-15 cm above the soil.

The expert grasps the handle top-down (the can is welded to the hand), lifts the can 15 cm,
carries it upright to where its tilted spout will be over the pot, and tips it 55 degrees forward
about the handle, which brings the spout's tip down to the centre of the pour point.
Differences from RLBench: MJX has no fluids and cannot spawn bodies mid-episode, so no water drops
fall: RLBench's test (five drops spawned when the spout enters the pour point, all landing in the
soil) becomes the spout tip held in the pour point with the can tilted past the pour angle. The
can's body collides only with the table and its handle only with the gripper; the pot, plant and
spout are drawn only (nothing in the task pushes against them), so the task adds only the
can-table and handle-gripper contacts. The layout's heading is limited as above (RLBench: +-180 degrees): tipping a can that points
away from the robot swings the wrist out beyond the arm's reach.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.base import TOP_DOWN, Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

GRASP_LOW, GRASP_HIGH = (0.0, -0.27), (0.4, 0.27)    # where the hand reaches the handle
# The tipped hand (its wrist swung out over the spout) is reachable only nearer the robot.
POUR_LOW, POUR_HIGH = (0.05, -0.2), (0.2, 0.2)
MAX_HEADING = 2 * np.pi / 3             # the spout points within +-120 degrees of straight towards the robot
# Can frame: origin at the body's base centre on the table, x along the spout, z up.
CAN_HALF = np.array([0.07, 0.045, 0.06])
CAN_MASS = 0.4
HANDLE_HALF = np.array([0.045, 0.007, 0.007])
HANDLE_CENTER = np.array([0.0, 0.0, 2 * CAN_HALF[2] + 0.04])   # the grasp point
SPOUT_RISE = np.radians(35.0)
SPOUT_BASE = np.array([CAN_HALF[0], 0.0, 0.03])
SPOUT_LENGTH, SPOUT_RADIUS = 0.18, 0.008
SPOUT_TIP = SPOUT_BASE + SPOUT_LENGTH * np.array([np.cos(SPOUT_RISE), 0.0, np.sin(SPOUT_RISE)])
# Pot frame: origin at its base centre on the table.
POT_AHEAD = 0.34                        # pot centre ahead of the can's centre, along the spout
POT_HALF = np.array([0.07, 0.07, 0.06])
SOIL_HEIGHT = 0.10
POUR_HALF = np.array([0.06, 0.06, 0.05])
POUR_CENTER = np.array([0.0, 0.0, SOIL_HEIGHT + 0.10])   # pot frame
POUR_ANGLE = np.radians(40.0)           # forward tilt past which the spout points downwards
TILT = np.radians(55.0)                 # the expert's tilt
LIFT = 0.15
PRE_GRASP = 0.08


@struct.dataclass
class WaterState:
  origin: jax.Array   # (3,) the can's base centre at reset, on the table
  yaw: jax.Array      # () the layout's heading (the spout's direction)


def _task_point(s: WaterState, p):
  return transforms.from_yaw_frame(s.origin, s.yaw, jnp.asarray(p, jnp.float32))


def _tilted(tilt) -> jax.Array:
  """The can's orientation in the task frame, tipped forward (spout down) by `tilt` about its y axis."""
  return transforms.quat_from_axis_angle(jnp.array([0.0, 1.0, 0.0]), tilt)


def pour_hand_point(tilt=TILT, pour_point=POUR_CENTER + [POT_AHEAD, 0.0, 0.0]) -> np.ndarray:
  """Task-frame TCP position that puts the spout tip of a can tipped by `tilt` at `pour_point` (task frame)."""
  x, _, z = SPOUT_TIP - HANDLE_CENTER
  tip = np.array([x * np.cos(tilt) + z * np.sin(tilt), 0.0, -x * np.sin(tilt) + z * np.cos(tilt)])  # turned about y
  return np.asarray(pour_point) - tip


@register
class WaterPlants(Task):
  name = "water_plants"
  variation_count = 1
  max_steps = 6

  def objects(self):
    visual = collision_attrs("visual")
    green, tin = "0.15 0.55 0.6 1", "0.1 0.4 0.45 1"
    # The body touches only the table (its affinity has the table's type bit), the handle only the gripper.
    body_attrs = f'contype="0" conaffinity="{CONTYPE["world"]}"'
    handle = (f'<geom name="waterer_handle" type="box" size="{hinged.mjcf_values(HANDLE_HALF)}" '
              f'pos="{hinged.mjcf_values(HANDLE_CENTER)}" mass="0" rgba="{tin}" '
              f'contype="0" conaffinity="{CONTYPE["gripper"]}"/>'
              + "".join(hinged.box_geom([0.005, 0.005, 0.02], [sx * 0.04, 0.0, 2 * CAN_HALF[2] + 0.02], tin)
                        for sx in (-1, 1)))
    # The spout stops 1 cm short of the tip, inside the rose drawn there.
    spout_end = SPOUT_TIP - 0.01 * (SPOUT_TIP - SPOUT_BASE) / SPOUT_LENGTH
    can = (f'<body name="waterer" pos="0 0 {TABLE_Z}"><freejoint name="waterer"/>'
           f'<geom name="waterer_body" type="box" size="{hinged.mjcf_values(CAN_HALF)}" '
           f'pos="0 0 {CAN_HALF[2]}" mass="{CAN_MASS}" rgba="{green}" {body_attrs}/>'
           f'{handle}'
           f'<geom name="waterer_spout" type="capsule" size="{SPOUT_RADIUS}" '
           f'fromto="{hinged.mjcf_values(SPOUT_BASE)} {hinged.mjcf_values(spout_end)}" '
           f'mass="0" rgba="{green}" {visual}/>'
           f'<geom name="waterer_rose" type="sphere" size="0.014" pos="{hinged.mjcf_values(SPOUT_TIP)}" mass="0" '
           f'rgba="{tin}" {visual}/>'
           f'{hinged.site_xml("waterer_grasp", HANDLE_CENTER)}{hinged.site_xml("head", SPOUT_TIP)}</body>')
    px, py, pz = POT_HALF
    clay, leaf = "0.72 0.36 0.2 1", "0.2 0.6 0.2 1"
    walls = "".join(hinged.box_geom([0.005, py, pz], [sx * (px - 0.005), 0.0, pz], clay) for sx in (-1, 1))
    walls += "".join(hinged.box_geom([px, 0.005, pz], [0.0, sy * (py - 0.005), pz], clay) for sy in (-1, 1))
    soil = hinged.box_geom([px - 0.01, py - 0.01, 0.005], [0.0, 0.0, SOIL_HEIGHT - 0.005], "0.3 0.2 0.1 1",
                           name="soil")
    stem = f'<geom type="capsule" size="0.005" fromto="0 0 {SOIL_HEIGHT} 0.01 0.01 {SOIL_HEIGHT + 0.09}" ' \
           f'rgba="{leaf}" {visual}/>'
    # Leaves to the sides and back of the stem, clear of the spout's tip over the pot's centre.
    leaves = "".join(
        f'<geom type="capsule" size="0.012" fromto="0.01 0.01 {SOIL_HEIGHT + z} {x} {y} {SOIL_HEIGHT + z + 0.03}" '
        f'rgba="{leaf}" {visual}/>'
        for x, y, z in ((-0.05, 0.04, 0.03), (0.03, 0.06, 0.05), (-0.04, -0.04, 0.06), (0.02, 0.07, 0.08)))
    pot = f'<body name="plant" pos="0 0 {TABLE_Z}">{walls}{soil}{stem}{leaves}</body>'
    return SceneObjects(worldbody=can + pot, graspables=(Graspable("waterer", "waterer_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._waterer = scene.body_id("waterer")
    self._waterer_qpos = scene.joint_qpos("waterer")
    self._plant = scene.body_id("plant")
    self._head = scene.site_id("head")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("water plant",
            "pick up the watering can by its handle and water the plant",
            "pour some water on the plant",
            "the plant needs hydration",
            "pour water from the watering can into the plant pot",
            "water the soil")

  def sample(self, rng, variation, init):
    rng_yaw, rng_xy = jax.random.split(rng)
    yaw = jnp.pi + jax.random.uniform(rng_yaw, (), minval=-MAX_HEADING, maxval=MAX_HEADING)
    quat = transforms.yaw_quat(yaw)
    # The can's spot is drawn so that the hand's poses at the grasp and over the pot lie in their workspaces.
    grasp_xy = transforms.quat_rotate(quat, jnp.asarray(HANDLE_CENTER, jnp.float32))[:2]
    pour_xy = transforms.quat_rotate(quat, jnp.asarray(pour_hand_point(), jnp.float32))[:2]
    low = jnp.maximum(jnp.asarray(GRASP_LOW) - grasp_xy, jnp.asarray(POUR_LOW) - pour_xy)
    high = jnp.minimum(jnp.asarray(GRASP_HIGH) - grasp_xy, jnp.asarray(POUR_HIGH) - pour_xy)
    s = WaterState(origin=jnp.append(jax.random.uniform(rng_xy, (2,), minval=low, maxval=high), TABLE_Z), yaw=yaw)
    qpos = set_free_pose(init.qpos, self._waterer_qpos, s.origin, quat)
    episode = place_body(init.replace(qpos=qpos), self._plant, _task_point(s, [POT_AHEAD, 0.0, 0.0]), quat)
    return episode.replace(task=s)

  def evaluate(self, d, episode):
    s = episode.task
    pour_point = jnp.asarray(POUR_CENTER + [POT_AHEAD, 0.0, 0.0], jnp.float32)
    local = transforms.to_yaw_frame(s.origin, s.yaw, d.site_xpos[self._head]) - pour_point
    over_pot = jnp.all(jnp.abs(local) <= jnp.asarray(POUR_HALF, jnp.float32))
    # The can's forward axis dips below the horizontal by its forward tilt.
    forward = transforms.quat_rotate(d.xquat[self._waterer], jnp.array([1.0, 0.0, 0.0]))
    tipped = forward[2] < -jnp.sin(POUR_ANGLE)
    return over_pot & tipped & (self.attached_body(d) == self._waterer), episode

  def expert(self, episode):
    return pad_plan(water_actions(episode.task), self.max_steps)


def water_actions(s: WaterState, grasp: float = 0.0, tilt: float = TILT, aside: float = 0.0):
  """The expert's macro steps; `grasp` is the gripper command from the grasp on, `tilt` the final forward tilt,
  and `aside` shifts the pour that far along the task's y axis (off the pot)."""
  # The fingers close across the handle, along the can's y axis (a top-down hand yawed by the heading); the
  # gripper is symmetric, so that yaw is folded into [-pi/2, pi/2].
  hand_yaw = jnp.mod(s.yaw + jnp.pi / 2, jnp.pi) - jnp.pi / 2
  grasp_quat = transforms.quat_mul(transforms.yaw_quat(hand_yaw), jnp.asarray(TOP_DOWN))
  task_quat = transforms.yaw_quat(s.yaw)
  # The hand turns with the can: about the task's y axis through the handle.
  tipped_quat = transforms.quat_mul(
      transforms.quat_mul(task_quat, transforms.quat_mul(_tilted(tilt), transforms.quat_conj(task_quat))), grasp_quat)
  handle = _task_point(s, HANDLE_CENTER)
  pour = _task_point(s, pour_hand_point(tilt) + [0.0, aside, 0.0])
  return [action(handle + jnp.array([0.0, 0.0, PRE_GRASP]), 1.0, quat=grasp_quat),
          action(handle, grasp, quat=grasp_quat),
          action(handle + jnp.array([0.0, 0.0, LIFT]), grasp, quat=grasp_quat),
          action(pour, grasp, quat=grasp_quat),
          action(pour, grasp, quat=tipped_quat)]
