"""Training configurations: one frozen dataclass tree per experiment, named, editable from the CLI.

    config = get_config("paper")                                    # a named config
    config = apply_overrides(config, ["policy.width=128", "steps=2000", "data.tasks=reach_target,push_button"])
    to_dict(config) / from_dict(d)                                  # JSON round trip (saved with checkpoints)

Values given as strings are parsed by the type of the field they replace (int, float, bool, str,
tuple of those, comma separated). Unknown keys raise ValueError listing the valid ones.

Paper defaults (InstructRL, Sec. 4 and appendix): AdamW lr 5e-4, weight decay 5e-5, global batch 512
windows of 4 steps, 100k iterations, RGB jitter, M3AE-B/16 frozen, context 4, 3 cameras.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from typing import Any

from mjx_instruct.data.augment import JitterConfig
from mjx_instruct.models.features import FeatureConfig
from mjx_instruct.models.policy import PolicyConfig


@dataclasses.dataclass(frozen=True)
class EncoderConfig:
  """The vision-language encoder: which variant (FeatureConfig) and its architecture.

  width/depth/heads/patch_size = 0 keep the sizes of `features.model` (e.g. "B/16"); non-zero values
  shrink it (the quickstart's tiny encoder). checkpoint: an Orbax directory of encoder parameters
  (the FeatureEncoder's component dict); empty = random init from the run's seed (what a from-scratch
  encoder wants; a frozen random encoder is only a cheap baseline).
  """

  features: FeatureConfig = FeatureConfig()
  width: int = 0
  depth: int = 0
  heads: int = 0
  patch_size: int = 0
  decoder_width: int = 0
  decoder_depth: int = 0
  decoder_heads: int = 0
  checkpoint: str = ""
  text_length: int = 64
  cache_features: bool = True   # frozen encoders: compute features once per dataset, not every step
  cache_on_disk: bool = True    # ... and keep them in <run_dir>/features/ for the next run

  def model_overrides(self) -> dict[str, int]:
    names = ("width", "depth", "heads", "patch_size", "decoder_width", "decoder_depth", "decoder_heads")
    return {n: getattr(self, n) for n in names if getattr(self, n)}


@dataclasses.dataclass(frozen=True)
class OptimConfig:
  """AdamW with linear warm-up and cosine decay to end_lr_fraction * learning_rate over the run."""

  learning_rate: float = 5e-4
  weight_decay: float = 5e-5
  b1: float = 0.9
  b2: float = 0.999
  warmup_steps: int = 1000
  end_lr_fraction: float = 0.01
  clip_grad_norm: float = 1.0  # <= 0 disables clipping


@dataclasses.dataclass(frozen=True)
class DataConfig:
  """Which demonstrations. path: a dataset folder written by `mjx-instruct demos`; tasks: a subset of
  its tasks (empty = all); the splits (data/splits.py) to train on and to compute the validation loss on."""

  path: str = ""
  tasks: tuple[str, ...] = ()
  train_split: str = "train"
  val_split: str = "validation"


@dataclasses.dataclass(frozen=True)
class TrainConfig:
  name: str = "paper"
  seed: int = 0
  steps: int = 100_000
  global_batch: int = 512           # windows per step, summed over all devices and hosts
  compute_dtype: str = "float32"    # or "bfloat16": activations of encoder and policy (params stay float32)
  jitter: JitterConfig = JitterConfig()  # RGB jitter where images enter the step (not on cached features)
  policy: PolicyConfig = PolicyConfig()
  encoder: EncoderConfig = EncoderConfig()
  optim: OptimConfig = OptimConfig()
  data: DataConfig = DataConfig()
  log_every: int = 100
  checkpoint_every: int = 5000       # validation (and closed-loop validators) run at each checkpoint
  keep_checkpoints: int = 2          # latest N kept ...
  keep_best: int = 1                 # ... plus the best N by best_metric
  best_metric: str = "val_loss"      # a key of the validation metrics; "success" when an evaluator is wired in
  best_mode: str = "min"             # "min" for losses, "max" for success

  def __post_init__(self):
    if self.global_batch < 1 or self.steps < 1:
      raise ValueError(f"global_batch and steps must be >= 1, got {self.global_batch} and {self.steps}")
    if self.compute_dtype not in ("float32", "bfloat16"):
      raise ValueError(f"compute_dtype must be 'float32' or 'bfloat16', got {self.compute_dtype!r}")
    if self.best_mode not in ("min", "max"):
      raise ValueError(f"best_mode must be 'min' or 'max', got {self.best_mode!r}")
    for name in ("log_every", "checkpoint_every"):
      if getattr(self, name) < 1:
        raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

  @property
  def jitter_enabled(self) -> bool:
    return any(v > 0 for v in dataclasses.astuple(self.jitter))

  def with_dtype(self) -> "TrainConfig":
    """compute_dtype pushed into the model configs (what the models read)."""
    features = dataclasses.replace(self.encoder.features, dtype=self.compute_dtype)
    return dataclasses.replace(self, policy=dataclasses.replace(self.policy, dtype=self.compute_dtype),
                               encoder=dataclasses.replace(self.encoder, features=features))


# ----------------------------------------------------------------------------------------------------
# Named configs

_CONFIGS: dict[str, Callable[[], TrainConfig]] = {}


def register_config(name: str):
  """Decorator: a zero-argument function returning a TrainConfig becomes `--config name`."""
  def wrap(fn):
    if name in _CONFIGS:
      raise ValueError(f"config {name!r} is registered twice")
    _CONFIGS[name] = fn
    return fn
  return wrap


def config_names() -> tuple[str, ...]:
  return tuple(sorted(_CONFIGS))


def get_config(name: str) -> TrainConfig:
  if name not in _CONFIGS:
    raise ValueError(f"unknown config {name!r}; choose from {', '.join(config_names())}")
  return _CONFIGS[name]()


@register_config("paper")
def _paper() -> TrainConfig:
  """InstructRL as published: frozen M3AE-B/16 features, batch 512, 100k steps, 128 px, 3 cameras."""
  return TrainConfig(name="paper")


@register_config("paper_finetune")
def _paper_finetune() -> TrainConfig:
  """The paper's fine-tuning row: gradients flow into the pretrained M3AE."""
  return _with_features(TrainConfig(name="paper_finetune"), finetune=True)


@register_config("scratch")
def _scratch() -> TrainConfig:
  """The "from scratch" row: the same encoder, random init, trained with the policy."""
  return _with_features(TrainConfig(name="scratch"), pretrained=False)


@register_config("no_instruction")
def _no_instruction() -> TrainConfig:
  return _with_features(TrainConfig(name="no_instruction"), use_instruction=False)


@register_config("clip_rl")
def _clip_rl() -> TrainConfig:
  return _with_features(TrainConfig(name="clip_rl"), encoder="clip")


@register_config("bert_rl")
def _bert_rl() -> TrainConfig:
  return _with_features(TrainConfig(name="bert_rl"), encoder="bert")


@register_config("concat")
def _concat() -> TrainConfig:
  return _with_features(TrainConfig(name="concat"), encoder="concat")


@register_config("film")
def _film() -> TrainConfig:
  return _with_features(TrainConfig(name="film"), encoder="film")


@register_config("quickstart")
def _quickstart() -> TrainConfig:
  """The 2-core-CPU default of `mjx-instruct quickstart` (eval/pipeline.py): a frozen, randomly initialised
  tiny M3AE (patch 8 on 32 px images, 2 blocks of width 64) whose features are cached once, and a
  2-block policy of width 64 with a 2-step context (the paper's 4 costs twice the steps' time on a
  CPU for no measured gain on the 3-step open_drawer) trained for 6000 steps of 32 windows."""
  encoder = EncoderConfig(features=FeatureConfig(model="tiny/8"), width=64, depth=2, heads=2, text_length=16)
  return TrainConfig(
      name="quickstart", steps=6000, global_batch=32, policy=PolicyConfig(context=2, width=64, depth=2, heads=2),
      encoder=encoder, optim=OptimConfig(learning_rate=1e-3, warmup_steps=200),
      log_every=100, checkpoint_every=2000)


@register_config("debug")
def _debug() -> TrainConfig:
  """Tiny everything, for tests and smoke runs."""
  encoder = EncoderConfig(features=FeatureConfig(model="tiny/16"), width=32, depth=2, heads=2, text_length=16)
  return TrainConfig(
      name="debug", steps=20, global_batch=8, policy=PolicyConfig(width=32, depth=1, heads=2, context=2),
      encoder=encoder, optim=OptimConfig(warmup_steps=2), log_every=5, checkpoint_every=10)


def _with_features(config: TrainConfig, **features: Any) -> TrainConfig:
  encoder = dataclasses.replace(config.encoder, features=dataclasses.replace(config.encoder.features, **features))
  return dataclasses.replace(config, encoder=encoder)


# ----------------------------------------------------------------------------------------------------
# Overrides and serialisation


def _parse_scalar(text: str, like: Any, key: str):
  if isinstance(like, bool):
    lowered = text.strip().lower()
    if lowered not in ("true", "false", "1", "0", "yes", "no"):
      raise ValueError(f"{key}: expected true/false, got {text!r}")
    return lowered in ("true", "1", "yes")
  if like is None:  # an optional field now unset: a number if it reads as one
    for kind in (int, float):
      try:
        return kind(text)
      except ValueError:
        pass
    return text
  try:
    if isinstance(like, int):
      return int(text)
    if isinstance(like, float):
      return float(text)
  except ValueError:
    raise ValueError(f"{key}: expected {type(like).__name__}, got {text!r}") from None
  return text


def _parse_value(text: str, like: Any, key: str):
  if isinstance(like, tuple):
    items = [t for t in (s.strip() for s in text.split(",")) if t]
    element = like[0] if like else ""
    return tuple(_parse_scalar(t, element, key) for t in items)
  if dataclasses.is_dataclass(like):
    raise ValueError(f"{key} is a group of settings; set one of its fields, e.g. {key}."
                     f"{dataclasses.fields(like)[0].name}=...")
  return _parse_scalar(text, like, key)


def replace_path(config, key: str, value: Any):
  """config with the dotted field `key` (e.g. "policy.width") set to value (a string is parsed)."""
  head, _, rest = key.partition(".")
  fields = {f.name: f for f in dataclasses.fields(config)}
  if head not in fields:
    raise ValueError(f"unknown setting {key!r}; valid here: {', '.join(fields)}")
  current = getattr(config, head)
  if rest:
    if not dataclasses.is_dataclass(current):
      raise ValueError(f"{head!r} has no sub-settings (got {key!r})")
    return dataclasses.replace(config, **{head: replace_path(current, rest, value)})
  if isinstance(value, str):
    optional = "None" in str(fields[head].type)
    value = None if optional and value.strip().lower() == "none" else _parse_value(value, current, key)
  return dataclasses.replace(config, **{head: value})


def apply_overrides(config, overrides: Sequence[str]):
  """Applies "key=value" strings in order to a config dataclass (TrainConfig, PretrainConfig, ...)."""
  for item in overrides:
    key, sep, value = item.partition("=")
    if not sep or not key.strip():
      raise ValueError(f"override {item!r} must look like key=value, e.g. steps=2000")
    config = replace_path(config, key.strip(), value)
  return config


def to_dict(config) -> dict:
  return dataclasses.asdict(config)


def _from_dict(cls_default, data: dict, where: str):
  names = {f.name for f in dataclasses.fields(cls_default)}
  unknown = set(data) - names
  if unknown:
    raise ValueError(f"{where or 'config'}: unknown setting(s) {sorted(unknown)}")
  values = {}
  for name in names & set(data):
    current, value = getattr(cls_default, name), data[name]
    if dataclasses.is_dataclass(current):
      value = _from_dict(current, value, f"{where}.{name}".strip("."))
    elif isinstance(current, tuple):
      value = tuple(value)
    values[name] = value
  return dataclasses.replace(cls_default, **values)


def from_dict(data: dict) -> TrainConfig:
  """Inverse of to_dict; missing fields take their defaults (configs saved by older code still load)."""
  return _from_dict(TrainConfig(), data, "")


def to_json(config: TrainConfig) -> str:
  return json.dumps(to_dict(config), indent=2, sort_keys=True)


def differences(a: TrainConfig, b: TrainConfig) -> list[str]:
  """Dotted keys whose values differ, with both values: ["policy.width: 64 != 128", ...]."""
  out = []

  def walk(x, y, prefix):
    for f in dataclasses.fields(x):
      u, v = getattr(x, f.name), getattr(y, f.name)
      key = f"{prefix}{f.name}"
      if dataclasses.is_dataclass(u):
        walk(u, v, key + ".")
      elif u != v:
        out.append(f"{key}: {u!r} != {v!r}")

  walk(a, b, "")
  return out
