import jax.numpy as jnp

from mjx_instruct.tasks.suite import open_drawer
from task_harness import task_tests


def wrong_plan(env, state):
  """Push the next drawer up (the top one: the bottom) instead of the open one."""
  episode = state.info["episode"]
  s = episode.task
  heights = jnp.asarray(open_drawer.DRAWER_HEIGHTS)
  lift = heights[(episode.variation + 1) % 3] - heights[episode.variation]
  return env.task.expert(episode.replace(task=s.replace(handle=s.handle + jnp.array([0.0, 0.0, 1.0]) * lift)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("close_drawer", wrong_plan)
