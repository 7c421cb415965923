import jax
import numpy as np

from mjx_instruct.tasks.suite import screw_nail
from task_harness import outcome, plan_for, rollout_test, task_tests


def turned_halfway(env, state):
  """Put the blade in the slot but stop the turn halfway."""
  return env.task.plan(state.info["episode"].task, screw_nail.TURN / 2, screw_nail.INSERT)


def turned_above_the_slot(env, state):
  """Turn the screwdriver with its blade still above the slot."""
  return env.task.plan(state.info["episode"].task, screw_nail.TURN, -screw_nail.HOVER)


test_expert, test_wrong_behaviour, test_instructions = task_tests("screw_nail", turned_halfway, turned_above_the_slot)


@plan_for("screw_nail")
def turned_in_the_air(env, start):
  return jax.vmap(lambda state: turned_above_the_slot(env, state))(start)


@rollout_test("screw_nail")
def test_only_the_blade_in_the_slot_turns_the_screw():
  env, start, final = outcome("screw_nail")
  screw = env.scene.joint_qpos("screw")
  assert np.all(np.asarray(final.data.qpos[:, screw]) > screw_nail.MIN_TURN)
  env, start, final = outcome("screw_nail", turned_in_the_air)
  assert np.all(np.abs(np.asarray(final.data.qpos[:, screw])) < 0.05)
  assert np.all(np.asarray(final.info["gripper"].attached) == 0)
