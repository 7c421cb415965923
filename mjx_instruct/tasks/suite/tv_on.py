"""tv_on: point the remote at the television and press its power button (RLBench `tv_on`).

A television (visual only, 62 x 12 x 40 cm) stands beyond the workspace, facing the robot, and a
free remote (21.6 x 5.1 x 1.9 cm, 0.2 kg) lies on the table at a random spot 10-22 cm to one side
of the line to the TV, with a yaw within +-90 degrees of pointing at it. The remote carries three
spring buttons along its top, 4 cm apart: power (red, nearest its front end), "+" and "-".
One variation. Success: the power button is pressed more than 3 mm and the remote points at the
TV from its spot on the table: its front and back end markers each lie in a 5 cm wide strip on the
line to the TV (the front one in the 20 cm nearer the TV, the back one in the 20 cm behind), at
most 4 cm above the table. `change_channel` shares the scene and presses "+" or "-" instead.

The expert grasps the remote behind its buttons, carries it to the spot on the line pointing at
the TV, sets it down, and presses the button with the closed gripper.
Differences from RLBench: the buttons are small boxes on slide joints that touch only the gripper
(an extra contact filter), so they add few pairs; the remote is spawned beside the line to the TV
(RLBench: anywhere on a 33 x 46 cm plane) so that it never starts in the pointing pose.
"""

import abc

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register

TV_POS = (0.62, 0.0)
POINT_AT = (0.2, 0.0)                  # the remote's centre when it points at the TV (along +x)
SPAWN_X, SPAWN_SIDE = (0.08, 0.32), (0.1, 0.22)
MAX_YAW = jnp.pi / 2
REMOTE_HALF = (0.108, 0.0255, 0.0095)
BUTTONS = ("power", "plus", "minus")
BUTTON_ALONG = (0.06, 0.02, -0.02)     # along the remote from its centre; +x is its front
BUTTON_HALF, BUTTON_PROUD, BUTTON_TRAVEL = 0.008, 0.006, 0.007
PRESS_DEPTH = 0.003                    # RLBench counts a press past 3 mm
PRESS_INTO = 0.005                     # the expert pushes the plate this far
GRASP_ALONG, GRASP_UP = -0.07, 0.004     # behind the buttons; pads clear the table
END_MARKER = 0.1
STRIP_HALF_WIDTH, STRIP_LENGTH, MAX_END_HEIGHT = 0.025, 0.2, 0.04
RELEASE_ABOVE = 0.003
_BUTTON_CONTACT = f'contype="0" conaffinity="{CONTYPE["gripper"]}"'  # pressed by the gripper, nothing else


def _button_xml(name: str, along: float) -> str:
  vis, h = collision_attrs("visual"), BUTTON_HALF
  rest = REMOTE_HALF[2] + BUTTON_PROUD - h / 2
  marks = {
      "power": f'<geom type="cylinder" size="{h * 0.9} 0.0015" pos="0 0 {h / 2}" rgba="0.85 0.1 0.1 1" {vis}/>',
      "plus": (f'<geom type="box" size="{h * 0.7} 0.0015 0.0015" pos="0 0 {h / 2}" rgba="0.95 0.95 0.95 1" {vis}/>'
               f'<geom type="box" size="0.0015 {h * 0.7} 0.0015" pos="0 0 {h / 2}" rgba="0.95 0.95 0.95 1" {vis}/>'),
      "minus": f'<geom type="box" size="0.0015 {h * 0.7} 0.0015" pos="0 0 {h / 2}" rgba="0.95 0.95 0.95 1" {vis}/>',
  }
  return (f'<body name="remote_{name}" pos="{along} 0 {rest}">'
          f'<joint name="remote_{name}" type="slide" axis="0 0 1" range="-{BUTTON_TRAVEL} 0.002" stiffness="200" '
          f'damping="2"/>'
          f'<geom name="remote_{name}" type="box" size="{h} {h} {h / 2}" mass="0.005" rgba="0.3 0.3 0.33 1" '
          f'{_BUTTON_CONTACT}/>{marks[name]}</body>')


def remote_xml() -> str:
  hx, hy, hz = REMOTE_HALF
  return (f'<body name="remote" pos="{POINT_AT[0]} {POINT_AT[1]} {TABLE_Z + hz}"><freejoint name="remote"/>'
          f'<geom name="remote" type="box" size="{hx} {hy} {hz}" mass="0.2" rgba="0.1 0.1 0.12 1" '
          f'friction="1 0.01 0.001" {collision_attrs("object")}/>'
          + "".join(_button_xml(n, a) for n, a in zip(BUTTONS, BUTTON_ALONG)) +
          f'<site name="remote_grasp" pos="{GRASP_ALONG} 0 0" size="0.005" rgba="0 0 0 0" group="4"/>'
          f'<site name="remote_front" pos="{END_MARKER} 0 0" size="0.005" rgba="0 0 0 0" group="4"/>'
          f'<site name="remote_back" pos="{-END_MARKER} 0 0" size="0.005" rgba="0 0 0 0" group="4"/>'
          f'</body>')


def tv_xml() -> str:
  vis = collision_attrs("visual")
  return (f'<body name="tv" pos="{TV_POS[0]} {TV_POS[1]} {TABLE_Z}">'
          f'<geom type="box" size="0.06 0.12 0.01" pos="0 0 0.01" rgba="0.15 0.15 0.15 1" {vis}/>'
          f'<geom type="box" size="0.02 0.03 0.06" pos="0 0 0.06" rgba="0.15 0.15 0.15 1" {vis}/>'
          f'<geom type="box" size="0.06 0.31 0.2" pos="0 0 0.32" rgba="0.1 0.1 0.1 1" {vis}/>'
          f'<geom name="tv_screen" type="box" size="0.002 0.29 0.18" pos="-0.061 0 0.32" rgba="0.05 0.07 0.12 1" '
          f'{vis}/></body>')


@struct.dataclass
class RemoteState:
  remote: jax.Array   # (3,) remote centre at reset
  yaw: jax.Array      # () remote yaw at reset; 0 points it at the TV
  button: jax.Array   # () int32 index into BUTTONS of the button to press


class RemoteTask(Task):
  """The TV-and-remote scene; a subclass picks the button per variation (`button_of`)."""
  max_steps = 6

  @abc.abstractmethod
  def button_of(self, variation: jax.Array) -> jax.Array:
    """() int32 index into BUTTONS of the button that `variation` (traced) asks for."""

  def objects(self):
    return SceneObjects(worldbody=tv_xml() + remote_xml(), graspables=(Graspable("remote", "remote_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("remote")
    self._buttons = jnp.array([scene.joint_qpos(f"remote_{b}") for b in BUTTONS])
    self._front, self._back = scene.site_id("remote_front"), scene.site_id("remote_back")

  def sample(self, rng, variation, init):
    rng_x, rng_side, rng_sign, rng_yaw = jax.random.split(rng, 4)
    x = jax.random.uniform(rng_x, (), minval=SPAWN_X[0], maxval=SPAWN_X[1])
    side = jax.random.uniform(rng_side, (), minval=SPAWN_SIDE[0], maxval=SPAWN_SIDE[1])
    y = POINT_AT[1] + jnp.where(jax.random.bernoulli(rng_sign), side, -side)
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    remote = jnp.array([x, y, TABLE_Z + REMOTE_HALF[2]])
    qpos = set_free_pose(init.qpos, self._qpos, remote, transforms.yaw_quat(yaw))
    return init.replace(qpos=qpos, task=RemoteState(remote=remote, yaw=yaw, button=self.button_of(variation)))

  def evaluate(self, d, episode):
    pressed = d.qpos[self._buttons[episode.task.button]] < -PRESS_DEPTH
    # The line to the TV runs along +x through POINT_AT.
    def in_strip(p, front):
      along = p[0] - POINT_AT[0]
      return ((jnp.abs(p[1] - POINT_AT[1]) <= STRIP_HALF_WIDTH) & (p[2] <= TABLE_Z + MAX_END_HEIGHT)
              & jnp.where(front, (along >= 0) & (along <= STRIP_LENGTH), (along <= 0) & (along >= -STRIP_LENGTH)))
    pointing = in_strip(d.site_xpos[self._front], True) & in_strip(d.site_xpos[self._back], False)
    return pressed & pointing, episode

  def expert(self, episode):
    s = episode.task
    along = lambda offset: jnp.array([jnp.cos(s.yaw), jnp.sin(s.yaw), 0.0]) * offset
    grasp = s.remote + along(GRASP_ALONG) + jnp.array([0.0, 0.0, GRASP_UP])
    seated = jnp.array([POINT_AT[0], POINT_AT[1], TABLE_Z + REMOTE_HALF[2]])
    place = seated + jnp.array([GRASP_ALONG, 0.0, GRASP_UP + RELEASE_ABOVE])
    # The closed fingertips push the plate PRESS_INTO down from its rest, on top of the remote.
    button = seated + jnp.array([jnp.asarray(BUTTON_ALONG)[s.button], 0.0,
                                 REMOTE_HALF[2] + BUTTON_PROUD - PRESS_INTO + fixtures.FINGERTIP_BEYOND_TCP])
    up = jnp.array([0.0, 0.0, 0.06])
    return pad_plan([action(grasp + up, 1.0, s.yaw), action(grasp, 0.0, s.yaw), action(place + 2 * up, 0.0),
                     action(place, 1.0), action(button + up, 0.0), action(button, 0.0)],
                    self.max_steps)


@register
class TvOn(RemoteTask):
  name = "tv_on"
  variation_count = 1

  def button_of(self, variation):
    return jnp.int32(BUTTONS.index("power"))

  def instructions(self, variation):
    self.check_variation(variation)
    return ("turn on the TV", "point the remote control at the television and turn on the television",
            "pick up the remote and rotate it such that the front of the remote is pointed straight at the television, "
            "then set the remote down and press the power button down in order to switch on the TV",
            "find the power button at the top of the remote, ensure the remote is pointed at the tv, then turn the tv on")
