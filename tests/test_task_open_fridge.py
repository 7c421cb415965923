import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Grasp the handle but stop pulling with the door 45 degrees open."""
  return env.task.pull_plan(state.info["episode"], np.radians([25.0, 45.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("open_fridge", wrong_plan)
