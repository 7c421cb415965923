"""take_money_out_safe: take the stack of money off the named shelf of a safe and put it on the table
(RLBench `take_money_out_safe`).

A static safe (30 cm wide, 25 cm deep, 48 cm tall; walls and open door drawn only) whose three
shelves have their tops at 4, 19 and 34 cm. The safe faces the robot with a random spot and a yaw
of +-15 degrees (RLBench: +-90; the open front has to face the arm). Three money stacks (14 x 6.6
x 1.6 cm, 0.5 kg), one per shelf, are jittered on their shelf with yaws of -18 to 0 degrees.
A placement area (24 x 24 cm, drawn) lies on the table beside the safe, on the side nearer the
workspace centre. Variations: 3 (bottom, middle, top shelf).
The expert approaches the stack's front end pitched 42 degrees down along the stack, fingers
closing across its width; it pulls the stack out 22 cm, carries it over the placement area and
lets go 1.2 cm above the table. Success: the chosen stack's centre is in a 22 x 28 x 1 cm region
on the table over the placement area, and nothing is grasped.
The shelves hold objects but let the gripper pass, so the lower finger may dip into a shelf under
a grasped stack (RLBench's planner threads the fingers above it).
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import OBJECT, collision_attrs
from mjx_instruct.sim.scene import ROBOT_BASE, TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

POSITIONS = ("bottom", "middle", "top")
ORDINALS = ("first", "second", "third")
SHELF_TOPS = (0.04, 0.19, 0.34)          # above the table
SAFE_HALF = np.array([0.125, 0.15, 0.24])  # depth (x, into the safe), width (y), height (z)
MONEY_HALF = np.array([0.07, 0.033, 0.008])
MONEY_INSET = 0.02                       # the stack's front edge sits this far inside the safe
GRASP_FROM_FRONT = 0.03                  # grasp point behind the stack's front edge
PITCH = np.radians(42.0)
PULL_OUT = 0.19                          # the stack's back end then clears the safe by 1 cm
PULL_LIFT = 0.06
MAX_YAW = np.radians(15.0)
SPAWN_LOW, SPAWN_HIGH = (0.46, -0.12), (0.52, 0.12)  # safe centre
PREGRASP = 0.13                          # back from the grasp point along the approach
REGION_HALF = np.array([0.11, 0.14, 0.005])  # success region around the placement area's centre
PLACE_DROP = 0.012                       # the stack's underside when the gripper lets go, above the table


def shelf_attrs() -> str:
  """Shelves carry objects but let the gripper through (the pitched fingers straddle a stack down to the shelf).

  Contacts need (contype1 & conaffinity2) | (contype2 & conaffinity1): a zero contype and an OBJECT-only
  conaffinity meet objects alone.
  """
  return f'contype="0" conaffinity="{OBJECT}"'


def safe_xml() -> str:
  """The safe (body `safe`, origin at its base centre, x into the safe) and its open door (body `safe_door`).

  The door is a separate body so that each episode can hinge it on the side away from the placement area.
  """
  vis = collision_attrs("visual")
  steel = 'rgba="0.35 0.37 0.4 1"'
  dx, dy, dz = SAFE_HALF
  t = 0.005
  walls = [((t, dy, dz), (dx - t, 0, dz)), ((dx, t, dz), (0, dy - t, dz)), ((dx, t, dz), (0, -dy + t, dz))]
  geoms = "".join(f'<geom type="box" size="{a} {b} {c}" pos="{x} {y} {z}" {steel} {vis}/>' for (a, b, c), (x, y, z) in walls)
  geoms += f'<geom type="box" size="{dx} {dy} {t}" pos="0 0 {2 * dz - t}" {steel} {shelf_attrs()}/>'  # holds put_money's stack
  floor = SHELF_TOPS[0] / 2
  geoms += f'<geom type="box" size="{dx} {dy - 2 * t} {floor}" pos="0 0 {floor}" {steel} {shelf_attrs()}/>'
  geoms += "".join(f'<geom type="box" size="{dx - 2 * t} {dy - 2 * t} 0.005" pos="0 0 {h - 0.005}" '
                   f'rgba="0.5 0.52 0.55 1" {shelf_attrs()}/>' for h in SHELF_TOPS[1:])
  door = (f'<body name="safe_door" pos="0 0 {TABLE_Z}">'
          f'<geom type="box" size="{dy} 0.01 {dz}" pos="0 0 {dz}" {steel} {vis}/>'
          f'<geom type="box" size="0.02 0.012 0.02" pos="0 -0.012 {dz}" rgba="0.8 0.7 0.2 1" {vis}/></body>')
  return f'<body name="safe" pos="0.45 0 {TABLE_Z}">{geoms}</body>' + door


def money_xml(name: str) -> str:
  """A free stack of bank notes with a grasp site near its front (-x) end."""
  hx, hy, hz = MONEY_HALF
  return (f'<body name="{name}" pos="0 0 {TABLE_Z + 0.6}"><freejoint name="{name}"/>'
          f'<geom name="{name}" type="box" size="{hx} {hy} {hz}" mass="0.5" rgba="0.45 0.65 0.4 1" '
          f'friction="1 0.01 0.001" {collision_attrs("object")}/>'
          f'<geom type="box" size="0.012 {hy + 0.001} {hz + 0.001}" pos="{-hx / 3} 0 0" rgba="0.9 0.88 0.8 1" '
          f'{collision_attrs("visual")}/>'
          f'<site name="{name}_grasp" pos="{-hx + GRASP_FROM_FRONT} 0 0" size="0.005" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class SafeState:
  safe: jax.Array         # (3,) safe base centre
  safe_quat: jax.Array    # (4,) x into the safe
  money: jax.Array        # (S, 3) stack centres
  money_yaw: jax.Array    # (S,) stack yaws, world frame
  place: jax.Array        # (3,) placement area centre on the table


def place_safe(scene, rng, init):
  """Puts the safe facing the robot (random spot, yaw +-MAX_YAW) and its door on the side away from the
  placement area, which lies beside the safe towards the workspace centre line.

  Returns (episode, safe centre, safe quaternion, placement area centre, side of the area (+-1 along the safe's y)).
  """
  rng_xy, rng_yaw = jax.random.split(rng)
  xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
  facing = jnp.arctan2(xy[1] - ROBOT_BASE[1], xy[0] - ROBOT_BASE[0])
  yaw = facing + jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
  quat = transforms.yaw_quat(yaw)
  safe = jnp.append(xy, TABLE_Z)
  side = jnp.where(xy[1] > 0, -1.0, 1.0)
  to_world = lambda p: safe + transforms.quat_rotate(quat, p)
  dx, dy, _ = SAFE_HALF
  place = to_world(jnp.array([-dx - 0.06, 0.0, 0.0]) + side * jnp.array([0.0, dy + 0.14, 0.0]))
  # The door hangs open at 90 degrees from its hinge at the front corner away from the area.
  door = to_world(jnp.array([-dx - dy, -side * (dy + 0.01), 0.0]))
  episode = place_body(init, scene.body_id("safe"), safe, quat)
  episode = place_body(episode, scene.body_id("safe_door"), door, transforms.yaw_quat(yaw + jnp.pi / 2))
  return episode, safe, quat, place, side


def on_shelf(safe, quat, shelf, offset):
  """World centre of a stack lying on `shelf` (index), shifted by `offset` (2,) in the safe frame."""
  dx = SAFE_HALF[0]
  local = jnp.array([-dx + MONEY_INSET + MONEY_HALF[0], 0.0, 0.0]) + jnp.append(offset, 0.0)
  local = local.at[2].set(jnp.asarray(SHELF_TOPS)[shelf] + MONEY_HALF[2])
  return safe + transforms.quat_rotate(quat, local)


def money_grasp(center, yaw):
  """World grasp point of a stack centred at `center` with world yaw `yaw`, and the horizontal unit vector
  from its front end to its back end."""
  along = jnp.array([jnp.cos(yaw), jnp.sin(yaw), 0.0])
  return center - (MONEY_HALF[0] - GRASP_FROM_FRONT) * along, along


def radial_from_base(point):
  """Horizontal unit vector from the arm's base towards `point` (3,)."""
  radial = (point - jnp.asarray(ROBOT_BASE)).at[2].set(0.0)
  return radial / jnp.linalg.norm(radial)


@register
class TakeMoneyOutSafe(Task):
  name = "take_money_out_safe"
  variation_count = 3
  max_steps = 6

  def objects(self):
    area = fixtures.marker_xml("placement_area", "box", "0.12 0.12 0.0008", "0.9 0.9 0.9 1")
    return SceneObjects(worldbody=safe_xml() + "".join(money_xml(f"money_{p}") for p in POSITIONS) + area,
                        graspables=tuple(Graspable(f"money_{p}", f"money_{p}_grasp") for p in POSITIONS))

  def setup(self, scene):
    super().setup(scene)
    self._money_qpos = [scene.joint_qpos(f"money_{p}") for p in POSITIONS]
    self._money_bodies = jnp.array([scene.body_id(f"money_{p}") for p in POSITIONS])

  def instructions(self, variation):
    v = self.check_variation(variation)
    p, o = POSITIONS[v], ORDINALS[v]
    return (f"take the money out of the {p} shelf and place it on the table",
            f"take the stack of money out of the {o} shelf and place it on the table",
            f"take one of the stacks of money out of the {p} bit of the safe",
            f"take the money off of the {o} shelf of the safe",
            f"grasp the bank notes in the {p} and remove it from the safe",
            f"get the money from the {o} shelf",
            f"retrieve the stack of bank notes from the {p} of the safe",
            f"locate the money on the {p} shelf, grasp it, remove if from the safe, and set it on the table",
            f"put the money on the {o} shelf down on the table")

  def sample(self, rng, variation, init):
    rng_safe, rng_off, rng_yaw = jax.random.split(rng, 3)
    episode, safe, quat, place, _ = place_safe(self.scene, rng_safe, init)
    offsets = jax.random.uniform(rng_off, (3, 2), minval=jnp.array([-0.01, -0.03]), maxval=jnp.array([0.01, 0.03]))
    local_yaw = jax.random.uniform(rng_yaw, (3,), minval=np.radians(-18.0), maxval=0.0)
    safe_yaw = 2 * jnp.arctan2(quat[3], quat[0])
    centres, yaws, qpos = [], [], episode.qpos
    for k, adr in enumerate(self._money_qpos):
      centre = on_shelf(safe, quat, k, offsets[k])
      qpos = set_free_pose(qpos, adr, centre, transforms.yaw_quat(safe_yaw + local_yaw[k]))
      centres.append(centre)
      yaws.append(safe_yaw + local_yaw[k])
    episode = place_body(episode, self.scene.body_id("placement_area"), place + jnp.array([0.0, 0.0, 0.0008]), quat)
    return episode.replace(qpos=qpos, task=SafeState(safe=safe, safe_quat=quat, money=jnp.stack(centres),
                                                     money_yaw=jnp.stack(yaws), place=place))

  def evaluate(self, d, episode):
    s = episode.task
    centre = d.xpos[self._money_bodies[episode.variation]]
    local = transforms.quat_rotate(transforms.quat_conj(s.safe_quat), centre - s.place)
    resting = jnp.array([0.0, 0.0, MONEY_HALF[2]])
    inside = jnp.all(jnp.abs(local - resting) <= jnp.asarray(REGION_HALF) + jnp.array([0.0, 0.0, 0.005]))
    return inside & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    return self.take_plan(s.money[episode.variation], s.money_yaw[episode.variation], s.place)

  def take_plan(self, centre, yaw, place):
    grasp, along = money_grasp(centre, yaw)
    quat = fixtures.pitched_quat(along, PITCH)
    approach = transforms.quat_rotate(quat, jnp.array([0.0, 0.0, 1.0]))
    pulled = grasp - PULL_OUT * along + jnp.array([0.0, 0.0, PULL_LIFT])
    # Once it has hold of the stack the hand turns to point radially away from the arm's base (its most
    # comfortable yaw; a stack yawed 18 degrees, pulled out low and near the base, is out of reach
    # otherwise) at the same pitch, so the stack stays level. Over the area the stack's centre, ahead of
    # the grasp point, goes over the area's centre.
    pulled_quat = fixtures.pitched_quat(radial_from_base(pulled), PITCH)
    drop_dir = radial_from_base(place)
    drop = place + jnp.array([0.0, 0.0, MONEY_HALF[2] + PLACE_DROP]) - (MONEY_HALF[0] - GRASP_FROM_FRONT) * drop_dir
    drop_quat = fixtures.pitched_quat(drop_dir, PITCH)
    above = jnp.array([0.0, 0.0, 0.06])
    return pad_plan([action(grasp - PREGRASP * approach, 1.0, quat=quat), action(grasp, 0.0, quat=quat),
                     action(pulled, 0.0, quat=pulled_quat), action(drop + above, 0.0, quat=drop_quat),
                     action(drop, 1.0, quat=drop_quat)], self.max_steps)

