import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Grasp the right knob but turn it only half as far."""
  return env.task.turn_knob(state.info["episode"], np.radians(47.0))


test_expert, test_wrong_behaviour, test_instructions = task_tests("turn_oven_on", wrong_plan)
