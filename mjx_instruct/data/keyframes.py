"""Keyframe discovery on dense trajectories (RLBench / C2F-ARM / PerAct style) and dense expert rollouts.

Our experts emit macro steps directly, so datasets need no keyframe extraction. This module is for
dense demonstrations (one frame per physics substep), e.g. to check that the standard heuristic
recovers the expert's macro steps, or to turn other dense demos into macro-step actions.

A frame i > 0 is an event when
  * the gripper's open state changes (open[i] != open[i-1]),
  * the arm comes to rest: every joint velocity within `stop_tolerance` (0.1 rad/s) of zero while
    the gripper is steady (open state unchanged over frames i-2..i+1), after a moving frame,
  * it is the last frame.
Two adaptations to dense 200 Hz frames (RLBench records ~20 Hz). A rest must last
`min_rest_frames` frames (default 10 = 50 ms, one RLBench frame): shorter dips below the threshold
are velocity reversals (a servo overshooting and coming back), not stops. And RLBench re-arms its
stop detector after 4 frames, while an arm at rest here stays below the threshold for dozens of
frames, so a rest counts once, and events with no moving frame between them (coming to rest, then
closing the gripper) collapse to the last one: the frame whose pose and gripper state the next
motion starts from. RLBench's final rule (drop the second-to-last keyframe when it is adjacent to
the last) is the special case of that merge at the end of the demo.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from mjx_instruct.tasks import env as env_lib


def _sustained(flags: np.ndarray, min_run: int) -> np.ndarray:
  """flags with True runs shorter than min_run cleared, except a run reaching the end (it may go on)."""
  change = np.flatnonzero(np.diff(np.concatenate([[False], flags, [False]]).astype(np.int8)))
  out = flags.copy()
  for start, stop in zip(change[::2], change[1::2]):
    if stop - start < min_run and stop < len(flags):
      out[start:stop] = False
  return out


def discover_keyframes(gripper_open: np.ndarray, joint_velocities: np.ndarray, stop_tolerance: float = 0.1,
                       min_rest_frames: int = 10) -> np.ndarray:
  """Keyframe indices, int64 [n] ascending, from gripper_open bool [T] and joint_velocities [T, J]."""
  gripper_open = np.asarray(gripper_open, bool)
  velocities = np.asarray(joint_velocities)
  if gripper_open.ndim != 1 or velocities.ndim != 2 or len(velocities) != len(gripper_open):
    raise ValueError(f"need gripper_open [T] and joint_velocities [T, J], got {gripper_open.shape} and "
                     f"{velocities.shape}")
  frames = len(gripper_open)
  if frames < 2:
    return np.zeros(0, np.int64)
  at_rest = _sustained(np.all(np.abs(velocities) <= stop_tolerance, axis=1), max(int(min_rest_frames), 1))
  index = np.arange(frames)
  window = np.stack([gripper_open[np.clip(index + k, 0, frames - 1)] for k in (-2, -1, 0, 1)])
  steady = np.all(window == window[0], axis=0)
  changed = np.zeros(frames, bool)
  changed[1:] = gripper_open[1:] != gripper_open[:-1]
  comes_to_rest = np.zeros(frames, bool)
  comes_to_rest[1:] = at_rest[1:] & ~at_rest[:-1] & steady[1:]
  event = changed | comes_to_rest
  event[0], event[-1] = False, True
  # Events with no moving frame between them share a segment id; keep the last of each segment.
  segment = np.cumsum(~at_rest)
  events = np.flatnonzero(event)
  last_of_segment = np.append(segment[events][1:] != segment[events][:-1], True)
  return events[last_of_segment].astype(np.int64)


@dataclasses.dataclass(frozen=True)
class DenseTrajectory:
  """One episode, one frame per physics substep (frame 0 = the reset state). T = 1 + macro steps x substeps."""
  arm_qvel: np.ndarray      # float32 [T, 7]
  gripper_open: np.ndarray  # bool [T] commanded open state
  tcp_pos: np.ndarray       # float32 [T, 3]
  tcp_quat: np.ndarray      # float32 [T, 4] (w, x, y, z)
  macro_step: np.ndarray    # int32 [T] macro step each frame belongs to (-1 for frame 0)
  actions: np.ndarray       # float32 [n, 8] the expert actions executed
  success: bool


def keyframe_actions(trajectory: DenseTrajectory, keyframes: np.ndarray) -> np.ndarray:
  """Macro actions float32 [n, 8] (TCP position, quaternion, gripper open) at the keyframes."""
  keyframes = np.asarray(keyframes)
  return np.concatenate([trajectory.tcp_pos[keyframes], trajectory.tcp_quat[keyframes],
                         trajectory.gripper_open[keyframes, None].astype(np.float32)], axis=1).astype(np.float32)


def dense_expert_rollout_fn(env: env_lib.TaskEnv):
  """Jitted (key, variation) -> (reset state, per-macro-step SubstepTrace, executed bool [S], success)."""

  def run(key, variation):
    start = env.reset(key, variation)

    def body(state, t):
      new, trace = env.step_recorded(state, state.info["expert_actions"][t])
      return new, (trace, ~state.done, state.info["expert_actions"][t])

    final, (traces, executed, actions) = jax.lax.scan(body, start, jnp.arange(env.max_steps))
    return start, traces, executed, actions, final.info["success"]

  return jax.jit(run)


def dense_expert_rollout(run, key: jax.Array, variation: int) -> DenseTrajectory:
  """The expert's episode as a dense trajectory; `run` = dense_expert_rollout_fn(env) (compile once, reuse)."""
  start, traces, executed, actions, success = jax.device_get(run(key, jnp.int32(variation)))
  steps = int(np.sum(executed))  # executed steps come first: done states stay done
  substeps = traces.arm_qvel.shape[1]

  def flat(x):
    return x[:steps].reshape((steps * substeps,) + x.shape[2:])

  pose = start.obs["gripper_pose"]
  return DenseTrajectory(
      arm_qvel=np.concatenate([np.zeros((1, 7), np.float32), flat(traces.arm_qvel)]),
      gripper_open=np.concatenate([[start.obs["proprio"][0] >= 0.5], flat(traces.gripper_open)]),
      tcp_pos=np.concatenate([pose[None, :3], flat(traces.tcp_pos)]),
      tcp_quat=np.concatenate([pose[None, 3:], flat(traces.tcp_quat)]),
      macro_step=np.concatenate([[-1], np.repeat(np.arange(steps), substeps)]).astype(np.int32),
      actions=np.asarray(actions[:steps], np.float32), success=bool(success))
