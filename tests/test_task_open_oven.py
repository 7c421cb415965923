import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Grasp the handle but let go with the door only 15 degrees open (the stiff hinge holds it there)."""
  return env.task.pull_down(state.info["episode"], np.radians([8.0, 15.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("open_oven", wrong_plan)
