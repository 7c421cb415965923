"""put_umbrella_in_umbrella_stand: stand the lying umbrella up in its stand (RLBench `put_umbrella_in_umbrella_stand`).

The stand and the 5 kg umbrella of `take_umbrella_out_of_umbrella_stand`. The umbrella lies on
the table, its handle pointing towards -y (yaw +-20 degrees), at a random spot; the stand stands
9-12 cm past its tip (and up to 5 cm to either side). One variation. Success: the umbrella's tip (2 cm above its lower end) is in
the 8 x 8 x 10 cm region at the bottom of the stand, and nothing is grasped.

The expert grips the handle with the hand pitched 45 degrees down, reaching along the umbrella
towards its tip; lifts it 15 cm; turns the hand 90 degrees about the fingers' closing axis (so the
umbrella hangs tip down and the hand ends pitched 45 degrees the other way) with the tip 3 cm
over the stand's rim; lowers the tip to 1 cm above the stand's floor and lets go.
Differences from RLBench: the umbrella starts on the table (RLBench: about the rim's height, on a
mount) and the grip is pitched rather than level, which keeps every pose inside the arm's
workspace; the umbrella's rest pose on the table (slightly tilted: its hidden foot is wider than
the handle) is computed exactly, so nothing settles at reset.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import take_umbrella_out_of_umbrella_stand as take

TIP_LOW, TIP_HIGH = (0.1, 0.0), (0.3, 0.12)
MAX_YAW = np.pi / 9
STAND_BEYOND_TIP = (0.09, 0.12)   # the stand's centre past the umbrella's tip, along the shaft
STAND_ASIDE = 0.05                # and up to this far to either side of it
FOOT_HALF, FOOT_LENGTH = 0.02, 0.01     # the hidden foot of take's umbrella: 4 x 4 cm, 1 cm along the shaft
HANDLE_END = take.HANDLE_TOP - take.HANDLE_RADIUS  # centre of the handle's end cap along the shaft
GRIP_ALONG = (take.HANDLE_TOP + take.HANDLE_BOTTOM) / 2
# Lying on the table the umbrella tilts by TILT (handle end down) so that the foot's edge and the
# handle's end cap both touch: 2 cm cos a - 1.2 cm = (handle end - foot length) sin a, solved numerically.
_a = 0.0
for _ in range(20):
  _a = np.arcsin((FOOT_HALF * np.cos(_a) - take.HANDLE_RADIUS) / (HANDLE_END - FOOT_LENGTH))
TILT = float(_a)
TIP_HEIGHT = FOOT_HALF * np.cos(TILT) + FOOT_LENGTH * np.sin(TILT)   # the tip (body origin) above the table
OVER_RIM = 0.03
RELEASE_ABOVE_FLOOR = 0.01
LIFT = 0.15


@struct.dataclass
class PutUmbrellaState:
  stand: jax.Array     # (3,) stand centre on the table
  tip: jax.Array       # (3,) umbrella body origin (its lower end) at reset
  heading: jax.Array   # (3,) unit horizontal vector from the tip towards the handle


def lying_frame(heading):
  """(axis, up) of the lying umbrella: its shaft (tip to handle, tilted TILT down) and its body x (3,) each."""
  axis = jnp.cos(TILT) * heading - jnp.sin(TILT) * jnp.array([0.0, 0.0, 1.0])
  up = jnp.sin(TILT) * heading + jnp.cos(TILT) * jnp.array([0.0, 0.0, 1.0])
  return axis, up


@register
class PutUmbrellaInUmbrellaStand(take.UmbrellaScene):
  name = "put_umbrella_in_umbrella_stand"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    # RLBench's two strings, run together where its list lacks commas, kept as they are; then two of ours.
    return ("put umbrella in umbrella standpick up the umbrella and drop it in its stand",
            "use the handle to lift the umbrella and place it in its holderset the umbrella down inside the umbrella "
            "stand", "put the umbrella in the umbrella stand", "stand the umbrella up in its stand")

  def sample(self, rng, variation, init):
    rng_tip, rng_yaw, rng_beyond, rng_aside = jax.random.split(rng, 4)
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    heading = jnp.array([jnp.sin(yaw), -jnp.cos(yaw), 0.0])
    side = jnp.array([jnp.cos(yaw), jnp.sin(yaw), 0.0])
    tip_xy = jax.random.uniform(rng_tip, (2,), minval=jnp.array(TIP_LOW), maxval=jnp.array(TIP_HIGH))
    tip = jnp.append(tip_xy, TABLE_Z + TIP_HEIGHT)
    # Past the tip the stand clears the umbrella's foot and canopy, and the handle stays in reach.
    beyond = jax.random.uniform(rng_beyond, (), minval=STAND_BEYOND_TIP[0], maxval=STAND_BEYOND_TIP[1])
    aside = jax.random.uniform(rng_aside, (), minval=-STAND_ASIDE, maxval=STAND_ASIDE)
    stand = jnp.append(tip_xy - beyond * heading[:2] + aside * side[:2], TABLE_Z)
    axis, up = lying_frame(heading)
    quat = fixtures.hand_quat(axis, jnp.cross(axis, up))   # body z along the shaft, body x up
    episode = place_body(init, self.scene.body_id("stand"), stand)
    qpos = set_free_pose(episode.qpos, self._qpos, tip, quat)
    return episode.replace(qpos=qpos, task=PutUmbrellaState(stand=stand, tip=tip, heading=heading))

  def evaluate(self, d, episode):
    region = episode.task.stand + jnp.array([0.0, 0.0, take.REGION_HALF[2]])
    inside = jnp.all(jnp.abs(d.site_xpos[self._tip] - region) <= jnp.asarray(take.REGION_HALF))
    return inside & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    z = jnp.array([0.0, 0.0, 1.0])
    axis, _ = lying_frame(s.heading)
    closing = jnp.cross(z, s.heading)
    s45 = np.sqrt(0.5)
    grip_quat = fixtures.hand_quat(-s45 * s.heading - s45 * z, closing)
    carry_quat = fixtures.hand_quat(s45 * s.heading - s45 * z, closing)
    grip = s.tip + GRIP_ALONG * axis
    above_rim = s.stand + (take.STAND_HEIGHT + OVER_RIM + GRIP_ALONG) * z
    release = s.stand + (RELEASE_ABOVE_FLOOR + GRIP_ALONG) * z
    approach = grip + 0.06 * s45 * (s.heading + z)
    return pad_plan([action(approach, 1.0, quat=grip_quat), action(grip, 0.0, quat=grip_quat),
                     action(grip + LIFT * z, 0.0, quat=grip_quat), action(above_rim, 0.0, quat=carry_quat),
                     action(release, 1.0, quat=carry_quat)], self.max_steps)
