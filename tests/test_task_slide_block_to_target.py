import numpy as np

from mjx_instruct.tasks.suite import slide_block_to_target as slide
from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """Stop the push halfway: the cube ends about 9 cm short of the patch."""
  episode = state.info["episode"]
  s = episode.task
  short = s.target - 0.5 * slide.TARGET_OFFSET * s.push_dir
  return env.task.expert(episode.replace(task=s.replace(target=short)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("slide_block_to_target", wrong_plan)


@rollout_test("slide_block_to_target")
def test_block_slides_on_the_table_without_being_grasped():
  """The expert pushes: nothing is ever attached and the cube stays flat on the table."""
  env, start, final = outcome("slide_block_to_target")
  assert np.all(np.asarray(final.info["gripper"].attached) == -1)
  block = env.scene.body_id("block")
  z = np.asarray(final.data.xpos[:, block, 2])
  np.testing.assert_allclose(z, env.scene.mj_model.body_pos[block][2], atol=0.005)
  moved = np.linalg.norm(np.asarray(final.data.xpos[:, block, :2] - start.data.xpos[:, block, :2]), axis=-1)
  assert np.all(moved > 0.1)
