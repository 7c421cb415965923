import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Push the door only part of the way, leaving it 20 degrees open."""
  return env.task.push_to(state.info["episode"], np.radians(20.0))


test_expert, test_wrong_behaviour, test_instructions = task_tests("close_microwave", wrong_plan)
