from task_harness import task_tests


def wrong_plan(env, state):
  """Put the next item of the list into the cupboard instead of the named one."""
  episode = state.info["episode"]
  return env.task.expert(episode.replace(variation=(episode.variation + 1) % env.variation_count))


test_expert, test_wrong_behaviour, test_instructions = task_tests("put_groceries_in_cupboard", wrong_plan)
