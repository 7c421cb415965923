import jax
import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.tasks.base import pad_plan
from mjx_instruct.tasks.suite import beat_the_buzz as buzz
from task_harness import outcome, plan_for, rollout_test, task_tests


def stop_short_plan(env, state):
  """Slide the ring only 15 cm: it stops 5 cm short of the far end."""
  return pad_plan(buzz.slide_actions(state.info["episode"].task, slide=0.15), env.max_steps)


def slide_too_low_plan(env, state):
  """Slide the ring to the far end while lowering it 2 cm: its top scrapes the bar."""
  return pad_plan(buzz.slide_actions(state.info["episode"].task, drop=0.02), env.max_steps)


def still_holding_plan(env, state):
  """Slide the ring all the way but keep holding the wand."""
  return pad_plan(buzz.slide_actions(state.info["episode"].task, release=0.0), env.max_steps)


test_expert, test_wrong_behaviour, test_instructions = task_tests("beat_the_buzz", stop_short_plan,
                                                                  slide_too_low_plan, still_holding_plan)


@plan_for("beat_the_buzz")
def lift_over_bar(env, start):
  """Lift the ring 10 cm (the bar passes through it), carry it over to the far end and lower it around the bar
  there: every macro step ends with the ring clear of the bar, but the paths of the lift and the drop cross it."""
  def plan(s):
    pre, grasp, end = buzz.slide_actions(s)
    up = jnp.array([0.0, 0.0, 0.10])
    return jnp.stack([pre, grasp, grasp.at[:3].add(up), end.at[:3].add(up).at[7].set(0.0), end])
  return jax.vmap(plan)(start.info["episode"].task)


def _ring_in_task_frame(env, state):
  """(episodes, 3) ring centres in the task frame (the bar's axis is the line x = 0, z = BAR_Z)."""
  s = state.info["episode"].task
  wand = state.data.xpos[:, env.scene.body_id("wand")]
  return np.asarray(transforms.quat_rotate(transforms.yaw_quat(-s.yaw)[:, None], (wand - s.origin)[:, None])[:, 0])


def _off_axis(ring):
  return np.hypot(ring[:, 0], ring[:, 2] - buzz.BAR_Z)


@rollout_test("beat_the_buzz")
def test_expert_keeps_the_ring_centred_on_the_bar():
  """The expert's ring ends at the far end within 1 mm of the bar's axis, never having touched it."""
  env, start, final = outcome("beat_the_buzz")
  ring = _ring_in_task_frame(env, final)
  assert not np.any(np.asarray(final.info["episode"].task.touched))
  assert np.all(_off_axis(ring) < 0.001)
  np.testing.assert_allclose(ring[:, 1], buzz.RING_START + buzz.SLIDE, atol=0.003)


@rollout_test("beat_the_buzz")
def test_touch_on_the_path_between_steps_latches():
  """Lifting the ring over the bar ends at the far end, centred and released, yet fails: the touch is latched."""
  env, start, final = outcome("beat_the_buzz", lift_over_bar)
  ring = _ring_in_task_frame(env, final)
  assert np.all(_off_axis(ring) < 0.002)
  assert np.all((ring[:, 1] > buzz.FAR_REGION[0]) & (ring[:, 1] < buzz.FAR_REGION[1]))
  assert np.all(np.asarray(final.info["gripper"].attached) < 0)
  assert np.all(np.asarray(final.info["episode"].task.touched))
  assert not np.any(np.asarray(final.info["success"]))
