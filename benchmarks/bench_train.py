"""Behaviour-cloning training throughput: steps/s of the real, data-parallel train step.

Three modes, each at several global batch sizes (paper: 512 windows of 4 steps, K = 3 cameras):
  cached       frozen encoder: each batch carries its windows' precomputed features from the host
  cached_rows  frozen encoder, what the trainer does: the feature table lives on the devices and each
               batch carries only row indices into it (the step gathers on the device)
  trainable    the encoder runs inside the step on uint8 images, with RGB jitter (`scratch`/finetune)
The step is mjx_instruct.train.step.make_train_step, jitted with the trainer's shardings over a
("data",) mesh of --devices devices (default all), so numbers are per global batch. Timings are
medians of --repeats steps after two warm-up steps; batches are placed on the devices beforehand,
and host_batch_s separately times assembling a batch of windows on the host (WindowSampler) and placing
it on the devices (median of 5).

  python benchmarks/bench_train.py --json train.json                      # GPU: paper config, 128 px
  python benchmarks/bench_train.py --tiny --batches 8,32 --repeats 3       # CPU smoke run
"""

from __future__ import annotations

import argparse
import statistics
import time

import mjx_instruct  # noqa: F401  (sets XLA flags before jax loads)

import jax
import numpy as np

from mjx_instruct.train import config as config_lib
from mjx_instruct.train import data_source, parallel
from mjx_instruct.train import step as step_lib
from mjx_instruct.train.model import BCModel

import bench_meta  # beside this script


def _config(args, mode: str, batch: int) -> config_lib.TrainConfig:
  name = "quickstart" if args.tiny else "paper"
  overrides = [f"global_batch={batch}", f"compute_dtype={args.dtype}", "optim.warmup_steps=10", "steps=1000"]
  overrides.append("encoder.features.pretrained=false" if mode == "trainable" else "encoder.features.pretrained=true")
  return config_lib.apply_overrides(config_lib.get_config(name), overrides + list(args.override))


def bench(args, mode: str, batch: int, mesh) -> dict:
  config = _config(args, mode, batch)
  model = BCModel.create(config, args.image_size)
  optimizer = step_lib.make_optimizer(config.optim, config.steps)
  replicated, sharded = parallel.replicated(mesh), parallel.batch_sharding(mesh)
  state = jax.jit(lambda r: step_lib.init_state(model, optimizer, r), out_shardings=replicated)(jax.random.key(0))
  episodes = max(4, batch // 2)
  if mode != "trainable":
    sources = data_source.synthetic_sources(1, episodes, 4, 3, feature_dim=model.feature_dim,
                                            text_length=config.encoder.text_length)
  else:
    sources = data_source.synthetic_sources(1, episodes, 4, 3, image_size=args.image_size,
                                            text_length=config.encoder.text_length)
  sampler = data_source.WindowSampler(sources, config.policy.context, batch, 0)
  rows = mode == "cached_rows"  # what the trainer does with cached features: they stay on the device
  host_times = []
  for k in range(5):
    start = time.perf_counter()
    host = step_lib.step_inputs(sampler.batch(k, table_rows=rows))
    device_batch = parallel.global_batch_array(host, batch, mesh)
    jax.block_until_ready(device_batch)
    host_times.append(time.perf_counter() - start)
  host_batch_s = statistics.median(host_times)
  train_fn = step_lib.make_train_step(model, optimizer, config)
  if rows:
    table = jax.device_put(sampler.feature_table(), replicated)
    table_step = jax.jit(step_lib.with_feature_table(train_fn), in_shardings=(replicated, sharded, replicated),
                         out_shardings=(replicated, replicated), donate_argnums=0)
    step = lambda state, b: table_step(state, b, table)
  else:
    step = jax.jit(train_fn, in_shardings=(replicated, sharded), out_shardings=(replicated, replicated),
                   donate_argnums=0)
  start = time.perf_counter()
  state, metrics = step(state, device_batch)
  jax.block_until_ready(metrics)
  compile_s = time.perf_counter() - start
  state, metrics = step(state, device_batch)
  jax.block_until_ready(metrics)
  times = []
  for _ in range(args.repeats):
    start = time.perf_counter()
    state, metrics = step(state, device_batch)
    jax.block_until_ready(metrics)
    times.append(time.perf_counter() - start)
  median = statistics.median(times)
  return {"mode": mode, "global_batch": batch, "devices": mesh.devices.size, "config": config.name,
          "encoder": config.encoder.features.model, "image_size": args.image_size, "dtype": args.dtype,
          "feature_dim": model.feature_dim, "steps_per_s": 1.0 / median, "windows_per_s": batch / median,
          "median_s": median, "times_s": times, "compile_and_first_step_s": compile_s,
          "host_batch_s": host_batch_s, "loss": float(metrics["loss"]),
          "finite": bool(np.isfinite(float(metrics["loss"])))}


def main():
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--tiny", action="store_true", help="the quickstart's tiny encoder/policy (CPU smoke runs)")
  parser.add_argument("--modes", default="cached,cached_rows,trainable",
                      help="cached: features sent each step; cached_rows: features on the device, rows sent "
                           "(the trainer's path); trainable: images, encoder in the step")
  parser.add_argument("--batches", default="64,128,512", help="global batch sizes")
  parser.add_argument("--image-size", type=int, default=None, help="default: 128, or 32 with --tiny")
  parser.add_argument("--dtype", default="float32", choices=("float32", "bfloat16"))
  parser.add_argument("--devices", type=int, help="first N devices (default: all)")
  parser.add_argument("--repeats", type=int, default=10)
  parser.add_argument("--override", action="append", default=[], metavar="KEY=VALUE")
  parser.add_argument("--json", help="write all results here")
  args = parser.parse_args()
  args.image_size = args.image_size or (32 if args.tiny else 128)
  mesh = parallel.make_mesh(args.devices)
  results = []
  for mode in args.modes.split(","):
    for batch in (int(b) for b in args.batches.split(",")):
      try:
        row = bench(args, mode, batch, mesh)
      except jax.errors.JaxRuntimeError as e:  # e.g. out of device memory: record it, go on with the rest
        results.append({"mode": mode, "global_batch": batch, "error": str(e)[:2000]})
        print(f"{mode:9s} batch {batch:4d}: failed: {str(e).splitlines()[0][:200]}")
        continue
      results.append(row)
      print(f"{mode:9s} batch {batch:4d} on {row['devices']} device(s): {row['steps_per_s']:8.2f} steps/s "
            f"({row['windows_per_s']:9.0f} windows/s), compile {row['compile_and_first_step_s']:.1f} s, "
            f"host batch {1e3 * row['host_batch_s']:.1f} ms, loss {row['loss']:.4f}")
  if args.json:
    bench_meta.write_results(args.json, list(mesh.devices.flat), results)


if __name__ == "__main__":
  main()
