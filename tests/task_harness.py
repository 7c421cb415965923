"""Shared checks for every task: the scripted expert succeeds, a plausible wrong behaviour fails,
and the instructions are complete. A task's test file supplies only its wrong behaviour:

    from task_harness import task_tests
    def wrong_plan(env, state): ...            # one episode's (steps, 8) actions that must fail
    test_expert, test_wrong_behaviour, test_instructions = task_tests("my_task", wrong_plan)

(further wrong plans go after the first: task_tests("my_task", wrong_plan, stop_short_plan)).
A test of its own registers a batched plan and reads back where it left the episodes:

    @plan_for("my_task")
    def half_done(env, start): ...             # (PLAN_EPISODES, steps, 8) actions for the start states
    @rollout_test("my_task")
    def test_half_done():
      env, start, final = outcome("my_task", half_done)

Tests that roll a task out carry the `rollout(task)` mark (`rollout_test` adds it to a test of its
own). The default run rolls out CORE_TASKS only; `pytest --all-tasks` rolls out every task (see
conftest.py): at two to six CPU-minutes a task, all of them take over an hour on two cores.

Compiling an env's rollout costs a minute of CPU, so each task compiles exactly one: the expert's
EPISODES episodes and PLAN_EPISODES episodes of every registered plan (every fourth of the expert's
start states) run as one batch, the first time any of the task's tests asks for an outcome. Test
files are imported before any test runs, so every plan is registered by then; the xdist_group
keeps a task's tests on one worker.
"""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct.tasks import env as env_lib

# Rolled out by the default test run: one task per mechanism of the shared code (tasks/fixtures.py,
# hinged.py, placement, colours, grasp welds), eight tasks at one to three CPU-minutes each: target
# reaching, buttons in sequence, a drawer's slide, the latched door, the oven knob, placing into the
# hinged safe, the jar's lid and the square peg. `--all-tasks` rolls out the other tasks, which reuse
# these mechanisms. stack_cups left this list: its rollout alone cost 78 CPU-s (46 s of it running, not
# compiling), and the safe and the peg cover its grasps and placements.
CORE_TASKS = frozenset({"reach_target", "push_buttons", "open_drawer", "open_door", "turn_oven_on", "put_money_in_safe",
                        "close_jar", "insert_onto_square_peg"})
EPISODES = 32
PLAN_EPISODES = 8
_PLANS: dict[str, dict] = {}  # task -> {plan as registered: batched plan(env, start) -> actions}


@dataclasses.dataclass(frozen=True)
class Outcome:
  env: env_lib.TaskEnv
  start: env_lib.State  # batched start states of the plan's episodes
  final: env_lib.State  # where the plan left them

  def __iter__(self):
    return iter((self.env, self.start, self.final))


def plan_for(name):
  """Registers a batched plan `plan(env, start) -> (episodes, steps, 8)` actions for task `name`."""
  def register(plan):
    _PLANS.setdefault(name, {})[plan] = plan
    return plan
  return register


def rollout_test(name):
  """Marks a test that reads `outcome(name, ...)`: kept on the task's xdist worker, run as a rollout test."""
  def mark(test):
    return pytest.mark.rollout(name)(pytest.mark.xdist_group(name)(test))
  return mark


def _register_episode_plan(name, plan):
  """Registers a per-episode plan `plan(env, state) -> (steps, 8)`, vmapped over the start states."""
  _PLANS.setdefault(name, {})[plan] = lambda env, start: jax.jit(jax.vmap(functools.partial(plan, env)))(start)


@functools.lru_cache(maxsize=None)
def task_env(name):
  return env_lib.make(name, render=False)


def spread_variations(variation_count):
  """Variations spread over the whole range (button counts, drawer positions), not just the first ones."""
  return (np.arange(EPISODES) * variation_count) // EPISODES


def yaw_of(quat):
  w, _, _, z = quat
  return 2 * jnp.arctan2(z, w)


def _rows(tree, rows):
  return jax.tree_util.tree_map(lambda x: x[rows], tree)


@functools.lru_cache(maxsize=None)
def _outcomes(name):
  """{None: the expert's Outcome, plan: that plan's Outcome} from one jitted rollout of every episode."""
  env = task_env(name)
  start = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(7), EPISODES),
                                      spread_variations(env.variation_count))
  plan_start = _rows(start, slice(None, None, EPISODES // PLAN_EPISODES))
  plans = list(_PLANS.get(name, {}).items())
  actions = [start.info["expert_actions"]] + [jnp.asarray(batched(env, plan_start), jnp.float32)
                                              for _, batched in plans]
  for (plan, _), a in zip(plans, actions[1:]):
    if a.ndim != 3 or a.shape[0] != PLAN_EPISODES or a.shape[2] != env.action_size:
      raise ValueError(f"plan {plan.__name__} of {name} gave actions of shape {a.shape}, expected "
                       f"({PLAN_EPISODES}, steps, {env.action_size})")
  steps = max(a.shape[1] for a in actions)
  lengths = jnp.concatenate([jnp.full(len(a), a.shape[1]) for a in actions])
  padded = jnp.concatenate([jnp.pad(a, ((0, 0), (0, steps - a.shape[1]), (0, 0))) for a in actions])
  states = jax.tree_util.tree_map(lambda *x: jnp.concatenate(x), start, *[plan_start] * len(plans))

  def run(state, actions, lengths):
    def body(state, t):
      moved = jax.vmap(env.step)(state, actions[:, t])
      # A plan shorter than the longest stops where it ends.
      return env_lib.where_episodes(t >= lengths, state, moved), None
    return jax.lax.scan(body, state, jnp.arange(actions.shape[1]))[0]

  final = jax.jit(run)(states, padded, lengths)
  results = {None: Outcome(env, start, _rows(final, slice(0, EPISODES)))}
  for k, (plan, _) in enumerate(plans):
    rows = slice(EPISODES + k * PLAN_EPISODES, EPISODES + (k + 1) * PLAN_EPISODES)
    results[plan] = Outcome(env, plan_start, _rows(final, rows))
  return results


def outcome(name, plan=None) -> Outcome:
  """(env, start, final) of the expert (plan None) or of a registered plan of task `name`."""
  results = _outcomes(name)
  if plan not in results:
    raise KeyError(f"plan {plan!r} is not registered for {name}: decorate it with @plan_for({name!r})")
  return results[plan]


def check_expert_succeeds_and_task_starts_unsolved(name):
  env, start, final = outcome(name)
  assert not np.any(np.asarray(start.info["success"])), "solved at reset"
  np.testing.assert_array_equal(np.asarray(start.info["episode"].variation), spread_variations(env.variation_count))
  success = np.asarray(final.info["success"])
  assert success.mean() >= 0.95, f"expert success {success.mean():.2f}; failed episodes {np.flatnonzero(~success)}"
  assert np.all(np.asarray(final.done)[success])
  assert not np.any(np.asarray(final.info["invalid_action"]))


def check_wrong_behaviour_fails(name, wrong_plan):
  final = outcome(name, wrong_plan).final
  assert np.asarray(final.info["success"]).mean() <= 0.05


def check_instructions_cover_every_variation(name):
  env = task_env(name)
  for v in range(env.variation_count):
    texts = env.task.instructions(v)
    assert len(texts) >= 2 and len(set(texts)) == len(texts)
    assert all(t and "{" not in t and "}" not in t for t in texts)
  with pytest.raises(ValueError, match="variations 0"):
    env.task.instructions(env.variation_count)


def task_tests(name, wrong_plan, *more_wrong_plans):
  """The three standard tests of task `name`, grouped on one xdist worker; test_wrong_behaviour checks
  `wrong_plan` and each of `more_wrong_plans` (same signature) as its own case."""
  plans = (wrong_plan,) + more_wrong_plans
  for plan in plans:
    _register_episode_plan(name, plan)

  @rollout_test(name)
  def test_expert():
    check_expert_succeeds_and_task_starts_unsolved(name)

  @rollout_test(name)
  @pytest.mark.parametrize("plan", plans, ids=[f"plan{k}" for k in range(len(plans))])
  def test_wrong_behaviour(plan):
    check_wrong_behaviour_fails(name, plan)

  def test_instructions():
    check_instructions_cover_every_variation(name)

  return test_expert, test_wrong_behaviour, test_instructions
