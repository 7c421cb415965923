"""place_hanger_on_rack: lift the coat hanger off its holder and hang it on the rack (RLBench `place_hanger_on_rack`).

A static clothes rack with a 1.1 m top rail (1.3 cm across) along y at h 53 cm, 50 cm ahead of
the robot's base; a holder (a post with a short 1.3 cm bar at h 16 cm) at a random spot in front
of it; a free coat hanger (50 cm wide, 17 cm tall, 0.15 kg: a wire triangle under a U-shaped
hook with a knob on top) hangs on the holder's bar, its plane across the bar. One variation.
Success: the hanger's hook point (the middle of the hook's ceiling) is in the 1.25 m line region
along the rail's top (2 x 2 cm across), and nothing is grasped.

The expert comes down on the hook's knob, fingers closing along the rail's direction, lifts the
hanger until its hook is 3 cm above the rail, carries it straight over the rail (at the holder's
y), lowers the hook to 3 mm above the rail and lets go: the hook drops onto the rail and the
hanger hangs from it.
Differences from RLBench: the grasp is top-down (RLBench tilts the gripper 45 degrees) and the
hook comes down straight onto the rail (RLBench: a 6-point arc); the holder is a post with a bar
(RLBench: a 10 x 43 x 10 cm box plus a bar) resampled on a 12 x 40 cm patch. Only the hook's
ceiling touches the rail and the holder's bar (an extra contact bit; both collide as boxes, so
the hanger hangs level without rocking) and the hanger's centre of mass is set under it; the knob
touches the gripper and the table, the bottom wire the table only; the rest is drawn only, so the
wire passes through the rail on its way down. The hanger, its hook and the rack are built here
once; `move_hanger` imports them.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import TASK_PAIR, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

BAR_RADIUS = 0.0065                 # the rack's rail and the holder's bar, 1.3 cm across
RAIL_Z = 0.53
RAIL_TOP = RAIL_Z + BAR_RADIUS
# The hanger's body frame: origin at the middle of the hook ceiling's underside (where it rests
# on a rail), x across the rail in the hanger's plane, y along the rail, z up.
HOOK_HALF = (0.015, 0.004, 0.003)   # the hook's ceiling
HOOK_LEG_X, HOOK_LEG_HALF = 0.012, (0.003, 0.004, 0.012)
KNOB_HALF = (0.006, 0.005, 0.015)   # the grasped knob on the hook's top
KNOB_Z = 2 * HOOK_HALF[2] + KNOB_HALF[2]   # knob centre: the TCP when grasped
NECK_Z, SHOULDER_HALF, BOTTOM_Z, WIRE_RADIUS = -0.05, 0.25, -0.13, 0.005
HANGER_MASS = 0.15
CLEARANCE = 0.03                    # the hook this far above the rail before lowering
ABOVE_RAIL = 0.003                  # and let go this far above it
APPROACH = 0.04                     # above the knob before closing on it
REGION_HALF = (0.01, 0.625, 0.01)   # (across, along, up) the rail line region, centred on the rail's top

RACK_X, RAIL_HALF_LENGTH = 0.2, 0.55
HOLDER_BAR_Z, HOLDER_BAR_HALF = 0.16, 0.05
HOLDER_LOW, HOLDER_HIGH = (0.0, -0.2), (0.12, 0.2)


def bar_geoms(half_length: float, z: float, rgba: str) -> str:
  """A horizontal bar along the body's y at height z: a drawn capsule and a box collider for the hook."""
  return (f'<geom type="capsule" size="{BAR_RADIUS} {half_length}" pos="0 0 {z}" euler="1.5708 0 0" '
          f'rgba="{rgba}" {collision_attrs("visual")}/>'
          f'<geom type="box" size="{BAR_RADIUS} {half_length} {BAR_RADIUS}" pos="0 0 {z}" rgba="0 0 0 0" '
          f'group="3" contype="{TASK_PAIR}" conaffinity="0"/>')


def rack_xml(name: str, x: float, y: float, yaw: float, half_length: float = RAIL_HALF_LENGTH) -> str:
  """A static clothes rack at (x, y) on the table, its rail (2 * half_length long) along the body's y turned by
  `yaw`."""
  vis, metal = collision_attrs("visual"), "0.3 0.3 0.33 1"
  legs = "".join(
      f'<geom type="capsule" size="0.012 {RAIL_Z / 2}" pos="0 {sign * half_length} {RAIL_Z / 2}" rgba="{metal}" '
      f'{vis}/><geom type="box" size="0.12 0.015 0.008" pos="0 {sign * half_length} 0.008" rgba="{metal}" {vis}/>'
      for sign in (-1, 1))
  return (f'<body name="{name}" pos="{x} {y} {TABLE_Z}" euler="0 0 {yaw}">{legs}'
          f'{bar_geoms(half_length, RAIL_Z, "0.7 0.7 0.72 1")}</body>')


def hanger_xml() -> str:
  """The free coat hanger (body and joint `hanger`), in its body frame described above."""
  vis, wood, steel = collision_attrs("visual"), "0.55 0.35 0.18 1", "0.75 0.75 0.78 1"
  hx, hy, hz = HOOK_HALF
  lx, ly, lz = HOOK_LEG_HALF
  kx, ky, kz = KNOB_HALF
  wire = lambda a, b, attrs: (f'<geom type="capsule" size="{WIRE_RADIUS}" fromto="{a[0]} 0 {a[1]} {b[0]} 0 {b[1]}" '
                              f'rgba="{wood}" {attrs}/>')
  return (
      f'<body name="hanger" pos="0 0 {TABLE_Z + 0.3}"><freejoint name="hanger"/>'
      f'<inertial pos="0 0 {(NECK_Z + BOTTOM_Z) / 2}" mass="{HANGER_MASS}" diaginertia="0.0003 0.003 0.003"/>'
      f'<geom name="hanger_hook" type="box" size="{hx} {hy} {hz}" pos="0 0 {hz}" rgba="{steel}" '
      f'contype="0" conaffinity="{TASK_PAIR}"/>'
      + "".join(f'<geom type="box" size="{lx} {ly} {lz}" pos="{sign * HOOK_LEG_X} 0 {-lz}" rgba="{steel}" {vis}/>'
                for sign in (-1, 1))
      + f'<geom name="hanger_knob" type="box" size="{kx} {ky} {kz}" pos="0 0 {KNOB_Z}" rgba="{steel}" '
      f'{collision_attrs("object")}/>'
      + wire((-HOOK_LEG_X, -2 * lz), (0, NECK_Z), vis)
      + wire((0, NECK_Z), (-SHOULDER_HALF, BOTTOM_Z), vis) + wire((0, NECK_Z), (SHOULDER_HALF, BOTTOM_Z), vis)
      # The bottom wire touches only the table, so a dropped hanger lands there.
      + wire((-SHOULDER_HALF, BOTTOM_Z), (SHOULDER_HALF, BOTTOM_Z), 'contype="0" conaffinity="1"')
      + f'<site name="hanger_hook" size="0.004" rgba="0 0 0 0" group="4"/>'
      f'<site name="hanger_grasp" pos="0 0 {KNOB_Z}" size="0.005" rgba="0 0 0 0" group="4"/>'
      f'</body>')


def on_rail(hook, rail_center, rail_yaw) -> jax.Array:
  """Whether the hook point (3,) is in the line region along the top of the rail whose axis is centred at
  `rail_center` (3,) and turned by `rail_yaw`."""
  rail_top = rail_center + jnp.array([0.0, 0.0, BAR_RADIUS])
  offset = transforms.to_yaw_frame(rail_top, rail_yaw, hook)
  return jnp.all(jnp.abs(offset) <= jnp.asarray(REGION_HALF))


def hang_and_release(contact, target, yaw) -> list:
  """Top-down expert steps: grasp the knob of the hanger resting at `contact` (3,), lift it, carry its hook
  over `target` (3,), the top of a bar, and let go just above it. `yaw` turns the fingers to close along the bars."""
  knob = jnp.array([0.0, 0.0, KNOB_Z])
  up = jnp.array([0.0, 0.0, 1.0])
  high = jnp.maximum(contact[2], target[2]) + CLEARANCE
  grasp = contact + knob
  return [action(grasp + APPROACH * up, 1.0, yaw), action(grasp, 0.0, yaw),
          action(grasp.at[2].set(high + KNOB_Z), 0.0, yaw), action(target.at[2].set(high) + knob, 0.0, yaw),
          action(target + ABOVE_RAIL * up + knob, 1.0, yaw)]


class HangerTask(Task):
  """The coat hanger's parts shared with `move_hanger`: ids, and placing it hanging from a bar."""

  def graspables(self):
    return (Graspable("hanger", "hanger_grasp"),)

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("hanger")
    self._hook = scene.site_id("hanger_hook")

  def hang(self, qpos, contact, yaw):
    """qpos with the hanger hanging from the top of a bar at `contact` (3,), its plane across the bar's `yaw`."""
    return set_free_pose(qpos, self._qpos, contact, transforms.yaw_quat(yaw))

  def hook_point(self, d):
    return d.site_xpos[self._hook]


def _holder_xml() -> str:
  """The static holder (body `hanger_holder`, placed per episode): a foot and a post holding a short bar along y,
  the hanger hanging from the bar's middle over the body origin."""
  vis, wood = collision_attrs("visual"), "0.25 0.18 0.12 1"
  post_y = -HOLDER_BAR_HALF - 0.01
  return (f'<body name="hanger_holder" pos="0 0 {TABLE_Z}">'
          f'<geom type="box" size="0.05 0.05 0.01" pos="0 {post_y} 0.01" rgba="{wood}" {vis}/>'
          f'<geom type="capsule" size="0.01 {HOLDER_BAR_Z / 2}" pos="0 {post_y} {HOLDER_BAR_Z / 2}" rgba="{wood}" '
          f'{vis}/>{bar_geoms(HOLDER_BAR_HALF, HOLDER_BAR_Z, wood)}</body>')


@struct.dataclass
class PlaceHangerState:
  contact: jax.Array   # (3,) top of the holder's bar where the hook rests at reset


@register
class PlaceHangerOnRack(HangerTask):
  name = "place_hanger_on_rack"
  variation_count = 1
  max_steps = 6

  def objects(self):
    return SceneObjects(worldbody=rack_xml("rack", RACK_X, 0.0, 0.0) + _holder_xml() + hanger_xml(),
                        graspables=self.graspables())

  def instructions(self, variation):
    self.check_variation(variation)
    # RLBench's first two strings run together where its list lacks a comma, kept as they are.
    return ("pick up the hanger and place in on the rackput the hanger on the rack", "hang the hanger up",
            "grasp the hanger and hang it up")

  def sample(self, rng, variation, init):
    xy = jax.random.uniform(rng, (2,), minval=jnp.array(HOLDER_LOW), maxval=jnp.array(HOLDER_HIGH))
    episode = place_body(init, self.scene.body_id("hanger_holder"), jnp.append(xy, TABLE_Z))
    contact = jnp.append(xy, TABLE_Z + HOLDER_BAR_Z + BAR_RADIUS)
    return episode.replace(qpos=self.hang(episode.qpos, contact, 0.0), task=PlaceHangerState(contact=contact))

  def evaluate(self, d, episode):
    hung = on_rail(self.hook_point(d), jnp.array([RACK_X, 0.0, TABLE_Z + RAIL_Z]), 0.0)
    return hung & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    contact = episode.task.contact
    target = jnp.array([RACK_X, contact[1], TABLE_Z + RAIL_TOP])
    return pad_plan(hang_and_release(contact, target, 0.0), self.max_steps)
