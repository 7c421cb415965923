"""insert_usb_in_computer: plug the USB stick into the computer's port (RLBench `insert_usb_in_computer`).

The computer and stick of `take_usb_out_of_computer`. The computer faces the robot with yaw 0
at a random spot along the workspace's far edge; the stick lies flat on the table in front of it,
its plug pointing within +-90 degrees of the computer. One variation. Success: the plug's tip is
within 4 mm (along the port) and 3 mm (across) of 2 mm short of fully home in the port; no release
is needed.

The expert grips the stick's body from above, carries it level to 5 cm in front of the port with
its plug on the port's axis and pushes it straight in.
Differences from RLBench (whose scene model is missing; this is a design from the task text): the
port is two plates 0.2 mm above and below the plug that touch only the plug; the stick's yaw is
limited so that the wrist need not turn more than 90 degrees.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks.base import action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import take_usb_out_of_computer as usb

STICK_LOW, STICK_HIGH = (0.04, -0.22), (0.2, 0.22)
MAX_STICK_YAW = jnp.pi / 2
GRASP_UP = 0.007            # TCP above the stick's centre, so the finger pads clear the table
PRE_INSERT = 0.05
HOME_SHORT = 0.002          # the expert stops this far before the plug's full depth
REGION_HALF = (0.004, 0.003, 0.003)


@struct.dataclass
class InsertUsbState:
  port: jax.Array      # (3,) the port's mouth (centre); the port points along -x
  stick: jax.Array     # (3,) the stick's origin (body-plug joint) at reset
  stick_yaw: jax.Array  # () its plug points along (cos, sin)


@register
class InsertUsbInComputer(usb.UsbScene):
  name = "insert_usb_in_computer"
  variation_count = 1
  max_steps = 4

  def instructions(self, variation):
    self.check_variation(variation)
    return ("insert usb in computer", "pick up the usb and put it in the computer", "slide the usb into the usb slot",
            "insert the usb stick into the usb port")

  def sample(self, rng, variation, init):
    rng_y, rng_xy, rng_yaw = jax.random.split(rng, 3)
    front = jnp.array([usb.FRONT_X, jax.random.uniform(rng_y, (), minval=usb.FRONT_Y[0], maxval=usb.FRONT_Y[1]),
                       TABLE_Z])
    episode = place_body(init, self.scene.body_id("computer"), front)
    xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array(STICK_LOW), maxval=jnp.array(STICK_HIGH))
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_STICK_YAW, maxval=MAX_STICK_YAW)
    stick = jnp.append(xy, TABLE_Z + usb.BODY_HALF[2])
    qpos = set_free_pose(episode.qpos, self._qpos, stick, transforms.yaw_quat(yaw))
    return episode.replace(qpos=qpos, task=InsertUsbState(port=front + jnp.array([0.0, 0.0, usb.PORT_Z]),
                                                          stick=stick, stick_yaw=yaw))

  def evaluate(self, d, episode):
    home = episode.task.port + jnp.array([2 * usb.PLUG_HALF[0] - HOME_SHORT, 0.0, 0.0])
    return jnp.all(jnp.abs(d.site_xpos[self._tip] - home) <= jnp.asarray(REGION_HALF)), episode

  def expert(self, episode):
    s = episode.task
    up = jnp.array([0.0, 0.0, GRASP_UP])
    axis = jnp.array([jnp.cos(s.stick_yaw), jnp.sin(s.stick_yaw), 0.0])
    grasp = s.stick + usb.GRASP_ALONG * axis + up
    # Home: the stick's origin HOME_SHORT outside the port's mouth, its plug along +x.
    home = s.port + jnp.array([usb.GRASP_ALONG - HOME_SHORT, 0.0, 0.0]) + up
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.06]), 1.0, s.stick_yaw),
                     action(grasp, 0.0, s.stick_yaw), action(home - jnp.array([PRE_INSERT, 0.0, 0.0]), 0.0),
                     action(home, 0.0)], self.max_steps)
