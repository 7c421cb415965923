import numpy as np

from mjx_instruct.tasks.suite import stack_wine
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Slide the bottle into the slot to the right of the middle one."""
  actions = env.task.expert(state.info["episode"])
  return actions.at[3:, 0].add(0.1)


test_expert, test_wrong_behaviour, test_instructions = task_tests("stack_wine", wrong_plan)


@plan_for("stack_wine")
def slide_stopped_at_5cm(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[:, 4:, 1] -= stack_wine.SLIDE - 0.05
  return actions


@rollout_test("stack_wine")
def test_bottle_left_in_front_of_the_rack_fails():
  """Stopping the slide after 5 cm leaves the bottle lying outside the slot."""
  env, start, final = outcome("stack_wine", slide_stopped_at_5cm)
  assert not np.any(np.asarray(final.info["success"]))
  # The bottle lies roughly along y (it dropped 2 cm to the table): the level grasp turned it over.
  bottle = env.scene.body_id("bottle")
  w, x, y, z = np.asarray(final.data.xquat[:, bottle]).T
  axis_y = 2 * (y * z - w * x)  # world y component of the bottle's axis
  assert np.all(axis_y < -0.9)
