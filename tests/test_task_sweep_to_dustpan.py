import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.tasks.suite import sweep_to_dustpan as sweep
from task_harness import outcome, rollout_test, task_tests


def stop_short_plan(env, state):
  """Stop the sweep 14 cm early: the dirt ends on the table in front of the dustpan."""
  return jnp.stack(sweep.sweep_actions(state.info["episode"].task, sweep_end=sweep.SWEEP_END + 0.14))


def no_grasp_plan(env, state):
  """Make the sweeping motion without closing the hand: the broom stays where it floats."""
  return jnp.stack(sweep.sweep_actions(state.info["episode"].task, grasp=1.0))


test_expert, test_wrong_behaviour, test_instructions = task_tests("sweep_to_dustpan", stop_short_plan, no_grasp_plan)


@rollout_test("sweep_to_dustpan")
def test_dirt_is_pushed_along_the_table_onto_the_pan():
  """Where the expert succeeds, its sweep has carried every dirt cube over 10 cm along the sweep (the task's -y),
  the cubes lie flat on the table, and the hand still holds the broom."""
  env, start, final = outcome("sweep_to_dustpan")
  success = np.asarray(final.info["success"])
  dirt = env.task._dirt_bodies
  s = final.info["episode"].task
  moved = final.data.xpos[:, dirt] - start.data.xpos[:, dirt]
  along = -np.asarray(transforms.quat_rotate(transforms.yaw_quat(-s.yaw)[:, None], moved))[..., 1]
  assert np.all(along[success] > 0.1)
  z = np.asarray(final.data.xpos[:, dirt, 2])[success]
  np.testing.assert_allclose(z, sweep.TABLE_Z + sweep.DIRT_HALF, atol=0.002)
  assert np.all(np.asarray(final.info["gripper"].attached)[success] == 0)
