"""Demo datasets: generation, storage (resume, corruption, config mismatch), splits, loader windows, keyframes."""

import json
import pathlib
import re
import shutil

import jax
import numpy as np
import pytest

from mjx_instruct import cli
from mjx_instruct.data import augment, demos, keyframes, loader, splits, store
from mjx_instruct.tasks import env as env_lib

SIZE, BATCH = 32, 4
TASKS = ("reach_target", "push_button")
SPLITS = splits.SplitConfig.create(0.25, heldout_variations={"reach_target": [3]},
                                   heldout_paraphrases={"push_button": [3]})
REACH_SPLITS = splits.SplitConfig.create(0.25, heldout_variations={"reach_target": [3]})
CONFIG = demos.DemoConfig(tasks=TASKS, per_task=6, image_size=SIZE, batch=BATCH, seed=0, splits=SPLITS)
CLI_ARGS = ["demos", "--tasks", ",".join(TASKS), "--per-task", "6", "--size", str(SIZE), "--batch", str(BATCH),
            "--val-fraction", "0.25", "--holdout-variations", "reach_target:3", "--holdout-paraphrases",
            "push_button:3"]

pytestmark = pytest.mark.xdist_group("data")


class Interrupt(Exception):
  pass


def counting_factory(calls):
  def factory(task, *args):
    rollout = demos.rollout_fn(task, *args)

    def run(keys, variations):
      calls.append(task)
      return rollout(keys, variations)
    return run
  return factory


def checksums(root):
  manifest = json.loads((pathlib.Path(root) / store.MANIFEST).read_text())
  return {(t, c["name"], f): info["sha256"] for t, e in manifest["tasks"].items() for c in e["chunks"]
          for f, info in c["files"].items()}


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
  """A straight run, and a run interrupted after its first chunk then resumed; plus what the resume rolled out."""
  root = tmp_path_factory.mktemp("demos")
  straight, resumed = root / "straight", root / "resumed"
  demos.generate(CONFIG, straight)

  def stop_after_first(task, count):
    raise Interrupt

  with pytest.raises(Interrupt):
    demos.generate(CONFIG, resumed, progress=stop_after_first)
  interrupted_manifest = json.loads((resumed / store.MANIFEST).read_text())
  (resumed / "reach_target" / ".tmp-chunk_00001.999").mkdir()  # a writer killed mid-chunk leaves this
  (resumed / "reach_target" / ".tmp-chunk_00001.999" / "rgb.npy").write_bytes(b"partial")
  calls = []
  summary = demos.generate(CONFIG, resumed, rollout_factory=counting_factory(calls))
  return {"straight": straight, "resumed": resumed, "interrupted_manifest": interrupted_manifest,
          "resume_calls": calls, "resume_summary": summary}


def test_plan_balances_variations():
  np.testing.assert_array_equal(demos.targets_per_variation(4, 3, None), [3, 3, 3, 3])
  per_task = demos.targets_per_variation(20, None, 6)
  assert per_task.sum() == 6 and per_task.max() == 1
  assert np.all(np.diff(np.flatnonzero(per_task)) >= 3)  # evenly spaced, not the first six
  np.testing.assert_array_equal(demos.targets_per_variation(3, None, 7), [2, 2, 3])
  np.testing.assert_array_equal(demos.slot_variations(np.array([2, 1, 2])), [0, 1, 2, 0, 2])
  a, b = demos.episode_seeds(0, "x", 1, 0, 3), demos.episode_seeds(0, "x", 1, 1, 3)
  assert a.dtype == np.uint64 and len(set(a) | set(b)) == 6
  np.testing.assert_array_equal(a, demos.episode_seeds(0, "x", 1, 0, 3))
  with pytest.raises(ValueError, match="exactly one"):
    demos.DemoConfig(tasks=TASKS, per_task=3, per_variation=1)
  with pytest.raises(ValueError, match="unknown task"):
    demos.resolve_tasks("reach_target,no_such_task")


def test_counts_shapes_and_contents(datasets):
  ds = store.Dataset.open(datasets["straight"])
  assert ds.tasks == TASKS and ds.manifest["complete"]
  for task_id, task in enumerate(TASKS):
    env = demos.make_env(task, SIZE, False)
    n, s = 6, env.max_steps
    assert ds.num_episodes(task) == n and ds.task_meta(task)["task_id"] == task_id
    rgb = ds.array(task, "rgb")
    assert rgb.shape == (n, s, 3, SIZE, SIZE, 3) and rgb.dtype == np.uint8
    shapes = {"proprio": (n, s, 4), "gripper_pose": (n, s, 7), "actions": (n, s, 8), "tokens": (n, 64),
              "padding_mask": (n, 64), "length": (n,), "seed": (n,), "instruction": (n,)}
    for name, shape in shapes.items():
      assert ds.array(task, name).shape == shape, name
    lengths, variation = ds.load(task, "length"), ds.load(task, "variation")
    np.testing.assert_array_equal(np.sort(variation), np.flatnonzero(demos.targets_per_variation(
        env.variation_count, None, 6)))
    assert np.all(ds.load(task, "success")) and np.all((lengths >= 1) & (lengths <= s))
    rgb_all, actions = np.asarray(rgb), ds.load(task, "actions")
    # On disk a chunk's per-step arrays stop at its longest episode; reads pad with zeros to max_steps.
    first_chunk = ds.manifest["tasks"][task]["chunks"][0]
    assert first_chunk["files"]["rgb.npy"]["shape"][1] == lengths[:first_chunk["episodes"]].max() < s
    np.testing.assert_array_equal(rgb.gather(np.arange(n)[:, None], np.arange(s)[None, :]), rgb_all)
    for i, length in enumerate(lengths):
      assert rgb_all[i, :length].any() and not rgb_all[i, length:].any()  # zero-filled past the end
      assert not actions[i, length:].any()
    texts, paraphrase = ds.load(task, "instruction"), ds.load(task, "paraphrase")
    for i in range(n):
      assert texts[i] == env.instruction(int(variation[i]), int(paraphrase[i]))
    assert ds.totals(task)["episodes"] == n and ds.totals(task)["attempts"] >= n
    # Stored seeds replay their episodes exactly.
    keys = demos.seed_keys(ds.load(task, "seed")[:BATCH])
    # The rollout `generate` compiled (style named) serves this call too (style left to its default).
    assert demos.rollout_fn(task, BATCH, SIZE, False) is demos.rollout_fn(task, BATCH, SIZE, False, "default")
    steps, _ = jax.device_get(demos.rollout_fn(task, BATCH, SIZE, False)(keys, variation[:BATCH]))
    np.testing.assert_array_equal(steps["rgb"], rgb_all[:BATCH])
    np.testing.assert_array_equal(steps["actions"], actions[:BATCH])


def test_resume_after_interrupt_is_identical(datasets):
  interrupted = datasets["interrupted_manifest"]
  assert [len(interrupted["tasks"][t]["chunks"]) for t in TASKS] == [1, 0] and not interrupted["complete"]
  # The resumed run rolled out only the three missing chunks (each needed one attempt here).
  assert datasets["resume_calls"] == ["reach_target", "push_button", "push_button"]
  assert datasets["resume_summary"]["reach_target"].new_demos == 2
  assert not list((datasets["resumed"] / "reach_target").glob(".tmp-*"))
  assert checksums(datasets["resumed"]) == checksums(datasets["straight"])  # determinism for a seed


def test_orphan_chunk_adopted_without_rollouts(datasets, tmp_path):
  copy = tmp_path / "copy"
  shutil.copytree(datasets["straight"], copy)
  manifest = json.loads((copy / store.MANIFEST).read_text())
  manifest["tasks"]["push_button"]["chunks"].pop()  # killed after the chunk's rename, before the manifest update
  manifest["tasks"]["push_button"]["complete"] = manifest["complete"] = False
  (copy / store.MANIFEST).write_text(json.dumps(manifest))
  calls = []
  demos.generate(CONFIG, copy, rollout_factory=counting_factory(calls))
  assert calls == [] and checksums(copy) == checksums(datasets["straight"])


def test_other_seed_gives_other_data(tmp_path, datasets):
  config = demos.DemoConfig(tasks=("reach_target",), per_task=6, image_size=SIZE, batch=BATCH, seed=1,
                            splits=REACH_SPLITS)
  demos.generate(config, tmp_path / "seed1")
  a = store.Dataset.open(tmp_path / "seed1").load("reach_target", "seed")
  b = store.Dataset.open(datasets["straight"]).load("reach_target", "seed")
  assert not set(a.tolist()) & set(b.tolist())


def test_only_successful_episodes_are_kept(tmp_path):
  def flaky_factory(*args):
    rollout = demos.rollout_fn(*args)

    def run(keys, variations):
      steps, episodes = jax.device_get(rollout(keys, variations))
      return steps, dict(episodes, success=episodes["success"] & (keys[:, 1] % 2 == 0))  # odd seeds "fail"
    return run

  config = demos.DemoConfig(tasks=("reach_target",), per_task=6, image_size=SIZE, batch=BATCH, splits=REACH_SPLITS)
  summary = demos.generate(config, tmp_path / "flaky", rollout_factory=flaky_factory)
  ds = store.Dataset.open(tmp_path / "flaky")
  seeds = ds.load("reach_target", "seed")
  assert len(seeds) == 6 and np.all(seeds % 2 == 0)  # the low 32 bits are keys[:, 1]
  row = summary["reach_target"]
  assert row.attempts > row.successes >= 6 and row.success_rate < 1.0
  assert ds.totals("reach_target")["attempts"] == row.attempts

  def broken_factory(*args):
    rollout = flaky_factory(*args)

    def run(keys, variations):
      steps, episodes = rollout(keys, variations)
      return steps, dict(episodes, success=np.zeros_like(episodes["success"]))
    return run

  broken = demos.DemoConfig(tasks=("reach_target",), per_task=2, image_size=SIZE, batch=BATCH, max_attempts=2)
  with pytest.raises(RuntimeError, match="succeeded on only 0 of 8"):
    demos.generate(broken, tmp_path / "broken", rollout_factory=broken_factory)


def test_instructions_longer_than_the_token_length_are_refused_before_anything_is_written(tmp_path):
  config = demos.DemoConfig(tasks=("push_buttons",), per_task=2, image_size=SIZE, batch=BATCH, token_length=12)
  with pytest.raises(ValueError, match=r"push_buttons's 'default' instructions need up to 20 tokens, more than the "
                                       r"token length 12 \(e\.g\. .*\); set the dataset's token_length to at least 20"):
    demos.generate(config, tmp_path / "short")
  assert not (tmp_path / "short").exists()


def test_corruption_is_detected_naming_the_file(datasets, tmp_path):
  copy = tmp_path / "copy"
  shutil.copytree(datasets["straight"], copy)
  rgb = copy / "push_button" / "chunk_00000" / "rgb.npy"
  data = bytearray(rgb.read_bytes())
  data[-100] ^= 0xFF
  rgb.write_bytes(bytes(data))
  with pytest.raises(store.DatasetError, match=f"{re.escape(str(rgb))} is corrupted"):
    store.Dataset.open(copy)
  lazy = store.Dataset.open(copy, verify="lazy")  # checks sizes now, checksums on first load
  lazy.load("reach_target", "rgb")
  with pytest.raises(store.DatasetError, match=re.escape(str(rgb))):
    lazy.load("push_button", "rgb")
  actions = copy / "reach_target" / "chunk_00001" / "actions.npy"
  actions.write_bytes(actions.read_bytes()[:-7])
  with pytest.raises(store.DatasetError, match=f"{re.escape(str(actions))} has .* bytes.*truncated"):
    store.Dataset.open(copy, verify="size")
  (copy / store.MANIFEST).write_text((copy / store.MANIFEST).read_text()[:200])
  with pytest.raises(store.DatasetError, match="manifest.json is not valid JSON"):
    store.Dataset.open(copy)


def test_config_mismatch_and_foreign_folders_are_refused(datasets, tmp_path):
  before = checksums(datasets["straight"])
  other = demos.DemoConfig(tasks=TASKS, per_task=6, image_size=SIZE, batch=BATCH, seed=5, splits=SPLITS)
  with pytest.raises(store.DatasetError, match="different configuration.*seed: dataset has 0, this run asks 5"):
    demos.generate(other, datasets["straight"])
  assert checksums(datasets["straight"]) == before
  meta = json.loads((datasets["straight"] / store.MANIFEST).read_text())
  task_meta = {t: meta["tasks"][t]["meta"] for t in TASKS}
  with store.DatasetWriter(datasets["straight"], meta["config"], task_meta):
    with pytest.raises(store.DatasetError, match="another process is writing"):
      demos.generate(CONFIG, datasets["straight"])
  (tmp_path / "notes.txt").write_text("mine")
  with pytest.raises(store.DatasetError, match="not empty and has no manifest.json"):
    demos.generate(CONFIG, tmp_path)
  with pytest.raises(store.DatasetError, match="does not exist"):
    store.Dataset.open(tmp_path / "missing")
  unfinished = tmp_path / "unfinished"
  shutil.copytree(datasets["straight"], unfinished)
  manifest = json.loads((unfinished / store.MANIFEST).read_text())
  (unfinished / store.MANIFEST).write_text(json.dumps(dict(manifest, complete=False)))
  with pytest.raises(store.DatasetError, match="incomplete"):
    store.Dataset.open(unfinished)
  assert store.Dataset.open(unfinished, allow_incomplete=True).num_episodes("push_button") == 6


def test_cli_resumes_finished_dataset_and_refuses_mismatch(datasets, capsys):
  assert cli.main(CLI_ARGS + ["--out", str(datasets["straight"])]) == 0
  out = capsys.readouterr().out
  assert "reach_target" in out and "wrote 0 new demos" in out and "12 were already there" in out
  assert cli.main(CLI_ARGS[:-2] + ["--out", str(datasets["straight"])]) == 2
  assert "heldout_paraphrases" in capsys.readouterr().err


def test_splits_follow_the_manifest_rule(datasets):
  ds = store.Dataset.open(datasets["straight"])
  assert ds.config["splits"]["heldout_variations"] == {"reach_target": [3]}
  for task in TASKS:
    counts = ds.totals(task)["split_counts"]
    assert sum(counts.values()) == 6
    for name in splits.SPLITS:
      (source,) = loader.sources_from_dataset(ds, name, tasks=[task])
      assert len(source.episodes) == counts[name]
      if name == "unseen_variation":
        assert set(source.variation[source.episodes]) <= {3} and (task != "reach_target" or counts[name] == 1)
      if name == "unseen_paraphrase":
        assert set(ds.load(task, "paraphrase")[source.episodes]) <= {3}
  seeds = np.array([5, 250_001, 999_999, 1_000_003], np.uint64)
  codes = SPLITS.assign("reach_target", seeds, np.array([0, 0, 3, 1]), np.zeros(4, int))
  assert [splits.SPLITS[c] for c in codes] == ["validation", "train", "unseen_variation", "validation"]
  assert splits.parse_heldout(["a:0-2,5", "b:1"]) == {"a": [0, 1, 2, 5], "b": [1]}
  with pytest.raises(ValueError, match="TASK:0-9"):
    splits.parse_heldout(["push_buttons"])


def synthetic_source(name, task_id, lengths, steps=5, token_length=6):
  n = len(lengths)
  e, s = np.meshgrid(np.arange(n), np.arange(steps), indexing="ij")
  code = (100 * e + s + 1).astype(np.float32)  # > 0 everywhere, so padding zeros are recognisable
  valid = s < np.asarray(lengths)[:, None]
  images = (np.broadcast_to((code % 250)[:, :, None, None, None, None], (n, steps, 2, 3, 3, 3)) * valid[
      ..., None, None, None, None]).astype(np.uint8)
  actions = np.repeat(code[..., None], 8, axis=2) * valid[..., None]
  return loader.TaskSource(
      name=name, task_id=task_id, per_step={"images": images}, proprio=np.repeat(code[..., None], 4, axis=2),
      actions=actions, lengths=np.asarray(lengths, np.int32),
      tokens=np.tile(np.arange(n, dtype=np.int32)[:, None], (1, token_length)),
      padding_mask=np.zeros((n, token_length), np.float32), variation=np.arange(n, dtype=np.int32) % 2)


def test_windows_are_right_aligned_and_masked_at_episode_start():
  source = synthetic_source("a", 7, lengths=[5, 2, 3])
  batches = loader.WindowLoader([source], batch_size=10, history=4, seed=0)
  batch = next(batches)
  expected_keys = {"images", "tokens", "padding_mask", "proprio", "prev_actions", "actions", "step_mask",
                   "task_id", "variation", "episode", "step"}
  assert set(batch) == expected_keys
  assert batch["images"].shape == (10, 4, 2, 3, 3, 3) and batch["images"].dtype == np.uint8
  assert batch["actions"].shape == (10, 4, 8) and batch["tokens"].dtype == np.int32
  # Ten windows = every (episode, step) of the 5 + 2 + 3 valid steps exactly once.
  assert sorted(zip(batch["episode"], batch["step"])) == [(0, s) for s in range(5)] + [(1, 0), (1, 1)] + [
      (2, s) for s in range(3)]
  for i in range(10):
    e, t = int(batch["episode"][i]), int(batch["step"][i])
    steps = np.arange(t - 3, t + 1)
    np.testing.assert_array_equal(batch["step_mask"][i], steps >= 0)
    np.testing.assert_array_equal(batch["actions"][i, :, 0], np.where(steps >= 0, 100 * e + steps + 1, 0))
    np.testing.assert_array_equal(batch["prev_actions"][i, :, 0], np.where(steps >= 1, 100 * e + steps, 0))
    np.testing.assert_array_equal(batch["proprio"][i, :, 3], np.where(steps >= 0, 100 * e + steps + 1, 0))
    np.testing.assert_array_equal(batch["images"][i, :, 1, 2, 2, 0], np.where(steps >= 0, (100 * e + steps + 1) % 250,
                                                                                 0))
    assert batch["tokens"][i, 0] == e and batch["task_id"][i] == 7 and batch["variation"][i] == e % 2


def test_loader_seed_mixing_weights_and_endless_passes():
  sources = [synthetic_source("a", 0, [5, 4]), synthetic_source("b", 1, [3, 3, 3])]
  run = lambda seed, **kw: [next(it) for it in [loader.WindowLoader(sources, 16, seed=seed, **kw)] for _ in range(5)]
  a, b, c = run(0), run(0), run(1)
  for x, y in zip(a, b):
    for key in x:
      np.testing.assert_array_equal(x[key], y[key])
  assert any(not np.array_equal(x["episode"], y["episode"]) for x, y in zip(a, c))
  tasks = np.concatenate([x["task_id"] for x in a])
  assert 20 <= np.sum(tasks == 0) <= 60  # uniform over tasks, not over windows (9 vs 9 here anyway)
  only_b = run(0, task_weights=[0.0, 1.0])
  assert all(np.all(x["task_id"] == 1) for x in only_b)
  # 80 windows from 9 distinct ones: every pass is a permutation, so counts differ by at most one.
  _, counts = np.unique(np.concatenate([x["episode"] * 10 + x["step"] for x in only_b]), return_counts=True)
  assert len(counts) == 9 and counts.max() - counts.min() <= 1
  with loader.WindowLoader(sources, 16, seed=0, prefetch=2) as prefetched:
    for expected in a:
      np.testing.assert_array_equal(next(prefetched)["actions"], expected["actions"])
  with pytest.raises(ValueError, match="no episodes"):
    loader.WindowLoader([sources[0].replace(episodes=np.zeros(0, np.int64))], 4)


def test_loader_over_dataset_features_and_sharding(datasets):
  ds = store.Dataset.open(datasets["straight"])
  sources = loader.sources_from_dataset(ds, split=None)
  batch = next(loader.WindowLoader(sources, batch_size=8, seed=3))
  assert batch["images"].shape == (8, 4, 3, SIZE, SIZE, 3)
  rgb = {t: np.asarray(ds.array(t, "rgb")) for t in TASKS}
  for i in range(8):
    task, e, t = TASKS[batch["task_id"][i]], batch["episode"][i], batch["step"][i]
    np.testing.assert_array_equal(batch["images"][i, -1], rgb[task][e, t])
  # Cached features replace images under their own key.
  features = [s.replace(per_step={"features": np.ones(s.actions.shape[:2] + (3, 5), np.float32)}) for s in sources]
  assert next(loader.WindowLoader(features, batch_size=8))["features"].shape == (8, 4, 3, 5)
  indices_only = next(loader.WindowLoader([s.replace(per_step={}) for s in sources], batch_size=8, seed=3))
  assert "images" not in indices_only and "features" not in indices_only
  np.testing.assert_array_equal(indices_only["actions"], batch["actions"])
  mesh = jax.sharding.Mesh(np.array(jax.devices()[:1]), ("data",))
  sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("data"))
  sharded = next(loader.WindowLoader(sources, batch_size=8, seed=3, sharding=sharding,
                                     jitter=augment.JitterConfig()))
  assert isinstance(sharded["images"], jax.Array) and sharded["images"].sharding.is_equivalent_to(sharding, 6)
  np.testing.assert_array_equal(np.asarray(sharded["actions"]), batch["actions"])
  assert not np.array_equal(np.asarray(sharded["images"]), batch["images"])  # jittered


def test_rgb_jitter():
  rng = np.random.default_rng(0)
  images = rng.integers(0, 256, (4, 2, 3, 8, 8, 3), dtype=np.uint8)
  images[0] = 0
  out = np.asarray(augment.rgb_jitter(jax.random.PRNGKey(0), images, shared_axes=(1,)))
  assert out.dtype == np.uint8 and out.shape == images.shape
  assert not out[0].any() and not np.array_equal(out[1:], images[1:])
  np.testing.assert_array_equal(out, np.asarray(augment.rgb_jitter(jax.random.PRNGKey(0), images, shared_axes=(1,))))
  # Shared over the history axis: two identical frames of one sample stay identical.
  same = np.repeat(images[:, :1], 2, axis=1)
  jittered = np.asarray(augment.rgb_jitter(jax.random.PRNGKey(1), same, shared_axes=(1,)))
  np.testing.assert_array_equal(jittered[:, 0], jittered[:, 1])
  off = augment.JitterConfig(brightness=0.0, contrast=0.0, saturation=0.0)
  np.testing.assert_array_equal(np.asarray(augment.rgb_jitter(jax.random.PRNGKey(2), images, off)), images)
  with pytest.raises(ValueError, match="uint8"):
    augment.rgb_jitter(jax.random.PRNGKey(0), images.astype(np.float32))


def test_keyframe_rules_on_a_synthetic_trajectory():
  moving, still = np.full((1, 2), 0.5), np.zeros((1, 2))
  # move 10, dip (3 frames, a reversal), move 5, rest 15 (gripper closes at frame 25), move 10, rest 12.
  velocity = np.concatenate([moving.repeat(10, 0), still.repeat(3, 0), moving.repeat(5, 0), still.repeat(15, 0),
                             moving.repeat(10, 0), still.repeat(12, 0)])
  gripper = np.ones(len(velocity), bool)
  gripper[25:] = False
  np.testing.assert_array_equal(keyframes.discover_keyframes(gripper, velocity), [25, 54])
  # Without the gripper change the first rest is found where it starts.
  np.testing.assert_array_equal(keyframes.discover_keyframes(np.ones(len(velocity), bool), velocity), [18, 54])


@pytest.mark.xdist_group("data_keyframes")
def test_keyframes_recover_the_expert_macro_steps():
  env = env_lib.make("push_button", render=False)
  run = keyframes.dense_expert_rollout_fn(env)
  for seed in range(3):
    trajectory = keyframes.dense_expert_rollout(run, jax.random.PRNGKey(seed), seed)
    assert trajectory.success and len(trajectory.actions) == 2
    found = keyframes.discover_keyframes(trajectory.gripper_open, trajectory.arm_qvel)
    np.testing.assert_array_equal(trajectory.macro_step[found], np.arange(len(trajectory.actions)))
    actions = keyframes.keyframe_actions(trajectory, found)
    assert np.max(np.linalg.norm(actions[:, :3] - trajectory.actions[:, :3], axis=1)) < 0.01
    assert np.min(np.abs(np.sum(actions[:, 3:7] * trajectory.actions[:, 3:7], axis=1))) > 0.999
    np.testing.assert_array_equal(actions[:, 7], trajectory.actions[:, 7] >= 0.5)
