import numpy as np
import pytest

from mjx_instruct.tasks.suite import take_toilet_roll_off_stand as roll_task
from task_harness import harness, task_tests


def wrong_plan(env, state):
  """Stop short: lift the roll and slide it only 3 cm, so it still hangs on the spindle."""
  plan = env.task.expert(state.info["episode"])
  return plan.at[3:].set(plan[2] + (plan[3] - plan[2]) * (0.03 / roll_task.SLIDE))


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_toilet_roll_off_stand", wrong_plan)


@pytest.mark.xdist_group("take_toilet_roll_off_stand")
def test_roll_hangs_still_on_the_spindle():
  """Going through the motions with the gripper open leaves the roll resting where it was."""
  env, start, run = harness("take_toilet_roll_off_stand")
  actions = np.array(start.info["expert_actions"])
  actions[..., 7] = 1.0
  final = run(start, actions)
  roll = env.scene.body_id("toilet_roll")
  np.testing.assert_allclose(np.asarray(final.data.xpos[:, roll]), np.asarray(start.info["episode"].task.roll),
                             atol=3e-3)
  assert not np.any(np.asarray(final.info["success"]))
