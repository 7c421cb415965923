"""Expert demonstrations at scale: one jitted rollout per (task, batch), successful episodes kept, written in chunks.

    config = DemoConfig(tasks=("reach_target", "push_button"), per_variation=10, image_size=128, batch=64)
    summary = generate(config, "data/demos")

A rollout is `vmap(reset)` over the batch's episodes and a `lax.while_loop` over (at most) the
task's `max_steps` macro steps of the scripted expert, ending when every episode is done. Step t records the observation BEFORE action t (RGB per camera
in CAMERAS order, proprio, gripper pose) and the expert action t; steps at and after an episode's
length are zero-filled, and on disk each chunk's per-step arrays are trimmed to its longest episode
(read back zero-padded to max_steps). Only successful episodes with finite numbers are kept.

Chunks. A task's requested episodes form a list of slots (one variation each, interleaved over
variations so every chunk is balanced); chunk c fills slots [c*batch, (c+1)*batch). Attempt a of
chunk c runs one batch whose lanes retry the still-empty slots; lane i's episode seed is a 64-bit
hash of (seed, task, c, a, i). A chunk's content therefore depends only on the config and its
index: resuming after a kill regenerates exactly the missing chunks, and the same command always
writes the same bytes (on the same backend).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from mjx_instruct.data import splits as splits_lib
from mjx_instruct.data import store
from mjx_instruct.data.tokenizer import DEFAULT_LENGTH, Tokenizer
from mjx_instruct.sim.scene import DEFAULT_CAMERAS
from mjx_instruct.tasks import env as env_lib
from mjx_instruct.tasks import registry
from mjx_instruct.tasks.base import INSTRUCTION_STYLES

CAMERAS = DEFAULT_CAMERAS  # (wrist, left_shoulder, right_shoulder): the K axis of every image array
PER_STEP = ("rgb", "proprio", "gripper_pose", "actions")  # + "depth" with DemoConfig.depth

# (rollout arrays, per-episode arrays) from (keys uint32 [B, 2], variations int32 [B]).
Rollout = Callable[[np.ndarray, np.ndarray], tuple[dict, dict]]


@dataclasses.dataclass(frozen=True)
class DemoConfig:
  """What to generate. Exactly one of per_variation / per_task. Every field goes into the manifest."""
  tasks: tuple[str, ...]
  per_variation: int | None = None
  per_task: int | None = None
  image_size: int = 128
  batch: int = 64
  seed: int = 0
  depth: bool = False
  token_length: int = DEFAULT_LENGTH
  max_attempts: int = 50  # rollout batches per chunk before giving up on a task's expert
  splits: splits_lib.SplitConfig = splits_lib.SplitConfig()
  instructions: str = "default"  # one of tasks.base.INSTRUCTION_STYLES

  def __post_init__(self):
    if not self.tasks:
      raise ValueError("no tasks given: pass --tasks T1,T2 or --tasks all")
    if len(set(self.tasks)) != len(self.tasks):
      raise ValueError(f"tasks listed twice: {list(self.tasks)}")
    if (self.per_variation is None) == (self.per_task is None):
      raise ValueError("give exactly one of --per-variation N or --per-task N")
    count = self.per_variation if self.per_variation is not None else self.per_task
    if count < 1:
      raise ValueError(f"the number of demos must be >= 1, got {count}")
    if self.instructions not in INSTRUCTION_STYLES:
      raise ValueError(f"unknown instruction style {self.instructions!r}; choose from {', '.join(INSTRUCTION_STYLES)}")
    for name, value in (("image_size", self.image_size), ("batch", self.batch), ("max_attempts", self.max_attempts)):
      if value < 1:
        raise ValueError(f"{name} must be >= 1, got {value}")

  def to_json(self) -> dict:
    """The manifest's config; max_attempts is left out (it bounds retries, it does not change what is written)."""
    out = dataclasses.asdict(self)
    del out["max_attempts"]
    if self.instructions == "default":  # datasets written before styles existed keep matching their manifests
      del out["instructions"]
    out.update(tasks=list(self.tasks), cameras=list(CAMERAS), splits=self.splits.to_json())
    return out


def resolve_tasks(spec: str) -> tuple[str, ...]:
  """"all" -> every implemented task (sorted); "a,b" -> ("a", "b") after checking each exists."""
  available = registry.available_tasks()
  names = available if spec.strip() == "all" else tuple(t.strip() for t in spec.split(",") if t.strip())
  for name in names:
    registry.make_task(name)  # raises ValueError naming the unknown task and the available ones
  return tuple(names)


def targets_per_variation(variation_count: int, per_variation: int | None, per_task: int | None) -> np.ndarray:
  """Demos wanted per variation, int64 [V]; per_task is spread evenly (remainders at evenly spaced variations)."""
  if per_variation is not None:
    return np.full(variation_count, per_variation, np.int64)
  edges = (np.arange(variation_count + 1) * per_task) // variation_count
  return np.diff(edges).astype(np.int64)


def slot_variations(targets: np.ndarray) -> np.ndarray:
  """Variation of each requested demo, int32 [sum(targets)], round-robin over variations."""
  rounds = [np.flatnonzero(targets > r) for r in range(int(targets.max(initial=0)))]
  return np.concatenate(rounds).astype(np.int32) if rounds else np.zeros(0, np.int32)


def episode_seeds(seed: int, task: str, chunk: int, attempt: int, lanes: int) -> np.ndarray:
  """uint64 [lanes] seeds, a hash of (seed, task, chunk, attempt, lane): independent of everything else."""
  out = np.empty(lanes, np.uint64)
  for lane in range(lanes):
    digest = hashlib.sha256(f"mjx_instruct.demos/{seed}/{task}/{chunk}/{attempt}/{lane}".encode()).digest()
    out[lane] = int.from_bytes(digest[:8], "little")
  return out


def seed_keys(seeds: np.ndarray) -> np.ndarray:
  """Raw JAX PRNG keys uint32 [N, 2] of 64-bit episode seeds: `env.reset(seed_keys(s)[i], v)` replays episode i."""
  seeds = np.asarray(seeds, np.uint64)
  return np.stack([(seeds >> np.uint64(32)).astype(np.uint32), (seeds & np.uint64(0xFFFFFFFF)).astype(np.uint32)],
                  axis=-1)


def make_env(task: str, image_size: int, depth: bool, instructions: str = "default") -> env_lib.TaskEnv:
  # The style sets how many paraphrases an episode draws from (tuned styles have two, defaults often three).
  return _cached_env(task, int(image_size), bool(depth), instructions)


def rollout_fn(task: str, batch: int, image_size: int, depth: bool, instructions: str = "default") -> Rollout:
  """Compiled expert rollout of `batch` episodes (once per argument tuple), called with numpy (keys, variations);
  its episodes draw paraphrases of the `instructions` style.

  However it is called (the style left to its default or named, keywords or not), the same values share one
  compiled rollout: lru_cache alone keys on the call's spelling and would compile again.

  Returns (steps, episodes) device arrays: steps["rgb"] uint8 [B, S, K, H, W, 3], "proprio" [B, S, 4],
  "gripper_pose" [B, S, 7], "actions" [B, S, 8] (+ "depth" float32 [B, S, K, H, W]); episodes
  "length" int32 [B], "success" bool [B] (also false for non-finite records), "paraphrase" int32 [B].
  """
  return _compiled_rollout(task, int(batch), int(image_size), bool(depth), instructions)


@functools.lru_cache(maxsize=None)
def _cached_env(task: str, image_size: int, depth: bool, instructions: str) -> env_lib.TaskEnv:
  return env_lib.make(task, image_size=image_size, cameras=CAMERAS, depth=depth, instructions=instructions)


@functools.lru_cache(maxsize=None)
def _compiled_rollout(task: str, batch: int, image_size: int, depth: bool, instructions: str) -> Rollout:
  env = make_env(task, image_size, depth, instructions)
  steps = env.max_steps

  def observe(state, t):
    rec = {"rgb": jnp.stack([state.obs["rgb"][c] for c in CAMERAS], axis=1), "proprio": state.obs["proprio"],
           "gripper_pose": state.obs["gripper_pose"], "actions": state.info["expert_actions"][:, t]}
    if depth:
      rec["depth"] = jnp.stack([state.obs["depth"][c] for c in CAMERAS], axis=1)
    return rec

  # A while loop, not a scan: the batch stops once every episode is done (stepping a done state
  # still costs a full macro step), e.g. after 1 of reach_target's 3 allowed steps.
  def cond(carry):
    t, state, _ = carry
    return (t < steps) & ~jnp.all(state.done)

  def body(carry):
    t, state, buffers = carry
    rec = observe(state, t)
    buffers = {k: jax.lax.dynamic_update_index_in_dim(buffers[k], v, t, axis=1) for k, v in rec.items()}
    return t + 1, jax.vmap(env.step)(state, rec["actions"]), buffers

  def run(keys, variations):
    state = jax.vmap(env.reset)(keys, variations)
    shapes = jax.eval_shape(lambda s: observe(s, 0), state)
    buffers = {k: jnp.zeros((v.shape[0], steps) + v.shape[1:], v.dtype) for k, v in shapes.items()}
    _, final, buffers = jax.lax.while_loop(cond, body, (jnp.int32(0), state, buffers))
    length = final.info["step"]
    valid = jnp.arange(steps)[None, :] < length[:, None]  # [B, S]
    out, finite = {}, jnp.ones(length.shape, bool)
    for key, value in buffers.items():
      mask = valid.reshape(valid.shape + (1,) * (value.ndim - 2))
      out[key] = jnp.where(mask, value, jnp.zeros_like(value))
      if jnp.issubdtype(value.dtype, jnp.floating):
        finite &= jnp.all(jnp.isfinite(out[key]).reshape(length.shape[0], -1), axis=1)
    success = final.info["success"] & finite & ~final.info["invalid_action"]
    return out, {"length": length, "success": success, "paraphrase": final.info["paraphrase"]}

  # Compiled ahead of time so that compiling is never counted as generation time.
  specs = jax.ShapeDtypeStruct((batch, 2), jnp.uint32), jax.ShapeDtypeStruct((batch,), jnp.int32)
  return jax.jit(run).lower(*specs).compile()


@dataclasses.dataclass
class ChunkResult:
  arrays: dict        # per-step and per-episode numpy arrays, leading axis = the chunk's slots
  attempts: int       # episodes simulated (lanes run), successful or not
  successes: int      # of those, successful
  seconds: float      # wall time of the rollouts incl. device-to-host copies


def fill_chunk(rollout: Rollout, config: DemoConfig, task: str, chunk: int, variations: np.ndarray) -> ChunkResult:
  """Rolls out batches until every slot (one per entry of `variations`) holds a successful episode."""
  t0 = time.perf_counter()
  n, lanes = len(variations), config.batch
  if not 1 <= n <= lanes:
    raise ValueError(f"a chunk holds 1..{lanes} slots, got {n}")
  picked: dict[int, tuple[dict, dict, int, int]] = {}  # slot -> (steps, episodes, lane, attempt)
  attempts = successes = 0
  for attempt in range(config.max_attempts):
    missing = [j for j in range(n) if j not in picked]
    if not missing:
      break
    lane_slot = np.array([missing[i % len(missing)] for i in range(lanes)])
    seeds = episode_seeds(config.seed, task, chunk, attempt, lanes)
    steps, episodes = jax.device_get(rollout(seed_keys(seeds), variations[lane_slot].astype(np.int32)))
    episodes["seed"] = seeds
    ok = np.asarray(episodes["success"], bool)
    attempts, successes = attempts + lanes, successes + int(ok.sum())
    for lane in np.flatnonzero(ok):
      picked.setdefault(int(lane_slot[lane]), (steps, episodes, int(lane), attempt))
  if len(picked) < n:
    raise RuntimeError(f"task {task!r}: the expert succeeded on only {successes} of {attempts} episodes in chunk "
                       f"{chunk} ({config.max_attempts} attempts); slots of variations "
                       f"{sorted({int(variations[j]) for j in range(n) if j not in picked})} stay empty. The "
                       "task's expert looks broken for these variations; raise --max-attempts only if it is rare")
  arrays = {}
  for key in list(picked[0][0]) + ["length", "success", "paraphrase", "seed"]:
    source = 0 if key in picked[0][0] else 1
    arrays[key] = np.stack([picked[j][source][key][picked[j][2]] for j in range(n)])
  arrays["variation"] = variations.astype(np.int32)
  return ChunkResult(arrays=arrays, attempts=attempts, successes=successes, seconds=time.perf_counter() - t0)


def _task_plan(config: DemoConfig, task: str) -> tuple[env_lib.TaskEnv, np.ndarray, np.ndarray]:
  env = make_env(task, config.image_size, config.depth, config.instructions)
  targets = targets_per_variation(env.variation_count, config.per_variation, config.per_task)
  return env, targets, slot_variations(targets)


def task_metadata(config: DemoConfig, task: str, task_id: int) -> dict:
  env, targets, slots = _task_plan(config, task)
  return {"task_id": task_id, "max_steps": env.max_steps, "variation_count": env.variation_count,
          "paraphrase_counts": env.paraphrase_counts.tolist(), "episodes_requested": int(len(slots)),
          "chunks": int(-(-len(slots) // config.batch)), "cameras": list(CAMERAS),
          "step_arrays": list(PER_STEP) + (["depth"] if config.depth else [])}


def _instruction_table(env: env_lib.TaskEnv) -> list[list[str]]:
  """Per variation, its paraphrases in the env's instruction style."""
  return [list(env.instructions(v)) for v in range(env.variation_count)]


@dataclasses.dataclass
class TaskSummary:
  demos: int = 0
  attempts: int = 0
  successes: int = 0
  new_demos: int = 0     # written by this run (the rest were already on disk)
  seconds: float = 0.0   # wall time of this run's chunks: rollouts, tokenizing, writing (compiling excluded)
  compile_seconds: float = 0.0

  @property
  def success_rate(self) -> float:
    return self.successes / self.attempts if self.attempts else float("nan")


def generate(config: DemoConfig, out: str | os.PathLike, progress: Callable[[str, int], None] | None = None,
             rollout_factory: Callable[[str, int, int, bool, str], Rollout] = rollout_fn) -> dict[str, TaskSummary]:
  """Generates (or resumes) the dataset in `out`. `progress(task, new_demos)` is called after each written chunk.

  Raises store.DatasetError if `out` holds a dataset made with another config.
  """
  tokenizer = Tokenizer(length=config.token_length)
  envs = {task: _task_plan(config, task)[0] for task in config.tasks}
  config.splits.check({t: e.variation_count for t, e in envs.items()},
                      {t: int(e.paraphrase_counts.max()) for t, e in envs.items()})
  for task, env in envs.items():
    tokenizer.require_fit([t for row in _instruction_table(env) for t in row],
                          f"{task}'s {config.instructions!r} instructions", "the dataset's token_length")
  meta = {task: task_metadata(config, task, i) for i, task in enumerate(config.tasks)}
  with store.DatasetWriter(out, config.to_json(), meta) as writer:
    summary = {task: _generate_task(writer, config, task, meta[task], tokenizer, progress, rollout_factory)
               for task in config.tasks}
    writer.mark_complete()
  return summary


def _generate_task(writer: store.DatasetWriter, config: DemoConfig, task: str, meta: dict, tokenizer: Tokenizer,
                   progress, rollout_factory) -> TaskSummary:
  env, _, slots = _task_plan(config, task)
  texts = _instruction_table(env)
  width = max(len(t) for row in texts for t in row)
  done = writer.completed_chunks(task)
  result, rollout = TaskSummary(), None
  for chunk in range(meta["chunks"]):
    if chunk in done:
      continue
    if rollout is None:
      t0 = time.perf_counter()
      rollout = rollout_factory(task, config.batch, config.image_size, config.depth, config.instructions)
      result.compile_seconds = time.perf_counter() - t0
    t0 = time.perf_counter()
    variations = slots[chunk * config.batch:(chunk + 1) * config.batch]
    filled = fill_chunk(rollout, config, task, chunk, variations)
    arrays = filled.arrays
    longest = int(arrays["length"].max())
    for key in meta["step_arrays"]:
      arrays[key] = arrays[key][:, :longest]
    instructions = [texts[v][p] for v, p in zip(arrays["variation"], arrays["paraphrase"])]
    arrays["instruction"] = np.asarray(instructions, dtype=f"<U{width}")
    arrays["tokens"], arrays["padding_mask"] = tokenizer(instructions)
    arrays["split"] = config.splits.assign(task, arrays["seed"], arrays["variation"], arrays["paraphrase"])
    chunk_meta = {
        "episodes": len(variations), "attempts": filled.attempts, "successes": filled.successes,
        "variation_counts": {str(v): int(c) for v, c in zip(*np.unique(variations, return_counts=True))},
        "split_counts": {name: int(np.sum(arrays["split"] == i)) for i, name in enumerate(splits_lib.SPLITS)},
        "steps": int(arrays["length"].sum()),
    }
    writer.write_chunk(task, chunk, arrays, chunk_meta)
    result.new_demos += len(variations)
    result.seconds += time.perf_counter() - t0
    if progress is not None:
      progress(task, len(variations))
  writer.mark_complete(task)
  totals = writer.manifest["tasks"][task]["totals"]
  result.demos, result.attempts, result.successes = totals["episodes"], totals["attempts"], totals["successes"]
  return result
