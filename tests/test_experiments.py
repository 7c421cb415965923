"""Every experiment script runs end to end at the "smoke" scale (demos -> encoder pretraining -> training ->
evaluation -> results.json, table and figure), and the cells it skips at that scale still build. The runs
share one output root, so demos and pretrained encoders are made once, and the persistent compilation
cache (conftest.py) shares compiled programs between experiments (a task's env programs between all of them)."""

import dataclasses
import importlib
import json
import os

import jax
import numpy as np
import pytest

from experiments import common

pytestmark = pytest.mark.xdist_group("experiments")

NAMES = ["e1_single_task", "e2_multi_task", "e3_instructions", "e4_unseen_instructions", "e5_tuned_instructions",
         "e6_encoder_scaling", "e7_ablations", "e8_sample_efficiency"]
INVESTIGATIONS = ["multitask_budget"]  # ours, not the paper's: same runner, own tables
SMOKE = common.SCALES["smoke"]


@pytest.fixture(scope="module")
def root(tmp_path_factory):
  return str(tmp_path_factory.mktemp("experiments"))


def test_every_script_is_listed_and_cells_are_unique():
  here = os.path.join(os.path.dirname(common.__file__))
  assert sorted(f[:-3] for f in os.listdir(here) if f.startswith("e") and f.endswith(".py")) == NAMES
  for name in NAMES + INVESTIGATIONS:
    experiment = importlib.import_module(f"experiments.{name}").EXPERIMENT
    assert experiment.name == name
    for scale in ("cpu", "cpu128", "gpu", "paper"):
      cells = experiment.cells(common.SCALES[scale], (0, 1))
      assert cells and len({common.slug(c.key) for c in cells}) == len(cells)
      assert all(c.method in common.METHODS for c in cells)


def test_e5_has_the_single_paraphrase_control_for_instructrl_only():
  from experiments import e5_tuned_instructions as e5
  cells = e5.cells(common.SCALES["gpu"], (0,))
  control = [c for c in cells if c.demos.instructions == "default_first"]
  assert [(c.method, c.train_tasks) for c in control] == [("InstructRL", (t,)) for t in e5.TASKS]
  assert {c.column for c in control} == {f"{t} Default, 1st paraphrase only" for t in e5.TASKS}
  assert not any(e5.CONTROL[1] in column for row in e5.EXPERIMENT.paper.values() for column in row)


@pytest.mark.parametrize("scale", ["gpu", "cpu"])
def test_cells_that_would_train_the_same_policy_are_found(scale):
  ctx = common.Context(out="unused", cache="unused", scale=common.SCALES[scale], deadline=0)
  for name in NAMES:
    cells = importlib.import_module(f"experiments.{name}").EXPERIMENT.cells(ctx.scale, (0, 1))
    expected = {f"{row}-s{seed}": f"fusion: joint (default)-s{seed}" for row in ("history 4", "layers: all")
                for seed in (0, 1)} if name == "e7_ablations" else {}
    if name == "e7_ablations" and scale == "cpu":  # a 4-block encoder: its last third is its last block
      expected.update({f"layers: last third-s{seed}": f"layers: last-s{seed}" for seed in (0, 1)})
    assert common.twins(ctx, cells) == expected


def test_tasks_option_runs_any_experiment_on_other_tasks_and_says_so(capsys):
  import argparse
  parser = argparse.ArgumentParser()
  scale = common.scale_with_tasks(common.SCALES["cpu"], "open_drawer,turn_tap", parser)
  e3 = importlib.import_module("experiments.e3_instructions").EXPERIMENT
  assert {c.column for c in e3.cells(scale, (0,))} == {"open_drawer", "turn_tap"}
  e5 = importlib.import_module("experiments.e5_tuned_instructions").EXPERIMENT
  assert {c.train_tasks for c in e5.cells(scale, (0,))} == {("open_drawer",), ("turn_tap",)}
  assert "only tasks open_drawer, turn_tap (not the paper's list)" in scale.describe()
  assert common.scale_with_tasks(scale, None, parser) is scale
  with pytest.raises(SystemExit):
    common.scale_with_tasks(scale, "open_drawer,no_such_task", parser)
  assert "no_such_task" in capsys.readouterr().err


def test_128px_scales_reuse_or_extend_the_cpu_encoder_and_say_so():
  ctx = {name: common.Context(out="unused", cache="/cache", scale=common.SCALES[name], deadline=0)
         for name in ("cpu", "cpu128", "cpu128_contrastive")}
  paths = {name: common.encoder_path(c, "m3ae", None, 64) for name, c in ctx.items()}
  assert paths["cpu128"] == paths["cpu"]  # the encoder pretrained for `cpu` serves 128 px cameras as it is
  contrastive, path = paths["cpu128_contrastive"]
  assert path != paths["cpu"][1]
  assert contrastive == dataclasses.replace(paths["cpu"][0], contrastive_loss_weight=1.0)
  assert contrastive.image_size == 64 and common.SCALES["cpu128_contrastive"].image_size == 128
  assert common.SCALES["cpu128_contrastive"].pretrain_config("clip").contrastive_loss_weight == 0
  header = common.SCALES["cpu128_contrastive"].describe()
  assert header.startswith("scale `cpu128_contrastive`: 128 px,") and "pretrained at 64 px, contrastive term 1" in header
  grid_ctx = common.Context(out="unused", cache="/cache", scale=common.SCALES["cpu128_contrastive_grid2"], deadline=0)
  assert common.encoder_path(grid_ctx, "m3ae", None, 64) == paths["cpu128_contrastive"]  # the same encoder
  assert "features mean + 2x2 grid pooled" in grid_ctx.scale.describe()
  e1 = importlib.import_module("experiments.e1_single_task").EXPERIMENT
  cells = {c.method: c for c in e1.cells(grid_ctx.scale, (0,))}
  grids = {m: common.train_config(grid_ctx, cells[m], "/data", "/enc").encoder.features.grid for m in cells}
  assert grids["InstructRL"] == 2 and grids["CLIP-RL"] == 0 and grids["BERT-RL"] == 0  # grid pooling is M3AE's
  assert common.train_config(ctx["cpu128"], cells["InstructRL"], "/data", "/enc").encoder.features.grid == 0


def test_methods_option_runs_only_those_methods_cells_and_says_so(capsys):
  import argparse
  parser = argparse.ArgumentParser()
  e1 = importlib.import_module("experiments.e1_single_task").EXPERIMENT
  scale = common.scale_with_methods(e1, common.SCALES["cpu"], "InstructRL, BERT-RL", parser)
  assert scale.only_methods == ("InstructRL", "BERT-RL") and "only methods InstructRL, BERT-RL" in scale.describe()
  with pytest.raises(SystemExit):
    common.scale_with_methods(e1, common.SCALES["cpu"], "InstructRL,FiLM", parser)
  err = capsys.readouterr().err
  assert "no method(s) ['FiLM']" in err and "From scratch" in err


def test_a_twin_cell_runs_once_and_is_reported_in_both_rows(root):
  e8 = importlib.import_module("experiments.e8_sample_efficiency").EXPERIMENT
  cell = e8.cells(SMOKE, (0,))[0]
  twin = dataclasses.replace(cell, key=cell.key + "-twin", row="twin row", overrides=("policy.context=4",))
  left_out = dataclasses.replace(cell, key=cell.key + "-bert", row="InstructRL 10 demos", method="BERT-RL")
  experiment = dataclasses.replace(e8, name="twins", cells=lambda scale, seeds: [cell, twin, left_out])
  # --tasks as well: the paper's numbers are of e8's tasks, so none of them is shown; --methods: the
  # left-out method's cell neither runs nor leaves its row of paper numbers.
  scale = dataclasses.replace(SMOKE, max_cells=3, only_tasks=SMOKE.smoke_tasks, only_methods=("InstructRL",))
  summary = common.run(experiment, root, scale, log=lambda *_: None)
  assert summary["rows"]["twin row"] == summary["rows"][cell.row]
  assert set(summary["rows"]) == {cell.row, "twin row"} and left_out.row in e8.paper
  assert set(summary["paper"]) == {cell.row} and not any(summary["paper"].values())
  assert summary["meta"]["cell_commits"] == [summary["meta"]["commit"]]  # each cell records the code it ran
  assert os.listdir(os.path.join(root, "twins", "cells")) == [common.slug(cell.key)]
  # The finished cell is not reported under a header it was not measured at; its result stays.
  longer = dataclasses.replace(scale, train_steps=SMOKE.train_steps + 1, episodes=SMOKE.episodes * 2)
  with pytest.raises(ValueError, match=rf"finished under another configuration \(.*[(; ]steps: {SMOKE.train_steps} "
                                       rf"-> {SMOKE.train_steps + 1};.*episodes per task: \[{SMOKE.episodes}\] -> "
                                       rf"{2 * SMOKE.episodes}\)"):
    common.run(experiment, root, longer, log=lambda *_: None)
  assert os.path.exists(os.path.join(root, "twins", "cells", common.slug(cell.key), "result.json"))


def test_table_header_names_the_commits_its_cells_ran():
  assert common._commits({"commit": "abc", "cell_commits": ["abc"]}) == "commit `abc`"
  assert common._commits({"commit": "abc", "cell_commits": ["0f0", "abc"]}) == \
      "cells run at commit `0f0`, `abc`, table written at `abc`"


@pytest.mark.parametrize("name", NAMES + INVESTIGATIONS)
def test_smoke_run_writes_results_table_and_figure(name, root):
  experiment = importlib.import_module(f"experiments.{name}").EXPERIMENT
  results_md = os.path.join(root, "RESULTS.md")
  summary = common.run(experiment, root, SMOKE, budget_minutes=60, results_md=results_md, log=lambda *_: None)
  out = os.path.join(root, name)
  with open(os.path.join(out, "results.json")) as f:
    assert json.load(f)["experiment"] == name
  assert os.path.getsize(os.path.join(out, f"{name}.png")) > 1000
  ran = summary["cells"]
  assert len(ran) == SMOKE.max_cells and ran[0]["cell"]["method"] == "InstructRL"
  for cell in ran:
    for task, s in cell["tasks"].items():
      assert task == SMOKE.smoke_tasks[0] and s["episodes"] == SMOKE.episodes and 0.0 <= s["success"] <= 1.0
  assert any(v for cols in summary["rows"].values() for v in cols.values())
  text = open(results_md).read()
  assert f"<!-- {name}:begin -->" in text and experiment.title in text and "scale `smoke`" in text


def test_a_spent_budget_stops_cleanly_and_a_rerun_finishes(root):
  experiment = importlib.import_module("experiments.e8_sample_efficiency").EXPERIMENT
  fresh = os.path.join(root, "budget")
  assert common.run(experiment, fresh, SMOKE, budget_minutes=0, cache=os.path.join(root, "cache"),
                    log=lambda *_: None) is None
  assert not os.path.exists(os.path.join(fresh, experiment.name, "results.json"))
  summary = common.run(experiment, fresh, SMOKE, budget_minutes=60, cache=os.path.join(root, "cache"),
                       log=lambda *_: None)
  assert summary["cells"][0]["tasks"]["reach_target"]["episodes"] == SMOKE.episodes


def test_a_cell_started_under_another_config_is_kept_and_the_error_says_how_to_restart(root):
  from mjx_instruct.train import config as config_lib
  from mjx_instruct.train import trainer
  experiment = importlib.import_module("experiments.e8_sample_efficiency").EXPERIMENT
  stale_root = os.path.join(root, "stale")
  cell = experiment.cells(SMOKE, (0,))[0]
  run_dir = os.path.join(stale_root, experiment.name, "cells", common.slug(cell.key), "run")
  os.makedirs(run_dir)
  stale = config_lib.to_json(config_lib.get_config("debug"))
  path = os.path.join(run_dir, trainer.CONFIG_FILE)
  with open(path, "w") as f:
    f.write(stale)
  with pytest.raises(ValueError, match=rf"cell {cell.key}: .* move {run_dir} aside"):
    common.run(experiment, stale_root, SMOKE, budget_minutes=60, cache=os.path.join(root, "cache"),
               log=lambda *_: None)
  assert open(path).read() == stale


def test_a_cached_encoder_of_another_config_is_refused_not_reused(tmp_path, monkeypatch):
  import dataclasses
  import time
  from mjx_instruct.train import pretrain_encoder as pretrain_lib
  ctx = common.Context(out=str(tmp_path), cache=str(tmp_path / "cache"), scale=SMOKE,
                       deadline=time.monotonic() - 1, log=lambda *_: None)  # no time left to pretrain
  with monkeypatch.context() as patch:
    patch.setattr(common, "make_once", lambda ctx, path, *_: path)
    path = common.encoder_stage(ctx, "m3ae", None, SMOKE.text_length)
  config = SMOKE.pretrain_config("m3ae", None, SMOKE.text_length)
  os.makedirs(path)
  with open(os.path.join(path, "summary.json"), "w") as f:
    json.dump({}, f)  # a finished run, as make_once sees it
  stored_config = os.path.join(path, pretrain_lib.CONFIG_FILE)
  with open(stored_config, "w") as f:
    json.dump(dataclasses.asdict(dataclasses.replace(config, steps=config.steps + 1)), f)
  with pytest.raises(ValueError, match=r"different config \(fields \['steps'\]\)"):
    common.encoder_stage(ctx, "m3ae", None, SMOKE.text_length)
  with open(stored_config, "w") as f:
    json.dump(dataclasses.asdict(config), f)
  assert common.encoder_stage(ctx, "m3ae", None, SMOKE.text_length) == path


def test_deep_clip_encoders_pretrain_at_the_rate_that_does_not_collapse():
  scales = common.SCALES
  assert scales["cpu"].pretrain_config("clip").learning_rate == 1e-3  # 4 blocks: learns at the default
  assert scales["cpu"].pretrain_config("clip", "tiny/16").learning_rate == common.DEEP_CLIP_LEARNING_RATE  # 12
  assert scales["gpu"].pretrain_config("clip").learning_rate == common.DEEP_CLIP_LEARNING_RATE  # 6 blocks
  assert scales["gpu"].pretrain_config("m3ae").learning_rate == 1e-3  # M3AE learns at 1e-3 at 12 blocks too


def test_results_md_sections_are_replaced_not_duplicated():
  text = common.replace_section("# R\n", "e9", "one")
  text = common.replace_section(text, "e9", "two")
  assert text.count("<!-- e9:begin -->") == 1 and "two" in text and "one" not in text


def test_shard_argument_is_checked():
  assert common.parse_shard("2/4") == (2, 4)
  for bad in ("4/4", "-1/2", "1", "a/b"):
    with pytest.raises(Exception, match="--shard"):
      common.parse_shard(bad)


def test_workers_split_the_cells_and_the_parent_reports(root, monkeypatch):
  """Two shard processes of e8 at the smoke scale (one has the cell, one none), then the parent's report.
  The shards reuse the module's demos and encoder (the cache folder) and the compiled programs."""
  out = os.path.join(root, "workers")
  os.makedirs(out)
  os.makedirs(os.path.join(root, "cache"), exist_ok=True)
  os.symlink(os.path.join(root, "cache"), os.path.join(out, "cache"))
  monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", os.path.abspath(jax.config.jax_compilation_cache_dir))
  experiment = importlib.import_module("experiments.e8_sample_efficiency").EXPERIMENT
  status = common.main(experiment, ["--out", out, "--scale", "smoke", "--workers", "2", "--no-results-md",
                                     "--train-steps", str(SMOKE.train_steps - 1)])  # reaches the shards
  assert status == 0
  logs = [open(os.path.join(out, experiment.name, f"worker-{k}.log")).read() for k in range(2)]
  assert "[e8_sample_efficiency 1/1 of shard 0/2]" in logs[0] and "shard 1/2: no cells" in logs[1]
  with open(os.path.join(out, experiment.name, "results.json")) as f:
    summary = json.load(f)
  assert [c["tasks"]["reach_target"]["episodes"] for c in summary["cells"]] == [SMOKE.episodes]
  assert f"{SMOKE.train_steps - 1} steps x batch" in summary["meta"]["scale"]
  [cell_dir] = os.listdir(os.path.join(out, experiment.name, "cells"))
  with open(os.path.join(out, experiment.name, "cells", cell_dir, "result.json")) as f:
    assert json.load(f)["train_config"]["steps"] == SMOKE.train_steps - 1
  with pytest.raises(SystemExit):
    common.main(experiment, ["--out", out, "--scale", "smoke", "--train-steps", "0"])


def test_localisation_probe_runs_on_the_smoke_encoder(root, tmp_path, capsys):
  from experiments import localisation_probe
  out = str(tmp_path / "probe.json")
  # --scale finds (or makes) the smoke experiments' cached encoder under --out.
  args = ["--tasks", "reach_target", "--scale", "smoke", "--out", root, "--scenes", "30", "--train-sizes", "8,20",
          "--batch", "10"]
  assert localisation_probe.main(args + ["--json", out]) == 0
  [result] = json.load(open(out))
  assert result["encoder"] == os.path.abspath(localisation_probe.scale_encoder("smoke", root))
  # 16 px / patch 8 = 2 x 2 patches: the 2 x 2 grid fits, the 4 x 4 one does not.
  assert sorted(result["error_cm"]) == ["pretrained/grid2", "pretrained/mean", "random_init/grid2", "random_init/mean"]
  for errors in result["error_cm"].values():
    assert sorted(errors) == ["20", "8"] and all(np.isfinite(v) and v > 0 for v in errors.values())
  assert "| predict the mean |" in capsys.readouterr().out
  with pytest.raises(SystemExit):  # never overwrites
    localisation_probe.main(args + ["--json", out])
  with pytest.raises(ValueError, match="train sizes"):
    localisation_probe.probe_task("reach_target", result["encoder"], scenes=30, train_sizes=(25,))
  # With the instruction, the same scenes are encoded jointly with its tokens: other features.
  joint = localisation_probe.probe_task("reach_target", result["encoder"], scenes=30, train_sizes=(8, 20), batch=10,
                                        instruction=True, log=lambda *_: None)
  assert result["instruction"] is None and "reach" in joint["instruction"]
  assert list(joint["baseline_cm"].values()) == list(result["baseline_cm"].values())
  assert list(joint["error_cm"]["pretrained/mean"].values()) != list(result["error_cm"]["pretrained/mean"].values())
  # At 32 px the 16 px encoder sees 4 x 4 patches, so the 4 x 4 grid fits too; sizes off the patch grid are refused.
  larger = localisation_probe.probe_task("reach_target", result["encoder"], scenes=30, train_sizes=(8, 20),
                                         batch=10, image_size=32, log=lambda *_: None)
  assert larger["image_size"] == 32 and "random_init/grid4" in larger["error_cm"]
  assert list(larger["baseline_cm"].values()) == list(result["baseline_cm"].values())  # the same scenes
  with pytest.raises(ValueError, match="multiple of 8"):
    localisation_probe.probe_task("reach_target", result["encoder"], scenes=30, train_sizes=(8, 20), image_size=20)


def test_instruction_probe_runs_on_the_smoke_encoder(root, tmp_path, capsys):
  from experiments import instruction_probe, localisation_probe
  out = str(tmp_path / "probe.json")
  args = ["--tasks", "turn_tap", "--scale", "smoke", "--out", root, "--scenes", "4", "--batch", "4"]
  assert instruction_probe.main(args + ["--json", out]) == 0
  [result] = json.load(open(out))
  assert result["encoder"] == os.path.abspath(localisation_probe.scale_encoder("smoke", root))
  styles = result["styles"]
  assert list(styles) == ["default", "default_first", "tuned_short", "tuned_long"]
  assert [s["paraphrases"] for s in styles.values()] == [3, 1, 2, 2]
  assert styles["default_first"]["within"] == styles["default_first"]["across"]  # one paraphrase: the same pools
  for s in styles.values():
    assert 0.0 <= s["across"] <= 1.0 and 0.0 <= s["within"] <= 1.0 and np.isfinite(s["separation"]) and s["separation"] > 0
  assert "| turn_tap | tuned_long | 2 |" in capsys.readouterr().out
  with pytest.raises(SystemExit):  # never overwrites
    instruction_probe.main(args + ["--json", out])
  labels, groups = np.array([0, 0, 1, 1]), np.zeros(4, int)
  assert instruction_probe.nearest_mean_accuracy(np.array([[0.0], [0.1], [1.0], [1.1]]), labels, groups) == 1.0
  assert instruction_probe.nearest_mean_accuracy(np.array([[0.0], [1.0], [0.1], [1.1]]), labels, groups) == 0.0
