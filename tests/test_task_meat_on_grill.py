from task_harness import task_tests


def wrong_plan(env, state):
  """Move the other meat instead."""
  episode = state.info["episode"]
  goal = episode.task.grate_spot
  return env.task.move_plan(episode, 1 - episode.variation, goal)


test_expert, test_wrong_behaviour, test_instructions = task_tests("meat_on_grill", wrong_plan)
