"""Runs one command as N processes joined by jax.distributed on localhost, as N hosts would run it
(one CPU device each); the tests of multi-host training and evaluation use it."""

import os
import socket
import subprocess


def run_as_hosts(argv: list[str], log_dir, hosts: int = 2, timeout: int = 300) -> list[str]:
  """Starts `argv` `hosts` times with the coordinator variables `parallel.maybe_initialize_distributed`
  reads; returns each process's output, after asserting that every one exited 0."""
  with socket.socket() as s:
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
  procs, logs = [], [os.path.join(log_dir, f"process{rank}.log") for rank in range(hosts)]
  for rank in range(hosts):  # output to files: a full pipe would stall one process and time out the others' collectives
    env = dict(os.environ, JAX_COORDINATOR_ADDRESS=f"127.0.0.1:{port}", JAX_NUM_PROCESSES=str(hosts),
               JAX_PROCESS_ID=str(rank))
    with open(logs[rank], "w") as out:
      procs.append(subprocess.Popen(argv, env=env, stdout=out, stderr=subprocess.STDOUT))
  for p in procs:
    p.wait(timeout=timeout)
  outputs = [open(path).read() for path in logs]
  for rank, p in enumerate(procs):
    assert p.returncode == 0, f"process {rank} of {hosts}: " + outputs[rank][-3000:]
  return outputs
