from task_harness import task_tests


def wrong_plan(env, state):
  """Put the ring onto the next peg, which has another colour."""
  episode = state.info["episode"]
  s = episode.task
  return env.task.expert(episode.replace(task=s.replace(target=(s.target + 1) % 3)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("insert_onto_square_peg", wrong_plan)
