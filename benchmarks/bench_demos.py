"""Demo generation and loading throughput: successful demos/s (without and with disk), bytes per demo, loader samples/s.

    python benchmarks/bench_demos.py --tasks reach_target pick_and_lift --batch 256 1024 --size 128 --out demos.json
    python benchmarks/bench_demos.py --tasks reach_target --batch 4 --size 32 --repeats 2 --write-chunks 1  # CPU smoke

Per (task, batch), after compiling (reported, not timed) and one warm-up chunk:
  * generate: `demos.fill_chunk` for one chunk of `batch` requested demos: the jitted rollout of
    every camera (3 x size^2 RGB per macro step) incl. retries of failed episodes and the copy to
    host, no disk. Median over --repeats chunks (different seeds).
  * write: `demos.generate` of --write-chunks chunks into a fresh folder (adds tokenizing, sha256,
    fsync'd .npy writes and manifest updates); median over --repeats folders; bytes per demo on disk.
  * loader: `WindowLoader` over that dataset (memory-mapped RGB, h = --history), --loader-batch
    windows per batch, with and without RGB jitter on the host CPU; median over --repeats x 5 batches.
"""

import argparse
import json
import pathlib
import statistics
import tempfile
import time

import mjx_instruct  # noqa: F401  (XLA CPU flag before jax)
import jax

from mjx_instruct.data import augment, demos, loader, store


def _folder_bytes(root: pathlib.Path) -> int:
  return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def bench_task(task: str, batch: int, size: int, repeats: int, write_chunks: int, loader_batch: int, history: int,
               workdir: pathlib.Path) -> dict:
  row = {"task": task, "batch": batch, "size": size, "cameras": len(demos.CAMERAS)}
  t0 = time.perf_counter()
  rollout = demos.rollout_fn(task, batch, size, False)
  row["compile_s"] = time.perf_counter() - t0
  env = demos.make_env(task, size, False)
  slots = demos.slot_variations(demos.targets_per_variation(env.variation_count, None, batch * (repeats + 1)))
  config = demos.DemoConfig(tasks=(task,), per_task=batch * write_chunks, image_size=size, batch=batch)
  seconds, attempts, successes = [], 0, 0
  for chunk in range(repeats + 1):  # chunk 0 warms up
    result = demos.fill_chunk(rollout, config, task, chunk, slots[chunk * batch:(chunk + 1) * batch])
    if chunk:
      seconds.append(result.seconds)
      attempts, successes = attempts + result.attempts, successes + result.successes
  row["generate_demos_per_s"] = batch / statistics.median(seconds)
  row["expert_success_rate"] = successes / attempts
  write_seconds = []
  for r in range(repeats):
    out = workdir / f"{task}-{batch}-{r}"
    t0 = time.perf_counter()
    demos.generate(config, out)
    write_seconds.append(time.perf_counter() - t0)
  row["write_demos_per_s"] = batch * write_chunks / statistics.median(write_seconds)
  row["bytes_per_demo"] = _folder_bytes(out) / (batch * write_chunks)
  row["max_steps"] = env.max_steps
  dataset = store.Dataset.open(out)
  row["mean_steps_per_demo"] = float(dataset.load(task, "length").mean())
  for name, jitter in (("loader", None), ("loader_jitter", augment.JitterConfig())):
    batches = loader.WindowLoader(loader.sources_from_dataset(dataset, split=None), batch_size=loader_batch,
                                  history=history, jitter=jitter)
    next(batches)
    times = []
    for _ in range(repeats * 5):
      t0 = time.perf_counter()
      next(batches)
      times.append(time.perf_counter() - t0)
    row[f"{name}_samples_per_s"] = loader_batch / statistics.median(times)
  return row


def main():
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--tasks", nargs="+", default=["reach_target", "pick_and_lift"])
  p.add_argument("--batch", type=int, nargs="+", default=[256, 1024])
  p.add_argument("--size", type=int, default=128)
  p.add_argument("--repeats", type=int, default=3)
  p.add_argument("--write-chunks", type=int, default=2, help="chunks per timed generate-and-write run")
  p.add_argument("--loader-batch", type=int, default=256)
  p.add_argument("--history", type=int, default=4)
  p.add_argument("--workdir", help="where the timed datasets go (default: a temporary folder, deleted after)")
  p.add_argument("--out", help="JSON file for the results")
  args = p.parse_args()

  device = jax.devices()[0]
  rows = []
  with tempfile.TemporaryDirectory(dir=args.workdir) as tmp:
    for task in args.tasks:
      for batch in args.batch:
        row = bench_task(task, batch, args.size, args.repeats, args.write_chunks, args.loader_batch, args.history,
                         pathlib.Path(tmp))
        row.update(device=device.device_kind, platform=device.platform)
        rows.append(row)
        print(json.dumps(row), flush=True)
  if args.out:
    with open(args.out, "w") as f:
      json.dump({"args": vars(args), "rows": rows}, f, indent=2)
  print(f"\n{'task':16s} {'batch':>6s} {'demos/s':>9s} {'+disk':>9s} {'MB/demo':>8s} {'success':>8s} "
        f"{'loader/s':>9s} {'+jitter':>9s} {'compile s':>10s}")
  for r in rows:
    print(f"{r['task']:16s} {r['batch']:6d} {r['generate_demos_per_s']:9.1f} {r['write_demos_per_s']:9.1f} "
          f"{r['bytes_per_demo'] / 1e6:8.2f} {r['expert_success_rate']:8.1%} {r['loader_samples_per_s']:9.0f} "
          f"{r['loader_jitter_samples_per_s']:9.0f} {r['compile_s']:10.0f}")


if __name__ == "__main__":
  main()
