"""Closed-loop evaluation: the scripted expert scores ~100% and a random policy ~0% on reach_target,
runs are deterministic for a seed and balanced over variations, the learned-policy evaluator runs
end to end from a tiny checkpoint, and the online history window matches the training windows.

Compiling a task's env programs costs ~1 minute on CPU: the expert and random agents share them (a
noisy expert with noise 0 / 1), and the policy test compiles one more.
"""

import dataclasses
import json
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct.data.tokenizer import Tokenizer
from mjx_instruct.eval import evaluator as ev
from mjx_instruct.eval import report, runner, stats
from mjx_instruct.tasks import env as env_lib
from mjx_instruct.train import config as config_lib
from mjx_instruct.train import data_source, trainer
from mjx_instruct.train.model import BCModel
import multihost

pytestmark = pytest.mark.xdist_group("eval")

TASK = "reach_target"
CAMERAS = ("wrist", "left_shoulder", "right_shoulder")


def test_wilson_interval():
  low, high = stats.wilson_interval(0, 500)
  assert low == 0.0 and 0.007 < high < 0.008
  low, high = stats.wilson_interval(50, 100)
  assert abs(low - 0.4038) < 1e-3 and abs(high - 0.5962) < 1e-3
  assert stats.wilson_interval(10, 10)[1] == 1.0 and stats.wilson_interval(0, 0) == (0.0, 1.0)


@pytest.fixture(scope="module")
def scripted():
  env = env_lib.make(TASK, render=False)
  config = ev.EvalConfig(episodes=24, batch=16, seed=3)  # two chunks, the second partly used
  return ev.TaskEvaluator(env, config, Tokenizer(length=16)), env


def _reader(needs_images=False):
  """Stands in for a policy (reads instructions); refused before anything compiles."""
  return ev.Agent(init=lambda n: (), act=lambda *a: None, needs_images=needs_images)


def test_agents_the_env_cannot_serve_are_refused():
  env = env_lib.make("push_buttons", render=False)
  config = ev.EvalConfig(episodes=4, batch=4)
  with pytest.raises(ValueError, match=r"push_buttons's instructions need up to 20 tokens.*encoder.text_length"):
    ev.TaskEvaluator(env, config, Tokenizer(length=16), agents=[(_reader(), None)])
  with pytest.raises(ValueError, match="needs images.*render=True"):
    ev.TaskEvaluator(env, config, Tokenizer(length=32), agents=[(_reader(needs_images=True), None)])
  expert = runner.reference_specs()["expert"]
  with pytest.raises(ValueError, match="share their env_key"):
    runner.task_evaluator("push_buttons", [expert, dataclasses.replace(expert, image_size=64)], config)


def test_expert_succeeds_and_random_fails(scripted):
  evaluator, env = scripted
  expert = evaluator.run_expert(ev.EXPERT_NOISE)
  random = evaluator.run_expert(ev.RANDOM_NOISE)
  assert expert["success"].mean() >= 0.95 and np.all(expert["length"] == 1)
  assert random["success"].mean() <= 0.1 and np.all(random["length"][~random["success"]] == env.max_steps)
  np.testing.assert_array_equal(expert["variation"], np.arange(24) % env.variation_count)
  summary = report.task_summary(TASK, expert, {"seen_instructions": {TASK: [[v, 0] for v in range(20)]}})
  assert summary["episodes"] == 24 and summary["ci_low"] > 0.8
  assert summary["seen"]["episodes"] + summary["unseen"]["episodes"] == 24


def test_evaluation_is_deterministic_for_a_seed(scripted):
  evaluator, _ = scripted
  a, b = evaluator.run_expert(0.5), evaluator.run_expert(0.5)
  for key in ("success", "length", "paraphrase"):
    np.testing.assert_array_equal(a[key], b[key])
  with pytest.raises(ValueError, match="probability"):
    evaluator.run_expert(-1.0)
  with pytest.raises(ValueError, match="not among the TaskEvaluator's `agents`"):
    evaluator.run(_reader(), None)


def test_the_experts_actions_through_the_agent_interface_score_like_the_expert(scripted):
  """An agent that replays the expert's plan (its params) runs through act and step as a policy does,
  and gets the expert's episodes exactly."""
  _, env = scripted
  config = ev.EvalConfig(episodes=16, batch=16, seed=3)  # the fixture's env programs, from the persistent cache
  replay = ev.Agent(init=lambda n: jnp.zeros(n, jnp.int32),
                    act=lambda plan, t, *_: (plan[jnp.arange(plan.shape[0]), jnp.minimum(t, plan.shape[1] - 1)], t + 1),
                    needs_images=False, reads_instructions=False)
  plan = np.zeros((16, env.max_steps, 8), np.float32)  # stands in for the shapes while compiling
  evaluator = ev.TaskEvaluator(env, config, Tokenizer(length=16), agents=[(replay, plan)])
  plan = evaluator.initial_states(0).info["expert_actions"]
  expert, replayed = evaluator.run_expert(ev.EXPERT_NOISE), evaluator.run(replay, plan)
  assert expert["success"].mean() >= 0.95
  for key in ("success", "length", "variation", "paraphrase", "invalid"):
    np.testing.assert_array_equal(replayed[key], expert[key])
  wrong = evaluator.run(replay, jnp.roll(plan, 1, axis=0))  # each episode given its neighbour's plan
  assert wrong["success"].mean() < 0.5


def test_two_hosts_evaluate_like_one(scripted, tmp_path):
  """`mjx-instruct eval` as two jax.distributed processes (one CPU device each): the episodes split over
  the hosts score as on one device, and process 0 alone writes the results."""
  evaluator, _ = scripted
  out = tmp_path / "eval"
  outputs = multihost.run_as_hosts(
      [sys.executable, "-m", "mjx_instruct.cli", "eval", "--agents", "expert,random", "--tasks", TASK,
       "--episodes", "24", "--batch", "16", "--seed", "3", "--out", str(out)], tmp_path)
  assert all("devices: 2 x cpu" in text for text in outputs)
  results = json.load(open(out / "results.json"))
  assert len(results["meta"]["devices"]) == 2
  for name, noise in runner.REFERENCE_NOISE.items():
    one = report.task_summary(TASK, evaluator.run_expert(noise), None)
    two = results["results"][name][TASK]
    for key in ("success", "mean_length", "per_variation"):
      assert two[key] == json.loads(json.dumps(one[key])), (name, key)


def test_instruction_table_covers_every_paraphrase(scripted):
  _, env = scripted
  tokenizer = Tokenizer(length=16)
  tokens, padding = ev.instruction_table(env, tokenizer)
  assert tokens.shape == (env.variation_count, int(env.paraphrase_counts.max()), 16)
  ids, _ = tokenizer(env.instruction(7, 2))
  np.testing.assert_array_equal(tokens[7, 2], ids[0])


def _tiny_model():
  config = config_lib.apply_overrides(config_lib.get_config("debug"), ["policy.context=3"])
  return BCModel.create(config, 32)


def test_history_window_matches_training_windows():
  """Three policy steps through the online buffers give the windows the sampler builds offline from
  the same trajectory (features, proprio, prev_actions, step_mask)."""
  model = _tiny_model()
  agent = ev.policy_agent(model, CAMERAS)
  trainable, frozen = jax.jit(model.init)(jax.random.key(0))
  rng = np.random.default_rng(0)
  images = rng.integers(0, 256, (3, 2, 3, 32, 32, 3), np.uint8)      # [T, N, K, H, W, 3]
  proprio = rng.uniform(size=(3, 2, 4)).astype(np.float32)
  tokens, padding = np.full((2, 16), 1000, np.int32), np.zeros((2, 16), np.float32)
  carry, features, actions = agent.init(2), [], []
  for t in range(3):
    obs = {"rgb": {c: images[t, :, k] for k, c in enumerate(CAMERAS)}, "proprio": proprio[t]}
    action, carry = agent.act((trainable, frozen), carry, obs, tokens, padding, None)
    features.append(model.features(BCModel.encoder_params(trainable, frozen), images[t][:, None], tokens, padding)[:, 0])
    actions.append(action)
  source = loader_source(np.stack(features, 1), np.stack(proprio, 1), np.stack(actions, 1), tokens, padding)
  window = data_source.WindowSampler([source], 3, 2, 0).windows(np.array([2, 5]))  # step 2 of both episodes
  np.testing.assert_allclose(carry.features, window["features"], rtol=1e-5, atol=1e-6)
  np.testing.assert_allclose(carry.proprio, window["proprio"])
  np.testing.assert_allclose(carry.prev_actions, window["prev_actions"], rtol=1e-6)
  np.testing.assert_array_equal(carry.step_mask, window["step_mask"])


def loader_source(features, proprio, actions, tokens, padding):
  from mjx_instruct.data.loader import TaskSource
  n, steps = actions.shape[:2]
  return TaskSource(name=TASK, task_id=0, per_step={"features": np.asarray(features)}, proprio=np.asarray(proprio),
                    actions=np.asarray(actions), lengths=np.full(n, steps, np.int32), tokens=tokens,
                    padding_mask=padding, variation=np.zeros(n, np.int32))


def test_policy_evaluator_end_to_end(tmp_path):
  config = config_lib.apply_overrides(config_lib.get_config("debug"), [
      "steps=4", "checkpoint_every=2", "log_every=2", "encoder.features.pretrained=false"])
  sources = data_source.synthetic_sources(1, 4, 2, cameras=3, image_size=32)
  demos = trainer.Demonstrations(sources, sources, 32, CAMERAS, {"tasks": [TASK]})
  run_dir, out_dir = str(tmp_path / "run"), str(tmp_path / "eval")
  trainer.train(config, run_dir, demos, progress=False, log=lambda *a: None)
  trained = runner.load_trained(run_dir, "best")
  assert trained.step in (2, 4) and trained.model.encoder.trainable
  eval_config = ev.EvalConfig(episodes=4, batch=4, gif_episodes=1)
  specs = runner.policy_and_reference_specs(trained, ("policy", "expert"))  # one compiled env for both
  result = runner.evaluate_agents(specs, [TASK], eval_config, trained.manifest, out_dir=out_dir, log=lambda *a: None)
  summary = result["policy"][TASK]
  assert summary["episodes"] == 4 and 0.0 <= summary["success"] <= 1.0 and summary["mean_length"] >= 1
  assert result["expert"][TASK]["success"] >= 0.75 and result["expert"][TASK]["mean_length"] < 2
  with open(os.path.join(out_dir, "results.json")) as f:
    assert json.load(f)["results"]["policy"][TASK]["episodes"] == 4
  assert "| reach_target | policy |" in open(os.path.join(out_dir, "results.md")).read()
  assert any(name.endswith(".gif") for name in os.listdir(os.path.join(out_dir, "gifs", "policy")))
  with pytest.raises(ValueError, match="already exists"):
    runner.evaluate_agents({"policy": runner.policy_spec(trained)}, [TASK], eval_config, out_dir=out_dir)
  with pytest.raises(ValueError, match="no checkpoints"):
    runner.load_trained(str(tmp_path))


def test_tasks_compiled_ahead_in_threads_report_like_one_at_a_time():
  """compile_workers > 1 compiles later tasks in threads while earlier ones run; the report is the same,
  in task order. (The second pass compiles from the persistent cache that conftest turns on.) An agent's
  act compiles once for both tasks: here one that holds the gripper where it is, in the experts' envs."""
  hold = ev.Agent(init=lambda n: (),
                  act=lambda params, carry, obs, *_: (jnp.concatenate(
                      [obs["gripper_pose"], jnp.ones_like(obs["gripper_pose"][:, :1])], axis=1), carry),
                  needs_images=False, reads_instructions=False)
  specs = dict(runner.reference_specs(), hold=runner.AgentSpec(hold, None, 32, CAMERAS, 16))
  tasks = ["push_button", TASK]
  # The scripted fixture's batch and seed: reach_target's env programs then come from the persistent cache.
  config = ev.EvalConfig(episodes=16, batch=16, seed=3)
  one = runner.evaluate_agents(specs, tasks, config, log=lambda *a: None)
  threaded = runner.evaluate_agents(specs, tasks, config, compile_workers=2, log=lambda *a: None)
  for name in specs:
    assert list(threaded[name]) == tasks
    for task in tasks:
      for key in ("success", "mean_length", "per_variation"):
        assert threaded[name][task][key] == one[name][task][key]
  assert one["expert"][TASK]["success"] >= 0.75 and one["hold"][TASK]["success"] == 0
  for report_ in (one, threaded):  # whichever task's evaluator asked first compiled the act
    assert sorted(s["act_compile_s"] > 0 for s in report_["hold"].values()) == [False, True]
  done = []

  def stop_after_first(task, summaries):  # what experiments do: save each task, stop when out of time
    done.append((task, summaries["expert"]["success"]))
    raise TimeoutError("out of time")

  with pytest.raises(TimeoutError):
    runner.evaluate_agents(specs, tasks, config, compile_workers=2, task_done=stop_after_first, log=lambda *a: None)
  assert done == [(tasks[0], one["expert"][tasks[0]]["success"])]
  with pytest.raises(ValueError, match="compile_workers"):
    runner.evaluate_agents(specs, tasks, config, compile_workers=0)
