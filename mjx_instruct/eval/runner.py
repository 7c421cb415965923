"""Evaluating checkpoints and reference agents on tasks; what `mjx-instruct eval` runs.

    trained = load_trained("runs/bc", step="best")
    report = evaluate_agents({"policy": policy_spec(trained), "expert": expert_spec()}, ["reach_target"],
                             EvalConfig(episodes=500), trained.manifest, out_dir="results/bc")
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import os
from collections.abc import Callable
from typing import Any

import jax
from jax.sharding import Mesh

from mjx_instruct.data.tokenizer import Tokenizer
from mjx_instruct.eval import evaluator as ev
from mjx_instruct.eval import report as report_lib
from mjx_instruct.tasks import env as env_lib
from mjx_instruct.train import checkpoint as ckpt
from mjx_instruct.train import config as config_lib
from mjx_instruct.train import parallel
from mjx_instruct.train import step as step_lib
from mjx_instruct.train import trainer
from mjx_instruct.train.model import BCModel


@dataclasses.dataclass(frozen=True)
class Trained:
  model: BCModel
  params: tuple[dict, dict]   # (trainable, frozen)
  config: config_lib.TrainConfig
  manifest: dict
  step: int


def load_trained(run_dir: str, step: str | int = "latest", mesh: Mesh | None = None) -> Trained:
  """Restores a training run's checkpoint (any device count) with its config and data manifest."""
  if not os.path.isdir(ckpt.checkpoint_dir(run_dir)):
    raise ValueError(f"{run_dir!r} has no checkpoints/ folder; pass the --run-dir of a training run")
  mesh = mesh or parallel.make_mesh()
  manager = ckpt.make_manager(run_dir, read_only=True)
  try:
    first = ckpt.resolve_step(manager, "latest")
    config = config_lib.from_dict(ckpt.read_json(manager, first, "config"))
    resolved = ckpt.resolve_step(manager, step, config.best_metric, config.best_mode)
    manifest = ckpt.read_json(manager, resolved, "manifest")
    model = BCModel.create(config, int(manifest["image_size"]))
    optimizer = step_lib.make_optimizer(config.optim, config.steps)
    state = ckpt.restore_state(manager, resolved, trainer.abstract_state(model, optimizer, parallel.replicated(mesh)))
  finally:
    manager.close()
  return Trained(model, (state.params, state.frozen), config, manifest, resolved)


@dataclasses.dataclass(frozen=True)
class AgentSpec:
  """An agent and the envs it runs in. With expert_noise set, the task's scripted expert (each action
  replaced with that probability by a random one) runs in the agent's envs instead of the agent; with
  agent None too, in envs without rendering."""
  agent: ev.Agent | None
  params: Any
  image_size: int
  cameras: tuple[str, ...]
  text_length: int
  expert_noise: float | None = None

  def __post_init__(self):
    if self.agent is None and self.expert_noise is None:
      raise ValueError("an AgentSpec without an agent runs the scripted expert: give it an expert_noise")

  @property
  def env_key(self) -> tuple:
    """Specs with equal keys share each task's compiled env programs."""
    render = self.agent is not None and self.agent.needs_images
    return self.image_size, self.cameras, self.text_length, render


def policy_spec(trained: Trained) -> AgentSpec:
  cameras = tuple(trained.manifest["cameras"])
  return AgentSpec(ev.policy_agent(trained.model, cameras), trained.params, int(trained.manifest["image_size"]),
                   cameras, trained.config.encoder.text_length)


REFERENCE_NOISE = {"expert": ev.EXPERT_NOISE, "random": ev.RANDOM_NOISE}


def reference_specs() -> dict[str, AgentSpec]:
  """The expert (sanity) and random (floor) agents, without rendering; they share one compiled env per task."""
  cameras = env_lib.EnvConfig().cameras
  return {name: AgentSpec(None, None, 32, cameras, 16, noise) for name, noise in REFERENCE_NOISE.items()}


def policy_and_reference_specs(trained: Trained, names: tuple[str, ...] = ("policy", "expert", "random")
                               ) -> dict[str, AgentSpec]:
  """The policy, expert and random agents in the policy's envs, sharing one compiled env per task (the
  expert and random agents do not call the policy)."""
  policy = policy_spec(trained)
  return {name: policy if name == "policy" else dataclasses.replace(policy, expert_noise=REFERENCE_NOISE[name])
          for name in names}


def evaluate_agents(specs: dict[str, AgentSpec], tasks: list[str], config: ev.EvalConfig, manifest: dict | None = None,
                    out_dir: str | None = None, mesh: Mesh | None = None, env_options: dict | None = None,
                    meta: dict | None = None, compile_workers: int = 1,
                    task_done: Callable[[str, dict[str, dict]], None] | None = None,
                    log=print) -> dict[str, dict[str, dict]]:
  """{agent name: {task: summary}}; writes results.json/.md (and GIFs) into out_dir when given.

  Specs with the same env_key share each task's compiled env programs, and an agent's act compiles
  once for all tasks. Compiling (about a minute per task) costs far more than running, so
  `compile_workers` threads compile the next tasks' env programs while the current one runs; tasks
  still run, and report, in order.
  task_done(task, {agent name: summary}) is called as each task finishes (to save progress); what it
  raises ends the evaluation once the compiles in flight finish. On a multi-host mesh every process
  runs this and gets the whole report; process 0 alone writes out_dir."""
  if compile_workers < 1:
    raise ValueError(f"compile_workers must be >= 1, got {compile_workers}")
  mesh = mesh or parallel.make_mesh()
  writer = jax.process_index() == 0
  if out_dir:
    report_lib.check_new(out_dir)
  # Policies are evaluated on the instruction templates their demonstrations used.
  style = (manifest or {}).get("dataset_config", {}).get("instructions", "default")
  env_options = {"instructions": style, **(env_options or {})}

  act_compiler = ev.ActCompiler()

  def compile_task(task: str) -> dict[tuple, ev.TaskEvaluator]:
    groups = collections.defaultdict(list)
    for spec in specs.values():
      groups[spec.env_key].append(spec)
    return {key: task_evaluator(task, group, config, mesh, act_compiler, env_options)
            for key, group in groups.items()}

  report: dict[str, dict[str, dict]] = {name: {} for name in specs}
  with concurrent.futures.ThreadPoolExecutor(compile_workers, thread_name_prefix="compile") as pool:
    # At most compile_workers tasks compile ahead, so finished programs do not pile up in memory.
    ahead = collections.deque(pool.submit(compile_task, task) for task in tasks[:compile_workers])
    for i, task in enumerate(tasks):
      evaluators = ahead.popleft().result()
      if i + compile_workers < len(tasks):
        ahead.append(pool.submit(compile_task, tasks[i + compile_workers]))
      summaries = _run_task(task, specs, evaluators, manifest, out_dir if writer else None, log)
      for name, summary in summaries.items():
        report[name][task] = summary
      if task_done:
        task_done(task, summaries)
  if out_dir and writer:
    report_lib.write_report(out_dir, report, run_meta(config, mesh, meta))
  return report


def run_meta(config: ev.EvalConfig, mesh: Mesh, meta: dict | None = None) -> dict:
  """What results.json records about an evaluation besides its results."""
  return {"episodes": config.episodes, "seed": config.seed, "batch": config.batch,
          "devices": [str(d) for d in mesh.devices.flat], "backend": jax.default_backend(), **(meta or {})}


def default_compile_workers(tasks: int) -> int:
  """Compiling is host CPU work: half the cores (the rest run XLA's own threads), at most 8 and one per task."""
  return max(1, min(8, tasks, (os.cpu_count() or 2) // 2))


def task_evaluator(task: str, specs: list[AgentSpec], config: ev.EvalConfig, mesh: Mesh | None = None,
                   act_compiler: ev.ActCompiler | None = None, env_options: dict | None = None) -> ev.TaskEvaluator:
  """The evaluator of `task` that runs every one of `specs`, which share one env_key."""
  keys = {spec.env_key for spec in specs}
  if len(keys) != 1:
    raise ValueError(f"specs of one evaluator share their env_key; got {sorted(map(str, keys))}")
  image_size, cameras, text_length, render = keys.pop()
  env = env_lib.make(task, image_size=image_size, cameras=cameras, render=render or config.gif_episodes > 0,
                     **(env_options or {}))
  agents = list({id(s.agent): (s.agent, s.params) for s in specs if s.expert_noise is None}.values())
  return ev.TaskEvaluator(env, config, Tokenizer(length=text_length), mesh, agents, act_compiler)


def _run_spec(evaluator: ev.TaskEvaluator, spec: AgentSpec) -> dict:
  if spec.expert_noise is not None:
    return evaluator.run_expert(spec.expert_noise)
  return evaluator.run(spec.agent, spec.params)


def _run_task(task: str, specs: dict[str, AgentSpec], evaluators: dict[tuple, ev.TaskEvaluator], manifest: dict | None,
              out_dir: str | None, log) -> dict[str, dict]:
  """{agent name: summary} of one task, GIFs written into out_dir."""
  summaries = {}
  for name, spec in specs.items():
    evaluator = evaluators[spec.env_key]
    results = _run_spec(evaluator, spec)
    summary = summaries[name] = report_lib.task_summary(task, results, manifest)
    act = f" + act {results['act_compile_s']:.0f} s" if results["act_compile_s"] else ""
    log(f"  {task:16s} {name:8s} success {100 * summary['success']:5.1f}% "
        f"[{100 * summary['ci_low']:.1f}, {100 * summary['ci_high']:.1f}]  {summary['episodes']} episodes, "
        f"{summary['episodes_per_s']:.1f} episodes/s (compile: env {results['compile_s']:.0f} s{act})")
    if out_dir and results["frames"] is not None:
      env = evaluator.env
      texts = [env.instruction(int(v), int(p)) for v, p in zip(results["variation"], results["paraphrase"])]
      report_lib.write_gifs(os.path.join(out_dir, "gifs", name), task, results["frames"], results, texts)
  return summaries


def success_validator(tasks: list[str], episodes: int, image_size: int, cameras: tuple[str, ...], text_length: int,
                      seed: int = 0, mesh: Mesh | None = None, log=print):
  """A trainer validator: closed-loop success of the current params, {"success": mean over tasks, plus
  "success/<task>"}. Each task's env programs, and the policy's act, compile once, at the first checkpoint."""
  config = ev.EvalConfig(episodes=episodes, batch=episodes, seed=seed)
  evaluators: dict[str, ev.TaskEvaluator] = {}
  act_compiler, agents = ev.ActCompiler(), {}

  def validate(step, model: BCModel, state) -> dict[str, float]:
    agent_params = (state.params, state.frozen)
    if id(model) not in agents:
      agents[id(model)] = ev.policy_agent(model, cameras)
    agent = agents[id(model)]
    out = {}
    for task in tasks:
      if task not in evaluators:
        env = env_lib.make(task, image_size=image_size, cameras=cameras)
        evaluators[task] = ev.TaskEvaluator(env, config, Tokenizer(length=text_length), mesh,
                                            [(agent, agent_params)], act_compiler)
      out[f"success/{task}"] = float(evaluators[task].run(agent, agent_params)["success"].mean())
    out["success"] = sum(out.values()) / len(tasks)
    log(f"step {step}: closed-loop success " + ", ".join(f"{k} {v:.1%}" for k, v in out.items()))
    return out

  return validate
