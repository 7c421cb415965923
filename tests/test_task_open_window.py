import numpy as np

from task_harness import task_tests

from mjx_instruct.tasks.suite import open_window


def wrong_plan(env, state):
  """Grasp the lever but push the casement round without turning the handle: the bolt keeps it locked."""
  return env.task.handle_plan(state.info["episode"], 0.0, open_window.ARC)


def stop_short_plan(env, state):
  """Turn the handle but stop pushing with the casement 20 degrees open."""
  return env.task.handle_plan(state.info["episode"], open_window.LEVER_RANGE, np.radians([10.0, 20.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("open_window", wrong_plan, stop_short_plan)
