"""take_umbrella_out_of_umbrella_stand: lift the umbrella out of its stand (RLBench `take_umbrella_out_of_umbrella_stand`).

A static umbrella stand (a 10.5 cm x 20 cm octagonal tube) at a random spot with a free, 5 kg
folded umbrella standing in it, handle up: a 22 cm canopy, a short shaft and a 5 cm vertical
handle, 30 cm in all. One variation. Success: the umbrella's tip (a point 2 cm above its
lower end) is no longer in the 8 x 8 x 10 cm region at the bottom of the stand.

The expert comes down on the handle from 6 cm above, closes on it (the grasp site sits on the
handle) and lifts it 22 cm.
Differences from RLBench: the umbrella is a capsule canopy on a small hidden foot, so it stands
upright where it is placed; the stand's four inner collision walls (drawn as eight panels)
touch only the canopy, and the foot touches only the table and the stand (extra contact bits),
which keeps the contact pairs few. The stand stays inside the trimmed workspace.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

SPAWN_LOW, SPAWN_HIGH = (0.05, -0.24), (0.35, 0.24)
STAND_RADIUS, STAND_HEIGHT = 0.0525, 0.20
INNER_HALF = 0.045                      # half width of the square collision tube inside
HANDLE_BOTTOM, HANDLE_TOP, HANDLE_RADIUS = 0.25, 0.30, 0.012
GRASP_BELOW_TOP = 0.015                 # TCP below the handle's top when grasping
LIFT = 0.22
REGION_HALF = (0.04, 0.04, 0.05)        # at the bottom of the stand
_STAND_BIT = 16
_STAND_WALL = f'contype="{_STAND_BIT}" conaffinity="0"'


def _stand_xml() -> str:
  vis, colour = collision_attrs("visual"), "0.2 0.25 0.3 1"
  panel_half = STAND_RADIUS * np.tan(np.pi / 8) + 0.002
  panels = "".join(
      f'<geom type="box" size="0.003 {panel_half:.4f} {STAND_HEIGHT / 2}" '
      f'pos="{STAND_RADIUS * np.cos(a):.4f} {STAND_RADIUS * np.sin(a):.4f} {STAND_HEIGHT / 2}" '
      f'euler="0 0 {a:.4f}" rgba="{colour}" {vis}/>'
      for a in np.arange(8) * np.pi / 4)
  walls = "".join(
      f'<geom type="box" size="0.004 {INNER_HALF} {STAND_HEIGHT / 2}" '
      f'pos="{(INNER_HALF + 0.004) * np.cos(a):.4f} {(INNER_HALF + 0.004) * np.sin(a):.4f} {STAND_HEIGHT / 2}" '
      f'euler="0 0 {a:.4f}" rgba="0 0 0 0" group="3" {_STAND_WALL}/>'
      for a in np.arange(4) * np.pi / 2)
  floor = f'<geom type="cylinder" size="{STAND_RADIUS} 0.002" pos="0 0 0.002" rgba="0.1 0.1 0.12 1" {vis}/>'
  return f'<body name="stand" pos="0 0 {TABLE_Z}">{panels}{walls}{floor}</body>'


def _umbrella_xml() -> str:
  """Body frame: origin at the tip, on the stand's floor; +z up the umbrella."""
  vis, cloth = collision_attrs("visual"), "0.6 0.05 0.1 1"
  handle_half = (HANDLE_TOP - HANDLE_BOTTOM) / 2 - HANDLE_RADIUS
  return (
      f'<body name="umbrella" pos="0 0 {TABLE_Z}"><freejoint name="umbrella"/>'
      # A hidden foot under the tip, touching only the table and the stand's walls.
      f'<geom type="box" size="0.02 0.02 0.005" pos="0 0 0.005" mass="0.5" rgba="0 0 0 0" group="3" '
      f'contype="0" conaffinity="{1 | _STAND_BIT}"/>'
      f'<geom name="umbrella_canopy" type="capsule" size="0.02 0.09" pos="0 0 0.12" mass="4.2" rgba="{cloth}" '
      f'contype="0" conaffinity="{_STAND_BIT}"/>'
      f'<geom type="capsule" size="0.006 0.02" pos="0 0 {HANDLE_BOTTOM - 0.02}" rgba="0.15 0.15 0.15 1" mass="0.05" '
      f'{vis}/>'
      f'<geom name="umbrella_handle" type="capsule" size="{HANDLE_RADIUS} {handle_half:.4f}" '
      f'pos="0 0 {(HANDLE_TOP + HANDLE_BOTTOM) / 2}" mass="0.25" rgba="0.25 0.15 0.08 1" {collision_attrs("object")}/>'
      f'<site name="umbrella_tip" pos="0 0 0.02" size="0.005" rgba="0 0 0 0" group="4"/>'
      f'<site name="umbrella_grasp" pos="0 0 {HANDLE_TOP - GRASP_BELOW_TOP}" size="0.005" rgba="0 0 0 0" group="4"/>'
      f'</body>')


@struct.dataclass
class UmbrellaState:
  stand: jax.Array   # (3,) stand centre on the table


class UmbrellaScene(Task):
  """The stand and the umbrella, shared with `put_umbrella_in_umbrella_stand`."""

  def objects(self):
    return SceneObjects(worldbody=_stand_xml() + _umbrella_xml(), graspables=(Graspable("umbrella", "umbrella_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("umbrella")
    self._tip = scene.site_id("umbrella_tip")


@register
class TakeUmbrellaOutOfUmbrellaStand(UmbrellaScene):
  name = "take_umbrella_out_of_umbrella_stand"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    return ("take umbrella out of umbrella stand",
            "grasping the umbrella by its handle, lift it up and out of the stand", "remove the umbrella from the stand",
            "retrieve the umbrella from the stand", "get the umbrella", "lift the umbrella out of the stand")

  def sample(self, rng, variation, init):
    xy = jax.random.uniform(rng, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
    stand = jnp.append(xy, TABLE_Z)
    episode = place_body(init, self.scene.body_id("stand"), stand)
    qpos = set_free_pose(episode.qpos, self._qpos, stand, jnp.array([1.0, 0.0, 0.0, 0.0]))
    return episode.replace(qpos=qpos, task=UmbrellaState(stand=stand))

  def evaluate(self, d, episode):
    region = episode.task.stand + jnp.array([0.0, 0.0, REGION_HALF[2]])
    inside = jnp.all(jnp.abs(d.site_xpos[self._tip] - region) <= jnp.asarray(REGION_HALF))
    return ~inside, episode

  def expert(self, episode):
    grasp = episode.task.stand + jnp.array([0.0, 0.0, HANDLE_TOP - GRASP_BELOW_TOP])
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.06]), 1.0), action(grasp, 0.0),
                     action(grasp + jnp.array([0.0, 0.0, LIFT]), 0.0)], self.max_steps)
