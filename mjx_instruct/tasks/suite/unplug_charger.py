"""unplug_charger: pull the charger out of the wall socket (RLBench `unplug_charger`).

A wall (visual, 40 x 40 x 6 cm) with a socket 22 cm above the table faces the robot at a random spot
along the workspace's far edge with a yaw in +-45 degrees; a free charger (a 2.5 x 5 x 5 cm body
and two 4 cm prongs, 0.1 kg) is plugged in level. One variation. Success: the charger's front face
(where its prongs start) is in a 5 cm cube region 15 cm in front of the socket.

The expert comes down on the charger's body from 6 cm above, grips it across and pulls it 15 cm
straight out along the socket's axis.
Differences from RLBench: the two 1 x 1 x 5 cm hole tubes are one pair of plates just above and
below the prongs, touching only the prongs' shared collision box (an extra contact bit), so the
socket adds two contact pairs; the wall does not collide; the region is 15 cm out (RLBench: 16 cm
from the wall, after a 12 cm pull from its own pose). `plug_charger_in_power_supply` shares
the wall and the charger.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

SOCKET_X, SOCKET_Y = 0.32, (-0.12, 0.12)
MAX_YAW = jnp.pi / 4
SOCKET_Z = 0.22
BODY_HALF = (0.0125, 0.025, 0.025)       # behind the charger's front face (-x in its frame)
PRONG_HALF, PRONG_SPACING = (0.02, 0.0035, 0.0035), 0.02
PLATE_GAP = 0.0002
PULL = 0.15
REGION_HALF = 0.025
_SOCKET_BIT = 16


def wall_xml() -> str:
  """The wall's frame: origin at the socket's centre on the wall face, +x into the wall, on the table."""
  vis = collision_attrs("visual")
  plate_z = PRONG_HALF[2] + PLATE_GAP + 0.001
  half_width = PRONG_SPACING / 2 + PRONG_HALF[1] + 0.003
  plates = "".join(
      f'<geom type="box" size="0.025 {half_width} 0.001" pos="0.025 0 {SOCKET_Z + sign * plate_z:.5f}" '
      f'rgba="0 0 0 0" group="3" contype="{_SOCKET_BIT}" conaffinity="0"/>' for sign in (-1, 1))
  holes = "".join(
      f'<geom type="box" size="0.0005 0.004 0.004" pos="-0.0025 {sign * PRONG_SPACING / 2} {SOCKET_Z}" '
      f'rgba="0.05 0.05 0.05 1" {vis}/>' for sign in (-1, 1))
  return (f'<body name="wall" pos="{SOCKET_X} 0 {TABLE_Z}">'
          f'<geom type="box" size="0.03 0.2 0.2" pos="0.03 0 0.2" rgba="0.85 0.82 0.75 1" {vis}/>'
          f'<geom type="box" size="0.002 0.035 0.035" pos="-0.002 0 {SOCKET_Z}" rgba="0.97 0.97 0.97 1" {vis}/>'
          f'{holes}{plates}</body>')


def charger_xml() -> str:
  """The charger's frame: origin at the middle of its front face, +x along the prongs."""
  vis = collision_attrs("visual")
  bx, by, bz = BODY_HALF
  px, py, pz = PRONG_HALF
  prongs = "".join(
      f'<geom type="box" size="{px} {py} {pz}" pos="{px} {sign * PRONG_SPACING / 2} 0" mass="0" '
      f'rgba="0.8 0.8 0.82 1" {vis}/>' for sign in (-1, 1))
  collider_y = PRONG_SPACING / 2 + py
  tips = "".join(
      f'<site name="charger_tip{k}" pos="{2 * px} {sign * PRONG_SPACING / 2} 0" size="0.003" rgba="0 0 0 0" '
      f'group="4"/>' for k, sign in enumerate((-1, 1)))
  return (f'<body name="charger" pos="{SOCKET_X} 0 {TABLE_Z + SOCKET_Z}"><freejoint name="charger"/>'
          f'<geom name="charger_body" type="box" size="{bx} {by} {bz}" pos="{-bx} 0 0" mass="0.08" '
          f'rgba="0.08 0.08 0.08 1" friction="1 0.01 0.001" {collision_attrs("object")}/>{prongs}'
          f'<geom name="charger_prongs" type="box" size="{px} {collider_y} {pz}" pos="{px} 0 0" mass="0.02" '
          f'rgba="0 0 0 0" group="3" contype="0" conaffinity="{_SOCKET_BIT | CONTYPE["world"]}"/>'
          f'<site name="charger_grasp" pos="{-bx} 0 0" size="0.004" rgba="0 0 0 0" group="4"/>{tips}</body>')


def charger_objects() -> SceneObjects:
  return SceneObjects(worldbody=wall_xml() + charger_xml(), graspables=(Graspable("charger", "charger_grasp"),))


def sample_wall(rng, init, scene, max_yaw):
  """(episode with the wall placed, socket centre (3,), wall yaw ()) for a socket facing the robot."""
  rng_y, rng_yaw = jax.random.split(rng)
  y = jax.random.uniform(rng_y, (), minval=SOCKET_Y[0], maxval=SOCKET_Y[1])
  yaw = jax.random.uniform(rng_yaw, (), minval=-max_yaw, maxval=max_yaw)
  base = jnp.array([SOCKET_X, y, TABLE_Z])
  episode = place_body(init, scene.body_id("wall"), base, transforms.yaw_quat(yaw))
  return episode, base + jnp.array([0.0, 0.0, SOCKET_Z]), yaw


@struct.dataclass
class ChargerState:
  socket: jax.Array   # (3,) the socket's centre on the wall face
  yaw: jax.Array      # () wall yaw: the socket's axis points into the wall along (cos, sin)


@register
class UnplugCharger(Task):
  name = "unplug_charger"
  variation_count = 1
  max_steps = 3

  def objects(self):
    return charger_objects()

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("charger")
    self._charger = scene.body_id("charger")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("unplug charger", "take the charger out of the wall", "grip the black charger and pull it out of its socket",
            "slide the plug out from the wall", "remove the charger from the mains", "get the charger from the wall plug")

  def sample(self, rng, variation, init):
    episode, socket, yaw = sample_wall(rng, init, self.scene, MAX_YAW)
    qpos = set_free_pose(episode.qpos, self._qpos, socket, transforms.yaw_quat(yaw))
    return episode.replace(qpos=qpos, task=ChargerState(socket=socket, yaw=yaw))

  def evaluate(self, d, episode):
    s = episode.task
    axis = jnp.array([jnp.cos(s.yaw), jnp.sin(s.yaw), 0.0])
    return jnp.all(jnp.abs(d.xpos[self._charger] - (s.socket - PULL * axis)) <= REGION_HALF), episode

  def expert(self, episode):
    s = episode.task
    axis = jnp.array([jnp.cos(s.yaw), jnp.sin(s.yaw), 0.0])
    grasp = s.socket - BODY_HALF[0] * axis
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.06]), 1.0, s.yaw), action(grasp, 0.0, s.yaw),
                     action(grasp - PULL * axis, 0.0, s.yaw)], self.max_steps)
