from task_harness import task_tests


def wrong_plan(env, state):
  """Press down on the lamp's base instead of its button."""
  episode = state.info["episode"]
  s = episode.task
  return env.task.expert(episode.replace(task=s.replace(button=s.lamp)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("lamp_off", wrong_plan)
