import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.tasks.suite import take_plate_off_colored_dish_rack as rack
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_colour(env, state):
  """Reach for the plate in the next slot along (the purple one wraps to black), which is empty."""
  episode = state.info["episode"]
  s = episode.task
  other = (episode.variation + 1) % 3
  shift = jnp.asarray(rack.SLOT_Y)[other] - jnp.asarray(rack.SLOT_Y)[episode.variation]
  plate = s.plate + transforms.quat_rotate(transforms.yaw_quat(s.yaw), jnp.array([0.0, 1.0, 0.0])) * shift
  return env.task.expert(episode.replace(task=s.replace(plate=plate)))


def onto_the_table(env, state):
  """Take the plate off but lay it down 15 cm short of the stand, where it drops onto the table."""
  return env.task.plan_to(state.info["episode"], rack.STAND_Y + 0.15)


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_plate_off_colored_dish_rack", wrong_colour,
                                                                  onto_the_table)


@plan_for("take_plate_off_colored_dish_rack")
def plate_kept_in_hand(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[:, 4:, 7] = 0.0
  return actions


@rollout_test("take_plate_off_colored_dish_rack")
def test_plate_held_flat_over_the_stand_is_not_enough():
  """Without the final release the plate is held flat just over the stand, and the task is not done."""
  env, start, final = outcome("take_plate_off_colored_dish_rack", plate_kept_in_hand)
  assert not np.any(np.asarray(final.info["success"]))
  plate = env.scene.body_id("plate")
  assert np.all(np.asarray(final.info["gripper"].attached) == 0)
  # The turned hand laid the plate flat: its face normal (body y) points up or down.
  w, x, y, z = np.asarray(final.data.xquat[:, plate]).T
  normal_z = 2 * (y * z + w * x)
  assert np.all(np.abs(normal_z) > 0.98)
  above_stand = np.asarray(final.data.xpos[:, plate, 2]) - (rack.TABLE_Z + 2 * rack.STAND_HALF)
  np.testing.assert_allclose(above_stand, rack.PLATE_HALF_THICK + rack.RELEASE_ABOVE, atol=0.01)
