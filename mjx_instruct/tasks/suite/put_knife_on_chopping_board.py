"""put_knife_on_chopping_board: take the knife out of its block and lay it on the board (RLBench `put_knife_on_chopping_board`).

A static knife block (5 x 8 x 16 cm, one slot along y) at a random spot left of a static chopping
board (20 x 41 x 1.5 cm, long side along y); a free knife (21.5 cm: a 10 cm handle over a
thin 11.5 cm blade) stands blade-down in the slot, handle up. One variation. Success: the knife's
centre is in the 20 x 25 x 2 cm region on the board and nothing is grasped.

The expert grasps the handle with the hand level, pointing +y, lifts the knife 15 cm out of the
slot, turns the hand to point down while moving over the board (the knife, fixed in the hand,
turns from vertical to lying along y) and opens just above the board.
Differences from RLBench: the block does not rotate and is resampled on a 30 x 7 cm strip
beside the board (RLBench: 50 x 25 cm), and the hand approaches along +y, not +x: a level
approach along +x near the arm's centre line is out of our arm's reach. The slot is five
boxes that touch only the blade, and the blade touches nothing else but the table and the
board (extra contact bits, below), which keeps the contact pairs few.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import TOP_DOWN, Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

BLOCK_LOW, BLOCK_HIGH = (0.03, 0.17), (0.33, 0.24)
BLOCK_HALF = (0.025, 0.04, 0.08)
SLOT_HALF = (0.003, 0.0145)           # slot half width (x) and half length (y)
SLOT_FLOOR = 0.045                    # slot bottom above the table
BOARD_CENTER = (0.28, -0.08)
BOARD_HALF = (0.1, 0.205, 0.0075)
REGION_HALF = (0.1, 0.125, 0.01)      # above the board top
KNIFE_HALF_LENGTH = 0.1075
HANDLE = (0.01, 0.0125, 0.05, 0.0575)  # half sizes (x, y, z) and centre above the knife centre
BLADE = (0.002, 0.0125, 0.0575, -0.05)
LIFT = 0.15
# Contact bit for the knife-in-slot pair only: the slot walls touch nothing but the blade, the
# blade nothing but the slot, the table and the board (world geoms).
_SLOT_BIT = 16
_SLOT_WALL = f'contype="{_SLOT_BIT}" conaffinity="0"'
_BLADE = f'contype="0" conaffinity="{_SLOT_BIT | 1}"'


def _box(size, pos, attrs, rgba="0 0 0 0", name="", mass=None):
  named = f'name="{name}" ' if name else ""
  massed = f'mass="{mass}" ' if mass is not None else ""
  return (f'<geom {named}type="box" size="{size[0]} {size[1]} {size[2]}" pos="{pos[0]} {pos[1]} {pos[2]}" '
          f'rgba="{rgba}" {massed}{attrs}/>')


def _block_xml() -> str:
  bx, by, bz = BLOCK_HALF
  sx, sy = SLOT_HALF
  wood, vis = "0.45 0.3 0.18 1", collision_attrs("visual")
  walls = [  # (half sizes, centre) of the slot's sides, ends and floor, in the block frame
      ((bx - sx) / 2, by, bz), ((sx + bx) / 2, 0.0, bz),
      ((bx - sx) / 2, by, bz), (-(sx + bx) / 2, 0.0, bz),
      (sx, (by - sy) / 2, bz), (0.0, (sy + by) / 2, bz),
      (sx, (by - sy) / 2, bz), (0.0, -(sy + by) / 2, bz),
      (sx, sy, SLOT_FLOOR / 2), (0.0, 0.0, SLOT_FLOOR / 2)]
  slot = "".join(_box(walls[i][:3], walls[i + 1], _SLOT_WALL) for i in range(0, len(walls), 2))
  look = (_box(BLOCK_HALF, (0, 0, bz), vis, wood)
          + _box((sx + 0.001, sy + 0.001, 0.0005), (0, 0, 2 * bz + 0.0005), vis, "0.1 0.07 0.05 1"))
  return f'<body name="knife_block" pos="0 0 {TABLE_Z}">{look}{slot}</body>'


def _knife_xml() -> str:
  hx, hy, hz, hc = HANDLE
  bx, by, bz, bc = BLADE
  return (f'<body name="knife" pos="0 0 {TABLE_Z + SLOT_FLOOR + KNIFE_HALF_LENGTH}"><freejoint name="knife"/>'
          + _box((hx, hy, hz), (0, 0, hc), collision_attrs("object"), "0.12 0.08 0.05 1", "knife_handle", 0.04)
          + _box((bx, by, bz), (0, 0, bc), _BLADE, "0.8 0.8 0.85 1", "knife_blade", 0.06)
          + f'<site name="knife_grasp" pos="0 0 {hc}" size="0.005" rgba="0 0 0 0" group="4"/></body>')


def _board_xml() -> str:
  return (f'<body name="board" pos="{BOARD_CENTER[0]} {BOARD_CENTER[1]} {TABLE_Z}">'
          + _box(BOARD_HALF, (0, 0, BOARD_HALF[2]), collision_attrs("world"), "0.9 0.8 0.6 1", "board")
          + '</body>')


@struct.dataclass
class KnifeState:
  handle: jax.Array   # (3,) handle centre (the grasp point) at reset


@register
class PutKnifeOnChoppingBoard(Task):
  name = "put_knife_on_chopping_board"
  variation_count = 1
  max_steps = 6

  def objects(self):
    return SceneObjects(worldbody=_block_xml() + _board_xml() + _knife_xml(),
                        graspables=(Graspable("knife", "knife_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("knife")
    self._knife = scene.body_id("knife")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("put the knife on the chopping board",
            "slide the knife out of the knife block and put it down on the chopping board",
            "place the knife on the chopping board", "pick up the knife and leave it on the chopping board",
            "move the knife from the holder to the chopping board")

  def sample(self, rng, variation, init):
    xy = jax.random.uniform(rng, (2,), minval=jnp.array(BLOCK_LOW), maxval=jnp.array(BLOCK_HIGH))
    episode = place_body(init, self.scene.body_id("knife_block"), jnp.append(xy, TABLE_Z))
    centre = jnp.append(xy, TABLE_Z + SLOT_FLOOR + KNIFE_HALF_LENGTH)
    qpos = set_free_pose(episode.qpos, self._qpos, centre, jnp.array([1.0, 0.0, 0.0, 0.0]))
    return episode.replace(qpos=qpos, task=KnifeState(handle=centre + jnp.array([0.0, 0.0, HANDLE[3]])))

  def evaluate(self, d, episode):
    board_top = jnp.array([BOARD_CENTER[0], BOARD_CENTER[1], TABLE_Z + 2 * BOARD_HALF[2]])
    offset = d.xpos[self._knife] - (board_top + jnp.array([0.0, 0.0, REGION_HALF[2]]))
    on_board = jnp.all(jnp.abs(offset) <= jnp.asarray(REGION_HALF))
    return on_board & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    handle = episode.task.handle
    # Release: pointing down, fingers closing along x. Grasp: the same turned +90 degrees about x,
    # so the hand points +y, level, and the knife hangs along the hand's x axis.
    release = transforms.quat_mul(transforms.yaw_quat(jnp.pi / 2), jnp.asarray(TOP_DOWN))
    grasp = transforms.quat_mul(transforms.quat_from_axis_angle(jnp.array([1.0, 0.0, 0.0]), jnp.pi / 2), release)
    # Laid down, the knife runs along y with the handle at +y; its centre goes over the board's
    # centre with the blade's edge 1 cm above the board.
    place = jnp.array([BOARD_CENTER[0], BOARD_CENTER[1] + HANDLE[3],
                       TABLE_Z + 2 * BOARD_HALF[2] + BLADE[1] + 0.01])
    return pad_plan([action(handle - jnp.array([0.0, 0.1, 0.0]), 1.0, quat=grasp), action(handle, 0.0, quat=grasp),
                     action(handle + jnp.array([0.0, 0.0, LIFT]), 0.0, quat=grasp),
                     action(place, 1.0, quat=release)], self.max_steps)
