from task_harness import task_tests


def wrong_plan(env, state):
  """Stack one block fewer than the instruction asks for (the plan's later rows grasp air)."""
  episode = state.info["episode"]
  s = episode.task
  return env.task.expert(episode.replace(task=s.replace(count=s.count - 1)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("stack_blocks", wrong_plan)
