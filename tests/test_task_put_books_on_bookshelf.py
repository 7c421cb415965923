import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.tasks.suite import put_books_on_bookshelf as shelf
from task_harness import outcome, rollout_test, task_tests


def one_book_short(env, state):
  """Shelve one book fewer than asked (none for one book)."""
  episode = state.info["episode"]
  return env.task.shelve_plan(episode, jnp.asarray(shelf.ORDER), episode.variation)


def in_front_of_the_shelf(env, state):
  """Let the books go in front of the shelf instead of over it: they drop onto the table."""
  episode = state.info["episode"]
  return env.task.shelve_plan(episode, jnp.asarray(shelf.ORDER), episode.variation + 1, stack_x=shelf.FRONT_X)


test_expert, test_wrong_behaviour, test_instructions = task_tests("put_books_on_bookshelf", one_book_short,
                                                                  in_front_of_the_shelf)


@rollout_test("put_books_on_bookshelf")
def test_expert_stacks_the_books_flat_on_the_top_shelf():
  """The shelved books lie flat, one on another in the order book2, book1, book0; the others stay on the table."""
  env, start, final = outcome("put_books_on_bookshelf")
  s = start.info["episode"].task
  variation = np.asarray(start.info["episode"].variation)
  for level, book in enumerate(shelf.ORDER):
    body = env.scene.body_id(shelf.BOOKS[book])
    height = np.asarray(final.data.xpos[:, body, 2] - s.shelf[:, 2])
    shelved = variation >= level
    np.testing.assert_allclose(height[shelved], shelf.SHELF_TOP + (2 * level + 1) * shelf.BOOK_HALF[2], atol=0.004)
    np.testing.assert_allclose(height[~shelved], shelf.BOOK_HALF[2], atol=0.004)
    up = np.asarray(jnp.vectorize(transforms.quat_rotate, signature="(4),(3)->(3)")(
        final.data.xquat[:, body], jnp.array([0.0, 0.0, 1.0])))
    assert np.all(np.abs(up[:, 2]) > np.cos(np.radians(5)))
