import numpy as np

from mjx_instruct.tasks.suite import take_toilet_roll_off_stand as roll_task
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Stop short: lift the roll and slide it only 3 cm, so it still hangs on the spindle."""
  plan = env.task.expert(state.info["episode"])
  return plan.at[3:].set(plan[2] + (plan[3] - plan[2]) * (0.03 / roll_task.SLIDE))


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_toilet_roll_off_stand", wrong_plan)


@plan_for("take_toilet_roll_off_stand")
def gripper_kept_open(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[..., 7] = 1.0
  return actions


@rollout_test("take_toilet_roll_off_stand")
def test_roll_hangs_still_on_the_spindle():
  """Going through the motions with the gripper open leaves the roll resting where it was."""
  env, start, final = outcome("take_toilet_roll_off_stand", gripper_kept_open)
  roll = env.scene.body_id("toilet_roll")
  np.testing.assert_allclose(np.asarray(final.data.xpos[:, roll]), np.asarray(start.info["episode"].task.roll),
                             atol=3e-3)
  assert not np.any(np.asarray(final.info["success"]))
