"""Per task: the scripted expert succeeds, a plausible wrong behaviour fails, instructions are complete.

Compiling an env costs ~30-60 s on CPU, so each task's functions are built once per process and
shared by its tests (the xdist_group keeps a task's tests on one worker).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct.tasks import env as env_lib
from mjx_instruct.tasks.suite import open_drawer, pick_and_lift

EPISODES = 32
# stack_blocks is not here: its 24-step rollouts deadlock XLA CPU (jaxlib 0.10.2) now and then, all
# threads idle (seen 4 times, with and without the broad-phase cull); see the issue-2 notes. Measured
# by hand before a hang: 16/16 expert successes at 2 blocks, 27/32 over all stack sizes.
TASK_NAMES = ("reach_target", "push_button", "pick_and_lift", "push_buttons", "open_drawer")
TASKS = [pytest.param(name, marks=pytest.mark.xdist_group(name)) for name in TASK_NAMES]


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
  variations = (np.arange(EPISODES) * env.variation_count) // EPISODES
  start = jax.jit(batch.reset)(jax.random.PRNGKey(7), variations)
  return env, start, jax.jit(run)


def _yaw_of(quat):
  w, _, _, z = quat
  return 2 * jnp.arctan2(z, w)


def _wrong_plan(env, state):
  """The expert's plan applied to the wrong thing, per task (one episode)."""
  task, episode = env.task, state.info["episode"]
  s = episode.task
  if env.name == "reach_target":
    wrong = episode.body_pos[env.scene.body_id("distractor0")]
    return task.expert(episode.replace(task=s.replace(target=wrong)))
  if env.name == "push_button":  # hover over the button without pressing
    return task.expert(episode.replace(task=s.replace(position=s.position + jnp.array([0, 0, 0.083]))))
  if env.name == "pick_and_lift":
    adr = env.scene.joint_qpos(pick_and_lift.CUBES[1])
    return task.expert(episode.replace(task=s.replace(block=episode.qpos[adr:adr + 3],
                                                      block_yaw=_yaw_of(episode.qpos[adr + 3:adr + 7]))))
  if env.name == "push_buttons":  # press the second button first
    return task.expert(episode.replace(task=s.replace(positions=s.positions[jnp.array([1, 0, 2])])))
  if env.name == "open_drawer":  # pull the next drawer up instead
    heights = jnp.asarray(open_drawer.DRAWER_HEIGHTS)
    lift = heights[(episode.variation + 1) % 3] - heights[episode.variation]
    return task.expert(episode.replace(task=s.replace(handle=s.handle + jnp.array([0.0, 0.0, 1.0]) * lift)))
  raise AssertionError(f"no wrong behaviour written for {env.name}")


@pytest.mark.parametrize("name", TASKS)
def test_expert_succeeds_and_task_starts_unsolved(name):
  env, start, run = harness(name)
  assert not np.any(np.asarray(start.info["success"])), "solved at reset"
  variations = np.asarray(start.info["episode"].variation)
  np.testing.assert_array_equal(variations, (np.arange(EPISODES) * env.variation_count) // EPISODES)
  final = run(start, start.info["expert_actions"])
  success = np.asarray(final.info["success"])
  assert success.mean() >= 0.95, f"expert success {success.mean():.2f}; failed episodes {np.flatnonzero(~success)}"
  assert np.all(np.asarray(final.done)[success])
  assert not np.any(np.asarray(final.info["invalid_action"]))


@pytest.mark.parametrize("name", TASKS)
def test_wrong_behaviour_fails(name):
  env, start, run = harness(name)
  actions = jax.jit(jax.vmap(functools.partial(_wrong_plan, env)))(start)
  final = run(start, actions)
  assert np.asarray(final.info["success"]).mean() <= 0.05


@pytest.mark.parametrize("name", TASKS)
def test_instructions_cover_every_variation(name):
  env = harness(name)[0]
  for v in range(env.variation_count):
    texts = env.task.instructions(v)
    assert len(texts) >= 2 and len(set(texts)) == len(texts)
    assert all(t and "{" not in t and "}" not in t for t in texts)
  with pytest.raises(ValueError, match="variations 0"):
    env.task.instructions(env.variation_count)


@pytest.mark.xdist_group("push_buttons")
def test_push_buttons_variations_encode_order_and_count():
  task = harness("push_buttons")[0].task
  assert task.variation_count == 200
  lengths = [len(task.colour_names(v)) for v in range(200)]
  assert lengths[:18] == [1] * 18 and lengths[18:22] == [2, 3, 2, 3]
  assert task.instructions(19)[0].count("then push") == 2
  assert len({tuple(task.colour_names(v)) for v in range(200)}) == 200


@pytest.mark.xdist_group("pick_and_lift")
def test_grasped_block_follows_the_hand():
  """The weld grasp holds: after the lift the target block stays where the hand carries it."""
  env, start, run = harness("pick_and_lift")
  final = run(start, start.info["expert_actions"])
  block = env.scene.body_id("target_block")
  tcp = np.asarray(final.data.site_xpos[:, env.scene.ids.tcp_site])
  offset = np.linalg.norm(np.asarray(final.data.xpos[:, block]) - tcp, axis=-1)
  assert np.max(offset) < 0.01
