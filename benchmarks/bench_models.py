"""Model throughput: M3AE encoding (images/s), M3AE pretraining steps and InstructRL BC steps (steps/s).

Encoder: encode_multiscale on (image, 64-token instruction) pairs, the feature-extraction workload
of InstructRL, for each image size and compute dtype (params stay float32; "bfloat16" computes in
bf16). Policy: one jitted AdamW behaviour-cloning step on a batch of context windows of cached
features (paper: batch 512, context 4, K = 3 cameras, features = depth x width of the encoder).
Pretraining: one jitted M3AE masked-modelling step (paired batch + a quarter as many text-only
sentences, 64 tokens) with the text terms' softmax over the whole vocabulary ("full") or over
--corpus-vocabulary ids ("corpus", what `mjx-instruct pretrain` does; our caption corpus holds ~440).

Each timing is the median of --repeats runs after --warmup runs (two warm-ups at least: the first
call compiles, and a dtype change between calls would compile again). first_call_s times the first
call alone: tracing, XLA compile and one run.

  python benchmarks/bench_models.py --json results.json                  # GPU defaults: B/16, 128+256 px
  python benchmarks/bench_models.py --tiny --repeats 3 --json /tmp/b.json  # CPU smoke run
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import mjx_instruct  # noqa: F401  (sets XLA flags before jax loads)

import jax
import jax.numpy as jnp
import numpy as np

from mjx_instruct.models import m3ae
from mjx_instruct.models import policy as pol
from mjx_instruct.models import pretrain
from mjx_instruct.train import pretrain_encoder

TINY_ENCODER = dict(width=64, depth=2, heads=2)
TINY_DECODER = dict(decoder_width=64, decoder_depth=1, decoder_heads=2)
TINY_POLICY = dict(width=64, depth=2, heads=2)


def encoder_overrides(args, decoder: bool = False) -> dict:
  """M3AEConfig fields: --tiny's sizes, then each --set."""
  tiny = {**TINY_ENCODER, **(TINY_DECODER if decoder else {})} if args.tiny else {}
  return {**tiny, **dict(args.set)}


def config_field(item: str) -> tuple[str, int]:
  """--set's FIELD=INT -> (field, value), refused unless FIELD is an M3AEConfig field."""
  field, _, value = item.partition("=")
  if not value.isdigit() or field not in m3ae.M3AEConfig.__dataclass_fields__:
    raise argparse.ArgumentTypeError(f"{item!r}: expected FIELD=INT with an M3AEConfig field, e.g. --set depth=6")
  return field, int(value)


def _time(fn, warmup: int, repeats: int) -> tuple[float, list[float]]:
  """(seconds of the first call, seconds of each of `repeats` calls after the warm-ups)."""
  start = time.perf_counter()
  jax.block_until_ready(fn())
  first = time.perf_counter() - start
  for _ in range(max(warmup, 2) - 1):
    jax.block_until_ready(fn())
  times = []
  for _ in range(repeats):
    start = time.perf_counter()
    jax.block_until_ready(fn())
    times.append(time.perf_counter() - start)
  return first, times


def bench_encoder(args, image_size: int, dtype: str) -> dict:
  config = m3ae.m3ae_config(args.encoder, dtype=dtype, **encoder_overrides(args))
  params = jax.jit(lambda k: m3ae.init_m3ae_encoder(k, config, image_size, args.text_length))(jax.random.PRNGKey(0))
  rng = np.random.default_rng(0)
  images = jax.device_put(rng.integers(0, 256, (args.encoder_batch, image_size, image_size, 3), dtype=np.uint8))
  tokens = jax.device_put(rng.integers(1000, 5000, (args.encoder_batch, args.text_length)).astype(np.int32))
  padding = jax.device_put((np.arange(args.text_length)[None] >= 12).repeat(args.encoder_batch, 0).astype(np.float32))
  encode = jax.jit(lambda p, i, t, m: m3ae.encode_multiscale(p, i, t, m, config=config))
  first, times = _time(lambda: encode(params, images, tokens, padding), args.warmup, args.repeats)
  out = encode(params, images, tokens, padding)
  median = statistics.median(times)
  return {
      "bench": "encoder", "model": args.encoder, "tiny": args.tiny, "image_size": image_size, "dtype": dtype,
      "batch": args.encoder_batch, "text_length": args.text_length, "feature_dim": int(out.shape[-1]),
      "finite": bool(jnp.all(jnp.isfinite(out))), "median_s": median, "images_per_s": args.encoder_batch / median,
      "first_call_s": first, "times_s": times,
  }


def bench_pretrain(args, dtype: str, softmax: str) -> dict:
  config = m3ae.m3ae_config(args.encoder, dtype=dtype, **encoder_overrides(args, decoder=True))
  rng = np.random.default_rng(0)
  corpus = np.sort(rng.choice(m3ae.VOCAB_SIZE, args.corpus_vocabulary, replace=False)).astype(np.int32)
  objective = pretrain.m3ae_objective(config, corpus if softmax == "corpus" else None)
  optimizer = pretrain_encoder.optimizer_for(pretrain_encoder.PretrainConfig())  # mjx-instruct pretrain's

  def text(batch):
    padding = (np.arange(args.text_length)[None] >= 24).repeat(batch, 0).astype(np.float32)
    return np.where(padding > 0, corpus[0], rng.choice(corpus, (batch, args.text_length))).astype(np.int32), padding

  size = args.image_sizes[0]
  batch = jax.device_put(pretrain.batch_dict(
      (rng.integers(0, 256, (args.pretrain_batch, size, size, 3), dtype=np.uint8), *text(args.pretrain_batch)),
      text(max(args.pretrain_batch // 4, 1))))
  params = jax.jit(objective.init)(jax.random.PRNGKey(0), batch)
  step = jax.jit(pretrain.make_train_step(objective, optimizer), donate_argnums=(0, 1))
  state = {"params": params, "opt_state": optimizer.init(params), "metrics": None}

  def run():
    state["params"], state["opt_state"], state["metrics"] = step(
        state["params"], state["opt_state"], batch, jax.random.PRNGKey(1))
    return state["metrics"]["loss"]

  first, times = _time(run, args.warmup, args.repeats)
  median = statistics.median(times)
  return {
      "bench": "pretrain", "model": args.encoder, "tiny": args.tiny, "image_size": size, "dtype": dtype,
      "softmax": softmax, "vocabulary": args.corpus_vocabulary if softmax == "corpus" else m3ae.VOCAB_SIZE,
      "batch": args.pretrain_batch, "finite": bool(state["metrics"]["all_finite"] == 1.0), "median_s": median,
      "steps_per_s": 1.0 / median, "first_call_s": first, "times_s": times,
  }


def bench_policy(args, dtype: str, feature_dim: int) -> dict:
  sizes = dict(width=args.policy_width, depth=args.policy_depth, heads=args.policy_heads)
  overrides = TINY_POLICY if args.tiny else sizes
  config = pol.PolicyConfig(num_cameras=args.cameras, context=args.context, dtype=dtype, **overrides)
  params = jax.jit(lambda k: pol.init_policy(k, config, feature_dim))(jax.random.PRNGKey(0))
  optimizer = pol.make_policy_optimizer()
  opt_state = optimizer.init(params)
  rng = np.random.default_rng(0)
  shape = (args.policy_batch, args.context)
  actions = rng.normal(size=shape + (8,)).astype(np.float32)
  batch = jax.device_put({
      "features": rng.normal(size=shape + (args.cameras, feature_dim)).astype(np.float32),
      "proprio": rng.uniform(size=shape + (4,)).astype(np.float32),
      "prev_actions": actions, "actions": actions, "step_mask": np.ones(shape, np.float32),
  })
  step = jax.jit(pol.make_policy_train_step(config, optimizer), donate_argnums=(0, 1))
  state = {"params": params, "opt_state": opt_state, "metrics": None}

  def run():
    state["params"], state["opt_state"], state["metrics"] = step(state["params"], state["opt_state"], batch)
    return state["metrics"]["loss"]

  first, times = _time(run, args.warmup, args.repeats)
  median = statistics.median(times)
  return {
      "bench": "policy", "tiny": args.tiny, "dtype": dtype, "batch": args.policy_batch, "context": args.context,
      "cameras": args.cameras, "feature_dim": feature_dim, "width": config.width, "depth": config.depth,
      "finite": bool(jnp.isfinite(state["metrics"]["loss"])), "median_s": median, "steps_per_s": 1.0 / median,
      "windows_per_s": args.policy_batch / median, "first_call_s": first, "times_s": times,
  }


def main(argv=None):
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--encoder", default="B/16", help="M3AE config name (B/16, L/16, ...)")
  parser.add_argument("--image-sizes", type=int, nargs="+", default=[128, 256])
  parser.add_argument("--dtypes", nargs="+", default=["float32", "bfloat16"], choices=["float32", "bfloat16"])
  parser.add_argument("--encoder-batch", type=int, default=64)
  parser.add_argument("--text-length", type=int, default=64)
  parser.add_argument("--pretrain-batch", type=int, default=128, help="image-caption pairs per pretraining step")
  parser.add_argument("--corpus-vocabulary", type=int, default=500, help="distinct token ids of the corpus")
  parser.add_argument("--policy-batch", type=int, default=512)
  parser.add_argument("--context", type=int, default=4)
  parser.add_argument("--cameras", type=int, default=3)
  parser.add_argument("--policy-width", type=int, default=pol.PolicyConfig.width)
  parser.add_argument("--policy-depth", type=int, default=pol.PolicyConfig.depth)
  parser.add_argument("--policy-heads", type=int, default=pol.PolicyConfig.heads)
  parser.add_argument("--feature-dim", type=int, default=None,
                      help="policy input per camera (default: encoder depth x width)")
  parser.add_argument("--warmup", type=int, default=3)
  parser.add_argument("--repeats", type=int, default=10)
  parser.add_argument("--skip-encoder", action="store_true")
  parser.add_argument("--skip-policy", action="store_true")
  parser.add_argument("--skip-pretrain", action="store_true")
  parser.add_argument("--tiny", action="store_true", help="tiny widths/depths, for a CPU smoke run")
  parser.add_argument("--set", action="append", default=[], metavar="FIELD=INT", type=config_field,
                      help="an integer M3AEConfig field (width, depth, heads, decoder_depth, ...), after --tiny")
  parser.add_argument("--json", default=None, help="write full results here")
  args = parser.parse_args(argv)

  device = jax.devices()[0]
  encoder_config = m3ae.m3ae_config(args.encoder, **encoder_overrides(args))
  feature_dim = args.feature_dim or encoder_config.depth * encoder_config.width
  results = []
  for dtype in args.dtypes:
    if not args.skip_encoder:
      for size in args.image_sizes:
        results.append(bench_encoder(args, size, dtype))
    if not args.skip_pretrain:
      results += [bench_pretrain(args, dtype, softmax) for softmax in ("full", "corpus")]
    if not args.skip_policy:
      results.append(bench_policy(args, dtype, feature_dim))

  report = {
      "device": device.device_kind, "platform": device.platform, "device_count": jax.device_count(),
      "jax": jax.__version__, "python": platform.python_version(), "args": vars(args), "results": results,
  }
  if args.json:
    with open(args.json, "w") as f:
      json.dump(report, f, indent=2)
  print(f"device: {device.device_kind} ({device.platform}), jax {jax.__version__}")
  for r in results:
    name = r.get("model", "") + (" (tiny)" if r["tiny"] else "")
    if r["bench"] == "encoder":
      print(f"encoder {name:>5} {r['image_size']:>4}px {r['dtype']:>8}  batch {r['batch']:>4}  "
            f"{r['images_per_s']:10.1f} images/s  (median {r['median_s'] * 1e3:.1f} ms, finite={r['finite']}, "
            f"first call {r['first_call_s']:.1f} s)")
    elif r["bench"] == "pretrain":
      print(f"pretrain {name:>5} {r['image_size']:>4}px {r['dtype']:>8}  batch {r['batch']:>4}  softmax over "
            f"{r['vocabulary']:>5} ids  {r['steps_per_s']:8.2f} steps/s  (median {r['median_s'] * 1e3:.1f} ms, "
            f"finite={r['finite']}, first call {r['first_call_s']:.1f} s)")
    else:
      print(f"policy  d{r['width']}x{r['depth']} F={r['feature_dim']:>6} {r['dtype']:>8}  batch {r['batch']:>4}  "
            f"{r['steps_per_s']:10.2f} steps/s   (median {r['median_s'] * 1e3:.1f} ms, finite={r['finite']}, "
            f"first call {r['first_call_s']:.1f} s)")


if __name__ == "__main__":
  main()
