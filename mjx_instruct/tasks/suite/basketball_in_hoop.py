"""basketball_in_hoop: pick up the ball and drop it through the hoop (RLBench `basketball_in_hoop`).

A free ball (6 cm, 0.11 kg) rests inside a 5 x 5 cm stop ring of four 1 cm bars; a static
backboard (1 x 42 x 30 cm, 18-49 cm above the table) on a post faces it from 36 cm ahead, with
a visual rim (15 cm across, its centre 25 cm ahead of the ball) at 34 cm. The task frame is
placed at a random spot with a random yaw of +-45 degrees. One variation. Success: the ball's
centre is in the 5 x 5 x 6 cm region on the table under the rim's centre.

The expert grasps the ball from 9 cm above, lifts it to 40 cm, opens over the rim's centre and
then moves up 3 cm, which gives the ball time to fall through and land.
Differences from RLBench: the stop ring and the backboard touch only free objects (an extra
contact bit), so the gripper passes through them; the layout stays inside the trimmed
workspace, so the ball lies nearer the robot than the hoop.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONAFFINITY, CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

WORKSPACE_LOW, WORKSPACE_HIGH = (0.0, -0.27), (0.4, 0.27)
BALL_RADIUS = 0.03
RIM_AHEAD, BOARD_AHEAD = 0.25, 0.36   # along the task frame's +x, from the ball
RIM_RADIUS, RIM_HEIGHT = 0.075, 0.34
LIFT_HEIGHT = 0.40
MAX_YAW = np.pi / 4
REGION_HALF = (0.025, 0.025, 0.03)
REGION_CENTER_HEIGHT = 0.05
_FIXTURE_BIT = 16
_FIXTURE = f'contype="{_FIXTURE_BIT}" conaffinity="0"'


def _ring_xml() -> str:
  """Four 1 cm bars round a 5 x 5 cm square, in the ball's frame (origin on the table)."""
  bars = "".join(
      f'<geom type="box" size="0.005 0.03 0.005" pos="{0.03 * np.cos(a):.4f} {0.03 * np.sin(a):.4f} 0.005" '
      f'euler="0 0 {a:.4f}" rgba="0.3 0.3 0.32 1" {_FIXTURE}/>'
      for a in np.arange(4) * np.pi / 2)
  return f'<body name="stop_ring" pos="0 0 {TABLE_Z}">{bars}</body>'


def _hoop_xml() -> str:
  """Backboard, post, bracket and rim, in the board's frame: origin on the table below the
  board's face, +x away from the ball."""
  vis, white, orange = collision_attrs("visual"), "0.95 0.95 0.95 1", "0.95 0.45 0.05 1"
  rim_x = -(BOARD_AHEAD - RIM_AHEAD)
  segments = ""
  for k in range(8):
    a0, a1 = 2 * np.pi * k / 8, 2 * np.pi * (k + 1) / 8
    p0 = (rim_x + RIM_RADIUS * np.cos(a0), RIM_RADIUS * np.sin(a0))
    p1 = (rim_x + RIM_RADIUS * np.cos(a1), RIM_RADIUS * np.sin(a1))
    segments += (f'<geom type="capsule" size="0.004" fromto="{p0[0]:.4f} {p0[1]:.4f} {RIM_HEIGHT} '
                 f'{p1[0]:.4f} {p1[1]:.4f} {RIM_HEIGHT}" rgba="{orange}" {vis}/>')
  return (f'<body name="hoop" pos="0 0 {TABLE_Z}">'
          f'<geom type="box" size="0.005 0.21 0.155" pos="0.005 0 0.335" rgba="{white}" {_FIXTURE}/>'
          f'<geom type="box" size="0.003 0.06 0.05" pos="-0.0005 0 {RIM_HEIGHT + 0.04}" rgba="0.9 0.1 0.1 1" {vis}/>'
          f'<geom type="box" size="0.02 0.02 0.09" pos="0.03 0 0.09" rgba="0.3 0.3 0.32 1" {vis}/>'
          f'<geom type="box" size="{(-rim_x - RIM_RADIUS) / 2:.4f} 0.01 0.005" '
          f'pos="{(rim_x + RIM_RADIUS) / 2:.4f} 0 {RIM_HEIGHT}" rgba="{orange}" {vis}/>'
          f'{segments}</body>')


def _ball_xml() -> str:
  collides = f'contype="{CONTYPE["object"]}" conaffinity="{CONAFFINITY["object"] | _FIXTURE_BIT}"'
  return (f'<body name="ball" pos="0 0 {TABLE_Z + BALL_RADIUS}"><freejoint name="ball"/>'
          f'<geom name="ball" type="sphere" size="{BALL_RADIUS}" mass="0.11" rgba="0.9 0.4 0.05 1" {collides}/>'
          f'<site name="ball_grasp" size="0.005" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class HoopState:
  ball: jax.Array   # (3,) ball centre at reset
  rim: jax.Array    # (3,) rim centre


@register
class BasketballInHoop(Task):
  name = "basketball_in_hoop"
  variation_count = 1
  max_steps = 6

  def objects(self):
    return SceneObjects(worldbody=_ring_xml() + _hoop_xml() + _ball_xml(), graspables=(Graspable("ball", "ball_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("ball")
    self._ball = scene.body_id("ball")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("put the ball in the hoop", "play basketball", "shoot the ball through the net",
            "pick up the basketball and put it in the hoop", "throw the basketball through the hoop",
            "place the basket ball through the hoop")

  def sample(self, rng, variation, init):
    rng_yaw, rng_xy = jax.random.split(rng)
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    quat = transforms.yaw_quat(yaw)
    ahead = transforms.quat_rotate(quat, jnp.array([1.0, 0.0, 0.0]))[:2]
    # The ball's spot is drawn so that the rim's centre is in the workspace too.
    low = jnp.asarray(WORKSPACE_LOW) - jnp.minimum(0.0, RIM_AHEAD * ahead)
    high = jnp.asarray(WORKSPACE_HIGH) - jnp.maximum(0.0, RIM_AHEAD * ahead)
    xy = jax.random.uniform(rng_xy, (2,), minval=low, maxval=high)
    ball = jnp.append(xy, TABLE_Z + BALL_RADIUS)
    episode = place_body(init, self.scene.body_id("stop_ring"), jnp.append(xy, TABLE_Z), quat)
    episode = place_body(episode, self.scene.body_id("hoop"), jnp.append(xy + BOARD_AHEAD * ahead, TABLE_Z), quat)
    qpos = set_free_pose(episode.qpos, self._qpos, ball)
    rim = jnp.append(xy + RIM_AHEAD * ahead, TABLE_Z + RIM_HEIGHT)
    return episode.replace(qpos=qpos, task=HoopState(ball=ball, rim=rim))

  def evaluate(self, d, episode):
    region = episode.task.rim.at[2].set(TABLE_Z + REGION_CENTER_HEIGHT)
    return jnp.all(jnp.abs(d.xpos[self._ball] - region) <= jnp.asarray(REGION_HALF)), episode

  def expert(self, episode):
    s = episode.task
    above_rim = s.rim.at[2].set(TABLE_Z + RIM_HEIGHT)
    return pad_plan([action(s.ball + jnp.array([0.0, 0.0, 0.09]), 1.0), action(s.ball, 0.0),
                     action(s.ball.at[2].set(TABLE_Z + LIFT_HEIGHT), 0.0), action(above_rim, 1.0),
                     action(above_rim + jnp.array([0.0, 0.0, 0.03]), 1.0)], self.max_steps)
