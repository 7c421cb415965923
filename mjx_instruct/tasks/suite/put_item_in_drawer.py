"""put_item_in_drawer: open the named drawer and put the block inside it (RLBench `put_item_in_drawer`).

The three-drawer chest of `open_drawer` (same size, yaw +-22.5 degrees, random spot) with a free
4 cm cube (64 g) lying on the chest's top near its front edge, at a random spot and yaw.
Variations: which drawer (bottom, middle, top). Success: the cube's centre is inside the chosen
drawer's interior region (30 x 30 x 7.5 cm box in the drawer's frame), whatever the drawer's
opening.

The expert takes 9 macro steps, as RLBench's: in front of the handle, grip it, pull the drawer
19 cm open and let go, move up, above the cube, grasp it, lift it, carry it over the open part of
the drawer, lower it and open the gripper just above the drawer floor. The hand stays top-down
with the fingers closing along the drawer front, so the palm passes between one handle and the
next drawer's.
Differences from RLBench: the handle bars are 4 cm tall (open_drawer's: 8 cm), which leaves the
palm room above the gripped bar; a top-down grasp keeps the 19 cm pull of the low drawers inside
the arm's workspace (open_drawer's pitched grasp is not). The cube lies near the chest's front
edge rather than anywhere on its top (farther spots are outside the trimmed top-down workspace).
The chest of `open_drawer` draws its panels only; here the top panel and each drawer floor get an
invisible collider that touches free objects alone (an extra contact bit), so the cube rests on
them while the gripper passes through, keeping the contact pairs few.
"""

import xml.etree.ElementTree as ET

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONAFFINITY, CONTYPE
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_drawer
from mjx_instruct.tasks.suite.open_drawer import DRAWER_HEIGHTS, HALF, HANDLE_OUT, MAX_YAW, POSITIONS

CUBE_HALF = 0.02
CHEST_TOP = 0.09 + 2 * HALF + 0.0035        # top panel's upper face above the table
FLOOR_TOP = -0.05                           # drawer floor's upper face in the drawer frame
CUBE_LOW, CUBE_HIGH = (-0.165, -0.06), (-0.145, 0.06)   # cube spot on the chest top, chest frame
PULL = 0.19
# Where the cube is released, drawer frame: in the part a 19 cm pull brings out of the chest, with the
# palm 2 cm clear of the handle of the drawer above.
DROP_X = -0.115
RELEASE_ABOVE_FLOOR = 0.015                 # cube bottom this far above the drawer floor when let go
REGION_HALF = (0.15, 0.15)
REGION_Z = (FLOOR_TOP, FLOOR_TOP + 0.075)
HANDLE_HALF_HEIGHT = 0.02
GRIP_BELOW_CENTRE = 0.005  # TCP this far below the bar's centre: the palm clears the bar and the one above
_SHELF_BIT = 16
_SHELF = f'contype="{_SHELF_BIT}" conaffinity="0"'


def _chest_xml() -> str:
  """open_drawer's chest with 4 cm handle bars and object-only colliders for its top panel and drawer floors."""
  chest = ET.fromstring(open_drawer._chest_xml())
  ET.SubElement(chest, "geom", dict(type="box", size=f"{HALF} {HALF} 0.0035",
                                    pos=f"0 0 {CHEST_TOP - 0.0035}", rgba="0 0 0 0", group="3",
                                    contype=str(_SHELF_BIT), conaffinity="0"))
  for p in POSITIONS:
    drawer = chest.find(f"./body[@name='{p}_drawer']")
    ET.SubElement(drawer, "geom", dict(name=f"{p}_floor", type="box", size="0.18 0.178 0.004",
                                       pos=f"0 0 {FLOOR_TOP - 0.004}", rgba="0 0 0 0", group="3",
                                       contype=str(_SHELF_BIT), conaffinity="0"))
    # Shorter bars leave room for the palm between one handle and the next drawer's.
    for geom in drawer.findall("geom"):
      if geom.get("name") == f"{p}_handle":
        geom.set("size", f"0.008 0.007 {HANDLE_HALF_HEIGHT}")
      elif geom.get("pos", "").endswith(" 0.035"):
        geom.set("pos", geom.get("pos")[:-len(" 0.035")] + f" {HANDLE_HALF_HEIGHT - 0.005}")
      elif geom.get("pos", "").endswith(" -0.035"):
        geom.set("pos", geom.get("pos")[:-len(" -0.035")] + f" {-HANDLE_HALF_HEIGHT + 0.005}")
  return ET.tostring(chest, encoding="unicode")


def _cube_xml() -> str:
  collides = f'contype="{CONTYPE["object"]}" conaffinity="{CONAFFINITY["object"] | _SHELF_BIT}"'
  h = CUBE_HALF
  return (f'<body name="item" pos="0 0 {TABLE_Z + h}"><freejoint name="item"/>'
          f'<geom name="item" type="box" size="{h} {h} {h}" mass="0.064" rgba="0.1 0.35 0.9 1" '
          f'friction="1 0.01 0.001" {collides}/>'
          f'<site name="item_grasp" size="0.005" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class ItemState:
  handle: jax.Array     # (3,) chosen handle at reset, world frame
  pull_dir: jax.Array   # (3,) unit opening direction, world frame
  chest: jax.Array      # (3,) chest origin on the table
  yaw: jax.Array        # () chest yaw
  item: jax.Array       # (3,) cube centre at reset
  item_yaw: jax.Array   # ()


@register
class PutItemInDrawer(Task):
  name = "put_item_in_drawer"
  variation_count = 3
  max_steps = 9

  def objects(self):
    return SceneObjects(worldbody=_chest_xml() + _cube_xml(),
                        graspables=tuple(Graspable(f"{p}_drawer", f"{p}_handle") for p in POSITIONS)
                        + (Graspable("item", "item_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._drawers = jnp.array([scene.body_id(f"{p}_drawer") for p in POSITIONS])
    self._item = scene.body_id("item")
    self._item_qpos = scene.joint_qpos("item")

  def instructions(self, variation):
    p = POSITIONS[self.check_variation(variation)]
    return (f"put item in {p} drawer", f"put the block away in the {p} drawer",
            f"open the {p} drawer and place the block inside of it", f"leave the block in the {p} drawer")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw, rng_item, rng_item_yaw = jax.random.split(rng, 4)
    xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array([0.48, -0.1]), maxval=jnp.array([0.52, 0.1]))
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    chest = jnp.append(xy, TABLE_Z)
    quat = transforms.yaw_quat(yaw)
    height = jnp.asarray(DRAWER_HEIGHTS)[variation]
    handle = chest + transforms.quat_rotate(quat, jnp.array([-HALF - HANDLE_OUT, 0.0, 0.0])) + jnp.array([0, 0, height])
    local = jax.random.uniform(rng_item, (2,), minval=jnp.array(CUBE_LOW), maxval=jnp.array(CUBE_HIGH))
    item = chest + transforms.quat_rotate(quat, jnp.append(local, CHEST_TOP + CUBE_HALF))
    item_yaw = jax.random.uniform(rng_item_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    episode = place_body(init, self.scene.body_id("chest"), chest, quat)
    qpos = set_free_pose(episode.qpos, self._item_qpos, item, transforms.yaw_quat(item_yaw))
    return episode.replace(qpos=qpos, task=ItemState(
        handle=handle, pull_dir=transforms.quat_rotate(quat, jnp.array([-1.0, 0.0, 0.0])), chest=chest, yaw=yaw,
        item=item, item_yaw=item_yaw))

  def evaluate(self, d, episode):
    drawer = self._drawers[episode.variation]
    local = transforms.quat_rotate(transforms.quat_conj(d.xquat[drawer]), d.xpos[self._item] - d.xpos[drawer])
    inside = (jnp.all(jnp.abs(local[:2]) <= jnp.asarray(REGION_HALF))
              & (local[2] >= REGION_Z[0]) & (local[2] <= REGION_Z[1]))
    return inside, episode

  def expert(self, episode):
    s = episode.task
    up = jnp.array([0.0, 0.0, 1.0])
    grip = s.handle - GRIP_BELOW_CENTRE * up
    pulled = grip + PULL * s.pull_dir
    height = jnp.asarray(DRAWER_HEIGHTS)[episode.variation]
    # Drawer-frame DROP_X once the drawer is out by PULL, in world coordinates.
    drop = (transforms.from_yaw_frame(s.chest, s.yaw, jnp.array([DROP_X - PULL, 0.0, 0.0]))
            + (height + FLOOR_TOP + RELEASE_ABOVE_FLOOR + CUBE_HALF) * up)
    item_yaw = grasp_yaw(s.item_yaw)
    carry = s.item[2] + 0.05  # clears the chest's top edge and the cube on it
    # Top-down on the vertical handle bar and over the drawer, fingers closing along the drawer
    # front (yaw = chest yaw), so the palm stays clear of the fronts. The hand reaches the bar from
    # the robot's side: from above, the palm would hit the handle of the drawer above.
    return pad_plan([
        action(grip + 0.1 * s.pull_dir, 1.0, s.yaw), action(grip, 0.0, s.yaw), action(pulled, 1.0, s.yaw),
        action(pulled.at[2].set(carry), 1.0, s.yaw), action(s.item.at[2].set(carry), 1.0, item_yaw),
        action(s.item, 0.0, item_yaw), action(s.item.at[2].set(carry), 0.0, item_yaw),
        action(drop.at[2].set(carry), 0.0, s.yaw), action(drop, 1.0, s.yaw)], self.max_steps)
