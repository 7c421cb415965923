import jax
import numpy as np

from mjx_instruct.tasks import env as env_lib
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


def reversed_squares(state):
  """The displaced checkers' squares in reverse order: the first and last of them swap squares."""
  s = state.info["episode"].task
  moved = np.arange(setup_checkers.MOVABLE)
  order = np.where(moved[None] < np.asarray(s.count)[:, None], np.asarray(s.count)[:, None] - 1 - moved[None],
                   moved[None])
  return order


@plan_for("setup_checkers")
def swapped(env, start):
  order = reversed_squares(start)
  s = start.info["episode"].task
  homes = np.take_along_axis(np.asarray(s.home), order[..., None], axis=1)
  return jax.vmap(lambda a, h, n: setup_checkers.plan(a, h, n, env.max_steps))(s.start, homes, s.count)


@rollout_test("setup_checkers")
def test_checkers_of_one_colour_may_take_each_others_squares():
  env, start, final = outcome("setup_checkers", swapped)
  s = start.info["episode"].task
  order, red = reversed_squares(start), np.asarray(s.red)
  keeps_colours = np.all(np.take_along_axis(red, order, axis=1) == red, axis=1)
  moved = np.any(order != np.arange(setup_checkers.MOVABLE), axis=1)
  assert np.any(keeps_colours & moved) and np.any(~keeps_colours)  # both cases occur among these starts
  np.testing.assert_array_equal(np.asarray(final.info["success"]), keeps_colours)


def test_displaced_checkers_go_to_the_emptied_squares_in_board_order():
  env = env_lib.make("setup_checkers", render=False)
  start = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(1), 24), np.arange(24) % 3)
  s = start.info["episode"].task
  home, count = np.asarray(s.home), np.asarray(s.count)
  key = np.round((home[..., 0] - setup_checkers.BOARD_CENTER[0]) / setup_checkers.SQUARE + 3.5) * 8 + np.round(
      (home[..., 1] - setup_checkers.BOARD_CENTER[1]) / setup_checkers.SQUARE + 3.5)
  for k, n in zip(key, count):
    assert np.all(np.diff(k[:n]) > 0)
  assert np.any(count > 1)
  # The red ones (rows 0-2) are the red squares' checkers.
  np.testing.assert_array_equal(np.asarray(s.red), home[..., 0] < setup_checkers.BOARD_CENTER[0])
