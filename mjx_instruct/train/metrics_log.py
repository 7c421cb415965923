"""Metric sinks for training: a JSONL file and TensorBoard event files, no TensorFlow needed.

TensorBoard reads TFRecord files of `Event` protobufs. Scalars need only three small messages
(Event{wall_time=1, step=2, file_version=3, summary=5}, Summary{value=1}, Value{tag=1,
simple_value=2}), so they are encoded here by hand; records are framed as TFRecord does: length
(uint64 LE), masked CRC-32C of the length, payload, masked CRC-32C of the payload.
"""

from __future__ import annotations

import json
import os
import socket
import struct as pystruct
import time


def _crc32c_table() -> list[int]:
  table = []
  for n in range(256):
    c = n
    for _ in range(8):
      c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
    table.append(c)
  return table


_TABLE = _crc32c_table()


def crc32c(data: bytes) -> int:
  crc = 0xFFFFFFFF
  for byte in data:
    crc = _TABLE[(crc ^ byte) & 0xFF] ^ (crc >> 8)
  return crc ^ 0xFFFFFFFF


def masked_crc32c(data: bytes) -> int:
  crc = crc32c(data)
  return (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def _varint(value: int) -> bytes:
  out = bytearray()
  while True:
    bits = value & 0x7F
    value >>= 7
    if value:
      out.append(bits | 0x80)
    else:
      out.append(bits)
      return bytes(out)


def _field(number: int, wire_type: int, payload: bytes) -> bytes:
  return _varint((number << 3) | wire_type) + payload


def _length_delimited(number: int, payload: bytes) -> bytes:
  return _field(number, 2, _varint(len(payload)) + payload)


def encode_event(wall_time: float, step: int | None = None, scalars: dict[str, float] | None = None,
                 file_version: str | None = None) -> bytes:
  out = _field(1, 1, pystruct.pack("<d", wall_time))
  if step is not None:
    out += _field(2, 0, _varint(step))
  if file_version is not None:
    out += _length_delimited(3, file_version.encode())
  if scalars:
    values = b"".join(_length_delimited(1, _length_delimited(1, tag.encode()) + _field(2, 5, pystruct.pack("<f", v)))
                      for tag, v in scalars.items())
    out += _length_delimited(5, values)
  return out


def frame_record(payload: bytes) -> bytes:
  header = pystruct.pack("<Q", len(payload))
  return header + pystruct.pack("<I", masked_crc32c(header)) + payload + pystruct.pack("<I", masked_crc32c(payload))


def read_records(path: str) -> list[bytes]:
  """The payloads of a TFRecord file, CRCs checked (for tests and tools)."""
  records = []
  with open(path, "rb") as f:
    data = f.read()
  pos = 0
  while pos < len(data):
    header = data[pos:pos + 8]
    (length,) = pystruct.unpack("<Q", header)
    if pystruct.unpack("<I", data[pos + 8:pos + 12])[0] != masked_crc32c(header):
      raise ValueError(f"{path}: corrupt record header at byte {pos}")
    payload = data[pos + 12:pos + 12 + length]
    if pystruct.unpack("<I", data[pos + 12 + length:pos + 16 + length])[0] != masked_crc32c(payload):
      raise ValueError(f"{path}: corrupt record payload at byte {pos}")
    records.append(payload)
    pos += 16 + length
  return records


class EventWriter:
  """Appends scalar summaries to <log_dir>/events.out.tfevents.<time>.<host> (one new file per run)."""

  def __init__(self, log_dir: str):
    os.makedirs(log_dir, exist_ok=True)
    self.path = os.path.join(log_dir, f"events.out.tfevents.{int(time.time())}.{socket.gethostname()}.{os.getpid()}")
    self._file = open(self.path, "ab")
    self._file.write(frame_record(encode_event(time.time(), file_version="brain.Event:2")))
    self._file.flush()

  def scalars(self, step: int, values: dict[str, float]) -> None:
    self._file.write(frame_record(encode_event(time.time(), step, {k: float(v) for k, v in values.items()})))
    self._file.flush()

  def close(self) -> None:
    self._file.close()


class MetricsLog:
  """metrics.jsonl (one JSON object per line, appended across resumes) + TensorBoard events.

  A resumed run re-logs the steps between its checkpoint and the kill; readers keep the last line per
  (step, kind) (see read_jsonl)."""

  def __init__(self, run_dir: str, tensorboard: bool = True):
    self.jsonl_path = os.path.join(run_dir, "metrics.jsonl")
    self._jsonl = open(self.jsonl_path, "a")
    self._events = EventWriter(os.path.join(run_dir, "tensorboard")) if tensorboard else None

  def write(self, step: int, kind: str, values: dict[str, float]) -> None:
    row = {"step": int(step), "kind": kind, "time": time.time(), **{k: float(v) for k, v in values.items()}}
    self._jsonl.write(json.dumps(row) + "\n")
    self._jsonl.flush()
    if self._events is not None:
      self._events.scalars(step, {f"{kind}/{k}": v for k, v in values.items()})

  def close(self) -> None:
    self._jsonl.close()
    if self._events is not None:
      self._events.close()


def read_jsonl(path: str) -> list[dict]:
  """Rows of metrics.jsonl, the last one per (step, kind), sorted by step."""
  latest = {}
  with open(path) as f:
    for line in f:
      if line.strip():
        row = json.loads(line)
        latest[(row["step"], row["kind"])] = row
  return [latest[k] for k in sorted(latest)]
