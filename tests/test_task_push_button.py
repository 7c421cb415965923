import jax.numpy as jnp

from task_harness import task_tests


def wrong_plan(env, state):
  """Hover over the button without pressing it."""
  episode = state.info["episode"]
  s = episode.task
  return env.task.expert(episode.replace(task=s.replace(position=s.position + jnp.array([0, 0, 0.083]))))


test_expert, test_wrong_behaviour, test_instructions = task_tests("push_button", wrong_plan)
