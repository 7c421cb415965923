"""Shared checks for every task: the scripted expert succeeds, a plausible wrong behaviour fails,
and the instructions are complete. A task's test file supplies only its wrong behaviour:

    from task_harness import task_tests
    def wrong_plan(env, state): ...            # one episode's (max_steps, 8) actions that must fail
    test_expert, test_wrong_behaviour, test_instructions = task_tests("my_task", wrong_plan)

(further wrong plans go after the first: task_tests("my_task", wrong_plan, stop_short_plan)).

Compiling an env costs ~30-60 s on CPU, so each task's functions are built once per process and
shared by its tests (the xdist_group keeps a task's tests on one worker).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct.tasks import env as env_lib

EPISODES = 32


@functools.lru_cache(maxsize=None)
def harness(name):
  """(env, start state of EPISODES envs, jitted run(state, actions) -> final state)."""
  env = env_lib.make(name, render=False)
  batch = env_lib.BatchedEnv(env, EPISODES)

  def run(state, actions):
    def body(state, action_t):
      return jax.vmap(env.step)(state, action_t), None
    return jax.lax.scan(body, state, jnp.swapaxes(actions, 0, 1))[0]

  # Variations spread over the whole range (button counts, drawer positions), not just the first 32.
  start = jax.jit(batch.reset)(jax.random.PRNGKey(7), spread_variations(env.variation_count))
  return env, start, jax.jit(run)


def spread_variations(variation_count):
  return (np.arange(EPISODES) * variation_count) // EPISODES


def yaw_of(quat):
  w, _, _, z = quat
  return 2 * jnp.arctan2(z, w)


def check_expert_succeeds_and_task_starts_unsolved(name):
  env, start, run = harness(name)
  assert not np.any(np.asarray(start.info["success"])), "solved at reset"
  np.testing.assert_array_equal(np.asarray(start.info["episode"].variation), spread_variations(env.variation_count))
  final = run(start, start.info["expert_actions"])
  success = np.asarray(final.info["success"])
  assert success.mean() >= 0.95, f"expert success {success.mean():.2f}; failed episodes {np.flatnonzero(~success)}"
  assert np.all(np.asarray(final.done)[success])
  assert not np.any(np.asarray(final.info["invalid_action"]))


def check_wrong_behaviour_fails(name, wrong_plan):
  env, start, run = harness(name)
  actions = jax.jit(jax.vmap(functools.partial(wrong_plan, env)))(start)
  final = run(start, actions)
  assert np.asarray(final.info["success"]).mean() <= 0.05


def check_instructions_cover_every_variation(name):
  env = harness(name)[0]
  for v in range(env.variation_count):
    texts = env.task.instructions(v)
    assert len(texts) >= 2 and len(set(texts)) == len(texts)
    assert all(t and "{" not in t and "}" not in t for t in texts)
  with pytest.raises(ValueError, match="variations 0"):
    env.task.instructions(env.variation_count)


def task_tests(name, wrong_plan, *more_wrong_plans):
  """The three standard tests of task `name`, grouped on one xdist worker; test_wrong_behaviour checks
  `wrong_plan` and each of `more_wrong_plans` (same signature) as its own case."""
  group = pytest.mark.xdist_group(name)
  plans = (wrong_plan,) + more_wrong_plans

  @group
  def test_expert():
    check_expert_succeeds_and_task_starts_unsolved(name)

  @group
  @pytest.mark.parametrize("plan", plans, ids=[f"plan{k}" for k in range(len(plans))])
  def test_wrong_behaviour(plan):
    check_wrong_behaviour_fails(name, plan)

  @group
  def test_instructions():
    check_instructions_cover_every_variation(name)

  return test_expert, test_wrong_behaviour, test_instructions
