"""Pretraining the M3AE encoder on simulator-rendered image-caption pairs, with Orbax checkpoints.

    run = pretrain_encoder(PretrainConfig(steps=2000), "runs/m3ae_tiny")   # resumable
    config, encoder_params = load_encoder("runs/m3ae_tiny")                  # -> FeatureEncoder {"m3ae": ...}
    PretrainConfig(objective="clip")                                         # CLIP-RL's encoder, same data
    PretrainConfig(contrastive_loss_weight=1.0)   # M3AE + InfoNCE: what gives our small runs grounding

Data: `CaptionScene` renders `scenes` random scenes from every policy camera; each image is paired
with its scene's caption, and the text-only term reads the instruction corpus of all tasks plus the
captions. Both are a pure function of the seed, and the batch of step t is a pure function of
(seed, t), so a killed run that restarts from its last checkpoint continues exactly where an
uninterrupted run would be.

The probe (in `summary.json`) fits linear classifiers on frozen image-only features of held-out
scenes (colour, shape and left/centre/right of object 0) for the pretrained encoder and for the same
architecture at random init, each at the ridge that validates best for it. For M3AE runs, the
grounding check (`caption_grounding`, also in `summary.json`) tests whether the text head reads the
image: masked colour and shape words of held-out captions, predicted with the right image vs another.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import time

import jax
import numpy as np
import orbax.checkpoint as ocp
import optax
from tqdm import tqdm

from mjx_instruct.data import captions as captions_lib
from mjx_instruct.data.tokenizer import Tokenizer
from mjx_instruct.models import clip as clip_lib
from mjx_instruct.models import m3ae as m3ae_lib
from mjx_instruct.models import pretrain as pretrain_lib
from mjx_instruct.models import probe as probe_lib
from mjx_instruct.tasks import colors

CONFIG_FILE = "pretrain_config.json"
OBJECTIVES = ("m3ae", "clip")
ENCODER_DIR = "encoder"


@dataclasses.dataclass(frozen=True)
class PretrainConfig:
  """Defaults: a small M3AE that pretrains on a 2-core CPU in minutes. Paper scale: model="B/16",
  width/depth/heads None (the named size), image_size=128+, scenes in the 100k, steps in the 100k."""

  objective: str = "m3ae"   # or "clip": CLIP-RL's dual encoder, contrastive on the same pairs
  model: str = "tiny/8"
  width: int | None = 128   # None: the named size's own width/depth/heads
  depth: int | None = 4
  heads: int | None = 4
  decoder_width: int = 128
  decoder_depth: int = 2
  decoder_heads: int = 4
  image_size: int = 64
  text_length: int = 64
  scenes: int = 1024
  max_objects: int = captions_lib.MAX_OBJECTS  # each caption scene holds 1..max_objects objects
  batch_size: int = 64
  text_batch_size: int = 32
  steps: int = 1000
  learning_rate: float = 1e-3
  warmup_steps: int = 100
  seed: int = 0
  checkpoint_every: int = 250
  probe_scenes: int = 3000  # held-out scenes for the probe (2/3 fit, 1/3 test: +-1.5% at 1,000)
  # M3AE's text terms as a softmax over all 30522 wordpieces; False: over the ids the data holds
  # (`pretrain.m3ae_objective`'s vocabulary; same targets, ~30x cheaper text head).
  full_vocabulary_softmax: bool = False
  # M3AE's masking (0.75 each). Lower ratios did not make the text predictions read the image
  # (summary.json's grounding; benchmarks/RESULTS.md), so the defaults stay M3AE's.
  image_mask_ratio: float = 0.75
  text_mask_ratio: float = 0.75
  # Not M3AE's: weight of an InfoNCE term between the M3AE's image-only and caption-only encodings
  # (`M3AEConfig.contrastive_loss_weight`). At the defaults above, 1.0 lifts the probe's colour
  # accuracy from 30% to 85% (random init 36%; benchmarks/RESULTS.md); masking alone learns no alignment.
  contrastive_loss_weight: float = 0.0

  def __post_init__(self):
    if self.objective not in OBJECTIVES:
      raise ValueError(f"unknown objective {self.objective!r}; choose from {', '.join(OBJECTIVES)}")
    if not 1 <= self.max_objects <= captions_lib.MAX_OBJECTS:
      raise ValueError(f"max_objects must be in 1..{captions_lib.MAX_OBJECTS}, got {self.max_objects}")
    if self.objective == "clip" and self.contrastive_loss_weight:
      raise ValueError("contrastive_loss_weight adds a term to the M3AE objective; objective=clip is contrastive "
                       "already, so leave it at 0")

  def _sizes(self) -> dict:  # None: the named size's own
    return {"width": self.width, "depth": self.depth, "heads": self.heads}

  def _sized(self) -> dict:
    return {k: v for k, v in self._sizes().items() if v is not None}

  def m3ae_config(self) -> m3ae_lib.M3AEConfig:
    return m3ae_lib.m3ae_config(self.model, decoder_width=self.decoder_width, decoder_depth=self.decoder_depth,
                                decoder_heads=self.decoder_heads, image_mask_ratio=self.image_mask_ratio,
                                text_mask_ratio=self.text_mask_ratio,
                                contrastive_loss_weight=self.contrastive_loss_weight, **self._sized())

  def clip_config(self) -> clip_lib.CLIPConfig:
    return clip_lib.clip_config(self.model, **self._sized())

  @property
  def patch_size(self) -> int:
    return (self.clip_config() if self.objective == "clip" else self.m3ae_config()).patch_size

  def encoder_overrides(self) -> list[str]:
    """TrainConfig overrides that give the policy's encoder this run's architecture and weights."""
    out = [f"encoder.features.model={self.model}", f"encoder.features.encoder={self.objective}",
           f"encoder.text_length={self.text_length}"]
    # 0 is EncoderConfig's "the named size's own": a base config's shrunken width must not survive.
    return out + [f"encoder.{k}={v or 0}" for k, v in self._sizes().items()]


def check_stored_config(config: PretrainConfig, out_dir: str) -> bool:
  """True if out_dir holds a run (finished or not) of exactly this config, False if it holds none;
  raises ValueError naming the fields if it holds a run of another config."""
  path = os.path.join(out_dir, CONFIG_FILE)
  if not os.path.exists(path):
    return False
  wanted = dataclasses.asdict(config)
  with open(path) as f:  # fields added since the run was made take their defaults
    stored = {**dataclasses.asdict(PretrainConfig()), **json.load(f)}
  if stored != wanted:
    changed = sorted(k for k in set(stored) | set(wanted) if stored.get(k) != wanted.get(k))
    raise ValueError(f"{out_dir} holds a pretraining run with a different config (fields {changed}); "
                     f"use a new --out directory or the same settings to resume. Nothing was changed.")
  return True


def _check_run_dir(config: PretrainConfig, out_dir: str) -> None:
  if check_stored_config(config, out_dir):
    return
  os.makedirs(out_dir, exist_ok=True)
  with open(os.path.join(out_dir, CONFIG_FILE), "w") as f:
    json.dump(dataclasses.asdict(config), f, indent=2)


class ContrastiveCollapse(RuntimeError):
  """A contrastive run stuck at chance: every image and caption embeds alike, and no gradient leads away."""


def contrastive_collapse(metrics: dict, batch_size: int) -> str | None:
  """What is wrong if a contrastive step's metrics show collapse, else None.

  Equal embeddings make every logit equal: the loss is ln(batch) whatever the targets, and its gradient
  cancels exactly, so training cannot leave that point. Our caption scenes look alike (one table, one to
  three small objects, templated captions), so at init every embedding is already close to the others; a
  tower deeper than 4 blocks at too high a learning rate closes the gap within the first hundred steps.
  """
  chance = float(np.log(batch_size))
  if abs(metrics["loss"] - chance) < 5e-3 and metrics["grad_norm"] < 1e-3:
    return (f"loss {metrics['loss']:.4f} is chance (ln {batch_size} = {chance:.4f}) and the gradient norm is "
            f"{metrics['grad_norm']:.1e}")
  return None


def check_step_metrics(config: PretrainConfig, metrics: dict, step: int, out_dir: str) -> None:
  """Stops a run whose logged step went non-finite or, for CLIP, collapsed."""
  if metrics["all_finite"] < 1.0:
    raise FloatingPointError(f"non-finite loss or gradient at step {step}: {metrics}")
  if config.objective == "clip" and (problem := contrastive_collapse(metrics, config.batch_size)):
    raise ContrastiveCollapse(
        f"{out_dir}: CLIP pretraining collapsed by step {step}: {problem}. Lower learning_rate (now "
        f"{config.learning_rate:g}; a 6-block, 192-wide CLIP on these scenes collapsed at 1e-3 and 3e-4 and trained "
        "at 1e-4) and pretrain into a new folder. This folder's checkpoints hold the collapsed encoder, so resuming "
        "them collapses again.")


@dataclasses.dataclass
class CaptionData:
  images: np.ndarray        # uint8 [N * ncam, H, W, 3]
  tokens: np.ndarray        # int32 [N * ncam, L]
  padding: np.ndarray       # float32 [N * ncam, L]
  text_tokens: np.ndarray   # int32 [M, L] text-only corpus
  text_padding: np.ndarray
  truncated: dict           # {"captions" | "corpus": texts longer than L, "longest": tokens the longest needs}

  @property
  def vocabulary(self) -> np.ndarray:
    return pretrain_lib.corpus_vocabulary(self.tokens, self.text_tokens)


def make_caption_data(config: PretrainConfig, tokenizer: Tokenizer, scene: captions_lib.CaptionScene) -> CaptionData:
  layouts, images = scene.render_batch(jax.random.PRNGKey(config.seed), config.scenes, config.max_objects)
  text_rng = np.random.default_rng(config.seed)
  texts = [captions_lib.caption(layouts, i, text_rng) for i in range(config.scenes)]
  tokens, padding = tokenizer(texts)
  ncam = images.shape[1]
  corpus = captions_lib.instruction_corpus()
  corpus_tokens, corpus_padding = tokenizer(corpus + texts)
  caption_counts, corpus_counts = tokenizer.token_counts(texts), tokenizer.token_counts(corpus)
  truncated = {"captions": int((caption_counts > tokenizer.length).sum()),
               "corpus": int((corpus_counts > tokenizer.length).sum()),
               "longest": int(max(caption_counts.max(initial=0), corpus_counts.max(initial=0)))}
  return CaptionData(images=images.reshape((-1,) + images.shape[2:]), tokens=np.repeat(tokens, ncam, axis=0),
                     padding=np.repeat(padding, ncam, axis=0), text_tokens=corpus_tokens, text_padding=corpus_padding,
                     truncated=truncated)


def batch_at(data: CaptionData, config: PretrainConfig, step: int) -> dict:
  """The batch of `step`: a pure function of (seed, step)."""
  rng = np.random.default_rng([config.seed, step])
  pairs = rng.integers(0, len(data.images), config.batch_size)
  texts = rng.integers(0, len(data.text_tokens), config.text_batch_size)
  return pretrain_lib.batch_dict((data.images[pairs], data.tokens[pairs], data.padding[pairs]),
                                 (data.text_tokens[texts], data.text_padding[texts]))


def optimizer_for(config: PretrainConfig) -> optax.GradientTransformation:
  """AdamW, warm-up then cosine decay over the run's steps, gradients clipped at global norm 1."""
  return pretrain_lib.make_optimizer(pretrain_lib.OptimizerConfig(
      learning_rate=config.learning_rate, warmup_steps=config.warmup_steps, total_steps=config.steps,
      clip_grad_norm=1.0))


def pretrain_encoder(config: PretrainConfig, out_dir: str, stop_after: int | None = None, log=print,
                     deadline: float | None = None, progress: bool = True) -> dict | None:
  """Trains (or resumes) and probes; returns the summary also written to `out_dir/summary.json`.

  stop_after: end this call after that many steps in total (checkpointed), for runs in stages;
  deadline: a time.monotonic() value after which the call checkpoints and ends the same way.
  Either returns None then, and the same call without them finishes the run. progress=False: no
  progress bar (the losses still go to metrics.jsonl and, every checkpoint, to `log`).
  """
  _check_run_dir(config, out_dir)
  if not 0 <= config.warmup_steps < config.steps:
    raise ValueError(f"warmup_steps ({config.warmup_steps}) must be smaller than steps ({config.steps})")
  if config.image_size % config.patch_size:
    raise ValueError(f"image_size {config.image_size} is not a multiple of the patch size {config.patch_size}")
  tokenizer = Tokenizer(length=config.text_length)
  scene = captions_lib.caption_scene(captions_lib.CaptionSceneConfig(image_size=config.image_size))
  t0 = time.perf_counter()
  data = make_caption_data(config, tokenizer, scene)
  log(f"rendered {config.scenes} scenes x {len(scene.config.cameras)} cameras in {time.perf_counter() - t0:.1f} s; "
      f"{len(data.text_tokens)} text-only sentences")
  if data.truncated["captions"] or data.truncated["corpus"]:
    log(f"cut to text_length={config.text_length} tokens: {data.truncated['captions']} of {config.scenes} captions "
        f"and {data.truncated['corpus']} instruction-corpus sentences (the longest needs {data.truncated['longest']}); "
        f"--set text_length={data.truncated['longest']} keeps every text whole")

  objective = (pretrain_lib.clip_objective(config.clip_config()) if config.objective == "clip"
               else pretrain_lib.m3ae_objective(
                   config.m3ae_config(), None if config.full_vocabulary_softmax else data.vocabulary))
  optimizer = optimizer_for(config)
  rng = jax.random.PRNGKey(config.seed)
  params = objective.init(rng, batch_at(data, config, 0))
  state = {"params": params, "opt_state": optimizer.init(params)}

  manager = ocp.CheckpointManager(os.path.abspath(os.path.join(out_dir, "checkpoints")),
                                  options=ocp.CheckpointManagerOptions(max_to_keep=2))
  start = manager.latest_step() or 0
  if start:
    state = manager.restore(start, args=ocp.args.StandardRestore(state))
    log(f"resumed from step {start}")
  step_fn = jax.jit(pretrain_lib.make_train_step(objective, optimizer), donate_argnums=(0, 1))
  history_path = os.path.join(out_dir, "metrics.jsonl")
  params, opt_state = state["params"], state["opt_state"]
  end = config.steps if stop_after is None else min(stop_after, config.steps)
  bar = tqdm(range(start, end), initial=start, total=config.steps, desc="pretrain", unit="step", disable=not progress)
  try:  # a run stopped by an error keeps the checkpoints it has saved
    for step in bar:
      params, opt_state, metrics = step_fn(params, opt_state, batch_at(data, config, step),
                                           jax.random.fold_in(rng, step))
      done = step + 1
      host = None  # the step's metrics on the host, fetched once for the log and the checkpoint line
      if done % 50 == 0 or done == config.steps:
        host = {k: float(v) for k, v in jax.device_get(metrics).items()}
        check_step_metrics(config, host, done, out_dir)
        bar.set_postfix({k: f"{v:.3f}" for k, v in host.items() if k.endswith("loss")})
        with open(history_path, "a") as f:
          f.write(json.dumps(dict(host, step=done)) + "\n")
      out_of_time = deadline is not None and time.monotonic() >= deadline and done < end
      if done % config.checkpoint_every == 0 or done == end or out_of_time:
        manager.save(done, args=ocp.args.StandardSave({"params": params, "opt_state": opt_state}))
        if not progress:
          host = host or {k: float(v) for k, v in jax.device_get(metrics).items()}
          log(f"pretrain step {done}/{config.steps}: " + ", ".join(
              f"{k} {v:.3f}" for k, v in host.items() if k.endswith("loss")))
      if out_of_time:
        end = done
        break
  finally:
    manager.wait_until_finished()
    manager.close()
  if end < config.steps:
    log(f"stopped after step {end} of {config.steps}; run again to continue")
    return None

  encoder_dir = os.path.abspath(os.path.join(out_dir, ENCODER_DIR))
  encoder_params = _encoder_part(config, params)
  if not os.path.exists(encoder_dir):
    checkpointer = ocp.StandardCheckpointer()  # asynchronous: wait on the instance that saves
    checkpointer.save(encoder_dir, encoder_params)
    checkpointer.wait_until_finished()
  accuracies = probe(config, encoder_params, scene)
  summary = {"steps": config.steps, "probe": accuracies, "config": dataclasses.asdict(config),
             "truncated_texts": data.truncated}
  if config.objective == "m3ae":
    summary["grounding"] = caption_grounding(config, params, scene, tokenizer, data.vocabulary)
  with open(os.path.join(out_dir, "summary.json"), "w") as f:
    json.dump(summary, f, indent=2)
  return summary


def _encoder_part(config: PretrainConfig, params: dict) -> dict:
  """What the policy's encoder reuses: the M3AE without its decoders, or the whole CLIP."""
  return params if config.objective == "clip" else params["encoder"]


def load_encoder(run_dir: str) -> tuple[PretrainConfig, dict]:
  """(PretrainConfig, encoder components {"m3ae": ...} or {"clip": ...}) of a finished pretraining run."""
  path = os.path.join(run_dir, CONFIG_FILE)
  encoder_dir = os.path.abspath(os.path.join(run_dir, ENCODER_DIR))
  if not os.path.exists(path) or not os.path.isdir(encoder_dir):
    raise ValueError(f"{run_dir} is not a finished pretraining run (needs {CONFIG_FILE} and {ENCODER_DIR}/); "
                     f"run `mjx-instruct pretrain --out {run_dir}` first")
  with open(path) as f:
    config = PretrainConfig(**json.load(f))
  abstract = jax.eval_shape(lambda: random_encoder(config, jax.random.PRNGKey(0)))
  name = "clip" if config.objective == "clip" else "m3ae"
  return config, {name: ocp.StandardCheckpointer().restore(encoder_dir, abstract)}


def random_encoder(config: PretrainConfig, rng: jax.Array) -> dict:
  """Random-init parameters of `config`'s encoder (the shape load_encoder restores into; the probes' baseline)."""
  if config.objective == "clip":
    return clip_lib.init_clip(rng, config.clip_config(), config.image_size, config.text_length)
  return m3ae_lib.init_m3ae_encoder(rng, config.m3ae_config(), config.image_size, config.text_length)


def whole_table_views(scene: captions_lib.CaptionScene, images: np.ndarray) -> np.ndarray:
  """[N, cameras, H, W, 3] -> [N, H, W, 3] from the left shoulder, the camera that sees the whole table."""
  return images[:, scene.config.cameras.index("left_shoulder")]


def probe(config: PretrainConfig, encoder_params: dict, scene: captions_lib.CaptionScene) -> dict:
  """Held-out linear-probe accuracy per property, pretrained vs random init, on image-only features
  of single-object scenes seen from the left shoulder (the encoder never sees the caption here)."""
  layouts, images = scene.render_batch(jax.random.PRNGKey(config.seed + 1_000_003), config.probe_scenes, max_count=1)
  labels = captions_lib.probe_labels(layouts)
  if config.objective == "clip":
    encode = jax.jit(lambda p, x: clip_lib.encode_multiscale(p, x, None, None, config=config.clip_config()))
  else:
    encode = jax.jit(lambda p, x: m3ae_lib.encode_multiscale(p, x, None, None, config=config.m3ae_config()))
  random_params = random_encoder(config, jax.random.PRNGKey(config.seed + 7))
  views = whole_table_views(scene, images)
  split = 2 * len(views) // 3
  results = {}
  for name, params in (("pretrained", encoder_params), ("random_init", random_params)):
    features = np.concatenate([np.asarray(encode(params, views[i:i + 100])) for i in range(0, len(views), 100)])
    if not np.all(np.isfinite(features)):
      raise FloatingPointError(f"non-finite {name} features in the probe")
    results[name] = {
        prop: probe_lib.tuned_probe_accuracy(features[:split], y[:split], features[split:], y[split:],
                                             captions_lib.PROBE_CLASSES[prop])[0]
        for prop, y in labels.items()}
  results["chance"] = {prop: float(np.max(np.bincount(y[split:])) / len(y[split:])) for prop, y in labels.items()}
  return results


GROUNDING_SCENES = 256


def word_grounding(predict, images: np.ndarray, tokens: np.ndarray, padding: np.ndarray, word_ids,
                   rngs: list) -> dict[str, float]:
  """How often the model picks the right word of a class (colours, say) at masked positions holding one,
  with each caption's own image ("matched") and with the next caption's ("shuffled"). Choosing among
  the class's words only separates reading the image from knowing that a colour goes there; equal
  values mean the choice ignores the image. Chance is about 1 / len(word_ids).

  predict(images, tokens, padding, rng) -> (the id among word_ids it picks per position [B, L],
  masked [B, L], 1 where hidden); every rng gives one random masking, the same for both pairings.
  """
  is_word = np.isin(tokens, np.asarray(sorted(word_ids))) & (padding == 0)
  result = {}
  for pairing, paired_images in (("matched", images), ("shuffled", np.roll(images, 1, axis=0))):
    hits = total = 0
    for rng in rngs:
      predicted, masked = (np.asarray(a) for a in predict(paired_images, tokens, padding, rng))
      chosen = is_word & (masked > 0)
      hits += int(np.sum(predicted[chosen] == tokens[chosen]))
      total += int(np.sum(chosen))
    result[pairing] = hits / total if total else float("nan")
  return result


def caption_grounding(config: PretrainConfig, params: dict, scene: captions_lib.CaptionScene, tokenizer: Tokenizer,
                      vocabulary: np.ndarray) -> dict:
  """Whether pretraining learned to read the image: which colour (shape) word the M3AE picks for masked
  colour (shape) words of held-out captions (scenes as in training), seeing the left-shoulder view of
  the right scene or of another."""
  seed = config.seed + 2_000_003
  layouts, images = scene.render_batch(jax.random.PRNGKey(seed), GROUNDING_SCENES, config.max_objects)
  text_rng = np.random.default_rng(seed)
  tokens, padding = tokenizer([captions_lib.caption(layouts, i, text_rng) for i in range(GROUNDING_SCENES)])
  columns = pretrain_lib.corpus_vocabulary(vocabulary, tokens)  # sorted ids
  model = m3ae_lib.M3AE(config.m3ae_config())

  @jax.jit
  def predict(params, choices, images, tokens, padding, rng):
    out = model.apply({"params": params}, images, tokens, padding, columns, rngs={"masking": rng})
    logits = out["logits"][..., jax.numpy.searchsorted(columns, choices)]
    return choices[jax.numpy.argmax(logits, axis=-1)], out["text_masked"]

  def ids_of(words):
    ids, pad = tokenizer(list(words))
    return np.unique(ids[pad == 0])

  words = {"colour": ids_of(colors.COLOR_NAMES),
           "shape": ids_of(w for names in captions_lib.SHAPE_WORDS.values() for w in names)}
  rngs = [jax.random.PRNGKey(seed + k) for k in range(4)]
  views = whole_table_views(scene, images)
  return {kind: word_grounding(functools.partial(predict, params, ids), views, tokens, padding, ids, rngs)
          for kind, ids in words.items()}
