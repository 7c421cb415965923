"""Data parallelism in today's JAX idiom: one "data" mesh axis over every device of every host.

Batches are sharded along their leading axis, parameters and optimiser state are replicated, and the
step is a plain `jax.jit` with NamedSharding in/out shardings. The loss is a mean over the global
batch, so XLA's partitioner inserts the cross-device gradient all-reduce itself: the same code and
the same numbers (up to float summation order) on 1 device or 8 hosts x 8 GPUs.

Multi-host: call `maybe_initialize_distributed()` before anything touches devices. It runs
`jax.distributed.initialize()` when the environment names a coordinator: JAX_COORDINATOR_ADDRESS
(host:port of process 0) with JAX_NUM_PROCESSES and JAX_PROCESS_ID on every process, or
MJX_INSTRUCT_DISTRIBUTED=1 on clusters whose scheduler jax auto-detects (SLURM, Open MPI, ...). Every
process then builds the same global batch indices and feeds only its own rows (`global_batch_array`).
"""

from __future__ import annotations

import os

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

DATA_AXIS = "data"


def maybe_initialize_distributed() -> bool:
  """Initialises multi-host JAX when the environment asks for it; returns whether it did."""
  if not (os.environ.get("JAX_COORDINATOR_ADDRESS") or os.environ.get("MJX_INSTRUCT_DISTRIBUTED") == "1"):
    return False
  if jax.distributed.is_initialized():
    return True
  counts = {}
  for name, arg in (("JAX_NUM_PROCESSES", "num_processes"), ("JAX_PROCESS_ID", "process_id")):
    if (value := os.environ.get(name)) is not None:
      try:
        counts[arg] = int(value)
      except ValueError:
        raise ValueError(f"{name}={value!r} is not an integer") from None
  try:
    jax.distributed.initialize(**counts)
  except ValueError as e:
    if "must be defined" not in str(e):
      raise
    raise ValueError(f"multi-host JAX could not start ({e}): outside a scheduler that jax detects, set "
                     "JAX_NUM_PROCESSES (all processes) and JAX_PROCESS_ID (0, 1, ...) beside "
                     "JAX_COORDINATOR_ADDRESS on every process") from None
  return True


def make_mesh(num_devices: int | None = None) -> Mesh:
  """A 1-D ("data",) mesh over the first num_devices devices (default: all of them, all hosts)."""
  devices = jax.devices()
  count = len(devices) if num_devices is None else num_devices
  if not 1 <= count <= len(devices):
    raise ValueError(f"asked for {count} devices but JAX sees {len(devices)}; pass --devices between 1 and "
                     f"{len(devices)}")
  return Mesh(np.asarray(devices[:count]), (DATA_AXIS,))


def batch_sharding(mesh: Mesh) -> NamedSharding:
  return NamedSharding(mesh, PartitionSpec(DATA_AXIS))


def replicated(mesh: Mesh) -> NamedSharding:
  return NamedSharding(mesh, PartitionSpec())


def check_divisible(global_batch: int, mesh: Mesh, what: str = "global_batch") -> None:
  devices = mesh.devices.size
  if global_batch % devices:
    raise ValueError(f"{what}={global_batch} is not divisible by the {devices} devices of the mesh; pick a "
                     f"multiple of {devices} (the global batch does not depend on the device count)")


def process_rows(global_batch: int, mesh: Mesh) -> slice:
  """The rows of the global batch that this process feeds (contiguous, devices in mesh order)."""
  check_divisible(global_batch, mesh)
  per_device = global_batch // mesh.devices.size
  mine = [i for i, d in enumerate(mesh.devices.flat) if d.process_index == jax.process_index()]
  if mine != list(range(mine[0], mine[-1] + 1)):
    raise ValueError("this process's devices are not contiguous in the mesh; build the mesh from jax.devices()")
  return slice(mine[0] * per_device, (mine[-1] + 1) * per_device)


def global_batch_array(local: dict, global_batch: int, mesh: Mesh) -> dict:
  """Host-local numpy rows (process_rows of the global batch) -> global jax arrays sharded over "data"."""
  sharding = batch_sharding(mesh)
  if jax.process_count() == 1:  # one batched transfer; the per-array path below costs ~1 ms an array
    return jax.device_put({k: np.asarray(v) for k, v in local.items()}, sharding)
  def put(x):
    x = np.asarray(x)
    return jax.make_array_from_process_local_data(sharding, x, (global_batch,) + x.shape[1:])
  return {k: put(v) for k, v in local.items()}


def replicate(tree, mesh: Mesh):
  """Places a host pytree (identical on every process) on every device of the mesh."""
  sharding = replicated(mesh)
  return jax.tree.map(lambda x: jax.device_put(x, sharding), tree)
