"""put_money_in_safe: put the stack of money on the named shelf of the safe (RLBench `put_money_in_safe`,
"put item in safe" in the paper).

The safe of `take_money_out_safe` (three shelves with tops at 4, 19 and 34 cm, door open, facing the
robot with a yaw of +-15 degrees) and one money stack lying on top of the safe, jittered over the
top with a yaw within +-20 degrees of the safe's axis (RLBench: 0-90 degrees; the pitched pinch
grasp needs the stack to point roughly away from the arm). Variations: 3 (bottom, middle, top).
The expert pinches the stack's front end pitched 42 degrees down, lifts it off the safe, withdraws
until it is clear of the safe's front, lowers it in front of the chosen shelf, slides it in and
lets go 1.5 cm above the shelf. While carrying it, the hand points radially away from the arm's
base (the stack turns with it), which keeps every pose in reach. Success: the stack's centre is in a 20 x 20 x 1 cm region on the chosen shelf,
and nothing is grasped.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import Graspable, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import take_money_out_safe as safe_lib

MAX_MONEY_YAW = np.radians(20.0)
REGION_HALF = np.array([0.10, 0.10, 0.005])
TARGET_X = -0.02        # the stack's centre on the shelf, along the safe's depth from its centre
SHELF_DROP = 0.015      # the stack's underside above the shelf when the gripper lets go (it sags a little in the weld)
IN_FRONT = 0.18         # the stack waits this far in front of its shelf spot before sliding in
WITHDRAW = 0.24         # and comes down from over the safe this far in front of it, clear of the safe's front
LIFT = 0.05


@struct.dataclass
class PutState:
  safe: jax.Array        # (3,) safe base centre
  safe_quat: jax.Array   # (4,)
  money: jax.Array       # (3,) stack centre at reset
  money_yaw: jax.Array   # ()
  targets: jax.Array     # (3, 3) the stack's resting centre on each shelf


@register
class PutMoneyInSafe(Task):
  name = "put_money_in_safe"
  variation_count = 3
  max_steps = 8

  def objects(self):
    return SceneObjects(worldbody=safe_lib.safe_xml() + safe_lib.money_xml("money"),
                        graspables=(Graspable("money", "money_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._money_qpos = scene.joint_qpos("money")
    self._money_body = scene.body_id("money")

  def instructions(self, variation):
    p = safe_lib.POSITIONS[self.check_variation(variation)]
    return (f"put the money away in the safe on the {p} shelf", f"leave the money on the {p} shelf on the safe",
            f"place the stack of bank notes on the {p} shelf of the safe")

  def sample(self, rng, variation, init):
    rng_safe, rng_xy, rng_yaw = jax.random.split(rng, 3)
    episode, safe, quat, _, _ = safe_lib.place_safe(self.scene, rng_safe, init)
    dx, dy, dz = safe_lib.SAFE_HALF
    top_xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array([-0.04, -0.07]), maxval=jnp.array([0.02, 0.07]))
    money = safe + transforms.quat_rotate(quat, jnp.append(top_xy, 2 * dz + safe_lib.MONEY_HALF[2]))
    yaw = 2 * jnp.arctan2(quat[3], quat[0]) + jax.random.uniform(rng_yaw, (), minval=-MAX_MONEY_YAW,
                                                                  maxval=MAX_MONEY_YAW)
    qpos = set_free_pose(episode.qpos, self._money_qpos, money, transforms.yaw_quat(yaw))
    targets = jnp.stack([safe + transforms.quat_rotate(quat, jnp.array([TARGET_X, 0.0, h + safe_lib.MONEY_HALF[2]]))
                         for h in safe_lib.SHELF_TOPS])
    return episode.replace(qpos=qpos, task=PutState(safe=safe, safe_quat=quat, money=money, money_yaw=yaw,
                                                    targets=targets))

  def evaluate(self, d, episode):
    s = episode.task
    # The region is centred on the shelf (the target sits 2 cm in front of the region's centre).
    region = s.targets[episode.variation] + transforms.quat_rotate(s.safe_quat, jnp.array([-TARGET_X, 0.0, 0.0]))
    local = transforms.quat_rotate(transforms.quat_conj(s.safe_quat), d.xpos[self._money_body] - region)
    inside = jnp.all(jnp.abs(local) <= jnp.asarray(REGION_HALF) + jnp.array([0.0, 0.0, 0.005]))
    return inside & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    return self.put_plan(episode, episode.variation)

  def put_plan(self, episode, shelf):
    """Pick the stack off the safe and put it on `shelf` (traced index)."""
    s = episode.task
    grasp, along = safe_lib.money_grasp(s.money, s.money_yaw)
    quat = fixtures.pitched_quat(along, safe_lib.PITCH)
    approach = transforms.quat_rotate(quat, jnp.array([0.0, 0.0, 1.0]))
    ahead = safe_lib.MONEY_HALF[0] - safe_lib.GRASP_FROM_FRONT   # stack centre ahead of the grasp point
    target = s.targets[shelf] + jnp.array([0.0, 0.0, SHELF_DROP])
    into = safe_lib.radial_from_base(target)
    inside = target - ahead * into
    carry_quat = fixtures.pitched_quat(into, safe_lib.PITCH)
    lifted = grasp + jnp.array([0.0, 0.0, LIFT])
    front = inside - IN_FRONT * into
    # Withdraw at the lifted height until the stack is clear of the safe's front, then go down to the
    # shelf: a direct path would drag the stack through the safe's top and shelves.
    # The descent goes in two halves: in one macro step the joint-space path of a long drop this near
    # the base sags far below the straight line (into the table, for the bottom shelf).
    withdrawn = (inside - WITHDRAW * into).at[2].set(lifted[2])
    halfway = (withdrawn + front) / 2
    return pad_plan([action(grasp - safe_lib.PREGRASP * approach, 1.0, quat=quat), action(grasp, 0.0, quat=quat),
                     action(lifted, 0.0, quat=quat), action(withdrawn, 0.0, quat=carry_quat),
                     action(halfway, 0.0, quat=carry_quat), action(front, 0.0, quat=carry_quat),
                     action(inside, 1.0, quat=carry_quat)], self.max_steps)
