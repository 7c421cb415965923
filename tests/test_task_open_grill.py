import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Grasp the handle but stop lifting the lid at 40 degrees."""
  return env.task.lift_plan(state.info["episode"], np.radians([20.0, 40.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("open_grill", wrong_plan)
