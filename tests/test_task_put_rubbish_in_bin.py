import numpy as np

from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """Drop the rubbish over a tomato instead of the bin."""
  episode = state.info["episode"]
  tomato = episode.body_pos[env.scene.body_id("tomato1")]
  return env.task.expert(episode.replace(task=episode.task.replace(bin=tomato.at[2].set(episode.task.bin[2]))))


test_expert, test_wrong_behaviour, test_instructions = task_tests("put_rubbish_in_bin", wrong_plan)


@rollout_test("put_rubbish_in_bin")
def test_rubbish_rests_on_the_bin_floor_released():
  env, start, final = outcome("put_rubbish_in_bin")
  assert np.all(np.asarray(final.info["gripper"].attached) == -1)
  rubbish = env.scene.body_id("rubbish")
  height = np.asarray(final.data.xpos[:, rubbish, 2] - start.info["episode"].task.bin[:, 2])
  np.testing.assert_allclose(height, 0.01 + 0.02, atol=0.01)  # bin floor 1 cm, then the paper's half height
