import functools

import numpy as np

from task_harness import outcome, plan_for, rollout_test, task_tests


def turned_by(degrees, env, state):
  """Grasp the crank as the expert does but turn it `degrees` clockwise."""
  return env.task.turn_crank(state.info["episode"], np.radians(degrees))


# Stopping half way (the minute hand shows 12.07 or so), turning the wrong way, turning too far.
test_expert, test_wrong_behaviour, test_instructions = task_tests(
    "change_clock", *(functools.partial(turned_by, degrees) for degrees in (45.0, -90.0, 130.0)))


@plan_for("change_clock")
def grasp_only(env, start):
  return np.array(start.info["expert_actions"])[:, :2]


@rollout_test("change_clock")
def test_approach_keeps_clear_of_the_wrist_singularity_and_grasps_the_crank_centred():
  """After the pre-grasp and the move onto the crank, joint 6 is clear of pi (where the approach swept the hand
  sideways into the crank), the crank is attached and both fingers stopped on it alike."""
  env, _, final = outcome("change_clock", grasp_only)
  ids = env.scene.ids
  assert np.all(np.asarray(final.data.qpos[:, ids.arm_qpos[5]]) < 3.0)
  assert np.all(np.asarray(final.info["gripper"].attached) == 0)
  fingers = np.asarray(final.data.qpos[:, ids.finger_qpos])
  assert np.all(fingers > 0.005) and np.all(np.abs(fingers[:, 0] - fingers[:, 1]) < 0.002)
