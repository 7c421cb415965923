import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.tasks.base import pad_plan
from mjx_instruct.tasks.suite import straighten_rope as rope
from task_harness import outcome, rollout_test, task_tests


def tail_only_plan(env, state):
  """Drag the tail onto its patch and stop: the head is left 8 cm short of its own."""
  return pad_plan(rope.straighten_actions(state.info["episode"].task)[:5], env.max_steps)


def head_short_plan(env, state):
  """Drag the head only 3 cm: its tip stops 5 cm short of its patch."""
  return jnp.stack(rope.straighten_actions(state.info["episode"].task, head_drag_to=rope.HEAD_START - 0.03))


def no_grasp_plan(env, state):
  """Make both drags with the hand open: the rope stays curled."""
  return jnp.stack(rope.straighten_actions(state.info["episode"].task, grasp=1.0))


test_expert, test_wrong_behaviour, test_instructions = task_tests("straighten_rope", tail_only_plan, head_short_plan,
                                                                  no_grasp_plan)


@rollout_test("straighten_rope")
def test_rope_ends_nearly_straight_along_the_patches_line():
  """Where the expert succeeds, the tips are over 36 cm apart (the rope is 40 cm long), every link's start lies
  within 4 cm of the line through the patches, and the links behind the held head's link lie on the table
  (link 1 starts where the lifted head link ends)."""
  env, start, final = outcome("straighten_rope")
  success = np.asarray(final.info["success"])
  d, s = final.data, final.info["episode"].task
  tips = np.asarray(d.site_xpos[:, env.task._head] - d.site_xpos[:, env.task._tail])
  assert np.all(np.linalg.norm(tips, axis=-1)[success] > 0.36)
  links = np.array([env.scene.body_id(f"rope{k}") for k in range(rope.LINKS)])
  local = np.asarray(transforms.quat_rotate(transforms.yaw_quat(-s.yaw)[:, None], d.xpos[:, links] - s.origin[:, None]))
  assert np.all(np.abs(local[success, :, 1]) < 0.04)
  np.testing.assert_allclose(local[success, 2:, 2], rope.LINK_RADIUS, atol=0.003)
