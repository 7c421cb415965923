import jax
import jax.numpy as jnp
import numpy as np

from mjx_instruct.tasks import env as env_lib
from task_harness import task_tests


def wrong_plan(env, state):
  """Stack one block fewer than the instruction asks for (the plan's later rows grasp air)."""
  episode = state.info["episode"]
  s = episode.task
  return env.task.expert(episode.replace(task=s.replace(count=s.count - 1)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("stack_blocks", wrong_plan)


def test_expert_takes_the_cubes_nearest_the_square_first():
  """The target cubes look alike, so the expert's order must be one the scene shows: by distance to the square."""
  env = env_lib.make("stack_blocks", image_size=16)
  batch = 16
  start = jax.jit(env_lib.BatchedEnv(env, batch).reset)(jax.random.PRNGKey(0), jnp.arange(batch, dtype=jnp.int32))
  s = start.info["episode"].task
  distance = np.linalg.norm(np.asarray(s.blocks[..., :2] - s.square[:, None, :2]), axis=-1)
  assert np.all(np.diff(distance, axis=1) >= 0) and np.any(np.diff(distance, axis=1) > 0.05)
  # The expert's first grasp is over the nearest cube, and the cubes are the scene's target cubes.
  first_grasp = np.asarray(start.info["expert_actions"][:, 1, :2])
  np.testing.assert_allclose(first_grasp, np.asarray(s.blocks[:, 0, :2]), atol=1e-5)
  qpos = np.asarray(start.data.qpos)
  cubes = np.stack([qpos[:, a:a + 2] for a in (env.task.scene.joint_qpos(f"target{k}") for k in range(4))], axis=1)
  for placed, ordered in zip(cubes, np.asarray(s.blocks[..., :2])):
    assert sorted(map(tuple, placed.round(5))) == sorted(map(tuple, ordered.round(5)))
