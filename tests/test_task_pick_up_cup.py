import numpy as np

from mjx_instruct.tasks.suite import pick_up_cup
from task_harness import outcome, rollout_test, task_tests, yaw_of


def wrong_plan(env, state):
  """Pick up the cup of the other colour."""
  episode = state.info["episode"]
  adr = env.scene.joint_qpos(pick_up_cup.CUPS[1])
  s = episode.task
  wrong = s.replace(cup=episode.qpos[adr:adr + 3], cup_yaw=yaw_of(episode.qpos[adr + 3:adr + 7]), other=s.cup)
  return env.task.expert(episode.replace(task=wrong))


test_expert, test_wrong_behaviour, test_instructions = task_tests("pick_up_cup", wrong_plan)


@rollout_test("pick_up_cup")
def test_cup_stays_upright_in_the_hand_and_the_other_cup_stays_put():
  env, start, final = outcome("pick_up_cup")
  cup, other = (env.scene.body_id(c) for c in pick_up_cup.CUPS)
  lift = np.asarray(final.data.xpos[:, cup, 2] - start.data.xpos[:, cup, 2])
  assert np.all(lift > 0.2)
  # Cup axis within 10 degrees of vertical: the weld holds the cup as it was gripped.
  quat = np.asarray(final.data.xquat[:, cup])
  up_z = 1 - 2 * (quat[:, 1] ** 2 + quat[:, 2] ** 2)
  assert np.all(up_z > np.cos(np.radians(10)))
  moved = np.linalg.norm(np.asarray(final.data.xpos[:, other] - start.data.xpos[:, other]), axis=-1)
  assert np.all(moved < 0.01)
