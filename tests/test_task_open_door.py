import numpy as np

from task_harness import task_tests

from mjx_instruct.tasks.suite import open_door


def wrong_plan(env, state):
  """Grasp the lever but push the door round without pressing the lever down: the bolt keeps it locked."""
  return env.task.handle_plan(state.info["episode"], 0.0, open_door.ARC)


def stop_short_plan(env, state):
  """Press the lever down but stop pushing with the door 20 degrees open."""
  return env.task.handle_plan(state.info["episode"], open_door.LEVER_RANGE, np.radians([10.0, 20.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("open_door", wrong_plan, stop_short_plan)
