"""The end-to-end job: expert demonstrations -> behaviour cloning -> closed-loop evaluation.

`mjx-instruct quickstart` runs it with QuickstartConfig's small default on a CPU; every stage is
resumable (re-running the command reuses finished demos and the trained run) and each evaluation
goes to a new folder. The same stages at paper scale are `mjx-instruct demos`, `mjx-instruct train
--config paper` and `mjx-instruct eval`.
"""

from __future__ import annotations

import dataclasses
import os
import time

from mjx_instruct.data import demos as demos_lib
from mjx_instruct.data import splits
from mjx_instruct.eval import evaluator as ev
from mjx_instruct.eval import report as report_lib
from mjx_instruct.eval import runner
from mjx_instruct.train import config as config_lib
from mjx_instruct.train import trainer


@dataclasses.dataclass(frozen=True)
class QuickstartConfig:
  tasks: tuple[str, ...] = ("open_drawer",)
  per_variation: int = 100
  image_size: int = 32
  demo_batch: int = 150
  episodes: int = 60              # evaluation episodes per task and agent
  seed: int = 0
  train_config: str = "quickstart"
  overrides: tuple[str, ...] = ()  # TrainConfig overrides, e.g. ("steps=2000",)
  out: str = "out/quickstart"


def _new_folder(parent: str, prefix: str) -> str:
  """parent/prefix-<n> with the first unused n (evaluation results are never overwritten)."""
  n = 0
  while os.path.exists(os.path.join(parent, f"{prefix}-{n}")):
    n += 1
  return os.path.join(parent, f"{prefix}-{n}")


def run_pipeline(config: QuickstartConfig, log=print) -> dict:
  """Runs the three stages; returns {"report": {agent: {task: summary}}, "eval_dir", "seconds": {...}}."""
  train_config = config_lib.apply_overrides(config_lib.get_config(config.train_config), [
      f"data.path={os.path.join(config.out, 'demos')}", f"data.tasks={','.join(config.tasks)}",
      f"seed={config.seed}", *config.overrides])
  seconds = {}

  t0 = time.perf_counter()
  demo_config = demos_lib.DemoConfig(
      tasks=config.tasks, per_variation=config.per_variation, image_size=config.image_size, batch=config.demo_batch,
      seed=config.seed, token_length=train_config.encoder.text_length,
      splits=splits.SplitConfig(validation_fraction=0.1))
  log(f"[1/3] expert demonstrations: {config.per_variation} per variation of {', '.join(config.tasks)}, "
      f"{config.image_size} px -> {train_config.data.path}")
  for task, row in demos_lib.generate(demo_config, train_config.data.path).items():
    log(f"      {task}: {row.demos} demos ({row.new_demos} new, expert success {row.success_rate:.0%}, "
        f"compile {row.compile_seconds:.0f} s)")
  seconds["demos"] = time.perf_counter() - t0

  t0 = time.perf_counter()
  run_dir = os.path.join(config.out, "run")
  log(f"[2/3] behaviour cloning: config {train_config.name!r}, {train_config.steps} steps of {train_config.global_batch} "
      f"windows -> {run_dir}")
  demos = trainer.open_demonstrations(train_config.data)
  trainer.train(train_config, run_dir, demos, log=lambda m: log(f"      {m}"))
  seconds["train"] = time.perf_counter() - t0

  t0 = time.perf_counter()
  trained = runner.load_trained(run_dir, "latest")
  eval_dir = _new_folder(config.out, "eval")
  log(f"[3/3] closed-loop evaluation: {config.episodes} episodes per task of the policy (step {trained.step}), "
      f"the scripted expert and a random policy -> {eval_dir}")
  specs = runner.policy_and_reference_specs(trained)
  report = runner.evaluate_agents(specs, list(config.tasks), ev.EvalConfig(episodes=config.episodes,
                                                                           batch=config.episodes, seed=config.seed),
                                  trained.manifest, out_dir=eval_dir, log=lambda m: log(f"      {m}"),
                                  meta={"checkpoint": os.path.abspath(run_dir), "step": trained.step})
  seconds["eval"] = time.perf_counter() - t0
  log("\n" + report_lib.markdown_table(report))
  return {"report": report, "eval_dir": eval_dir, "seconds": seconds}
