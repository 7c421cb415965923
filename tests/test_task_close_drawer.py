import jax.numpy as jnp

from mjx_instruct.tasks.suite import open_drawer
from task_harness import task_tests


def wrong_plan(env, state):
  """Push the next drawer up (the top one: the bottom) instead of the open one."""
  episode = state.info["episode"]
  s = episode.task
  heights = jnp.asarray(open_drawer.DRAWER_HEIGHTS)
  lift = heights[(episode.variation + 1) % 3] - heights[episode.variation]
  wrong = s.handle + jnp.array([0.0, 0.0, 1.0]) * lift
  plan = env.task.expert(episode.replace(task=s.replace(handle=wrong)))
  # From 30 cm in front of the chest first: with the top drawer open, the straight path from the
  # start pose down to the bottom one passes through the open drawer and pushes it shut on the way.
  far = plan[0].at[:3].set(wrong + 0.3 * s.pull_dir + jnp.array([0.0, 0.0, 0.08]))
  return jnp.concatenate([far[None], plan[:-1]])


test_expert, test_wrong_behaviour, test_instructions = task_tests("close_drawer", wrong_plan)
