"""Diagnostic: can a frozen encoder's features tell a policy where its first macro step must go?

A policy's first action in most tasks is a position that depends on where the task put its objects
(over the cube, at the drawer handle). This renders `--scenes` resets of one variation of a task (so
the target depends on the scene alone, not on the instruction) from its cameras,
encodes each camera image alone (image-only; with --instruction jointly with the variation's first
instruction, as the policy's features are), pools every block's output up to three ways and fits a
ridge regression (models/probe.py) from all cameras' features to the expert's first target position:

  mean   the paper's multi-scale representation (each block mean-pooled over the sequence: cls, patches
         and, with --instruction, the non-pad text tokens)
  grid2  each block mean-pooled over the patches of each cell of a 2 x 2 grid (keeps coarse "where")
  grid4  the same over a 4 x 4 grid (grids that do not divide the patch rows are left out)

It reports the held-out error in cm against predicting the mean position, for the pretrained encoder
and for a random init of the same architecture, at several training-set sizes: 100 scenes is what a
task's 100 demos give a policy for its first step.

    python -m experiments.localisation_probe --tasks slide_block_to_target,open_drawer --scale gpu
    python -m experiments.localisation_probe --tasks slide_block_to_target --encoder RUN_DIR

--scale probes the encoder that the experiments of that scale use (cached under OUT/cache, pretrained
first if absent: run this before spending hours on a scale's cells). RUN_DIR is any finished
`mjx-instruct pretrain` run of the M3AE objective.
"""

from __future__ import annotations

import mjx_instruct  # noqa: F401  (sets the XLA CPU flags before jax loads)

import argparse
import dataclasses
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from experiments import common
from mjx_instruct.data import tokenizer as tokenizer_lib
from mjx_instruct.models import m3ae as m3ae_lib
from mjx_instruct.models import probe as probe_lib
from mjx_instruct.models import transformer as tfm
from mjx_instruct.tasks import env as env_lib
from mjx_instruct.train import pretrain_encoder as pretrain_lib

GRIDS = (2, 4)


def poolings(rows: int) -> tuple[str, ...]:
  """The poolings an image of rows x rows patches allows (a grid must divide the rows)."""
  return ("mean",) + tuple(f"grid{cells}" for cells in GRIDS if rows % cells == 0)


def reset_views(task: str, image_size: int, scenes: int, batch: int, seed: int, variation: int
                ) -> tuple[np.ndarray, np.ndarray, str]:
  """-> (rgb uint8 [N, cameras, H, W, 3] at reset, the expert's first target position [N, 3], the
  variation's first instruction)."""
  env = env_lib.make(task, image_size=image_size)
  env.task.check_variation(variation)
  reset = jax.jit(env_lib.BatchedEnv(env, batch).reset)
  images, targets = [], []
  for start in range(0, scenes, batch):
    state = reset(jax.random.PRNGKey(seed + start), jnp.full((batch,), variation, jnp.int32))
    images.append(np.stack([np.asarray(state.obs["rgb"][cam]) for cam in env.config.cameras], axis=1))
    targets.append(np.asarray(state.info["expert_actions"][:, 0, :3]))
  return np.concatenate(images)[:scenes], np.concatenate(targets)[:scenes], env.instruction(variation, 0)


def pooling_encoder(config: m3ae_lib.M3AEConfig, rows: int):
  """A jitted (params, uint8 images [B, H, W, 3], text) -> {pooling: float32 [B, depth * cells * width]}.

  text: (token ids [L], padding mask [L]) encoded with every image, or None for image-only; a call
  argument, so one compile serves every instruction.
  """
  def encode(params, images, text):
    batch = images.shape[0]
    tokens, padding_mask = (None, None) if text is None else (jnp.broadcast_to(t, (batch, t.shape[0])) for t in text)
    _, hidden, padding = m3ae_lib.M3AEEncoder(config).apply({"params": params}, images, tokens, padding_mask)
    layers = range(config.depth)
    out = {"mean": tfm.pooled_layers(hidden, padding, layers)}  # the policy's features (features.grid = 0)
    for cells in (c for c in GRIDS if rows % c == 0):
      out[f"grid{cells}"] = tfm.grid_pooled_layers(hidden, layers, rows, cells)
    return out
  return jax.jit(encode)


def pooled_features(encode, params: dict, images: np.ndarray, batch: int,
                    text: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
  """images [N, cameras, H, W, 3] -> {pooling: float32 [N, cameras * features]}, cameras side by side;
  text as pooling_encoder takes it."""
  flat = images.reshape(-1, *images.shape[2:])
  parts = [jax.device_get(encode(params, flat[i:i + batch], text)) for i in range(0, len(flat), batch)]
  features = {name: np.concatenate([p[name] for p in parts]).reshape(len(images), -1) for name in parts[0]}
  for name, value in features.items():
    if not np.all(np.isfinite(value)):
      raise FloatingPointError(f"non-finite {name} features")
  return features


def probe_task(task: str, encoder_dir: str, scenes: int = 900, train_sizes: tuple[int, ...] = (100, 600),
               batch: int = 100, seed: int = 0, variation: int = 0, instruction: bool = False,
               image_size: int | None = None, log=print) -> dict:
  """Held-out localisation error (cm) per encoder, pooling and training-set size; the last third of the
  scenes is the test set. instruction: encode each image jointly with the variation's first instruction.
  image_size: render and encode at this size instead of the encoder's pretraining size (the encoder's
  positions are sin-cos of the patch grid, so any multiple of its patch size runs; a larger grid puts
  the pretrained weights on positions they never saw, which random init does not mind)."""
  config, encoder = load_m3ae(encoder_dir)
  if image_size is not None:
    patch = config.m3ae_config().patch_size
    if image_size % patch:
      raise ValueError(f"image size {image_size} is not a multiple of the encoder's {patch} px patches; pass a "
                       f"multiple of {patch}")
    config = dataclasses.replace(config, image_size=image_size)
  test_start = scenes - scenes // 3
  if max(train_sizes) > test_start or min(train_sizes) < 8:
    raise ValueError(f"train sizes {train_sizes} must lie in 8..{test_start} (the first two thirds of "
                     f"{scenes} scenes); pass more --scenes or smaller --train-sizes")
  start = time.time()
  images, targets, text = reset_views(task, config.image_size, scenes, batch, seed, variation)
  log(f"{task}: {scenes} resets rendered in {time.time() - start:.0f} s")
  model = config.m3ae_config()
  encoders = {"pretrained": encoder["m3ae"],
              "random_init": pretrain_lib.random_encoder(config, jax.random.PRNGKey(config.seed + 7))}
  test = slice(test_start, scenes)
  baseline = {n: float(np.mean(np.linalg.norm(targets[test] - targets[:n].mean(0), axis=1))) * 100
              for n in train_sizes}
  rows = config.image_size // model.patch_size
  tokens = tuple(a[0] for a in tokenizer_lib.Tokenizer(length=config.text_length)(text)) if instruction else None
  encode = pooling_encoder(model, rows)
  errors = {}
  for name, params in encoders.items():
    features = pooled_features(encode, params, images, batch, tokens)
    for pooling in poolings(rows):
      x = features[pooling]
      errors[f"{name}/{pooling}"] = {
          n: 100 * probe_lib.tuned_regression_error(x[:n], targets[:n], x[test], targets[test])[0]
          for n in train_sizes}
      log(f"  {name:11s} {pooling:5s} {x.shape[1]:6d} features: " +
          ", ".join(f"{errors[f'{name}/{pooling}'][n]:.1f} cm ({n} scenes)" for n in train_sizes))
  return {"task": task, "encoder": os.path.abspath(encoder_dir), "scenes": scenes, "test_scenes": scenes - test_start,
          "train_sizes": list(train_sizes), "seed": seed, "variation": variation, "image_size": config.image_size,
          "instruction": text if instruction else None,
          "cameras": int(images.shape[1]), "baseline_cm": baseline, "error_cm": errors,
          "commit": common._commit(), "machine": common.machine()}


def markdown(result: dict) -> str:
  sizes = result["train_sizes"]
  text = f", with \"{result['instruction']}\"" if result.get("instruction") else ""
  lines = [f"| features ({result['task']} variation {result['variation']}{text}, {result['image_size']} px, "
           f"{result['cameras']} cameras) | " +
           " | ".join(f"{n} scenes" for n in sizes) + " |", "|---|" + "---:|" * len(sizes),
           "| predict the mean | " + " | ".join(f"{result['baseline_cm'][n]:.1f}" for n in sizes) + " |"]
  lines += [f"| {name} | " + " | ".join(f"{row[n]:.1f}" for n in sizes) + " |" for name, row in result["error_cm"].items()]
  return "\n".join(lines)


def scale_encoder(scale_name: str, out: str) -> str:
  """The experiments' cached M3AE encoder of a scale under OUT/cache (pretrained now if absent)."""
  scale = common.SCALES[scale_name]
  ctx = common.Context(out=out, cache=os.path.join(out, "cache"), scale=scale, deadline=float("inf"))
  return common.encoder_stage(ctx, "m3ae", None, scale.text_length)


def probe_parser(description: str) -> argparse.ArgumentParser:
  """The options every encoder probe takes: tasks, the encoder (a run dir or a scale's cached one), seed, JSON."""
  parser = argparse.ArgumentParser(description=description)
  parser.add_argument("--tasks", required=True, help="comma-separated tasks")
  source = parser.add_mutually_exclusive_group(required=True)
  source.add_argument("--encoder", help="a finished M3AE pretraining run dir")
  source.add_argument("--scale", choices=sorted(common.SCALES),
                      help="the experiments' encoder of this scale, from OUT/cache (pretrained first if absent)")
  parser.add_argument("--out", default="out/experiments", help="the experiments' output root (with --scale)")
  parser.add_argument("--seed", type=int, default=0)
  parser.add_argument("--json", help="write the results (a list, one per task) here; never overwrites")
  return parser


def parse_probe_args(parser: argparse.ArgumentParser, argv) -> tuple[argparse.Namespace, str]:
  """-> (the options, the encoder's run dir); refuses an existing --json before any work."""
  args = parser.parse_args(argv)
  if args.json and os.path.exists(args.json):
    parser.error(f"--json {args.json} exists; pass a new path")
  return args, args.encoder or scale_encoder(args.scale, args.out)


def write_results(path: str | None, results: list[dict]) -> None:
  if path:
    with open(path, "w") as f:
      json.dump(results, f, indent=1)


def load_m3ae(encoder_dir: str):
  """-> (pretraining config, encoder params) of an M3AE run; other objectives are refused."""
  config, encoder = pretrain_lib.load_encoder(encoder_dir)
  if config.objective != "m3ae":
    raise ValueError(f"{encoder_dir} was pretrained with objective={config.objective!r}; this probe reads M3AE "
                     "block outputs, so pass an M3AE run")
  return config, encoder


def main(argv=None) -> int:
  parser = probe_parser(__doc__.split("\n")[0])
  parser.add_argument("--scenes", type=int, default=900)
  parser.add_argument("--train-sizes", default="100,600", help="comma-separated training-set sizes")
  parser.add_argument("--batch", type=int, default=100)
  parser.add_argument("--variation", type=int, default=0, help="every scene is of this variation")
  parser.add_argument("--image-size", type=int,
                      help="render and encode at this size (default: the encoder's pretraining size)")
  parser.add_argument("--instruction", action="store_true",
                      help="encode each image jointly with the variation's first instruction (the policy's input)")
  args, encoder = parse_probe_args(parser, argv)
  sizes = tuple(int(s) for s in args.train_sizes.split(","))
  results = []
  for task in args.tasks.split(","):
    results.append(probe_task(task, encoder, args.scenes, sizes, args.batch, args.seed, args.variation,
                              args.instruction, args.image_size))
    print(markdown(results[-1]), flush=True)
  write_results(args.json, results)
  return 0


if __name__ == "__main__":
  sys.exit(main())
