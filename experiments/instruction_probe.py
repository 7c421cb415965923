"""Diagnostic: how clearly do a frozen encoder's features tell a task's variations apart, per instruction style?

In tasks such as open_drawer and turn_tap the start scene shows nothing of the variation (every drawer
is shut, both taps are off): only the instruction says which drawer or tap. This renders `--scenes`
resets of every variation, encodes each camera image jointly with one paraphrase of its variation's
instruction, in turn (as demos draw them), in each style (mean-pooled blocks, the policy's features;
cameras side by side) and, on standardised features, classifies each encoding by its nearest variation
mean (leave-one-out). 33 scenes per variation are what 100 demos of a 3-variation task give:

  across     variation means over all paraphrases: what a policy that sees every paraphrase must map
             to one behaviour
  within     variation means of the same paraphrase only: whether the variation is in the features at all
  separation between-variation variance of those means over the within-variation variance (across)

    python -m experiments.instruction_probe --tasks open_drawer,turn_tap --scale cpu --out /work/runs/exp
"""

from __future__ import annotations

import mjx_instruct  # noqa: F401  (sets the XLA CPU flags before jax loads)

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from experiments import common
from experiments.localisation_probe import (load_m3ae, parse_probe_args, pooled_features, pooling_encoder,
                                            probe_parser, write_results)
from mjx_instruct.data import tokenizer as tokenizer_lib
from mjx_instruct.tasks import env as env_lib
from mjx_instruct.tasks import registry
from mjx_instruct.tasks.base import INSTRUCTION_STYLES


def start_views(task: str, image_size: int, scenes: int, seed: int) -> list[np.ndarray]:
  """Per variation, rgb uint8 [scenes, cameras, H, W, 3] of `scenes` resets (one batched reset for all)."""
  env = env_lib.make(task, image_size=image_size)
  variations = np.repeat(np.arange(env.variation_count, dtype=np.int32), scenes)
  state = jax.jit(env_lib.BatchedEnv(env, len(variations)).reset)(jax.random.PRNGKey(seed), jnp.asarray(variations))
  rgb = np.stack([np.asarray(state.obs["rgb"][cam]) for cam in env.config.cameras], axis=1)
  return [rgb[variations == v] for v in range(env.variation_count)]


def nearest_mean_accuracy(x: np.ndarray, labels: np.ndarray, groups: np.ndarray) -> float:
  """Leave-one-out accuracy of classifying each row by the nearest label mean of the rows in its group."""
  hits = []
  for i in range(len(x)):
    pool = (np.arange(len(x)) != i) & (groups == groups[i])
    classes = [c for c in np.unique(labels) if np.any(pool & (labels == c))]
    means = np.stack([x[pool & (labels == c)].mean(0) for c in classes])
    hits.append(classes[int(np.argmin(((means - x[i]) ** 2).sum(1)))] == labels[i])
  return float(np.mean(hits))


def separation(x: np.ndarray, labels: np.ndarray) -> float:
  means = np.stack([x[labels == c].mean(0) for c in np.unique(labels)])
  within = np.mean([((x[labels == c] - m) ** 2).sum(1).mean() for c, m in zip(np.unique(labels), means)])
  return float(((means - x.mean(0)) ** 2).sum(1).mean() / within)


def probe_task(task: str, encoder_dir: str, scenes: int = 33, batch: int = 33, seed: int = 0, log=print) -> dict:
  """{style: {"across", "within", "separation", "paraphrases"}} for every style the task has."""
  config, encoder = load_m3ae(encoder_dir)
  definition = registry.make_task(task)
  styles = INSTRUCTION_STYLES if task in registry.tasks_with_tuned_instructions() else ("default", "default_first")
  tokenizer = tokenizer_lib.Tokenizer(length=config.text_length)
  views = start_views(task, config.image_size, scenes, seed)
  model = config.m3ae_config()
  encode = pooling_encoder(model, config.image_size // model.patch_size)
  out = {}
  for style in styles:
    texts = [definition.instructions_in_style(v, style) for v in range(definition.variation_count)]
    tokenizer.require_fit([t for row in texts for t in row], f"{task}'s {style!r} instructions",
                          "the encoder's text_length")
    features, variations, paraphrases = [], [], []
    for v, row in enumerate(texts):
      for p, text in enumerate(row):  # as in demos: each scene comes with one paraphrase, in turn
        tokens = tuple(a[0] for a in tokenizer(text))
        features.append(pooled_features(encode, encoder["m3ae"], views[v][p::len(row)], batch, tokens)["mean"])
        variations += [v] * len(features[-1])
        paraphrases += [p] * len(features[-1])
    x = np.concatenate(features).astype(np.float64)
    x = (x - x.mean(0)) / (x.std(0) + 1e-8)
    variations, paraphrases = np.array(variations), np.array(paraphrases)
    out[style] = {"across": nearest_mean_accuracy(x, variations, np.zeros_like(variations)),
                  "within": nearest_mean_accuracy(x, variations, paraphrases),
                  "separation": separation(x, variations), "paraphrases": len(texts[0])}
    log(f"  {task} {style:11s} across {out[style]['across']:.2f}  within {out[style]['within']:.2f}  "
        f"separation {out[style]['separation']:.3f}  ({out[style]['paraphrases']} paraphrases)")
  return {"task": task, "encoder": os.path.abspath(encoder_dir), "scenes_per_variation": scenes, "seed": seed,
          "styles": out, "commit": common._commit(), "machine": common.machine()}


def markdown(results: list[dict]) -> str:
  lines = ["| task | style | paraphrases | across | within | separation |", "|---|---|---:|---:|---:|---:|"]
  for r in results:
    lines += [f"| {r['task']} | {style} | {s['paraphrases']} | {s['across']:.2f} | {s['within']:.2f} | "
              f"{s['separation']:.3f} |" for style, s in r["styles"].items()]
  return "\n".join(lines)


def main(argv=None) -> int:
  parser = probe_parser(__doc__.split("\n")[0])
  parser.add_argument("--scenes", type=int, default=33, help="resets rendered per variation")
  parser.add_argument("--batch", type=int, default=33)
  args, encoder = parse_probe_args(parser, argv)
  results = [probe_task(task, encoder, args.scenes, args.batch, args.seed) for task in args.tasks.split(",")]
  print(markdown(results), flush=True)
  write_results(args.json, results)
  return 0


if __name__ == "__main__":
  sys.exit(main())
