"""take_usb_out_of_computer: pull the USB stick out of the computer's port (RLBench `take_usb_out_of_computer`).

A desktop computer (visual, 30 x 18 x 32 cm) stands at the far edge of the workspace, its front
(with a port 8 cm above the table) towards the robot, at a random spot with a yaw in +-30 degrees;
a free USB stick (a 3.5 x 1.5 x 0.8 cm body and a 1.5 cm plug, 10 g) is plugged into the port,
level, its body sticking out. One variation. Success: the stick's tip has left the port region
(4 x 2 x 2 cm around its plugged position) and nothing is grasped.

The expert comes down on the stick's body from 6 cm above, grips it across, pulls it 8 cm straight
out along the port's axis and lets go (the stick drops to the table).
Differences from RLBench (whose scene model is missing; this is a design from the task text): the
port is two plates above and below the plug that touch only the plug (an extra contact bit), so
the socket adds two contact pairs; the computer itself does not collide. Most of the stick's mass
sits in its plug, so it rests level in the port instead of drooping on the plates' softness, and
the plug collides as an 8 mm box (drawn 4.5 mm thick, the port drawn 1 cm tall), so the stick also
lies flat on the table.
`insert_usb_in_computer` shares the computer and the stick.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

FRONT_X, FRONT_Y = 0.3, (-0.15, 0.15)   # the port's spot on the computer's front face
MAX_YAW = jnp.pi / 6
PORT_Z = 0.08                           # port centre above the table
PC_HALF = (0.15, 0.09, 0.16)            # behind the front face (+x in the computer's frame)
PLUG_HALF = (0.0075, 0.006, 0.00225)    # in the port, along +x from the stick's origin (the front face)
PLUG_COLLIDER_HALF_Z = 0.004            # the plug collides as thick as the body, so the stick lies flat
BODY_HALF = (0.0175, 0.0075, 0.004)     # outside, along -x
PLATE_GAP = 0.0002                      # vertical clearance between the plug and each port plate
GRASP_ALONG = -0.022                    # on the body, clear of the front face by the pads' half width
PULL = 0.08
REGION_HALF = (0.02, 0.01, 0.01)        # around the tip's plugged position, in the computer's frame
_PORT_BIT = 16


def computer_xml() -> str:
  """The computer's frame: origin at the port's mouth, +x into the computer, on the table."""
  vis = collision_attrs("visual")
  hx, hy, hz = PC_HALF
  plate_z = PLUG_COLLIDER_HALF_Z + PLATE_GAP + 0.001
  plates = "".join(
      f'<geom type="box" size="0.01 0.008 0.001" pos="0.0075 0 {PORT_Z + sign * plate_z:.5f}" rgba="0 0 0 0" '
      f'group="3" contype="{_PORT_BIT}" conaffinity="0"/>' for sign in (-1, 1))
  return (f'<body name="computer" pos="{FRONT_X} 0 {TABLE_Z}">'
          f'<geom type="box" size="{hx} {hy} {hz}" pos="{hx + 0.001} 0 {hz}" rgba="0.78 0.78 0.8 1" {vis}/>'
          f'<geom type="box" size="0.001 0.01 0.005" pos="0 0 {PORT_Z}" rgba="0.05 0.05 0.05 1" {vis}/>'
          f'<geom type="box" size="0.001 0.07 0.06" pos="0 0 {2 * hz - 0.08}" rgba="0.6 0.6 0.63 1" {vis}/>'
          f'<geom type="cylinder" size="0.012 0.002" pos="0 0 {2 * hz - 0.03}" euler="0 1.5708 0" '
          f'rgba="0.2 0.5 0.9 1" {vis}/>{plates}</body>')


def usb_xml() -> str:
  """The stick's frame: origin where its body meets its plug, +x towards the plug's tip."""
  px, py, pz = PLUG_HALF
  bx, by, bz = BODY_HALF
  return (f'<body name="usb" pos="{FRONT_X} 0 {TABLE_Z + PORT_Z}"><freejoint name="usb"/>'
          f'<geom type="box" size="{px} {py} {pz}" pos="{px} 0 0" mass="0" rgba="0.8 0.8 0.82 1" '
          f'{collision_attrs("visual")}/>'
          f'<geom name="usb_plug" type="box" size="{px} {py} {PLUG_COLLIDER_HALF_Z}" pos="{px} 0 0" mass="0.008" '
          f'rgba="0 0 0 0" group="3" contype="0" conaffinity="{_PORT_BIT | CONTYPE["world"]}"/>'
          f'<geom name="usb_body" type="box" size="{bx} {by} {bz}" pos="{-bx} 0 0" mass="0.002" rgba="0.1 0.3 0.8 1" '
          f'friction="1 0.01 0.001" {collision_attrs("object")}/>'
          f'<site name="usb_grasp" pos="{GRASP_ALONG} 0 0" size="0.004" rgba="0 0 0 0" group="4"/>'
          f'<site name="usb_tip" pos="{2 * px} 0 0" size="0.003" rgba="0 0 0 0" group="4"/></body>')


class UsbScene(Task):
  """The computer and the stick, shared with `insert_usb_in_computer`."""

  def objects(self):
    return SceneObjects(worldbody=computer_xml() + usb_xml(), graspables=(Graspable("usb", "usb_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("usb")
    self._tip = scene.site_id("usb_tip")


@struct.dataclass
class UsbState:
  port: jax.Array   # (3,) the port's mouth (centre)
  yaw: jax.Array    # () the computer's yaw; its port points along -(cos, sin)


@register
class TakeUsbOutOfComputer(UsbScene):
  name = "take_usb_out_of_computer"
  variation_count = 1
  max_steps = 3

  def instructions(self, variation):
    self.check_variation(variation)
    return ("take usb out of computer", "remove the usb stick from its port", "retrieve the usb stick",
            "grasp the usb stick and slide it out of the pc",
            "get a hold of the usb stick and pull it out of the desktop computer")

  def sample(self, rng, variation, init):
    rng_y, rng_yaw = jax.random.split(rng)
    y = jax.random.uniform(rng_y, (), minval=FRONT_Y[0], maxval=FRONT_Y[1])
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    quat = transforms.yaw_quat(yaw)
    front = jnp.array([FRONT_X, y, TABLE_Z])
    episode = place_body(init, self.scene.body_id("computer"), front, quat)
    port = front + jnp.array([0.0, 0.0, PORT_Z])
    qpos = set_free_pose(episode.qpos, self._qpos, port, quat)
    return episode.replace(qpos=qpos, task=UsbState(port=port, yaw=yaw))

  def evaluate(self, d, episode):
    s = episode.task
    offset = transforms.to_yaw_frame(s.port, s.yaw, d.site_xpos[self._tip])
    plugged = jnp.all(jnp.abs(offset - jnp.array([2 * PLUG_HALF[0], 0.0, 0.0])) <= jnp.asarray(REGION_HALF))
    return ~plugged & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    axis = jnp.array([jnp.cos(s.yaw), jnp.sin(s.yaw), 0.0])   # into the computer
    grasp = s.port + GRASP_ALONG * axis
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.06]), 1.0, s.yaw), action(grasp, 0.0, s.yaw),
                     action(grasp - PULL * axis, 1.0, s.yaw)], self.max_steps)
