"""light_bulb_in: screw the bulb from the named-colour holder into the lamp (RLBench `light_bulb_in`, "screw bulb in").

A static lamp (base, post, and a socket open at the top, 28-33 cm above the table) placed at a
random spot in front of the robot; two bulb holders (10 cm discs, 2.2 cm tall) resampled at least
12 cm apart on a 20 x 44 cm plane before it, each with a free bulb (a 6.8 cm glass sphere on a
3.3 x 3.3 x 4.9 cm neck, 0.21 kg) standing on it. Variations: 20 colours; the target holder is
holder (variation mod 2), the other takes another colour. Success: the target holder's bulb sits
in the socket (its neck centre inside a 2 cm cube region), nothing is grasped, and the bulb has
been turned more than 60 degrees clockwise (seen from above) since it came to sit there. The
glass then turns yellow.

The expert grasps the glass from above, lifts it, carries it over the socket, lowers the neck
into it and, still holding it, twists it 120 degrees clockwise, then lets go.
Differences from RLBench: MJX has no threads, so "screwing" is a twist of the seated bulb: the
task latches the bulb's yaw when it first sits in the socket and counts the clockwise turn from
there (RLBench twists 166 degrees during the last 3.6 cm of insertion and tests the region only).
The neck is a box and the socket a square tube wide enough for it to turn; the socket and the
holders touch free objects only, so the gripper passes through them.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors, placement
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

NECK_HALF, NECK_HALF_Z = 0.0165, 0.0245
GLASS_RADIUS = 0.034
GLASS_Z = NECK_HALF_Z + GLASS_RADIUS - 0.008      # glass centre above the neck centre (they overlap)
HOLDER_HALF_Z = 0.011
SOCKET_FLOOR, SOCKET_TOP = 0.28, 0.33             # above the table
SOCKET_INNER, SOCKET_WALL = 0.025, 0.005          # inner half width: the neck's diagonal turns inside
LAMP_LOW, LAMP_HIGH = (0.3, -0.05), (0.34, 0.05)
HOLDER_LOW, HOLDER_HIGH = (0.0, -0.22), (0.2, 0.22)
GRIP_ABOVE_GLASS = 0.005   # TCP above the glass centre when grasping
LIFT_HEIGHT = 0.42         # TCP above the table while carrying (RLBench's wp2)
PLACE_YAW = np.pi / 4      # hand yaw when seating; the clockwise twist ends at -75 degrees, inside the wrist range
TWIST = 2 * np.pi / 3
MIN_TURN = np.pi / 3
REGION_HALF = 0.01
YELLOW = np.array([1.0, 1.0, 0.0], np.float32)
_OBJECTS_ONLY = f'contype="0" conaffinity="{CONTYPE["object"]}"'


def _lamp_xml() -> str:
  vis = collision_attrs("visual")
  metal = 'rgba="0.3 0.3 0.32 1"'
  i, w, h = SOCKET_INNER, SOCKET_WALL, (SOCKET_TOP - SOCKET_FLOOR) / 2
  zc = SOCKET_FLOOR + h
  walls = "".join(
      f'<geom type="box" size="{sx} {sy} {h}" pos="{x} {y} {zc}" {metal} {_OBJECTS_ONLY}/>'
      for (sx, sy), (x, y) in (((w, i + 2 * w), (i + w, 0)), ((w, i + 2 * w), (-i - w, 0)),
                               ((i, w), (0, i + w)), ((i, w), (0, -i - w))))
  floor = f'<geom type="box" size="{i} {i} 0.004" pos="0 0 {SOCKET_FLOOR - 0.004}" {metal} {_OBJECTS_ONLY}/>'
  post_h = (SOCKET_FLOOR - 0.008 - 0.02) / 2
  return (f'<body name="lamp" pos="0.32 0 {TABLE_Z}">'
          f'<geom type="box" size="0.07 0.07 0.01" pos="0 0 0.01" rgba="0.15 0.15 0.17 1" {vis}/>'
          f'<geom type="box" size="0.012 0.012 {post_h}" pos="0 0 {0.02 + post_h}" {metal} {vis}/>'
          f'{walls}{floor}</body>')


def _holder_xml(name: str) -> str:
  return (f'<body name="{name}" pos="0 0 {TABLE_Z}">'
          f'<geom name="{name}" type="cylinder" size="0.05 {HOLDER_HALF_Z}" pos="0 0 {HOLDER_HALF_Z}" rgba="1 1 1 1" '
          f'{collision_attrs("visual")}/>'
          f'<geom type="box" size="0.035 0.035 {HOLDER_HALF_Z}" pos="0 0 {HOLDER_HALF_Z}" rgba="0 0 0 0" group="3" '
          f'{_OBJECTS_ONLY}/></body>')


def _bulb_xml(name: str) -> str:
  obj = collision_attrs("object")
  return (f'<body name="{name}" pos="0 0 {TABLE_Z + 2 * HOLDER_HALF_Z + NECK_HALF_Z}"><freejoint name="{name}"/>'
          f'<geom type="box" size="{NECK_HALF} {NECK_HALF} {NECK_HALF_Z}" mass="0.06" rgba="0.7 0.7 0.68 1" '
          f'friction="1 0.01 0.001" {obj}/>'
          f'<geom name="{name}_glass" type="sphere" size="{GLASS_RADIUS}" pos="0 0 {GLASS_Z}" mass="0.15" '
          f'rgba="0.92 0.92 0.95 1" friction="1 0.01 0.001" {obj}/>'
          f'<site name="{name}_grasp" pos="0 0 {GLASS_Z}" size="0.004" rgba="0 0 0 0" group="4"/></body>')


def _yaw_of(quat):
  return 2.0 * jnp.arctan2(quat[3], quat[0])


@struct.dataclass
class BulbState:
  bulbs: jax.Array       # (2, 3) neck centres at reset
  socket: jax.Array      # (3,) neck centre when seated in the socket
  target: jax.Array      # () int32 index of the target holder (and its bulb)
  seated: jax.Array      # () bool: the target bulb sat in the socket after the last macro step
  seated_yaw: jax.Array  # () its yaw when it came to sit there


@register
class LightBulbIn(Task):
  name = "light_bulb_in"
  variation_count = 20
  max_steps = 6

  def objects(self):
    return SceneObjects(
        worldbody=_lamp_xml() + "".join(_holder_xml(f"holder{k}") + _bulb_xml(f"bulb{k}") for k in range(2)),
        graspables=tuple(Graspable(f"bulb{k}", f"bulb{k}_grasp") for k in range(2)), max_geom_pairs=8)

  def setup(self, scene):
    super().setup(scene)
    self._bulbs = jnp.array([scene.body_id(f"bulb{k}") for k in range(2)])
    self._bulb_qpos = [scene.joint_qpos(f"bulb{k}") for k in range(2)]
    self._holder_geoms = [scene.geom_id(f"holder{k}") for k in range(2)]
    self._glass_geoms = jnp.array([scene.geom_id(f"bulb{k}_glass") for k in range(2)])

  def instructions(self, variation):
    c = colors.COLOR_NAMES[self.check_variation(variation)]
    return (f"screw in the {c} light bulb", f"screw the light bulb from the {c} holder into the lamp",
            f"pick up the light bulb from the {c} stand, lift it up to just above the lamp, then screw it down "
            f"into the lamp in a clockwise fashion", f"put the light bulb from the {c} casing into the lamp")

  def sample(self, rng, variation, init):
    rng_lamp, rng_xy, rng_yaw, rng_col = jax.random.split(rng, 4)
    lamp = jnp.append(jax.random.uniform(rng_lamp, (2,), minval=jnp.array(LAMP_LOW), maxval=jnp.array(LAMP_HIGH)),
                      TABLE_Z)
    xy = placement.sample_separated(rng_xy, 2, HOLDER_LOW, HOLDER_HIGH, 0.12)
    yaw = jax.random.uniform(rng_yaw, (2,), minval=-jnp.pi, maxval=jnp.pi)
    episode = place_body(init, self.scene.body_id("lamp"), lamp)
    qpos = episode.qpos
    bulbs = jnp.concatenate([xy, jnp.full((2, 1), TABLE_Z + 2 * HOLDER_HALF_Z + NECK_HALF_Z)], axis=1)
    for k in range(2):
      episode = place_body(episode, self.scene.body_id(f"holder{k}"), jnp.append(xy[k], TABLE_Z))
      qpos = set_free_pose(qpos, self._bulb_qpos[k], bulbs[k], transforms.yaw_quat(yaw[k]))
    target = variation % 2
    other = placement.sample_distinct(rng_col, 1, len(colors.COLOR_NAMES), variation)[0]
    rgb = jnp.asarray(colors.COLOR_RGB)
    rgba = episode.geom_rgba
    for k in range(2):
      rgba = rgba.at[self._holder_geoms[k], :3].set(jnp.where(k == target, rgb[variation], rgb[other]))
    socket = lamp + jnp.array([0.0, 0.0, SOCKET_FLOOR + NECK_HALF_Z])
    return episode.replace(qpos=qpos, geom_rgba=rgba, task=BulbState(
        bulbs=bulbs, socket=socket, target=target.astype(jnp.int32), seated=jnp.bool_(False),
        seated_yaw=jnp.float32(0.0)))

  def evaluate(self, d, episode):
    s = episode.task
    body = self._bulbs[s.target]
    seated = jnp.all(jnp.abs(d.xpos[body] - s.socket) <= REGION_HALF)
    yaw = _yaw_of(d.xquat[body])
    turn = jnp.arctan2(jnp.sin(yaw - s.seated_yaw), jnp.cos(yaw - s.seated_yaw))
    screwed = seated & s.seated & (turn < -MIN_TURN)   # clockwise seen from above: negative yaw
    success = screwed & (self.attached_body(d) < 0)
    # The yaw latches when the bulb comes to sit in the socket; taking it out forgets it.
    seated_yaw = jnp.where(seated & ~s.seated, yaw, s.seated_yaw)
    glass = self._glass_geoms[s.target]
    rgba = episode.geom_rgba.at[glass, :3].set(jnp.where(success, YELLOW, episode.geom_rgba[glass, :3]))
    return success, episode.replace(geom_rgba=rgba, task=s.replace(seated=seated, seated_yaw=seated_yaw))

  def expert(self, episode):
    s = episode.task
    grip_offset = jnp.array([0.0, 0.0, GLASS_Z + GRIP_ABOVE_GLASS])  # TCP above the neck centre
    bulb = s.bulbs[s.target]
    seat = s.socket + grip_offset
    lift = TABLE_Z + LIFT_HEIGHT
    return pad_plan([
        action(bulb + grip_offset + jnp.array([0.0, 0.0, 0.05]), 1.0, PLACE_YAW),
        action(bulb + grip_offset, 0.0, PLACE_YAW), action((bulb + grip_offset).at[2].set(lift), 0.0, PLACE_YAW),
        action(seat.at[2].set(lift), 0.0, PLACE_YAW), action(seat + jnp.array([0.0, 0.0, 0.002]), 0.0, PLACE_YAW),
        action(seat + jnp.array([0.0, 0.0, 0.002]), 1.0, PLACE_YAW - TWIST)], self.max_steps)
