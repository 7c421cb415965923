"""phone_on_base: put the handset into the slot of its base (RLBench `phone_on_base`).

A static base (28 x 20 x 5 cm, two rails on a slab leaving a 7 cm wide, 3 cm deep slot along its
length) and a free handset (27 x 6 x 7 cm, 1.9 kg) lying 24 cm to the base's left, parallel to the
slot. The pair is placed at a random spot with a yaw in +-30 degrees. One variation.
Success: the handset's centre is in a 15 x 5 x 5 cm region centred where it sits in the slot, and
nothing is grasped.

The expert comes down on the handset's middle from 7.5 cm above, grasps it across its width,
lifts it to 20 cm, carries it over the slot, lowers it to 5 mm above its seat and lets go.
Differences from RLBench: the handset and base are boxes (RLBench: meshes); the base touches only
the handset (an extra contact bit), so it adds three contact pairs; the layout's yaw is limited
to +-30 degrees (RLBench: +-180) so both parts stay in the trimmed workspace.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONAFFINITY, CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

CENTER_LOW, CENTER_HIGH = (0.12, -0.08), (0.26, 0.08)   # midpoint between base and handset
MAX_YAW = jnp.pi / 6
BASE_OFFSET, PHONE_OFFSET = -0.12, 0.12                  # along the layout's y axis
BASE_HALF = (0.14, 0.10)
SLAB_TOP, RAIL_TOP, SLOT_HALF_WIDTH = 0.02, 0.05, 0.035
PHONE_HALF = (0.135, 0.03, 0.035)
SEAT_Z = SLAB_TOP + PHONE_HALF[2]     # handset centre above the table when seated in the slot
RELEASE_ABOVE_SEAT = 0.005
REGION_HALF = (0.075, 0.025, 0.025)   # in the base's frame
_BASE_BIT = 16


def _base_xml() -> str:
  hx, hy = BASE_HALF
  rail_half_y = (hy - SLOT_HALF_WIDTH) / 2
  rail_half_z = (RAIL_TOP - SLAB_TOP) / 2
  plastic, walls = "0.85 0.85 0.82 1", f'contype="{_BASE_BIT}" conaffinity="0"'
  rails = "".join(
      f'<geom type="box" size="{hx} {rail_half_y} {rail_half_z}" '
      f'pos="0 {sign * (SLOT_HALF_WIDTH + rail_half_y):.4f} {SLAB_TOP + rail_half_z}" rgba="{plastic}" {walls}/>'
      for sign in (-1, 1))
  slab = (f'<geom type="box" size="{hx} {hy} {SLAB_TOP / 2}" pos="0 0 {SLAB_TOP / 2}" rgba="0.3 0.3 0.32 1" '
          f'{walls}/>')
  keypad = (f'<geom type="box" size="0.03 0.04 0.002" pos="{hx - 0.04} {-SLOT_HALF_WIDTH - rail_half_y:.4f} '
            f'{RAIL_TOP + 0.002}" rgba="0.2 0.2 0.2 1" {collision_attrs("visual")}/>')
  return f'<body name="phone_base" pos="0 0 {TABLE_Z}">{slab}{rails}{keypad}</body>'


def _phone_xml() -> str:
  hx, hy, hz = PHONE_HALF
  vis = collision_attrs("visual")
  collides = f'contype="{CONTYPE["object"]}" conaffinity="{CONAFFINITY["object"] | _BASE_BIT}"'
  ends = "".join(
      f'<geom type="box" size="0.025 {hy + 0.001} 0.008" pos="{sign * (hx - 0.03)} 0 {hz - 0.006}" '
      f'rgba="0.1 0.1 0.1 1" {vis}/>' for sign in (-1, 1))
  return (f'<body name="phone" pos="0 0 {TABLE_Z + hz}"><freejoint name="phone"/>'
          f'<geom name="phone" type="box" size="{hx} {hy} {hz}" mass="1.9" rgba="0.9 0.9 0.88 1" '
          f'friction="1 0.01 0.001" {collides}/>{ends}'
          f'<site name="phone_grasp" size="0.005" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class PhoneState:
  phone: jax.Array   # (3,) handset centre at reset
  seat: jax.Array    # (3,) handset centre when seated in the slot
  yaw: jax.Array     # () layout yaw (base, slot and handset are parallel)


@register
class PhoneOnBase(Task):
  name = "phone_on_base"
  variation_count = 1
  max_steps = 5

  def objects(self):
    return SceneObjects(worldbody=_base_xml() + _phone_xml(), graspables=(Graspable("phone", "phone_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("phone")
    self._phone = scene.body_id("phone")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("put the phone on the base", "put the phone on the stand", "put the hone on the hub",
            "grasp the phone and put it on the base", "place the phone on the base", "put the phone back on the base")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    center = jax.random.uniform(rng_xy, (2,), minval=jnp.array(CENTER_LOW), maxval=jnp.array(CENTER_HIGH))
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    quat = transforms.yaw_quat(yaw)
    side = jnp.array([-jnp.sin(yaw), jnp.cos(yaw)])   # the layout's +y in the world
    base = jnp.append(center + BASE_OFFSET * side, TABLE_Z)
    phone = jnp.append(center + PHONE_OFFSET * side, TABLE_Z + PHONE_HALF[2])
    episode = place_body(init, self.scene.body_id("phone_base"), base, quat)
    qpos = set_free_pose(episode.qpos, self._qpos, phone, quat)
    return episode.replace(qpos=qpos, task=PhoneState(phone=phone, seat=base + jnp.array([0.0, 0.0, SEAT_Z]),
                                                      yaw=yaw))

  def evaluate(self, d, episode):
    s = episode.task
    offset = transforms.to_yaw_frame(s.seat, s.yaw, d.xpos[self._phone])
    inside = jnp.all(jnp.abs(offset) <= jnp.asarray(REGION_HALF))
    return inside & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    up = lambda p, h: p.at[2].set(TABLE_Z + h)
    release = s.seat + jnp.array([0.0, 0.0, RELEASE_ABOVE_SEAT])
    return pad_plan([action(s.phone + jnp.array([0.0, 0.0, 0.075]), 1.0, s.yaw), action(s.phone, 0.0, s.yaw),
                     action(up(s.phone, 0.2), 0.0, s.yaw), action(up(release, 0.2), 0.0, s.yaw),
                     action(release, 1.0, s.yaw)], self.max_steps)
