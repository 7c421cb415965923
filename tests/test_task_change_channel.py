import jax.numpy as jnp
import numpy as np

from mjx_instruct.tasks.suite import tv_on
from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """Point the remote at the TV, then press the other channel button."""
  episode = state.info["episode"]
  s = episode.task
  other = jnp.where(s.button == tv_on.BUTTONS.index("plus"), tv_on.BUTTONS.index("minus"), tv_on.BUTTONS.index("plus"))
  return env.task.expert(episode.replace(task=s.replace(button=other)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("change_channel", wrong_plan)


@rollout_test("change_channel")
def test_wrong_plan_presses_the_other_button():
  env, start, final = outcome("change_channel", wrong_plan)
  variation = np.asarray(start.info["episode"].variation)
  plus = np.asarray(final.data.qpos[:, env.scene.joint_qpos("remote_plus")]) < -tv_on.PRESS_DEPTH
  minus = np.asarray(final.data.qpos[:, env.scene.joint_qpos("remote_minus")]) < -tv_on.PRESS_DEPTH
  np.testing.assert_array_equal(plus, variation == 0)   # variation 0 asks for "-": the wrong plan presses "+"
  np.testing.assert_array_equal(minus, variation == 1)
