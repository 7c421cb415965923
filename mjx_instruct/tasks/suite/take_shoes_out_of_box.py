"""take_shoes_out_of_box: open the shoe box and set both shoes down on the table beside it (RLBench
`take_shoes_out_of_box`).

The box of `open_box` (25 x 35 x 15 cm, its lid hinged along the back top edge, shut at reset) at a random spot
(open_box's area, 8 cm nearer the robot) with a yaw of +-15 degrees. Two free shoes (a 16 x 6 x 2 cm sole under
a 9 x 5.6 x 5 cm upper, 0.2 kg) lie inside, along the box's depth, side by side, with a yaw jitter of +-8
degrees. Variations: 1. Success: both shoes lie in the 30 x 20 cm region on the table beside the box's left (+y)
side, and nothing is grasped.

The expert takes 16 macro steps: open_box's lid opening (grasp the lid's side edge, carry it round the hinge to
105 degrees) lets go at the end, so the lid falls back against its 150-degree stop; the hand backs away
sideways, off the lid's edge; then for each shoe: above it, grip its upper top-down across its width, lift it
clear of the box's walls, carry it over the region (the hand turned 90 degrees, so the shoe lies along the box's
side), lower it and let go 1 cm above the table.
Differences from RLBench: RLBench's scene model is not available; this design follows its task definition (a
shoe box with a hinged lid `box_joint`, two shoes, a region outside). The shoes are narrower than RLBench's
(about 25 x 9 x 8 cm) so they fit the gripper's 8 cm opening; the box is open_box's (RLBench's shoe box is about
35 x 20 x 12 cm), its lid hinge is named `box_lid`, and its yaw range is +-15 degrees (RLBench: +-22.5). The
box's floor touches free objects only and its walls are drawn only; a shoe's upper touches only the gripper, so
each shoe adds few contact pairs. The scene keeps the 16 nearest box pairs per substep.
"""

import xml.etree.ElementTree as ET

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.base import action, pad_plan, set_free_pose
from mjx_instruct.tasks.hinged import mjcf_values, site_xml
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_box

SHOES = ("shoe0", "shoe1")
SOLE_HALF = np.array([0.08, 0.03, 0.01])       # the shoe's long side along its x
UPPER_HALF = np.array([0.045, 0.028, 0.025])
UPPER_X = -0.015                               # the upper's centre along the shoe, towards the heel
GRIP_HEIGHT = 2 * SOLE_HALF[2] + 2 * UPPER_HALF[2] - 0.02   # TCP above the sole's underside: 2 cm below the top
FLOOR_TOP = 0.01                               # the box floor's upper face above the table
IN_BOX_Y = (0.07, -0.07)                       # shoe centres across the box (its y), box frame
MAX_SHOE_YAW = np.radians(8.0)
OUT_X = (-0.055, 0.055)                        # where the shoes are set down, box frame, at y = OUT_Y
OUT_Y = 0.27
REGION_X, REGION_Y = (-0.15, 0.15), (0.19, 0.39)
REGION_TOP = 0.05                              # a shoe's underside at most this high above the table
LIFT_ABOVE_WALLS = 0.04
RELEASE_ABOVE = 0.01
BACK_OFF = 0.04                                # sideways, clear of the lid's edge (the pads reach 2 cm in)
_GRIPPER_ONLY = f'contype="0" conaffinity="{CONTYPE["gripper"]}"'


def _shoe_xml(name: str, rgba: str) -> str:
  """A shoe (body `name`, origin under the sole's centre): the sole touches the world and free objects, the
  upper only the gripper; grasp site `{name}_grasp` where the TCP grips the upper."""
  sole = (f'<geom name="{name}_sole" type="box" size="{mjcf_values(SOLE_HALF)}" pos="0 0 {SOLE_HALF[2]}" '
          f'mass="0.1" rgba="0.2 0.15 0.1 1" friction="1 0.01 0.001" {collision_attrs("object")}/>')
  upper = (f'<geom name="{name}_upper" type="box" size="{mjcf_values(UPPER_HALF)}" '
           f'pos="{mjcf_values((UPPER_X, 0, 2 * SOLE_HALF[2] + UPPER_HALF[2]))}" mass="0.1" rgba="{rgba}" '
           f'{_GRIPPER_ONLY}/>')
  return (f'<body name="{name}" pos="0 0 1"><freejoint name="{name}"/>{sole}{upper}'
          + site_xml(f"{name}_grasp", (0.0, 0.0, GRIP_HEIGHT)) + '</body>')


@struct.dataclass
class ShoeState(hinged.HingedState):
  shoes: jax.Array       # (2, 3) shoe origins (under the sole's centre) at reset
  shoe_yaws: jax.Array   # (2,)


@register
class TakeShoesOutOfBox(open_box.Box):
  name = "take_shoes_out_of_box"
  variation_count = 1
  max_steps = 17
  # open_box's spawn area moved 8 cm nearer the robot and 2-4 cm to the right: the hand letting go of the
  # lid and the region beside the box stay in reach.
  SPAWN_LOW, SPAWN_HIGH = (0.06, -0.1), (0.12, -0.04)

  def fixture_xml(self):
    box = ET.fromstring(super().fixture_xml())
    dx, dy, _ = open_box.BOX_HALF
    # An invisible floor for the shoes over the drawn one, touching free objects only.
    ET.SubElement(box, "geom", dict(type="box", size=mjcf_values((dx, dy, FLOOR_TOP / 2)),
                                    pos=mjcf_values((0, 0, FLOOR_TOP / 2)), rgba="0 0 0 0", group="3", contype="0",
                                    conaffinity=str(CONTYPE["object"])))
    return ET.tostring(box, encoding="unicode")

  def objects(self):
    lid = super().objects()
    shoes = "".join(_shoe_xml(s, c) for s, c in zip(SHOES, ("0.75 0.2 0.15 1", "0.15 0.3 0.7 1")))
    return SceneObjects(worldbody=lid.worldbody + shoes,
                        graspables=lid.graspables + tuple(Graspable(s, f"{s}_grasp") for s in SHOES),
                        max_geom_pairs=16)

  def setup(self, scene):
    super().setup(scene)
    self._shoe_qpos = [scene.joint_qpos(s) for s in SHOES]
    self._shoes = jnp.array([scene.body_id(s) for s in SHOES])

  def instructions(self, variation):
    self.check_variation(variation)
    return ("take shoes out of box", "open the shoe box and take the shoes out",
            "put the shoes found inside the box on the table", "set the shoes down on the table",
            "pick up the shoes from the box and put them down",
            "grasp the edge of the box lid to open it, then grasp each shoe, lifting up out of the shoe box and "
            "leaving them down on the table")

  def sample(self, rng, variation, init):
    rng_box, rng_yaw = jax.random.split(rng)
    episode = super().sample(rng_box, variation, init)
    yaws = self.box_yaw(episode) + jax.random.uniform(rng_yaw, (len(SHOES),), minval=-MAX_SHOE_YAW,
                                                      maxval=MAX_SHOE_YAW)
    shoes = jnp.stack([self.to_world(episode, jnp.array([0.0, y, FLOOR_TOP])) for y in IN_BOX_Y])
    qpos = episode.qpos
    for k, adr in enumerate(self._shoe_qpos):
      qpos = set_free_pose(qpos, adr, shoes[k], transforms.yaw_quat(yaws[k]))
    return episode.replace(qpos=qpos, task=ShoeState(**vars(episode.task), shoes=shoes, shoe_yaws=yaws))

  def box_yaw(self, episode):
    q = episode.task.fixture_quat
    return 2 * jnp.arctan2(q[3], q[0])

  def shoes_out(self, d, episode):
    """(2,) bool: which shoes lie in the region beside the box."""
    s = episode.task
    local = transforms.quat_rotate(transforms.quat_conj(s.fixture_quat)[None], d.xpos[self._shoes] - s.fixture_pos)
    return ((local[:, 0] >= REGION_X[0]) & (local[:, 0] <= REGION_X[1]) & (local[:, 1] >= REGION_Y[0])
            & (local[:, 1] <= REGION_Y[1]) & (local[:, 2] <= REGION_TOP))

  def evaluate(self, d, episode):
    return jnp.all(self.shoes_out(d, episode)) & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    return pad_plan(self.lid_steps(episode) + self.shoe_steps(episode, len(SHOES)), self.max_steps)

  def lid_steps(self, episode):
    """Six actions: open_box's lid opening, letting go at its end, then backing away sideways."""
    opening = self.lift_plan(episode, open_box.ARC)[:2 + len(open_box.ARC)]
    opening = opening.at[-1, 7].set(1.0)
    away = opening[-1].at[:3].add(BACK_OFF * self.fixture_dir(episode, [0.0, 1.0, 0.0]))
    return list(opening) + [away]

  def shoe_steps(self, episode, count: int):
    """Five actions per shoe, for the first `count` shoes: take it out and set it down in the region."""
    s = episode.task
    up = jnp.array([0.0, 0.0, 1.0])
    lift_z = TABLE_Z + 2 * open_box.BOX_HALF[2] + LIFT_ABOVE_WALLS + GRIP_HEIGHT
    steps = []
    for k in range(count):
      # Inside, the fingers close across the shoe (hand yaw = the shoe's); outside, the shoe lies along
      # the box's y, so the hand turns by +90 degrees about the grip, which is over the shoe's centre.
      grip = s.shoes[k] + GRIP_HEIGHT * up
      out = self.to_world(episode, jnp.array([OUT_X[k], OUT_Y, 0.0])) + (GRIP_HEIGHT + RELEASE_ABOVE) * up
      yaw, out_yaw = s.shoe_yaws[k], self.box_yaw(episode) + jnp.pi / 2
      steps += [action(grip + 0.06 * up, 1.0, yaw), action(grip, 0.0, yaw), action(grip.at[2].set(lift_z), 0.0, yaw),
                action(out.at[2].set(lift_z), 0.0, out_yaw), action(out, 1.0, out_yaw)]
    return steps
