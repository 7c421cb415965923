import jax.numpy as jnp

from mjx_instruct.tasks.suite import open_drawer
from task_harness import task_tests


def wrong_plan(env, state):
  """Open the next drawer up (the top one wraps to the bottom) and put the block in there."""
  episode = state.info["episode"]
  s = episode.task
  other = (episode.variation + 1) % 3
  heights = jnp.asarray(open_drawer.DRAWER_HEIGHTS)
  handle = s.handle + jnp.array([0.0, 0.0, 1.0]) * (heights[other] - heights[episode.variation])
  return env.task.expert(episode.replace(variation=other, task=s.replace(handle=handle)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("put_item_in_drawer", wrong_plan)
