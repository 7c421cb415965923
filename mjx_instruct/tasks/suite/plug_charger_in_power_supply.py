"""plug_charger_in_power_supply: plug the charger into the wall socket (RLBench `plug_charger_in_power_supply`).

The wall and charger of `unplug_charger`. The wall faces the robot at a random spot along the
workspace's far edge with a yaw in +-30 degrees; the charger stands on the table in front of it,
prongs level, on a 12 x 36 cm plane, turned up to 60 degrees either way from facing the socket.
One variation. Success: both prong tips are within 5 mm of their plugged positions in the socket's
holes, and nothing is grasped.

The expert grips the charger's body from above, carries it 11 cm in front of the socket with its
prongs on the socket's axis, pushes it home and lets go.
Differences from RLBench: the charger stands on its side with the prongs already level (RLBench:
lying on its side, turned 90 degrees to face the wall), so the grip stays top-down and only the
yaw changes; the charger's yaw is limited so the wrist turns at most 90 degrees.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks.base import Task, action, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import unplug_charger as charger

MAX_WALL_YAW = jnp.pi / 6
MAX_TURN = jnp.pi / 3                     # the charger's yaw away from facing the socket
SPAWN_LOW, SPAWN_HIGH = (0.04, -0.18), (0.16, 0.18)
ALIGN_OUT = 0.11
TIP_TOLERANCE = 0.005


@struct.dataclass
class PlugState:
  socket: jax.Array       # (3,) the socket's centre on the wall face
  yaw: jax.Array          # () wall yaw: the socket's axis points into the wall along (cos, sin)
  charger: jax.Array      # (3,) the charger's front face centre at reset
  charger_yaw: jax.Array  # () its prongs point along (cos, sin)


@register
class PlugChargerInPowerSupply(Task):
  name = "plug_charger_in_power_supply"
  variation_count = 1
  max_steps = 4

  def objects(self):
    return charger.charger_objects()

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("charger")
    self._tips = jnp.array([scene.site_id("charger_tip0"), scene.site_id("charger_tip1")])

  def instructions(self, variation):
    self.check_variation(variation)
    return ("plug charger in power supply", "pick up the charger and plug in it", "plug the charger into the mains",
            "lift the charger up to the wall and plug it in", "plug the charger into the wall")

  def sample(self, rng, variation, init):
    rng_wall, rng_xy, rng_turn = jax.random.split(rng, 3)
    episode, socket, yaw = charger.sample_wall(rng_wall, init, self.scene, MAX_WALL_YAW)
    xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
    charger_yaw = yaw + jax.random.uniform(rng_turn, (), minval=-MAX_TURN, maxval=MAX_TURN)
    start = jnp.append(xy, TABLE_Z + charger.BODY_HALF[2])
    qpos = set_free_pose(episode.qpos, self._qpos, start, transforms.yaw_quat(charger_yaw))
    return episode.replace(qpos=qpos, task=PlugState(socket=socket, yaw=yaw, charger=start, charger_yaw=charger_yaw))

  def evaluate(self, d, episode):
    s = episode.task
    axis = jnp.array([jnp.cos(s.yaw), jnp.sin(s.yaw), 0.0])
    across = jnp.array([-jnp.sin(s.yaw), jnp.cos(s.yaw), 0.0])
    along = 2 * charger.PRONG_HALF[0]
    homes = jnp.stack([s.socket + along * axis + side * charger.PRONG_SPACING / 2 * across for side in (-1, 1)])
    plugged = jnp.all(jnp.linalg.norm(d.site_xpos[self._tips] - homes, axis=-1) <= TIP_TOLERANCE)
    return plugged & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    behind = lambda yaw: -charger.BODY_HALF[0] * jnp.array([jnp.cos(yaw), jnp.sin(yaw), 0.0])
    axis = jnp.array([jnp.cos(s.yaw), jnp.sin(s.yaw), 0.0])
    grasp = s.charger + behind(s.charger_yaw)
    home = s.socket + behind(s.yaw)
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.06]), 1.0, s.charger_yaw),
                     action(grasp, 0.0, s.charger_yaw), action(home - ALIGN_OUT * axis, 0.0, s.yaw),
                     action(home, 1.0, s.yaw)], self.max_steps)
