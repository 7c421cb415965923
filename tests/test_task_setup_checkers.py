import jax
import numpy as np

from mjx_instruct.tasks.suite import setup_checkers
from task_harness import outcome, plan_for, rollout_test, task_tests


def stop_one_short(env, state):
  """Restore all but the last checker off the board."""
  s = state.info["episode"].task
  return setup_checkers.plan(s.start, s.home, s.count - 1, env.max_steps)


def one_square_over(env, state):
  """Set every checker down on the (empty, light) square beside its own."""
  s = state.info["episode"].task
  return setup_checkers.plan(s.start, s.home.at[:, 1].add(setup_checkers.SQUARE), s.count, env.max_steps)


test_expert, test_wrong_behaviour, test_instructions = task_tests("setup_checkers", stop_one_short, one_square_over)


@plan_for("setup_checkers")
def restored_but_the_last(env, start):
  return jax.vmap(lambda state: stop_one_short(env, state))(start)


@rollout_test("setup_checkers")
def test_stopping_short_leaves_only_the_last_checker_off_the_board():
  env, start, final = outcome("setup_checkers", restored_but_the_last)
  s = start.info["episode"].task
  count = np.asarray(s.count)
  checkers = np.asarray(final.data.xpos[:, [env.scene.body_id(f"checker{k}") for k in range(setup_checkers.MOVABLE)]])
  last = count - 1
  rows = np.arange(len(count))
  # The one left lies where it started, on the table; the others sit flat on their squares.
  np.testing.assert_allclose(checkers[rows, last], np.asarray(s.start)[rows, last], atol=0.002)
  for episode, n in enumerate(count):
    np.testing.assert_allclose(checkers[episode, :n - 1], np.asarray(s.home)[episode, :n - 1], atol=0.008)
