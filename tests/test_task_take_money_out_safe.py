from task_harness import task_tests


def wrong_plan(env, state):
  """Take the stack off the next shelf up (from the top shelf: the bottom one) instead."""
  episode = state.info["episode"]
  s = episode.task
  other = (episode.variation + 1) % 3
  return env.task.take_plan(s.money[other], s.money_yaw[other], s.place)


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_money_out_safe", wrong_plan)
