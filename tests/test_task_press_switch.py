from task_harness import task_tests


def wrong_plan(env, state):
  """Flick the switch the other way, against its stop."""
  return env.task.sweep(state.info["episode"], -1)


test_expert, test_wrong_behaviour, test_instructions = task_tests("press_switch", wrong_plan)
