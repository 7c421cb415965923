"""Environment interface: jit/vmap, determinism, observations, rendering and bad input."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct.tasks import env as env_lib
from mjx_instruct.tasks import registry

pytestmark = pytest.mark.xdist_group("env")  # the tests share rendered_env's compiled reset and step
SIZE = 32


@functools.lru_cache(maxsize=None)
def rendered_env():
  env = env_lib.make("reach_target", image_size=SIZE, depth=True)
  batch = env_lib.BatchedEnv(env, 8)
  return env, batch, jax.jit(batch.reset), jax.jit(batch.step)


def test_batched_reset_and_step_shapes_over_variations():
  env, batch, reset, step = rendered_env()
  state = reset(jax.random.PRNGKey(0))
  np.testing.assert_array_equal(np.asarray(state.info["episode"].variation), np.arange(8))
  for cam in env.config.cameras:
    assert state.obs["rgb"][cam].shape == (8, SIZE, SIZE, 3) and state.obs["rgb"][cam].dtype == jnp.uint8
    assert state.obs["depth"][cam].shape == (8, SIZE, SIZE)
  assert state.obs["proprio"].shape == (8, 4) and state.obs["gripper_pose"].shape == (8, 7)
  np.testing.assert_allclose(np.asarray(state.obs["proprio"][:, 0]), 1.0)  # gripper open
  state = step(state, state.info["expert_actions"][:, 0])
  assert np.all(np.asarray(state.info["success"]))
  assert np.all(np.asarray(state.reward) == 1.0) and np.all(np.asarray(state.done))
  np.testing.assert_allclose(np.asarray(state.obs["proprio"][:, 3]), 1.0 / env.max_steps)


def test_seeds_change_layouts_and_repeat_exactly():
  _, _, reset, _ = rendered_env()
  a, b, c = (reset(jax.random.PRNGKey(k)) for k in (1, 1, 2))
  np.testing.assert_array_equal(np.asarray(a.obs["rgb"]["left_shoulder"]), np.asarray(b.obs["rgb"]["left_shoulder"]))
  np.testing.assert_array_equal(np.asarray(a.info["episode"].body_pos), np.asarray(b.info["episode"].body_pos))
  assert not np.allclose(np.asarray(a.info["episode"].task.target), np.asarray(c.info["episode"].task.target))
  first = np.asarray(a.info["episode"].task.target)
  assert len({tuple(np.round(p, 4)) for p in first}) == 8  # every env its own layout


def test_target_colour_appears_where_the_target_projects():
  env, _, reset, _ = rendered_env()
  state = reset(jax.random.PRNGKey(3))
  cam = env.scene.mj_model.camera("left_shoulder").id
  for i in range(8):
    target = np.asarray(state.info["episode"].task.target[i])
    cam_pos = np.asarray(state.data.cam_xpos[i, cam])
    cam_mat = np.asarray(state.data.cam_xmat[i, cam]).reshape(3, 3)
    local = cam_mat.T @ (target - cam_pos)             # camera looks along -z, y up
    focal = (SIZE / 2) / np.tan(np.radians(env.scene.mj_model.cam_fovy[cam]) / 2)
    col = int(SIZE / 2 + focal * local[0] / -local[2])
    row = int(SIZE / 2 - focal * local[1] / -local[2])
    if not (1 <= row < SIZE - 1 and 1 <= col < SIZE - 1):
      continue
    patch = np.asarray(state.obs["rgb"]["left_shoulder"][i, row - 1:row + 2, col - 1:col + 2]).reshape(-1, 3) / 255.0
    colour = np.asarray(state.info["episode"].geom_rgba[i, env.scene.geom_id("target"), :3])
    # Shading scales the colour; compare directions of the RGB vectors (hue), black targets aside.
    if colour.sum() < 0.2:
      continue
    cosine = patch @ colour / (np.linalg.norm(patch, axis=1) * np.linalg.norm(colour) + 1e-6)
    assert cosine.max() > 0.97, f"env {i}: colour {colour} not near pixel ({row}, {col})"


def test_nan_action_ends_episode_as_failure_without_motion():
  env, batch, reset, step = rendered_env()
  state = reset(jax.random.PRNGKey(0))
  actions = state.info["expert_actions"][:, 0].at[0, 2].set(jnp.nan)
  new = step(state, actions)
  assert bool(new.done[0]) and bool(new.info["invalid_action"][0]) and not bool(new.info["success"][0])
  assert float(new.reward[0]) == 0.0
  moved = np.linalg.norm(np.asarray(new.obs["gripper_pose"][0, :3] - state.obs["gripper_pose"][0, :3]))
  assert moved < 0.01
  assert bool(new.info["success"][1])  # the other envs are unaffected
  again = step(new, state.info["expert_actions"][:, 0])  # done episodes stay frozen
  assert not bool(again.info["success"][0])


def test_auto_reset_restarts_finished_episodes_in_the_same_step():
  env = env_lib.make("reach_target", render=False)
  batch = env_lib.BatchedEnv(env, 4, auto_reset=True)
  reset, step = jax.jit(batch.reset), jax.jit(batch.step)
  state = reset(jax.random.PRNGKey(0))
  hold = state.obs["gripper_pose"]
  actions = jnp.concatenate([hold, jnp.ones((4, 1))], axis=1)
  # env 0 succeeds (the expert's move), env 1 fails (a NaN action ends it), envs 2 and 3 hold still.
  actions = actions.at[0].set(state.info["expert_actions"][0, 0]).at[1, 0].set(jnp.nan)
  new = step(state, actions)
  np.testing.assert_array_equal(np.asarray(new.done), [True, True, False, False])
  np.testing.assert_array_equal(np.asarray(new.reward), [1.0, 0.0, 0.0, 0.0])  # the finished steps' rewards
  np.testing.assert_array_equal(np.asarray(new.info["step"]), [0, 0, 1, 1])    # 0, 1: new episodes
  assert not np.any(np.asarray(new.info["success"][:2])) and not np.any(np.asarray(new.info["invalid_action"]))
  np.testing.assert_array_equal(np.asarray(new.info["episode"].variation), np.arange(4))  # variations kept
  targets = np.asarray(new.info["episode"].task.target)
  assert np.all(np.linalg.norm(targets[:2] - np.asarray(state.info["episode"].task.target[:2]), axis=1) > 1e-3)
  np.testing.assert_array_equal(targets[2:], np.asarray(state.info["episode"].task.target[2:]))
  # The new episodes run: the expert's move for the new layout succeeds in env 0 on the next step.
  again = step(new, actions.at[0].set(new.info["expert_actions"][0, 0]).at[1, 0].set(0.3))
  assert bool(again.done[0]) and float(again.reward[0]) == 1.0 and int(again.info["step"][1]) == 1
  assert not bool(again.done[1]) and not bool(again.done[2])
  # Same key, same episodes; a state from a plain reset is refused with the fix.
  np.testing.assert_array_equal(np.asarray(step(reset(jax.random.PRNGKey(0)), actions).info["episode"].task.target),
                                targets)
  with pytest.raises(ValueError, match="auto_reset BatchedEnv's reset"):
    # Refused on the state's structure, so its shapes suffice (an eager reset costs 15 s of CPU).
    batch.step(jax.eval_shape(env_lib.BatchedEnv(env, 4).reset, jax.random.PRNGKey(0)), actions)


def test_playground_model_properties():
  env, _, reset, _ = rendered_env()
  assert env.mj_model.nbody == env.mjx_model.nbody and env.unwrapped is env
  assert env.sim_dt == 0.005 and env.dt == pytest.approx(env.n_substeps * 0.005)
  state = reset(jax.random.PRNGKey(0))
  assert env.observation_size == jax.tree_util.tree_map(lambda x: x.shape[1:], state.obs)
  assert env.observation_size["rgb"]["wrist"] == (SIZE, SIZE, 3) and env.observation_size["proprio"] == (4,)


def test_unreachable_target_is_recorded_not_raised():
  _, _, reset, step = rendered_env()
  state = reset(jax.random.PRNGKey(0))
  far = state.info["expert_actions"][:, 0].at[:, 0].set(2.5)
  new = step(state, far)
  assert np.all(np.asarray(new.info["unreachable_steps"]) == 1)
  assert np.all(np.isfinite(np.asarray(new.data.qpos)))


def test_bad_inputs_give_clear_errors():
  env, batch, _, _ = rendered_env()
  with pytest.raises(ValueError, match="available: .*reach_target"):
    registry.make_task("no_such_task")
  with pytest.raises(ValueError, match="variations 0..19"):
    env.reset(jax.random.PRNGKey(0), 20)
  with pytest.raises(ValueError, match="variations 0..19"):
    batch.reset(jax.random.PRNGKey(0), np.full(8, 25))
  # Shapes are checked before anything runs, so abstract states (no eager MJX) suffice.
  state = jax.eval_shape(lambda key: env.reset(key, 3), jax.random.PRNGKey(0))
  with pytest.raises(ValueError, match=r"action must have shape \(8,\)"):
    env.step(state, jnp.zeros(7))
  with pytest.raises(ValueError, match=r"actions must have shape \(8, 8\)"):
    batch.step(jax.eval_shape(batch.reset, jax.random.PRNGKey(0)), jnp.zeros((8, 7)))
  with pytest.raises(TypeError, match="unknown env option"):
    env_lib.make("reach_target", image_sise=64)


def test_registry_lists_the_papers_74_tasks_in_9_groups():
  assert len(registry.GROUPS) == 9 and len(registry.PAPER_TASKS) == 74
  assert set(registry.available_tasks()) >= set(registry.PAPER_TASKS) | set(registry.ABLATION_TASKS)
  assert registry.groups_of("push_buttons") == ("Planning", "Rotation-invariant")
