"""Behaviour-cloning training: configs, the (seed, step)-pure window sampler, 8-device data parallelism,
kill/resume, restore onto another device count, config refusal, logs.

Runs on tiny synthetic demonstrations (features of the "debug" config's encoder width), so every
compile is seconds. Multi-device checks run in a subprocess with 8 fake CPU devices, because this
process initialised jax with one.
"""

import json
import os
import subprocess
import sys
import textwrap
import time

import jax
import numpy as np
import pytest

from mjx_instruct.data import loader as loader_lib
from mjx_instruct.train import checkpoint as ckpt
from mjx_instruct.train import config as config_lib
from mjx_instruct.train import data_source, metrics_log, trainer
import multihost

pytestmark = pytest.mark.xdist_group("train")

OVERRIDES = ["steps=12", "checkpoint_every=4", "log_every=4", "keep_checkpoints=1", "keep_best=1"]
FEATURES = 64  # the debug encoder: depth 2 x width 32


def _config(*extra):
  return config_lib.apply_overrides(config_lib.get_config("debug"), OVERRIDES + list(extra))


def _demos():
  """The same tiny demonstrations in every process (the subprocess scripts rebuild them)."""
  train = data_source.synthetic_sources(2, 5, 3, cameras=3, feature_dim=FEATURES, seed=0)
  val = data_source.synthetic_sources(1, 2, 3, cameras=3, feature_dim=FEATURES, seed=1)
  return trainer.Demonstrations(train, val, image_size=16, cameras=("wrist", "left_shoulder", "right_shoulder"),
                                manifest={"tasks": ["synthetic"]})


_PRELUDE = """
import sys, json
sys.path.insert(0, {tests!r})
import mjx_instruct
import jax, numpy as np
import test_train as t
from mjx_instruct.train import config as config_lib, parallel, step as step_lib, trainer, checkpoint as ckpt
"""


def _run_script(body: str, devices: int = 1, timeout: int = 240) -> subprocess.CompletedProcess:
  env = dict(os.environ)
  if devices > 1:
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={devices}").strip()
  script = _PRELUDE.format(tests=os.path.dirname(__file__)) + textwrap.dedent(body)
  return subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=timeout)


def _params(state):
  return jax.tree.leaves(jax.device_get(state.params))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
  run_dir = str(tmp_path_factory.mktemp("uninterrupted"))
  return trainer.train(_config(), run_dir, _demos(), progress=False, log=lambda *a: None)


def test_overrides_parse_by_field_type():
  cfg = config_lib.apply_overrides(config_lib.get_config("paper"), [
      "policy.width=128", "optim.learning_rate=1e-3", "encoder.features.finetune=true",
      "data.tasks=reach_target,push_button", "encoder.cache_on_disk=no"])
  assert cfg.policy.width == 128 and cfg.optim.learning_rate == 1e-3 and cfg.encoder.features.finetune
  assert cfg.data.tasks == ("reach_target", "push_button") and not cfg.encoder.cache_on_disk
  assert config_lib.from_dict(json.loads(config_lib.to_json(cfg))) == cfg
  for bad, message in [("policy.wdth=3", "unknown setting"), ("policy.width=wide", "expected int"),
                       ("policy=3", "group of settings"), ("steps", "key=value")]:
    with pytest.raises(ValueError, match=message):
      config_lib.apply_overrides(cfg, [bad])
  with pytest.raises(ValueError, match="unknown config"):
    config_lib.get_config("nope")


def test_sampler_is_a_pure_function_of_seed_and_step():
  sources = _demos().train
  a = data_source.WindowSampler(sources, context=3, global_batch=6, seed=5)
  b = data_source.WindowSampler(sources, context=3, global_batch=6, seed=5)
  for step in (0, 3, 17):  # 17 * 6 windows wraps several epochs
    full = a.batch(step)
    np.testing.assert_array_equal(full["features"], b.batch(step)["features"])
    halves = [b.batch(step, slice(0, 3)), b.batch(step, slice(3, 6))]
    np.testing.assert_array_equal(full["actions"], np.concatenate([h["actions"] for h in halves]))
  other = data_source.WindowSampler(sources, context=3, global_batch=6, seed=6)
  assert not np.array_equal(a.batch(0)["episode"], other.batch(0)["episode"]) or \
      not np.array_equal(a.batch(0)["step"], other.batch(0)["step"])
  # Each epoch visits every window once.
  ids = np.concatenate([a.window_ids(s) for s in range(a.num_windows // 6)])
  assert len(ids) == len(set(ids.tolist()))


def test_feature_table_rows_select_the_same_windows():
  """Training on cached features keeps them on the device and sends rows; those rows give the same windows."""
  import jax.numpy as jnp
  from mjx_instruct.train import step as step_lib
  sampler = data_source.WindowSampler(_demos().train, context=3, global_batch=6, seed=5)
  table = sampler.feature_table()
  for step in (0, 5):
    full, rows = sampler.batch(step), sampler.batch(step, table_rows=True)
    assert "features" not in rows and rows["table_rows"].dtype == np.int32
    np.testing.assert_array_equal(rows["actions"], full["actions"])
    resolved = step_lib.with_feature_table(lambda state, batch: batch["features"])(
        None, step_lib.step_inputs(rows), jnp.asarray(table))
    np.testing.assert_array_equal(np.asarray(resolved), full["features"])


def test_windows_follow_the_data_stage_convention():
  """Right-aligned windows, zero padding in front, prev_actions shifted by one: the same arrays the
  data stage's WindowLoader builds for the same (task, episode, step)."""
  sources = _demos().train
  loader = loader_lib.WindowLoader(sources, batch_size=16, history=3, seed=0)
  theirs = next(loader)
  sampler = data_source.WindowSampler(sources, context=3, global_batch=16, seed=0)
  lookup = {(int(s), int(e), int(t)): i for i, (s, e, t) in
            enumerate(zip(sampler.window_source, sampler.window_episode, sampler.window_step))}
  ids = [lookup[(int(s), int(e), int(t))] for s, e, t in zip(theirs["task_id"], theirs["episode"], theirs["step"])]
  ours = sampler.windows(np.asarray(ids))
  for key in ("features", "tokens", "padding_mask", "proprio", "prev_actions", "actions", "step_mask", "variation"):
    np.testing.assert_array_equal(ours[key], theirs[key], err_msg=key)
  first = np.flatnonzero(ours["step"] == 0)[0]
  np.testing.assert_array_equal(ours["step_mask"][first], [0, 0, 1])
  np.testing.assert_array_equal(ours["prev_actions"][first], 0)


def test_training_lowers_the_loss_and_logs(uninterrupted):
  rows = metrics_log.read_jsonl(os.path.join(uninterrupted.run_dir, "metrics.jsonl"))
  train_rows = [r for r in rows if r["kind"] == "train"]
  assert [r["step"] for r in train_rows] == [4, 8, 12]
  assert train_rows[-1]["loss"] < train_rows[0]["loss"] and all(r["all_finite"] == 1.0 for r in train_rows)
  assert {r["step"] for r in rows if r["kind"] == "val"} == {4, 8, 12}
  events = [os.path.join(uninterrupted.run_dir, "tensorboard", f)
            for f in os.listdir(os.path.join(uninterrupted.run_dir, "tensorboard"))]
  records = metrics_log.read_records(events[0])
  assert b"brain.Event:2" in records[0] and any(b"train/loss" in r for r in records[1:])
  assert metrics_log.crc32c(b"123456789") == 0xE3069283  # the CRC-32C check value


def test_keeps_latest_and_best_checkpoints(uninterrupted):
  manager = ckpt.make_manager(uninterrupted.run_dir, read_only=True)
  steps = manager.all_steps()
  losses = {s: manager.metrics(s)["val_loss"] for s in steps}
  assert 12 in steps and len(steps) <= 2
  best = ckpt.resolve_step(manager, "best")
  assert losses[best] == min(losses.values())
  saved_config = config_lib.from_dict(ckpt.read_json(manager, 12, "config"))
  assert saved_config == _config() and ckpt.read_json(manager, 12, "manifest")["tasks"] == ["synthetic"]
  manager.close()


def test_refuses_a_run_dir_with_another_config(uninterrupted):
  config_path = os.path.join(uninterrupted.run_dir, trainer.CONFIG_FILE)
  before = open(config_path).read()
  with pytest.raises(ValueError, match=r"policy.width: 32 != 48"):
    trainer.train(_config("policy.width=48"), uninterrupted.run_dir, _demos(), progress=False, log=lambda *a: None)
  assert open(config_path).read() == before and 12 in ckpt.make_manager(uninterrupted.run_dir, read_only=True).all_steps()


def test_resume_after_kill_equals_uninterrupted(uninterrupted, tmp_path):
  run_dir = str(tmp_path / "killed")
  killed = _run_script(f"""
    import os, signal
    def kill(step, state):
      if step == 10:  # the step-8 save may still be in flight
        os.kill(os.getpid(), signal.SIGKILL)
    trainer.train(t._config(), {run_dir!r}, t._demos(), progress=False, log=lambda *a: None, on_step=kill)
  """)
  assert killed.returncode == -9, killed.stderr[-3000:]
  resumed = trainer.train(_config(), run_dir, _demos(), progress=False, log=lambda *a: None)
  assert resumed.resumed_from in (4, 8) and resumed.step == 12
  for a, b in zip(_params(resumed.state), _params(uninterrupted.state)):
    np.testing.assert_array_equal(a, b)


def test_deadline_stops_in_stages_that_end_like_one_run(uninterrupted, tmp_path):
  run_dir, quiet = str(tmp_path / "staged"), dict(progress=False, log=lambda *a: None)
  first = trainer.train(_config(), run_dir, _demos(), deadline=time.monotonic(), **quiet)
  assert not first.complete and first.step == 1
  assert 1 in ckpt.make_manager(run_dir, read_only=True).all_steps()
  second = trainer.train(_config(), run_dir, _demos(), **quiet)
  assert second.complete and second.resumed_from == 1 and second.step == 12
  for a, b in zip(_params(second.state), _params(uninterrupted.state)):
    np.testing.assert_array_equal(a, b)


def test_eight_devices_match_one_and_restore_across_device_counts(uninterrupted, tmp_path):
  """Same global batch on 1 and 8 devices: same loss and update. The 1-device run's checkpoint
  restores onto 8 devices with identical parameters."""
  result = _run_script(f"""
    config = t._config()
    demos = t._demos()
    from mjx_instruct.train.model import BCModel
    from mjx_instruct.train.data_source import WindowSampler
    model = BCModel.create(config, demos.image_size)
    optimizer = step_lib.make_optimizer(config.optim, config.steps)
    batch = WindowSampler(demos.train, config.policy.context, config.global_batch, config.seed).batch(0)
    out = {{}}
    for devices in (1, 8):
      mesh = parallel.make_mesh(devices)
      rep = parallel.replicated(mesh)
      state = jax.jit(lambda r: step_lib.init_state(model, optimizer, r), out_shardings=rep)(jax.random.key(0))
      step = jax.jit(step_lib.make_train_step(model, optimizer, config),
                     in_shardings=(rep, parallel.batch_sharding(mesh)), out_shardings=(rep, rep))
      state, metrics = step(state, parallel.global_batch_array(batch, config.global_batch, mesh))
      out[devices] = (float(metrics["loss"]), float(metrics["grad_norm"]),
                      np.concatenate([np.ravel(x) for x in jax.tree.leaves(jax.device_get(state.params))]))
    assert len(jax.devices()) == 8
    np.testing.assert_allclose(out[8][0], out[1][0], rtol=1e-5)
    np.testing.assert_allclose(out[8][1], out[1][1], rtol=1e-4)
    np.testing.assert_allclose(out[8][2], out[1][2], rtol=1e-4, atol=1e-6)
    mesh = parallel.make_mesh(8)
    manager = ckpt.make_manager({uninterrupted.run_dir!r}, read_only=True)
    restored = ckpt.restore_state(manager, 12, trainer.abstract_state(model, optimizer, parallel.replicated(mesh)))
    leaf = jax.tree.leaves(restored.params)[0]
    assert len(leaf.sharding.device_set) == 8
    np.save({str(tmp_path / "restored8.npy")!r},
            np.concatenate([np.ravel(x) for x in jax.tree.leaves(jax.device_get(restored.params))]))
  """, devices=8)
  assert result.returncode == 0, result.stderr[-3000:]
  restored = np.load(tmp_path / "restored8.npy")
  np.testing.assert_array_equal(restored, np.concatenate([np.ravel(x) for x in _params(uninterrupted.state)]))


def test_two_hosts_train_like_one(uninterrupted, tmp_path):
  """Two processes joined by jax.distributed (one CPU device each, as two hosts would be) train to the
  parameters of the one-device run, into one run dir whose checkpoints and logs a later run resumes."""
  run_dir = tmp_path / "two_hosts"
  body = textwrap.dedent(f"""
    assert parallel.maybe_initialize_distributed() and jax.process_count() == 2 and len(jax.local_devices()) == 1
    result = trainer.train(t._config(), {str(run_dir)!r}, t._demos(), progress=False, log=lambda *a: None)
    np.save({str(tmp_path)!r} + f"/params{{jax.process_index()}}.npy",
            np.concatenate([np.ravel(x) for x in t._params(result.state)]))
  """)
  multihost.run_as_hosts([sys.executable, "-c", _PRELUDE.format(tests=os.path.dirname(__file__)) + body], tmp_path)
  # Process 0 alone writes the logs: one row per step and kind, with the one-device run's losses.
  raw = [json.loads(line) for line in open(run_dir / "metrics.jsonl")]
  single = metrics_log.read_jsonl(os.path.join(uninterrupted.run_dir, "metrics.jsonl"))
  assert [(m["step"], m["kind"]) for m in raw] == [(m["step"], m["kind"]) for m in single]
  for mine, theirs in zip(raw, single):
    for key in ("loss", "val_loss"):
      if key in mine:
        np.testing.assert_allclose(mine[key], theirs[key], rtol=1e-4)
  # Both hosts hold the same parameters, those of one device up to summation order: Adam scales each
  # update to about the learning rate (5e-4), so order noise in a near-zero gradient moves that parameter
  # by up to that much a step; 12 steps moved none by more than 5e-5.
  expected = np.concatenate([np.ravel(x) for x in _params(uninterrupted.state)])
  hosts = [np.load(tmp_path / f"params{rank}.npy") for rank in range(2)]
  np.testing.assert_array_equal(hosts[0], hosts[1])
  np.testing.assert_allclose(hosts[0], expected, rtol=1e-4, atol=2e-4)
  restored = trainer.train(_config(), str(run_dir), _demos(), progress=False, log=lambda *a: None)
  assert restored.step == 12
  np.testing.assert_array_equal(np.concatenate([np.ravel(x) for x in _params(restored.state)]), hosts[0])


def test_a_coordinator_without_process_counts_is_refused_with_the_variables_to_set():
  """Outside a scheduler jax detects, the coordinator's address alone cannot start multi-host JAX."""
  env = {k: v for k, v in os.environ.items() if k not in ("JAX_NUM_PROCESSES", "JAX_PROCESS_ID")}
  for extra, message in [({}, "set JAX_NUM_PROCESSES (all processes) and JAX_PROCESS_ID"),
                         ({"JAX_NUM_PROCESSES": "two"}, "JAX_NUM_PROCESSES='two' is not an integer")]:
    result = subprocess.run([sys.executable, "-c", "import mjx_instruct\nfrom mjx_instruct.train import parallel\n"
                             "parallel.maybe_initialize_distributed()"],
                            env=dict(env, JAX_COORDINATOR_ADDRESS="127.0.0.1:1", **extra), capture_output=True,
                            text=True, timeout=120)
    assert result.returncode != 0 and message in result.stderr, result.stderr[-2000:]


def test_bad_inputs_give_clear_errors(tmp_path):
  demos = _demos()
  with pytest.raises(ValueError, match="not divisible by the 1 devices|global_batch"):
    config_lib.apply_overrides(_config(), ["global_batch=0"])
  with pytest.raises(ValueError, match="cameras"):
    trainer.train(_config("policy.num_cameras=2"), str(tmp_path / "a"), demos, progress=False)
  with pytest.raises(ValueError, match="warmup_steps"):
    trainer.train(_config("optim.warmup_steps=50"), str(tmp_path / "b"), demos, progress=False)
  with pytest.raises(ValueError, match="data.path"):
    trainer.open_demonstrations(config_lib.DataConfig())


def test_bert_rl_text_tower_starts_from_the_shipped_minilm_weights():
  from mjx_instruct.data.tokenizer import default_model_dir
  from mjx_instruct.models import weights
  from mjx_instruct.train.model import BCModel
  config = config_lib.apply_overrides(config_lib.get_config("bert_rl"), [
      "encoder.features.model=tiny/16", "encoder.width=32", "encoder.depth=1", "encoder.heads=2",
      "encoder.text_length=16", "policy.width=32", "policy.depth=1", "policy.heads=2"])
  trainable, frozen = BCModel.create(config, 32).initial_params(jax.random.key(0))
  _, minilm = weights.load_bert_safetensors(default_model_dir() / "model.safetensors")
  assert "vision" in trainable["encoder"] and "bert" not in trainable["encoder"]
  for a, b in zip(jax.tree.leaves(frozen["encoder"]["bert"]), jax.tree.leaves(minilm)):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
