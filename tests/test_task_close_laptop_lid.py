import numpy as np

from task_harness import task_tests
from mjx_instruct.tasks.suite import close_laptop_lid


def wrong_plan(env, state):
  """Come down behind the lid and stop there, one step short of pushing it. (A nudge to 100 degrees
  was the wrong plan before: at the controller's speed it flings the light lid past upright, so it
  shut in 1 to 3 of 8 episodes.)"""
  return env.task.press_plan(state.info["episode"], close_laptop_lid.PUSH_RADIUS, np.radians([]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("close_laptop_lid", wrong_plan)
