"""put_groceries_in_cupboard: put the named grocery item into the cupboard (RLBench `put_groceries_in_cupboard`).

Nine free grocery items (crackers box, chocolate and strawberry jello boxes, soup, tuna and
coffee cans, spam tin, mustard bottle, sugar box) resampled at least 8 cm apart with random yaw
on a 22 x 52 cm plane, and a static cupboard (36 cm wide, 16 cm deep, open towards the robot,
its bottom shelf 12 cm above the table) behind them at a random spot with a yaw of +-10 degrees.
Variations: which item (9). Success: the item's centre is inside the cupboard's bottom
compartment and nothing is grasped.

The expert grasps the item from above across its narrow side, lifts it, brings it in front of the
cupboard at shelf height, slides it in and lets go.
Differences from RLBench: RLBench's scene model is not available; this design follows its task
definition (nine YCB-like items, a cupboard region, nothing grasped). The items are scaled down
to fit the gripper's 8 cm opening and collide as one box each (cans and the bottle are drawn as
cylinders or rounded boxes over it); the cupboard stands on the table rather than hanging on a
wall, inside the arm's trimmed workspace. Its shelf, walls and top touch free objects only, so
the gripper passes through them; the scene keeps the 16 nearest box pairs per substep.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import placement
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

# name: (half sizes x, y, z of the collision box (y is the side the fingers close across), rgba, drawn as a can)
ITEMS = {
    "crackers": ((0.03, 0.012, 0.045), "0.85 0.15 0.1 1", False),
    "chocolate jello": ((0.022, 0.015, 0.02), "0.4 0.22 0.1 1", False),
    "strawberry jello": ((0.022, 0.015, 0.02), "0.95 0.45 0.55 1", False),
    "soup": ((0.02, 0.02, 0.025), "0.8 0.1 0.1 1", True),
    "tuna": ((0.022, 0.022, 0.012), "0.2 0.4 0.8 1", True),
    "spam": ((0.025, 0.015, 0.018), "0.15 0.25 0.6 1", False),
    "coffee": ((0.022, 0.022, 0.03), "0.3 0.2 0.15 1", True),
    "mustard": ((0.025, 0.013, 0.04), "0.95 0.85 0.1 1", False),
    "sugar": ((0.022, 0.01, 0.04), "0.95 0.95 0.9 1", False),
}
NAMES = tuple(ITEMS)
BODIES = tuple(n.replace(" ", "_") for n in NAMES)
HALF = np.array([ITEMS[n][0] for n in NAMES], np.float32)   # (9, 3)
SPAWN_LOW, SPAWN_HIGH = (0.02, -0.26), (0.24, 0.26)
CUPBOARD_LOW, CUPBOARD_HIGH = (0.30, -0.05), (0.33, 0.05)   # shelf front edge
MAX_CUPBOARD_YAW = np.radians(10.0)
DEPTH_HALF, WIDTH_HALF = 0.08, 0.18
SHELF, COMPARTMENT = 0.12, 0.14          # shelf top above the table, compartment height
GRIP_BELOW_TOP = 0.02                    # TCP below an item's top when grasping
GRASP_MIN = 0.012                        # lowest TCP above the table: fingertips stay clear of it
CARRY_HEIGHT = 0.28                      # TCP above the table when lifted
SHELF_CLEARANCE = 0.01                   # item bottom above the shelf while sliding in
INSIDE = 0.01                            # release point: this far in front of the compartment's centre
_OBJECTS_ONLY = f'contype="0" conaffinity="{CONTYPE["object"]}"'


def _grip_above_centre(half_z):
  """Where the TCP grasps an item, above its centre: near the top of tall items, clear of the table on flat ones."""
  return jnp.maximum(GRASP_MIN - half_z, half_z - GRIP_BELOW_TOP)


def _item_xml(name: str, body: str) -> str:
  (hx, hy, hz), rgba, can = ITEMS[name]
  vis = collision_attrs("visual")
  look = (f'<geom type="cylinder" size="{hx} {hz}" rgba="{rgba}" {vis}/>' if can else "")
  return (f'<body name="{body}" pos="0 0 {TABLE_Z + hz}"><freejoint name="{body}"/>'
          f'<geom name="{body}" type="box" size="{hx} {hy} {hz}" mass="0.1" rgba="{"0 0 0 0" if can else rgba}" '
          f'group="{3 if can else 0}" friction="1 0.01 0.001" {collision_attrs("object")}/>{look}'
          f'<site name="{body}_grasp" pos="0 0 {float(_grip_above_centre(hz)):.4f}" size="0.004" rgba="0 0 0 0" group="4"/>'
          f'</body>')


def _cupboard_xml() -> str:
  """Origin at the middle of the shelf's front edge on the table; the compartment opens towards -x."""
  wood, vis, t = 'rgba="0.82 0.78 0.7 1"', collision_attrs("visual"), 0.006
  d, w, top = DEPTH_HALF, WIDTH_HALF, SHELF + COMPARTMENT
  panels = [((d, w, t), (d, 0, SHELF - t)), ((d, w, t), (d, 0, top + t)),        # shelf, top
            ((t, w, COMPARTMENT / 2), (2 * d + t, 0, SHELF + COMPARTMENT / 2)),  # back
            ((d, t, COMPARTMENT / 2), (d, w + t, SHELF + COMPARTMENT / 2)),
            ((d, t, COMPARTMENT / 2), (d, -w - t, SHELF + COMPARTMENT / 2))]
  geoms = "".join(f'<geom type="box" size="{a} {b} {c}" pos="{x} {y} {z}" {wood} {_OBJECTS_ONLY}/>'
                  for (a, b, c), (x, y, z) in panels)
  base = (f'<geom type="box" size="{d} {w + t} {(SHELF - 2 * t) / 2}" pos="{d} 0 {(SHELF - 2 * t) / 2}" '
          f'rgba="0.7 0.66 0.58 1" {vis}/>')
  return f'<body name="cupboard" pos="0.4 0 {TABLE_Z}">{geoms}{base}</body>'


@struct.dataclass
class GroceryState:
  items: jax.Array       # (9, 3) item centres at reset, in NAMES order
  yaws: jax.Array        # (9,)
  cupboard: jax.Array    # (3,) cupboard origin
  cupboard_yaw: jax.Array  # ()


@register
class PutGroceriesInCupboard(Task):
  name = "put_groceries_in_cupboard"
  variation_count = len(NAMES)
  max_steps = 5

  def objects(self):
    return SceneObjects(worldbody=_cupboard_xml() + "".join(_item_xml(n, b) for n, b in zip(NAMES, BODIES)),
                        graspables=tuple(Graspable(b, f"{b}_grasp") for b in BODIES), max_geom_pairs=16)

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(b) for b in BODIES]
    self._bodies = jnp.array([scene.body_id(b) for b in BODIES])

  def instructions(self, variation):
    item = NAMES[self.check_variation(variation)]
    return (f"put the {item} in the cupboard", f"pick up the {item} and place it in the cupboard",
            f"move the {item} to the bottom shelf", f"put away the {item} in the cupboard")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw, rng_cup, rng_cup_yaw = jax.random.split(rng, 4)
    xy = placement.sample_separated(rng_xy, len(NAMES), SPAWN_LOW, SPAWN_HIGH, 0.08)
    yaw = jax.random.uniform(rng_yaw, (len(NAMES),), minval=-jnp.pi, maxval=jnp.pi)
    centres = jnp.concatenate([xy, TABLE_Z + jnp.asarray(HALF[:, 2:])], axis=1)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, centres[k], transforms.yaw_quat(yaw[k]))
    cup = jnp.append(jax.random.uniform(rng_cup, (2,), minval=jnp.array(CUPBOARD_LOW),
                                        maxval=jnp.array(CUPBOARD_HIGH)), TABLE_Z)
    cup_yaw = jax.random.uniform(rng_cup_yaw, (), minval=-MAX_CUPBOARD_YAW, maxval=MAX_CUPBOARD_YAW)
    episode = place_body(init.replace(qpos=qpos), self.scene.body_id("cupboard"), cup, transforms.yaw_quat(cup_yaw))
    return episode.replace(task=GroceryState(items=centres, yaws=yaw, cupboard=cup, cupboard_yaw=cup_yaw))

  def evaluate(self, d, episode):
    s = episode.task
    local = transforms.to_yaw_frame(s.cupboard, s.cupboard_yaw, d.xpos[self._bodies[episode.variation]])
    inside = ((local[0] >= 0.0) & (local[0] <= 2 * DEPTH_HALF) & (jnp.abs(local[1]) <= WIDTH_HALF)
              & (local[2] >= SHELF) & (local[2] <= SHELF + COMPARTMENT))
    return inside & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    v = episode.variation
    half = jnp.asarray(HALF)[v]
    item = s.items[v]
    # Fingers close across the item's y side: the hand's closing axis is its y axis at the item's
    # yaw, folded into [-90, 90] degrees (a box is 2-fold symmetric).
    yaw = jnp.mod(s.yaws[v] + jnp.pi / 2, jnp.pi) - jnp.pi / 2
    tcp_z = item[2] + _grip_above_centre(half[2])
    grasp = item.at[2].set(tcp_z)
    below_tcp = tcp_z - (item[2] - half[2])                # item bottom below the TCP
    slide_z = TABLE_Z + SHELF + SHELF_CLEARANCE + below_tcp
    rot = transforms.yaw_quat(s.cupboard_yaw)
    inside = s.cupboard + transforms.quat_rotate(rot, jnp.array([DEPTH_HALF - INSIDE, 0.0, 0.0]))
    front = s.cupboard + transforms.quat_rotate(rot, jnp.array([-0.1, 0.0, 0.0]))
    place_yaw = s.cupboard_yaw   # fingers closing along the shelf's width
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.05]), 1.0, yaw), action(grasp, 0.0, yaw),
                     action(grasp.at[2].set(TABLE_Z + CARRY_HEIGHT), 0.0, yaw),
                     action(front.at[2].set(slide_z), 0.0, place_yaw), action(inside.at[2].set(slide_z), 1.0, place_yaw)],
                    self.max_steps)
