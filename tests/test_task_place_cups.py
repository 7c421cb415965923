import jax
import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks.suite import place_cups
from task_harness import outcome, rollout_test, task_tests


def _last_release(state):
  """Index of the expert's step that lets go of the last mug this variation asks for."""
  return place_cups.STEPS_PER_MUG * (state.info["episode"].variation + 1) - 2


def keep_holding_plan(env, state):
  """Slide the last mug onto its spoke but never let go of it."""
  actions = state.info["expert_actions"]
  after = jnp.arange(actions.shape[0]) >= _last_release(state)
  return actions.at[:, 7].set(jnp.where(after, 0.0, actions[:, 7]))


def release_beyond_tip_plan(env, state):
  """Let go of the last mug where its handle lines up with the spoke, before sliding it on: it falls."""
  actions = state.info["expert_actions"]
  last = _last_release(state)
  after = (jnp.arange(actions.shape[0]) >= last)[:, None]
  return jnp.where(after, actions[last - 1].at[7].set(1.0), actions)


test_expert, test_wrong_behaviour, test_instructions = task_tests("place_cups", keep_holding_plan,
                                                                  release_beyond_tip_plan)


@rollout_test("place_cups")
def test_hung_mugs_stay_on_their_spokes_off_the_table_and_come_to_rest():
  """Where three mugs were hung, the first has hung on through two more placements (about 10 s):
  every mug is still on a spoke, clear of the table, and the first one has stopped swinging."""
  env, start, final = outcome("place_cups")
  three = np.asarray(start.info["episode"].variation) == 2
  assert three.any()
  hanging = np.asarray(jax.vmap(env.task.hanging)(final.data, final.info["episode"]))
  assert np.all(hanging[three])
  mugs = [env.scene.body_id(m) for m in place_cups.MUGS]
  height = np.asarray(final.data.xpos[:, mugs, 2])[three] - TABLE_Z
  assert np.all(height > 0.05)
  # The first mug hung is the one nearest the tree's post.
  s = start.info["episode"].task
  nearest = np.argmin(np.linalg.norm(np.asarray(s.mugs[:, :, :2] - s.spoke_root[:, :1, :2]), axis=-1), axis=1)
  first = np.array([env.scene.joint_dof(place_cups.MUGS[k]) for k in nearest])[:, None] + np.arange(3)
  speed = np.linalg.norm(np.take_along_axis(np.asarray(final.data.qvel), first, axis=1)[three], axis=-1)
  assert np.all(speed < 0.02)
