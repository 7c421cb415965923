"""stack_wine: lay the wine bottle into the middle slot of the rack (RLBench `stack_wine`).

A free bottle (0.54 kg; a 6 cm x 18 cm body under a 2.4 cm x 7 cm neck, 25 cm tall) stands
upright about 25 cm right of (-y) a static wine rack whose front faces it: two 34 x 25 x 8 cm
layers, each with three slots that run along +y. One variation. Success: the bottle's body centre
is inside a horizontal cylinder (radius 2 cm, 20 cm long, along y) in the bottom layer's middle slot.

The expert grasps the neck with the hand level, pointing -y; lifts the bottle while turning the
hand to point down (the bottle, fixed in the hand, swings horizontal, base towards the rack);
lowers it in front of the middle slot and slides it 20.5 cm in, opening the gripper.
Differences from RLBench: the task frame does not rotate (RLBench: yaw +-45 degrees; level
approaches other than along y are out of our arm's reach near its centre line) and is placed
at a random spot; the bottle stands at a random offset of up to 6 cm across the slots. The
bottle's body collides as a square 5 cm prism (drawn as a cylinder; MJX-JAX has no cylinder-box
collisions and a capsule would neither stand nor stay put lying down), its neck as a capsule.
The rack's colliding parts (floor and the middle slot's dividers) touch only free objects, not
the gripper (an extra contact bit), which keeps the contact pairs few.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONAFFINITY, CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import TOP_DOWN, Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

BODY_HALF = 0.025            # square body's half width (collision)
BODY_LENGTH = 0.18
NECK_RADIUS, NECK_TOP = 0.012, 0.25
NECK_CENTER = 0.215          # grasp point on the axis above the base
RACK_HALF = (0.17, 0.125)    # half width (x) and half depth (y)
RACK_FLOOR = 0.02            # floor top above the table
DIVIDER_X = 0.04             # middle slot's dividers at +-DIVIDER_X
LAYER = 0.08
SLOT_AXIS = RACK_FLOOR + BODY_HALF  # a bottle lying in the slot has its axis this high
SLIDE = 0.205
REGION_RADIUS, REGION_LENGTH = 0.02, 0.2
ORIGIN_LOW, ORIGIN_HIGH = (0.12, -0.05), (0.28, 0.05)   # the rack front's centre
BOTTLE_BACK = 0.25           # bottle stands this far in front of (-y) the rack front
# Contact bit for the bottle-in-rack pairs only: the rack's colliding parts touch free objects.
_RACK_BIT = 16
_RACK = f'contype="{_RACK_BIT}" conaffinity="0"'
_BOTTLE = f'contype="{CONTYPE["object"]}" conaffinity="{CONAFFINITY["object"] | _RACK_BIT}"'


def _geom(kind, size, pos, attrs, rgba, name="", mass=None, group=None):
  extra = (f'name="{name}" ' if name else "") + (f'mass="{mass}" ' if mass is not None else "")
  extra += f'group="{group}" ' if group is not None else ""
  return (f'<geom {extra}type="{kind}" size="{size}" pos="{pos[0]} {pos[1]} {pos[2]}" rgba="{rgba}" {attrs}/>')


def _bottle_xml() -> str:
  vis, glass = collision_attrs("visual"), "0.1 0.35 0.15 1"
  neck_half = (NECK_TOP - BODY_LENGTH) / 2 - NECK_RADIUS
  return (
      f'<body name="bottle" pos="0 0 {TABLE_Z}"><freejoint name="bottle"/>'
      + _geom("box", f"{BODY_HALF} {BODY_HALF} {BODY_LENGTH / 2}", (0, 0, BODY_LENGTH / 2), _BOTTLE, "0 0 0 0",
              "bottle_body", 0.5, 3)
      + _geom("capsule", f"{NECK_RADIUS} {neck_half:.4f}", (0, 0, (NECK_TOP + BODY_LENGTH) / 2), _BOTTLE, glass,
              "bottle_neck", 0.04)
      + _geom("cylinder", f"0.03 {BODY_LENGTH / 2}", (0, 0, BODY_LENGTH / 2), vis, glass)
      + _geom("ellipsoid", "0.03 0.03 0.022", (0, 0, BODY_LENGTH), vis, glass)
      + f'<site name="bottle_grasp" pos="0 0 {NECK_CENTER}" size="0.005" rgba="0 0 0 0" group="4"/>'
      + f'<site name="bottle_centre" pos="0 0 {BODY_LENGTH / 2}" size="0.005" rgba="0 0 0 0" group="4"/>'
      + '</body>')


def _rack_xml() -> str:
  """Rack frame: origin on the table at the centre of the front face, slots along +y."""
  wx, wy = RACK_HALF
  vis, wood = collision_attrs("visual"), "0.55 0.35 0.2 1"
  half_floor = RACK_FLOOR / 2
  parts = _geom("box", f"{wx} {wy} {half_floor}", (0, wy, half_floor), _RACK, wood)
  for x in (-DIVIDER_X, DIVIDER_X):
    parts += _geom("box", f"0.004 {wy} {LAYER / 2}", (x, wy, RACK_FLOOR + LAYER / 2), _RACK, wood)
  # Drawn only: outer walls, the dividers between side slots, the shelf and the upper layer.
  top = RACK_FLOOR + LAYER
  for x in (-wx + 0.004, wx - 0.004):
    parts += _geom("box", f"0.004 {wy} {LAYER}", (x, wy, RACK_FLOOR + LAYER), vis, wood)
  for x in (-DIVIDER_X, DIVIDER_X):
    parts += _geom("box", f"0.004 {wy} {LAYER / 2}", (x, wy, top + LAYER / 2), vis, wood)
  parts += _geom("box", f"{wx} {wy} 0.005", (0, wy, top), vis, wood)
  parts += _geom("box", f"{wx} {wy} 0.005", (0, wy, top + LAYER), vis, wood)
  return f'<body name="rack" pos="0 0 {TABLE_Z}">{parts}</body>'


@struct.dataclass
class WineState:
  bottle: jax.Array   # (3,) bottle base centre at reset
  front: jax.Array    # (3,) centre of the rack's front face on the table


@register
class StackWine(Task):
  name = "stack_wine"
  variation_count = 1
  max_steps = 6

  def objects(self):
    return SceneObjects(worldbody=_rack_xml() + _bottle_xml(), graspables=(Graspable("bottle", "bottle_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("bottle")
    self._centre = scene.site_id("bottle_centre")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("stack wine bottle", "slide the bottle onto the wine rack", "put the wine away",
            "leave the wine on the shelf", "grasp the bottle and put it away", "place the wine bottle on the wine rack")

  def sample(self, rng, variation, init):
    rng_origin, rng_offset = jax.random.split(rng)
    origin = jax.random.uniform(rng_origin, (2,), minval=jnp.array(ORIGIN_LOW), maxval=jnp.array(ORIGIN_HIGH))
    front = jnp.append(origin, TABLE_Z)
    offset = jax.random.uniform(rng_offset, (), minval=-0.06, maxval=0.06)
    bottle = front + jnp.array([offset, -BOTTLE_BACK, 0.0])
    episode = place_body(init, self.scene.body_id("rack"), front)
    qpos = set_free_pose(episode.qpos, self._qpos, bottle, jnp.array([1.0, 0.0, 0.0, 0.0]))
    return episode.replace(qpos=qpos, task=WineState(bottle=bottle, front=front))

  def evaluate(self, d, episode):
    offset = d.site_xpos[self._centre] - (episode.task.front + jnp.array([0.0, 0.0, SLOT_AXIS]))
    radial = jnp.linalg.norm(offset[jnp.array([0, 2])])
    along = (offset[1] >= 0.0) & (offset[1] <= REGION_LENGTH)
    return (radial < REGION_RADIUS) & along, episode

  def expert(self, episode):
    s = episode.task
    # Down: pointing down with the hand's x axis along -y, which is where the bottle's axis
    # (base to neck) ends up. Level: the same turned -90 degrees about x, pointing -y with x up.
    down = transforms.quat_mul(transforms.yaw_quat(-jnp.pi / 2), jnp.asarray(TOP_DOWN))
    level = transforms.quat_mul(transforms.quat_from_axis_angle(jnp.array([1.0, 0.0, 0.0]), -jnp.pi / 2), down)
    neck = s.bottle + jnp.array([0.0, 0.0, NECK_CENTER])
    # Lying in the hand, the bottle's base is NECK_CENTER ahead (+y) of the TCP; it starts 2 cm
    # in front of the slot, 3 mm above the rack floor.
    before = s.front + jnp.array([0.0, -0.02 - NECK_CENTER, SLOT_AXIS + 0.003])
    return pad_plan([action(neck + jnp.array([0.0, 0.05, 0.0]), 1.0, quat=level), action(neck, 0.0, quat=level),
                     action(neck.at[2].set(TABLE_Z + 0.3), 0.0, quat=down), action(before, 0.0, quat=down),
                     action(before + jnp.array([0.0, SLIDE, 0.0]), 1.0, quat=down)], self.max_steps)
