"""Throughput of batched rendering: images/s of `Renderer.render` under jit(vmap), per batch size.

    python benchmarks/bench_render.py --batch 1 16 64 --size 64 --cameras 3 --backend jax --out render.jsonl

Backends: "jax" (mjx_instruct's ray caster), "warp" (MJX-Warp's renderer through the same
Renderer API; needs warp-lang) and "mjx_ray" (the naive baseline: `jax.vmap(mjx.ray)` over
pixels, flat geom colours, no shading or shadows; compare it with `--no-shadows`).
The scene is a table-top like the tasks' (floor, table, a primitive robot arm, 6 objects:
20 drawn geoms) without cylinders, which `mjx.ray` cannot intersect; every env gets its
own object positions and colours. One "image" is one camera view, so a batch of B envs
with C cameras is B * C images. Prints one line per batch size and appends one JSON line
per batch size to --out.
"""

import argparse
import json
import statistics
import sys
import time

import mjx_instruct  # noqa: F401  (sets the XLA CPU flag before jax is imported)

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_instruct.sim.render import Renderer, camera_frame_rays

CAMERAS = ("front", "left_shoulder", "right_shoulder", "overhead", "wrist")
NUM_OBJECTS = 6


def scene_xml() -> str:
  # A zig-zag chain of capsules standing in for the robot arm.
  joints = [(0.0, -0.25, 0.42), (0.0, -0.25, 0.75), (0.1, -0.15, 0.95), (0.1, 0.0, 1.0), (0.05, -0.1, 0.9)]
  arm_links = "".join(
      f'<geom type="capsule" size="0.045" fromto="{" ".join(map(str, a + b))}" rgba="0.9 0.9 0.92 1"/>'
      for a, b in zip(joints[:-1], joints[1:])
  )
  objects = "".join(
      f'<body name="obj{i}" pos="0 0 0.5"><freejoint/>'
      + (
          '<geom type="box" size="0.03 0.03 0.03" rgba="1 0 0 1"/>'
          if i % 3 == 0
          else '<geom type="sphere" size="0.03" rgba="0 0 1 1"/>'
          if i % 3 == 1
          else '<geom type="capsule" size="0.02 0.03" rgba="0 1 0 1"/>'
      )
      + "</body>"
      for i in range(NUM_OBJECTS)
  )
  legs = "".join(
      f'<geom type="box" size="0.03 0.03 0.19" pos="{x} {y} 0.19" rgba="0.5 0.4 0.3 1"/>'
      for x in (-0.45, 0.45)
      for y in (-0.35, 0.35)
  )
  return f"""
<mujoco>
  <asset><material name="floor" rgba="0.6 0.6 0.62 1"/></asset>
  <worldbody>
    <light directional="true" dir="0.3 0.4 -1"/>
    <geom name="floor" type="plane" size="0 0 0.1" material="floor"/>
    <geom name="table" type="box" size="0.5 0.4 0.02" pos="0 0 0.4" rgba="0.75 0.6 0.45 1"/>
    {legs}
    <geom type="box" size="0.08 0.08 0.02" pos="0 -0.25 0.44" rgba="0.3 0.3 0.3 1"/>
    {arm_links}
    <geom type="box" size="0.02 0.08 0.02" pos="0.05 -0.1 1.0" rgba="0.3 0.3 0.3 1"/>
    <geom type="box" size="0.01 0.01 0.04" pos="0.05 -0.16 0.96" rgba="0.3 0.3 0.3 1"/>
    <geom type="box" size="0.01 0.01 0.04" pos="0.05 -0.04 0.96" rgba="0.3 0.3 0.3 1"/>
    {objects}
    <camera name="front" pos="0 1.3 1.1" xyaxes="-1 0 0 0 -0.6 0.8"/>
    <camera name="left_shoulder" pos="-0.6 -0.6 1.2" xyaxes="0.707 -0.707 0 0.45 0.45 0.77"/>
    <camera name="right_shoulder" pos="0.6 -0.6 1.2" xyaxes="0.707 0.707 0 -0.45 0.45 0.77"/>
    <camera name="overhead" pos="0 0 1.8" xyaxes="1 0 0 0 1 0"/>
    <camera name="wrist" pos="0.05 -0.1 0.9" xyaxes="1 0 0 0 -1 0"/>
  </worldbody>
</mujoco>"""


def make_batch(mj_model: mujoco.MjModel, batch: int, seed: int = 0):
  """Batched mjx.Data with random object positions, and per-env colours [B, ngeom, 4]."""
  mx = mjx.put_model(mj_model)
  rng = np.random.default_rng(seed)
  qpos = np.tile(mj_model.qpos0, (batch, 1))
  for i in range(NUM_OBJECTS):
    adr = mj_model.jnt_qposadr[i]
    qpos[:, adr : adr + 3] = np.column_stack([
        rng.uniform(-0.35, 0.35, batch),
        rng.uniform(-0.1, 0.3, batch),
        np.full(batch, 0.45),
    ])

  @jax.jit
  @jax.vmap
  def forward_kinematics(q):
    d = mjx.make_data(mx).replace(qpos=q)
    return mjx.camlight(mx, mjx.kinematics(mx, d))

  data = forward_kinematics(jnp.asarray(qpos, jnp.float32))
  rgba = np.tile(mj_model.geom_rgba, (batch, 1, 1))
  objects = mj_model.geom_bodyid >= 1
  rgba[:, objects, :3] = rng.uniform(0, 1, (batch, int(objects.sum()), 3))
  return mx, data, jnp.asarray(rgba, jnp.float32)


def mjx_ray_render_fn(mx: mjx.Model, renderer: Renderer):
  """The naive baseline: mjx.ray per pixel (vmapped), flat geom colour, depth along the camera axis."""
  local_dirs = jnp.asarray(camera_frame_rays(renderer).reshape(renderer.ncam, -1, 3))  # [C, P, 3], z = -1
  cams = np.asarray(renderer.camera_ids)

  def render(d, rgba):
    def one_camera(pos, mat, dirs):
      dist, geom = jax.vmap(lambda v: mjx.ray(mx, d, pos, v, geomgroup=(1, 1, 1, 0, 0, 0)))(dirs @ mat.T)
      hit = geom >= 0
      rgb = jnp.where(hit[:, None], rgba[geom, :3], 0.9)
      return (rgb * 255).astype(jnp.uint8), jnp.where(hit, dist, renderer.far)

    rgb, depth = jax.vmap(one_camera)(d.cam_xpos[cams], d.cam_xmat[cams], local_dirs)
    shape = (renderer.ncam, renderer.height, renderer.width)
    return rgb.reshape(*shape, 3), depth.reshape(shape)

  return render


def time_batch(render_fn, data, rgba, repeats: int) -> tuple[list[float], float, int | None]:
  """Returns (seconds per call for each repeat, compile+first-call seconds, XLA temp bytes per call)."""
  fn = jax.jit(jax.vmap(render_fn))
  start = time.perf_counter()
  compiled = fn.lower(data, rgba).compile()
  jax.block_until_ready(compiled(data, rgba))
  first = time.perf_counter() - start
  memory = compiled.memory_analysis()
  temp_bytes = None if memory is None else int(memory.temp_size_in_bytes)
  jax.block_until_ready(compiled(data, rgba))  # second warm-up: first-touch allocations, caches
  times = []
  for _ in range(repeats):
    start = time.perf_counter()
    jax.block_until_ready(compiled(data, rgba))
    times.append(time.perf_counter() - start)
  return times, first, temp_bytes


def main(argv=None) -> None:
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--batch", type=int, nargs="+", default=[1, 16, 64], help="env batch sizes")
  parser.add_argument("--size", type=int, default=128, help="image height = width (64 or 128)")
  parser.add_argument("--cameras", type=int, default=3, choices=range(1, len(CAMERAS) + 1))
  parser.add_argument("--backend", choices=("jax", "warp", "mjx_ray"), default="jax")
  parser.add_argument("--no-shadows", action="store_true", help="jax/warp: skip shadow rays")
  parser.add_argument("--repeats", type=int, default=5)
  parser.add_argument("--out", help="append one JSON line per batch size to this file")
  args = parser.parse_args(argv)

  mj_model = mujoco.MjModel.from_xml_string(scene_xml())
  cameras = list(CAMERAS[: args.cameras])
  device = jax.devices()[0]
  drawn = None
  for batch in args.batch:
    renderer = Renderer.create(
        mj_model, cameras, args.size, args.size,
        backend="warp" if args.backend == "warp" else "jax",
        shadows=not args.no_shadows, warp_nworld=batch,
    )
    drawn = len(renderer.geom_ids)
    mx, data, rgba = make_batch(mj_model, batch)
    render_fn = mjx_ray_render_fn(mx, renderer) if args.backend == "mjx_ray" else renderer.render
    times, first, temp_bytes = time_batch(render_fn, data, rgba, args.repeats)
    median = statistics.median(times)
    record = {
        "backend": args.backend,
        "shadows": args.backend != "mjx_ray" and not args.no_shadows,
        "device": device.device_kind,
        "platform": device.platform,
        "batch": batch,
        "cameras": args.cameras,
        "size": args.size,
        "drawn_geoms": drawn,
        "median_s": median,
        "images_per_s": batch * args.cameras / median,
        "env_steps_per_s": batch / median,
        "first_call_s": first,
        "temp_mb_per_image": None if temp_bytes is None else temp_bytes / (batch * args.cameras) / 1e6,
        "repeats": args.repeats,
    }
    print(
        f"{args.backend:8s} {record['device']:>12s} batch {batch:5d} x {args.cameras} cam {args.size}px"
        f" shadows={record['shadows']!s:5s}: {record['images_per_s']:10.1f} images/s"
        f" (median {median * 1e3:.2f} ms, first call {first:.1f} s,"
        f" XLA temp {record['temp_mb_per_image'] or float('nan'):.2f} MB/image)",
        flush=True,
    )
    if args.out:
      with open(args.out, "a") as f:
        f.write(json.dumps(record) + "\n")


if __name__ == "__main__":
  sys.exit(main())
