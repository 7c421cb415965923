import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks.suite import wipe_desk as wipe
from task_harness import outcome, rollout_test, task_tests


def one_stroke_plan(env, state):
  """Stop after the first stroke: the specks in the second lane stay on the desk."""
  return jnp.stack(wipe.wipe_actions(state.info["episode"].task, strokes=1))


def no_grasp_plan(env, state):
  """Make the wiping motion without closing the hand: the sponge stays where it lies."""
  return jnp.stack(wipe.wipe_actions(state.info["episode"].task, grasp=1.0))


test_expert, test_wrong_behaviour, test_instructions = task_tests("wipe_desk", one_stroke_plan, no_grasp_plan)


@rollout_test("wipe_desk")
def test_wiped_specks_are_latched_and_hidden():
  """After the expert every speck is latched as wiped and sunk into the table; at reset all lie on it."""
  env, start, final = outcome("wipe_desk")
  specks = env.task._specks
  assert not np.any(np.asarray(start.info["episode"].task.wiped))
  np.testing.assert_allclose(np.asarray(start.info["episode"].body_pos[:, specks, 2]), TABLE_Z + wipe.SPECK_HALF[2],
                             atol=1e-6)
  success = np.asarray(final.info["success"])
  assert np.all(np.asarray(final.info["episode"].task.wiped)[success])
  np.testing.assert_allclose(np.asarray(final.info["episode"].body_pos[:, specks, 2])[success], wipe.HIDDEN_Z,
                             atol=1e-6)
