"""pick_up_cup: grasp the cup of the named colour and lift it (RLBench `pick_up_cup`).

Two free cups, the target and a distractor of another random colour, resampled at least 18 cm
apart with random yaw. Variations: the 20 RLBench colours. Success: the target cup has left its
5 x 5 x 2.5 cm start region and is grasped.

A cup is a tapered octagonal ring of eight wall boxes on a square floor (MJX-JAX has no
cylinder-box collisions). The walls collide with the gripper and with other cups' floors, never
with the table, and the scene keeps only the nearest 16 box pairs per substep (broad-phase cull),
so two cups cost few contacts. The gripper can close on any wall: the cup's grasp site sits on
its axis just below the rim, inside the grasp region for every wall (the multimodal part).
Differences from RLBench: the cups are smaller (8.4 cm across the rim, 12 cm tall; RLBench about
9.4 x 14 cm) so a rim grasp keeps the cup's axis inside our grasp region, and they stand farther
apart (RLBench: 10 cm) so the outer finger never touches the other cup.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors, placement
from mjx_instruct.tasks.base import Task, action, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register

SPAWN_LOW, SPAWN_HIGH = (0.04, -0.24), (0.36, 0.24)
CUP_HEIGHT = 0.12
CUP_TOP_RADIUS = 0.042     # outer radius of the rim (octagon apothem)
CUP_BOTTOM_RADIUS = 0.026  # outer radius at the floor
WALL_HALF_THICKNESS = 0.004
FLOOR_HALF_THICKNESS = 0.004
FLOOR_HALF = 0.013           # the floor is a 2.6 cm square
GRIP_BELOW_RIM = 0.025     # TCP height below the rim when gripping a wall
CUP_WALLS = 8
# Most of a cup's mass sits in its floor: a low centre of mass keeps a cup nested in another
# (resting on four floor corners) from slowly tipping over.
WALL_MASS_SHARE = 0.2
CUPS = ("target_cup", "distractor_cup")


def wall_radius(height):
  """Radius of a wall's mid-plane at `height` above the cup's base."""
  taper = (CUP_TOP_RADIUS - CUP_BOTTOM_RADIUS) / CUP_HEIGHT
  return CUP_BOTTOM_RADIUS - WALL_HALF_THICKNESS + taper * height


def cup_xml(name: str, mass: float = 0.1, walls_touch_cups: bool = True) -> str:
  """A free cup whose body frame sits on the axis at the base; geoms `{name}_wall{k}`, `{name}_floor`.

  The walls never touch the table; they touch the gripper, and other cups' floors unless
  `walls_touch_cups` is False (then cups meet floor to floor only, fewer pairs compete in the
  broad-phase cull). The grasp site `{name}_grasp` lies on the axis 1.5 cm below the rim: for a grasp on any wall,
  centred on the wall at GRIP_BELOW_RIM, it is wall_radius() away along the hand's closing axis.
  """
  tilt = np.arctan2(CUP_TOP_RADIUS - CUP_BOTTOM_RADIUS, CUP_HEIGHT)
  r_mid = wall_radius(CUP_HEIGHT / 2)
  # Octagon side at the mid radius, with a little overlap so the corners stay closed.
  half_width = r_mid * np.tan(np.pi / CUP_WALLS) + 0.002
  half_length = 0.5 * CUP_HEIGHT / np.cos(tilt)
  # Like articulated parts, the walls collide with the gripper and free objects (other cups'
  # floors), or, with contype 0, only with what has the gripper's bit in its contype.
  wall_attrs = collision_attrs("articulated") if walls_touch_cups else f'contype="0" conaffinity="{CONTYPE["gripper"]}"'
  walls = ""
  for k in range(CUP_WALLS):
    phi = 2 * np.pi * k / CUP_WALLS
    # Yaw to the wall's outward normal, then tilt its top outwards about the tangent (local y).
    c1, s1, c2, s2 = np.cos(phi / 2), np.sin(phi / 2), np.cos(tilt / 2), np.sin(tilt / 2)
    quat = (c1 * c2, -s1 * s2, c1 * s2, s1 * c2)  # yaw(phi) * rot_y(tilt)
    pos = (r_mid * np.cos(phi), r_mid * np.sin(phi), CUP_HEIGHT / 2)
    walls += (f'<geom name="{name}_wall{k}" type="box" size="{WALL_HALF_THICKNESS} {half_width:.5f} '
              f'{half_length:.5f}" pos="{pos[0]:.5f} {pos[1]:.5f} {pos[2]:.5f}" '
              f'quat="{" ".join(f"{q:.6f}" for q in quat)}" mass="{mass * WALL_MASS_SHARE / CUP_WALLS:.5f}" rgba="1 1 1 1" '
              f'friction="1 0.01 0.001" {wall_attrs}/>')
  return (f'<body name="{name}" pos="0 0 {TABLE_Z}"><freejoint name="{name}"/>'
          f'<geom name="{name}_floor" type="box" size="{FLOOR_HALF} {FLOOR_HALF} {FLOOR_HALF_THICKNESS}" '
          f'pos="0 0 {FLOOR_HALF_THICKNESS}" mass="{mass * (1 - WALL_MASS_SHARE):.4f}" rgba="1 1 1 1" {collision_attrs("object")}/>'
          f'{walls}'
          f'<site name="{name}_grasp" pos="0 0 {CUP_HEIGHT - 0.015}" size="0.005" rgba="0 0 0 0" group="4"/>'
          f'</body>')


# A cup set into another stands on the other's floor, this much higher. The floor is small
# enough that its corners pass the other cup's walls (walls never touch walls), so the walls of
# nested cups overlap by about 7 mm; standing floor on floor, a nested cup is as stable as one on
# the table (resting on its floor's corners against the tapered walls, it tips over).
NEST_STEP = 2 * FLOOR_HALF_THICKNESS


def cup_geom_names(name: str) -> tuple[str, ...]:
  return (f"{name}_floor",) + tuple(f"{name}_wall{k}" for k in range(CUP_WALLS))


def rim_grasp(center, cup_yaw, away_from):
  """(grasp TCP position (3,), hand yaw ()) for a top-down grasp centred on one wall of a cup.

  `center` is the cup's base centre. The hand yaw is folded into [-pi/8, pi/8], which puts the
  closing axis along one of the walls' normals near world y; of the two such walls the one
  farther from the point `away_from` (xy) is taken, so the outer finger stays clear of it.
  """
  step = 2 * np.pi / CUP_WALLS
  yaw = jnp.mod(cup_yaw + jnp.pi / 2 + step / 2, step) - step / 2
  closing = jnp.array([jnp.sin(yaw), -jnp.cos(yaw), 0.0])  # the hand's y axis for a top-down grasp
  height = CUP_HEIGHT - GRIP_BELOW_RIM
  options = center[None] + jnp.array([1.0, -1.0])[:, None] * wall_radius(height) * closing[None]
  far = jnp.argmax(jnp.linalg.norm(options[:, :2] - away_from[None, :2], axis=-1))
  return options[far] + jnp.array([0.0, 0.0, height]), yaw


@struct.dataclass
class CupState:
  cup: jax.Array        # (3,) target cup base centre at reset
  cup_yaw: jax.Array    # ()
  other: jax.Array      # (3,) distractor cup base centre at reset


@register
class PickUpCup(Task):
  name = "pick_up_cup"
  variation_count = len(colors.COLOR_NAMES)
  max_steps = 5

  def objects(self):
    return SceneObjects(worldbody="".join(cup_xml(c) for c in CUPS),
                        graspables=tuple(Graspable(c, f"{c}_grasp") for c in CUPS), max_geom_pairs=16)

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(c) for c in CUPS]
    self._target = scene.body_id(CUPS[0])
    self._geoms = [jnp.array([scene.geom_id(g) for g in cup_geom_names(c)]) for c in CUPS]

  def instructions(self, variation):
    c = colors.COLOR_NAMES[self.check_variation(variation)]
    return (f"pick up the {c} cup", f"grasp the {c} cup and lift it", f"lift the {c} cup")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw, rng_col = jax.random.split(rng, 3)
    xy = placement.sample_separated(rng_xy, len(CUPS), SPAWN_LOW, SPAWN_HIGH, 0.18)
    yaw = jax.random.uniform(rng_yaw, (len(CUPS),), minval=-jnp.pi, maxval=jnp.pi)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, jnp.append(xy[k], TABLE_Z), transforms.yaw_quat(yaw[k]))
    other = placement.sample_distinct(rng_col, 1, len(colors.COLOR_NAMES), variation)[0]
    rgb = jnp.asarray(colors.COLOR_RGB)
    rgba = init.geom_rgba.at[self._geoms[0], :3].set(rgb[variation]).at[self._geoms[1], :3].set(rgb[other])
    return init.replace(qpos=qpos, geom_rgba=rgba,
                        task=CupState(cup=jnp.append(xy[0], TABLE_Z), cup_yaw=yaw[0], other=jnp.append(xy[1], TABLE_Z)))

  def evaluate(self, d, episode):
    held = self.attached_body(d) == self._target
    offset = jnp.abs(d.xpos[self._target] - episode.task.cup)
    left_start = jnp.any(offset > jnp.array([0.025, 0.025, 0.0125]))
    return held & left_start, episode

  def expert(self, episode):
    s = episode.task
    grasp, yaw = rim_grasp(s.cup, s.cup_yaw, s.other)
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.06]), 1.0, yaw), action(grasp, 0.0, yaw),
                     action(grasp + jnp.array([0.0, 0.0, 0.26]), 0.0, yaw)], self.max_steps)
