"""open_microwave: pull the microwave door open (RLBench `open_microwave`).

A static microwave (42 x 28 x 26 cm shell, drawn only; RLBench's is 57 x 28 x 31 cm) facing the
robot with a random spot and a yaw of +-15 degrees (RLBench: +-22.5). Its door (31 x 1.4 x 25 cm,
1.8 kg) hangs on a vertical hinge at the shell's left front edge (as the robot sees it), range 0-90
degrees, and carries a vertical handle bar (1.6 x 1.6 x 16 cm) 5 cm off its face near the free
edge. Variations: 1. The expert approaches the handle pitched 45 degrees down, fingers closing
across the bar; closing attaches the door (weld), and three macro steps carry the hand around the
hinge to 88 degrees (RLBench: a 10-point arc to about 90). Success: the door turned more than 80
degrees (RLBench's test).
The shell is scaled down (door 31 cm wide, RLBench 46 cm) and spawned 0.44-0.49 m out: a wider door
swings its handle into the arm's base.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures, hinged
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body
from mjx_instruct.tasks.registry import register

SHELL_HALF = np.array([0.14, 0.21, 0.13])   # depth (x, into the microwave), width (y), height (z)
DOOR_HALF = np.array([0.007, 0.155, 0.125])
DOOR_PIVOT = np.array([-SHELL_HALF[0] - DOOR_HALF[0], SHELL_HALF[1], 0.0])  # left front edge, at the table
DOOR_AXIS = np.array([0.0, 0.0, -1.0])      # positive angles swing the free edge towards the robot
OPEN_RANGE = np.radians(90.0)
HANDLE_STANDOFF = 0.05
HANDLE_HALF = np.array([0.008, 0.008, 0.06])
# Handle centre in the door body's frame (origin on the hinge line, at the table), and the grasp point
# near its top: the hand comes down on the bar from above, fingers straddling it.
HANDLE = np.array([-DOOR_HALF[0] - HANDLE_STANDOFF, -2 * DOOR_HALF[1] + 0.03, 0.17])
GRASP = HANDLE + np.array([0.0, 0.0, 0.04])
SPAWN_LOW, SPAWN_HIGH = (0.44, -0.06), (0.49, 0.06)
MAX_YAW = np.radians(15.0)
PREGRASP = 0.08
OPENED = np.radians(80.0)
ARC = np.radians([30.0, 60.0, 88.0])


def microwave_xml() -> str:
  """The microwave (body `microwave`, origin at its base centre, x into it) and its door (body and hinge
  `microwave_door`, handle geom and site `microwave_door_handle`)."""
  dx, dy, dz = SHELL_HALF
  t = 0.01
  white, dark = "0.9 0.9 0.88 1", "0.12 0.12 0.14 1"
  shell = "".join(hinged.box_geom(h, p, white) for h, p in [
      ((dx, dy, t), (0, 0, 2 * dz - t)), ((dx, dy, t), (0, 0, t)), ((t, dy, dz), (dx - t, 0, dz)),
      ((dx, t, dz), (0, dy - t, dz)), ((dx, t, dz), (0, -dy + t, dz))])
  panel_y = -dy + (2 * dy - 2 * DOOR_HALF[1]) / 2   # control panel right of the door
  shell += hinged.box_geom((0.004, dy - DOOR_HALF[1], dz - t), (-dx + 0.004, panel_y, dz), "0.3 0.3 0.32 1")
  shell += hinged.box_geom((dx - 2 * t, 2 * DOOR_HALF[1] / 2 - t, 0.003), (0, dy - DOOR_HALF[1], 0.06),
                           "0.8 0.8 0.8 1")   # turntable floor, seen through the open door
  door_center = np.array([0.0, -DOOR_HALF[1], dz])
  door = (hinged.box_geom(DOOR_HALF, door_center, white, "articulated", name="microwave_door_panel", mass=1.8)
          + hinged.box_geom((0.002, DOOR_HALF[1] * 0.7, DOOR_HALF[2] * 0.7), door_center - [DOOR_HALF[0], 0.02, 0],
                            dark)
          + hinged.handle_xml("microwave_door", HANDLE, HANDLE_HALF, (-HANDLE_STANDOFF, 0, 0), GRASP))
  door = hinged.hinged_body_xml("microwave_door", DOOR_PIVOT, DOOR_AXIS, (0.0, OPEN_RANGE), door, damping=0.5)
  return f'<body name="microwave" pos="0.45 0 {TABLE_Z}">{shell}{door}</body>'


@struct.dataclass
class MicrowaveState:
  fixture_quat: jax.Array    # (4,) microwave orientation, x into it
  hinge: hinged.HingeFrame   # the door's hinge line, world frame
  handle: jax.Array          # (3,) handle centre with the door shut, world frame


@register
class OpenMicrowave(Task):
  name = "open_microwave"
  variation_count = 1
  max_steps = 5

  def objects(self):
    return SceneObjects(worldbody=microwave_xml(),
                        graspables=(Graspable("microwave_door", "microwave_door_handle"),))

  def setup(self, scene):
    super().setup(scene)
    self._door = scene.joint_qpos("microwave_door")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("open microwave", "open the microwave door", "pull the microwave door open")

  def sample(self, rng, variation, init):
    pos, quat, _ = hinged.facing_pose(rng, SPAWN_LOW, SPAWN_HIGH, MAX_YAW, TABLE_Z)
    frame = hinged.hinge_frame(pos, quat, DOOR_PIVOT, DOOR_AXIS)
    handle = pos + transforms.quat_rotate(quat, jnp.asarray(DOOR_PIVOT + GRASP, jnp.float32))
    episode = place_body(init, self.scene.body_id("microwave"), pos, quat)
    return episode.replace(task=MicrowaveState(fixture_quat=quat, hinge=frame, handle=handle))

  def door_angle(self, d):
    return d.qpos[self._door]

  def evaluate(self, d, episode):
    return self.door_angle(d) > OPENED, episode

  def expert(self, episode):
    return self.pull_plan(episode, ARC)

  def pull_plan(self, episode, arc):
    """Grasp the handle, then carry it round the hinge through the door angles `arc` (rad)."""
    s = episode.task
    rotate = lambda v: transforms.quat_rotate(s.fixture_quat, jnp.asarray(v, jnp.float32))
    # Top-down, fingers closing along the door: turning the door then only yaws the hand, the arm's
    # easiest motion (a pitched grasp sends the wrist through joint limits as the door swings).
    quat = fixtures.hand_quat(jnp.array([0.0, 0.0, -1.0]), rotate([0.0, 1.0, 0.0]))
    steps = [action(s.handle + jnp.array([0.0, 0.0, PREGRASP]), 1.0, quat=quat), action(s.handle, 0.0, quat=quat)]
    return pad_plan(steps + hinged.arc_actions(s.hinge, s.handle, quat, jnp.asarray(arc), 0.0), self.max_steps)
