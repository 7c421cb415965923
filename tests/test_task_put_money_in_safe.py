from task_harness import task_tests


def wrong_plan(env, state):
  """Put the stack on the next shelf up (for the top shelf: the bottom one)."""
  episode = state.info["episode"]
  return env.task.put_plan(episode, (episode.variation + 1) % 3)


test_expert, test_wrong_behaviour, test_instructions = task_tests("put_money_in_safe", wrong_plan)
