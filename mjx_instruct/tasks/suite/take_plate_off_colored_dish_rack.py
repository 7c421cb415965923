"""take_plate_off_colored_dish_rack: lift the plate out of the named slot of a dish rack and lay it on the stand
(RLBench `take_plate_off_colored_dish_rack`).

A static dish rack (two 30 cm base rails along its y, 12 capsule pillars 15 cm tall forming three slots at
y = -10, 0 and +10 cm, coloured black, red and purple) with a 10 cm cube stand 31 cm to its right (-y), both
in one fixture placed at a random spot with a yaw of +-10 degrees. A free plate (a disc 20 cm across and
1.2 cm thick, 0.25 kg) stands upright on the rails in the slot of the named colour. Variations: the slot's
colour (black, red, purple). Success: the plate's centre has left the rack's 20 x 22 x 10 cm region, lies in
the 10 x 10 x 5 cm region on top of the stand, and nothing is grasped.

The expert comes down 7 cm above the plate's top edge, grips the rim top-down with the fingers closing
across the plate, lifts it 18 cm (clear of the pillars), turns the hand level, pointing at the stand (the
plate, fixed in the hand, turns flat) while carrying it over the stand, lowers it until its underside is
1 cm above the stand and lets go.
Differences from RLBench: the plate is a flat disc (RLBench: a dished one 2.5 cm deep) that collides as a
square slab of its diameter (MJX-JAX has no cylinder-box collisions; the slab's corners are undrawn); the
rack turns +-10 degrees (RLBench: +-180), so the level carry stays inside the arm's workspace; the region
tests use the plate's centre. The lift is 18 cm (RLBench: 15), as our pillars start on the rails. The
rails and pillars touch free objects only (so the gripper passes through them), the scene keeps the 16
nearest pairs of each collision type per substep.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors
from mjx_instruct.tasks.base import TOP_DOWN, Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.hinged import box_geom, mjcf_values, site_xml
from mjx_instruct.tasks.registry import register

COLOR_NAMES = ("black", "red", "purple")
SLOT_Y = (-0.1, 0.0, 0.1)               # slot centres along the rack's y, in COLOR_NAMES order
RAIL_X, RAIL_HALF = 0.03, (0.008, 0.15, 0.01)
RAIL_TOP = 2 * RAIL_HALF[2]
PILLAR_RADIUS, PILLAR_HEIGHT = 0.005, 0.15
PLATE_RADIUS = 0.1
PLATE_HALF_THICK = 0.006
PILLAR_GAP = PLATE_HALF_THICK + PILLAR_RADIUS + 0.003   # pillar axes this far either side of a slot's centre
STAND_Y, STAND_HALF = -0.31, 0.05
RACK_REGION_HALF = (0.1, 0.11, 0.05)
STAND_REGION_HALF = (0.05, 0.05, 0.025)   # above the stand's top
SPAWN_LOW, SPAWN_HIGH = (0.16, 0.06), (0.26, 0.14)   # rack centre
MAX_YAW = np.radians(10.0)
GRIP_BELOW_TOP = 0.02   # TCP below the plate's top edge when gripping the rim
PREGRASP = 0.07
LIFT = 0.18
CARRY_ABOVE = 0.06      # plate underside above the stand while being carried over it
RELEASE_ABOVE = 0.01
_OBJECTS_ONLY = f'contype="0" conaffinity="{CONTYPE["object"]}"'


def _rack_xml() -> str:
  """The rack (body `dish_rack`, origin on the table at the rails' centre) and the stand, one fixture."""
  grey = "0.6 0.6 0.62 1"
  rails = "".join(f'<geom type="box" size="{mjcf_values(RAIL_HALF)}" pos="{x} 0 {RAIL_HALF[2]}" rgba="{grey}" '
                  f'{_OBJECTS_ONLY}/>' for x in (-RAIL_X, RAIL_X))
  pillars = ""
  for name, slot_y in zip(COLOR_NAMES, SLOT_Y):
    rgb = mjcf_values(colors.COLOR_RGB[colors.COLOR_NAMES.index(name)])
    # Four pillars per slot: a pair on each rail, either side of the plate.
    for k, (x, y) in enumerate([(x, slot_y + side * PILLAR_GAP) for x in (-RAIL_X, RAIL_X) for side in (-1, 1)]):
      pillars += (f'<geom name="{name}_pillar{k}" type="capsule" size="{PILLAR_RADIUS}" '
                  f'fromto="{mjcf_values((x, y, RAIL_TOP))} {mjcf_values((x, y, RAIL_TOP + PILLAR_HEIGHT))}" '
                  f'rgba="{rgb} 1" {_OBJECTS_ONLY}/>')
  stand = box_geom((STAND_HALF,) * 3, (0, STAND_Y, STAND_HALF), "0.85 0.85 0.8 1", "world", name="stand")
  return f'<body name="dish_rack" pos="0.2 0.1 {TABLE_Z}">{rails}{pillars}{stand}</body>'


def _plate_xml() -> str:
  """The plate (body `plate`): a drawn disc over a square collision slab of the disc's diameter (its flat
  bottom edge is the disc's lowest point), centre at the origin, faces normal to y; grasp site `plate_grasp`
  just below its top rim."""
  half = (PLATE_RADIUS, PLATE_HALF_THICK, PLATE_RADIUS)
  return (f'<body name="plate" pos="0 0 {TABLE_Z + 0.5}"><freejoint name="plate"/>'
          f'<geom name="plate" type="box" size="{mjcf_values(half)}" mass="0.25" rgba="0 0 0 0" group="3" '
          f'friction="1 0.01 0.001" {collision_attrs("object")}/>'
          f'<geom name="plate_disc" type="cylinder" size="{PLATE_RADIUS} {PLATE_HALF_THICK}" '
          f'euler="{np.pi / 2:.6f} 0 0" rgba="0.95 0.95 0.92 1" mass="0" {collision_attrs("visual")}/>'
          + site_xml("plate_grasp", (0.0, 0.0, PLATE_RADIUS - GRIP_BELOW_TOP + 0.005)) + '</body>')


@struct.dataclass
class PlateState:
  rack: jax.Array     # (3,) rack origin on the table
  yaw: jax.Array      # () rack yaw
  plate: jax.Array    # (3,) plate centre at reset


@register
class TakePlateOffColoredDishRack(Task):
  name = "take_plate_off_colored_dish_rack"
  variation_count = len(COLOR_NAMES)
  max_steps = 6

  def objects(self):
    return SceneObjects(worldbody=_rack_xml() + _plate_xml(), graspables=(Graspable("plate", "plate_grasp"),),
                        max_geom_pairs=16)

  def setup(self, scene):
    super().setup(scene)
    self._plate = scene.body_id("plate")
    self._plate_qpos = scene.joint_qpos("plate")

  def instructions(self, variation):
    c = COLOR_NAMES[self.check_variation(variation)]
    return (f"take plate off the {c} colored rack", f"remove the dish from the {c} rack",
            f"find the dish placed between the {c} spokes of the dish rack and drop it on the table",
            f"grasp the plate from the {c} part of the dish rack, lift it up off of the rack, and leave it on the "
            f"table top", f"move the plate from the {c} rack to the table's surface",
            f"lift the plate up off the {c} colored rack and drop it onto the table from a considerable height")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    rack = jnp.append(jax.random.uniform(rng_xy, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH)),
                      TABLE_Z)
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    quat = transforms.yaw_quat(yaw)
    slot = jnp.asarray(SLOT_Y)[variation]
    plate = rack + transforms.quat_rotate(quat, jnp.array([0.0, slot, RAIL_TOP + PLATE_RADIUS]))
    episode = place_body(init, self.scene.body_id("dish_rack"), rack, quat)
    qpos = set_free_pose(episode.qpos, self._plate_qpos, plate, quat)
    return episode.replace(qpos=qpos, task=PlateState(rack=rack, yaw=yaw, plate=plate))

  def to_world(self, episode, local):
    s = episode.task
    return transforms.from_yaw_frame(s.rack, s.yaw, jnp.asarray(local, jnp.float32))

  def evaluate(self, d, episode):
    s = episode.task
    local = transforms.to_yaw_frame(s.rack, s.yaw, d.xpos[self._plate])
    in_rack = jnp.all(jnp.abs(local - jnp.array([0.0, 0.0, RACK_REGION_HALF[2]])) <= jnp.asarray(RACK_REGION_HALF))
    on_stand_centre = jnp.array([0.0, STAND_Y, 2 * STAND_HALF + STAND_REGION_HALF[2]])
    on_stand = jnp.all(jnp.abs(local - on_stand_centre) <= jnp.asarray(STAND_REGION_HALF))
    return ~in_rack & on_stand & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    return self.plan_to(episode, STAND_Y)

  def plan_to(self, episode, target_y):
    """Take the plate off and lay it down centred at the rack's y = `target_y` (the stand's, for the expert), on
    the stand's top height."""
    s = episode.task
    up = jnp.array([0.0, 0.0, 1.0])
    grasp = s.plate + (PLATE_RADIUS - GRIP_BELOW_TOP) * up
    # Fingers close across the plate (along the rack's y); turning the hand -90 degrees about the rack's x
    # points it along the rack's -y, level, with the fingers closing vertically: the plate lies flat,
    # its centre PLATE_RADIUS - GRIP_BELOW_TOP beyond the TCP.
    grip_quat = transforms.quat_mul(transforms.yaw_quat(s.yaw), jnp.asarray(TOP_DOWN))
    rack_x = transforms.quat_rotate(transforms.yaw_quat(s.yaw), jnp.array([1.0, 0.0, 0.0]))
    level_quat = transforms.quat_mul(transforms.quat_from_axis_angle(rack_x, -jnp.pi / 2), grip_quat)
    reach = PLATE_RADIUS - GRIP_BELOW_TOP
    over = self.to_world(episode, jnp.array([0.0, target_y + reach, 2 * STAND_HALF + PLATE_HALF_THICK]))
    return pad_plan([action(grasp + PREGRASP * up, 1.0, quat=grip_quat), action(grasp, 0.0, quat=grip_quat),
                     action(grasp + LIFT * up, 0.0, quat=grip_quat),
                     action(over + CARRY_ABOVE * up, 0.0, quat=level_quat),
                     action(over + RELEASE_ABOVE * up, 1.0, quat=level_quat)], self.max_steps)
