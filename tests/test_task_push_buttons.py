import jax.numpy as jnp

from task_harness import task_env, task_tests


def wrong_plan(env, state):
  """Press the second button first."""
  episode = state.info["episode"]
  s = episode.task
  return env.task.expert(episode.replace(task=s.replace(positions=s.positions[jnp.array([1, 0, 2])])))


test_expert, test_wrong_behaviour, test_instructions = task_tests("push_buttons", wrong_plan)


def test_variations_encode_order_and_count():
  task = task_env("push_buttons").task
  assert task.variation_count == 200
  lengths = [len(task.colour_names(v)) for v in range(200)]
  assert lengths[:18] == [1] * 18 and lengths[18:22] == [2, 3, 2, 3]
  assert task.instructions(19)[0].count("then push") == 2
  assert len({tuple(task.colour_names(v)) for v in range(200)}) == 200
