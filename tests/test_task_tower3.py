import jax.numpy as jnp

from task_harness import task_tests


def wrong_plan(env, state):
  """Stack in the wrong order: the first two blocks swapped (with one listed block, a spare one instead)."""
  return env.task.stack_plan(state.info["episode"], jnp.array([1, 0, 2]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("tower3", wrong_plan)
