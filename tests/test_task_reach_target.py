from task_harness import task_tests


def wrong_plan(env, state):
  """Reach the distractor instead of the target."""
  episode = state.info["episode"]
  wrong = episode.body_pos[env.scene.body_id("distractor0")]
  return env.task.expert(episode.replace(task=episode.task.replace(target=wrong)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("reach_target", wrong_plan)
