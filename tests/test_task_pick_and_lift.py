import numpy as np

from mjx_instruct.tasks.suite import pick_and_lift
from task_harness import EPISODES, outcome, rollout_test, task_tests, yaw_of


def wrong_plan(env, state):
  """Pick and lift a distractor block."""
  episode = state.info["episode"]
  adr = env.scene.joint_qpos(pick_and_lift.CUBES[1])
  wrong = episode.task.replace(block=episode.qpos[adr:adr + 3], block_yaw=yaw_of(episode.qpos[adr + 3:adr + 7]))
  return env.task.expert(episode.replace(task=wrong))


test_expert, test_wrong_behaviour, test_instructions = task_tests("pick_and_lift", wrong_plan)


@rollout_test("pick_and_lift")
def test_grasped_block_follows_the_hand():
  """The weld grasp holds: after the lift the target block stays where the hand carries it."""
  env, start, final = outcome("pick_and_lift")
  block = env.scene.body_id("target_block")
  tcp = np.asarray(final.data.site_xpos[:, env.scene.ids.tcp_site])
  offset = np.linalg.norm(np.asarray(final.data.xpos[:, block]) - tcp, axis=-1)
  assert offset.shape == (EPISODES,) and np.max(offset) < 0.01
