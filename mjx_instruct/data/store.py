"""On-disk dataset format: per task a sequence of chunk folders of `.npy` files, and a JSON manifest.

    DIR/manifest.json                      schema version, config, per-task counts, per-file sha256
    DIR/<task>/chunk_00000/chunk.json      this chunk's metadata and file checksums
    DIR/<task>/chunk_00000/<array>.npy     one array per file, leading axis = episodes of the chunk

Every file is written under a temporary name and moved into place with `os.replace`, and a chunk
folder appears only once all its files are complete (the folder itself is renamed), so a killed
writer leaves either a whole chunk or a `.tmp-*` folder that the next run deletes. The manifest is
rewritten after every chunk; a chunk folder whose manifest update was lost is adopted from its
`chunk.json` after its checksums are verified. `.npy` files are memory-mapped on read
(`np.load(mmap_mode="r")`), so a dataset larger than RAM is fine. Arrays that a task's metadata
lists under "step_arrays" ([episodes, steps, ...]) may be stored trimmed along the step axis (to
the chunk's longest episode) and read back zero-padded to the metadata's "max_steps".

Reading verifies files against the manifest: sizes and `.npy` headers always, sha256 of every
file at open (`verify="full"`, the default) or of each file when first loaded (`verify="lazy"`).
Any mismatch raises `DatasetError` naming the file.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import pathlib
import shutil
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

SCHEMA_VERSION = 1
FORMAT = "mjx_instruct.demos"
MANIFEST = "manifest.json"
CHUNK_META = "chunk.json"
LOCK = ".lock"
_TMP_PREFIX = ".tmp-"
VERIFY_MODES = ("full", "lazy", "size")


class DatasetError(ValueError):
  """A dataset folder is missing, truncated, corrupted, or was made with a different config."""


def chunk_name(index: int) -> str:
  return f"chunk_{index:05d}"


def sha256_file(path: pathlib.Path) -> str:
  digest = hashlib.sha256()
  with open(path, "rb") as f:
    while block := f.read(1 << 22):
      digest.update(block)
  return digest.hexdigest()


class _HashingFile:
  """File object that hashes what is written through it (np.save writes via .write())."""

  def __init__(self, f):
    self._f, self.digest, self.size = f, hashlib.sha256(), 0

  def write(self, data) -> int:
    data = memoryview(data).cast("B")
    self.digest.update(data)
    self.size += len(data)
    return self._f.write(data)


def _fsync_dir(path: pathlib.Path) -> None:
  fd = os.open(path, os.O_RDONLY)
  try:
    os.fsync(fd)
  finally:
    os.close(fd)


def write_json_atomic(path: pathlib.Path, obj: Any) -> None:
  tmp = path.with_name(f"{_TMP_PREFIX}{path.name}.{os.getpid()}")
  with open(tmp, "w") as f:
    json.dump(obj, f, indent=1, sort_keys=True)
    f.flush()
    os.fsync(f.fileno())
  os.replace(tmp, path)


def _read_json(path: pathlib.Path) -> dict:
  try:
    with open(path) as f:
      return json.load(f)
  except FileNotFoundError:
    raise DatasetError(f"{path} is missing") from None
  except (json.JSONDecodeError, UnicodeDecodeError) as e:
    raise DatasetError(f"{path} is not valid JSON (truncated or corrupted?): {e}") from None


def _write_npy(path: pathlib.Path, array: np.ndarray) -> dict:
  if array.dtype == object:
    raise ValueError(f"{path.name}: object arrays cannot be stored (they would need pickle)")
  with open(path, "wb") as f:
    hashing = _HashingFile(f)
    np.lib.format.write_array(hashing, np.ascontiguousarray(array), allow_pickle=False)
    f.flush()
    os.fsync(f.fileno())
  return {"sha256": hashing.digest.hexdigest(), "bytes": hashing.size,
          "shape": list(array.shape), "dtype": array.dtype.str}


def _sum_meta(metas: list[Mapping]) -> dict:
  """Sums numeric fields of chunk metadata (nested dicts of numbers merge by key)."""
  total: dict = {}
  for meta in metas:
    for key, value in meta.items():
      if isinstance(value, Mapping):
        total[key] = _sum_meta([total.get(key, {}), value])
      elif isinstance(value, (int, float)) and not isinstance(value, bool):
        total[key] = total.get(key, 0) + value
  return total


def _diff(old: Any, new: Any, prefix: str = "") -> list[str]:
  if isinstance(old, Mapping) and isinstance(new, Mapping):
    out = []
    for key in sorted(set(old) | set(new)):
      out += _diff(old.get(key, "<unset>"), new.get(key, "<unset>"), f"{prefix}{key}.")
    return out
  return [] if old == new else [f"{prefix[:-1]}: dataset has {old!r}, this run asks {new!r}"]


class DatasetWriter:
  """Creates or resumes a dataset folder. `tasks` = {name: static task metadata (JSON)}.

  Holds an exclusive lock on DIR/.lock until close(), so two writers never share a folder.
  """

  def __init__(self, root: str | os.PathLike, config: Mapping, tasks: Mapping[str, Mapping]):
    self.root = pathlib.Path(root)
    self.config = json.loads(json.dumps(dict(config)))  # JSON-normalised: tuples become lists
    task_meta = json.loads(json.dumps({t: dict(m) for t, m in tasks.items()}))
    manifest_path = self.root / MANIFEST
    if not manifest_path.exists() and self.root.exists() and any(
        p.name not in (LOCK, ".DS_Store") for p in self.root.iterdir()):
      raise DatasetError(f"{self.root} exists, is not empty and has no {MANIFEST}: refusing to write a dataset "
                         "into it; choose a new or empty --out folder")
    self.root.mkdir(parents=True, exist_ok=True)
    self._lock = open(self.root / LOCK, "a")
    try:
      fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
      self._lock.close()
      raise DatasetError(f"another process is writing {self.root} (it holds {self.root / LOCK})") from None
    try:
      for path in self.root.glob(f"{_TMP_PREFIX}*"):  # a manifest update cut short
        path.unlink()
      if manifest_path.exists():
        self.manifest = _read_json(manifest_path)
        self._check_same(self.manifest, task_meta)
      else:
        self.manifest = {"format": FORMAT, "schema_version": SCHEMA_VERSION, "config": self.config,
                         "complete": False, "task_order": list(task_meta),
                         "tasks": {t: {"meta": m, "chunks": [], "totals": {}, "complete": False}
                                   for t, m in task_meta.items()}}
        self._save()
      for task in self.manifest["tasks"]:
        self._recover(task)
    except BaseException:
      self.close()
      raise

  def _check_same(self, manifest: dict, task_meta: dict) -> None:
    if manifest.get("format") != FORMAT or manifest.get("schema_version") != SCHEMA_VERSION:
      raise DatasetError(f"{self.root / MANIFEST} is format {manifest.get('format')!r} schema "
                         f"{manifest.get('schema_version')!r}; this code writes {FORMAT!r} schema {SCHEMA_VERSION}")
    stored_meta = {t: v["meta"] for t, v in manifest["tasks"].items()}
    problems = _diff(manifest["config"], self.config) + _diff(stored_meta, task_meta, "task.")
    if problems:
      raise DatasetError(f"{self.root} holds a dataset generated with a different configuration; refusing to mix or "
                         "overwrite it. Use a new --out folder, or re-run the original command to resume. "
                         "Differences: " + "; ".join(problems))

  def _recover(self, task: str) -> None:
    """Deletes half-written temporaries; adopts complete chunk folders the manifest does not list yet."""
    folder = self.root / task
    if not folder.exists():
      return
    known = {c["name"] for c in self.manifest["tasks"][task]["chunks"]}
    for path in sorted(folder.iterdir()):
      if path.name.startswith(_TMP_PREFIX):
        shutil.rmtree(path) if path.is_dir() else path.unlink()
      elif path.is_dir() and path.name not in known:
        meta = _read_json(path / CHUNK_META)
        _verify_files(path, meta["files"], "full")
        self._register(task, meta)

  def completed_chunks(self, task: str) -> set[int]:
    return {c["index"] for c in self.manifest["tasks"][task]["chunks"]}

  def write_chunk(self, task: str, index: int, arrays: Mapping[str, np.ndarray], meta: Mapping) -> None:
    """Writes one chunk atomically, then records it in the manifest. Arrays share their leading axis."""
    name = chunk_name(index)
    if index in self.completed_chunks(task):
      raise DatasetError(f"{self.root / task / name} is already written; chunks are never overwritten")
    sizes = {k: len(v) for k, v in arrays.items()}
    if len(set(sizes.values())) != 1:
      raise ValueError(f"chunk arrays must share their leading (episode) axis, got {sizes}")
    folder = self.root / task
    folder.mkdir(exist_ok=True)
    tmp = folder / f"{_TMP_PREFIX}{name}.{os.getpid()}"
    if tmp.exists():
      shutil.rmtree(tmp)
    tmp.mkdir()
    files = {f"{key}.npy": _write_npy(tmp / f"{key}.npy", np.asarray(value)) for key, value in arrays.items()}
    chunk = {"name": name, "index": int(index), "files": files, **json.loads(json.dumps(dict(meta)))}
    write_json_atomic(tmp / CHUNK_META, chunk)
    _fsync_dir(tmp)
    os.replace(tmp, folder / name)
    _fsync_dir(folder)
    self._register(task, chunk)

  def _register(self, task: str, chunk: dict) -> None:
    entry = self.manifest["tasks"][task]
    entry["chunks"] = sorted(entry["chunks"] + [chunk], key=lambda c: c["index"])
    entry["totals"] = _sum_meta([{k: v for k, v in c.items() if k not in ("files", "index")}
                                 for c in entry["chunks"]])
    self._save()

  def mark_complete(self, task: str | None = None) -> None:
    """Marks one task (or, with None, the whole dataset) as finished."""
    if task is None:
      self.manifest["complete"] = True
    else:
      self.manifest["tasks"][task]["complete"] = True
    self._save()

  def _save(self) -> None:
    write_json_atomic(self.root / MANIFEST, self.manifest)

  def close(self) -> None:
    """Releases the folder lock."""
    self._lock.close()

  def __enter__(self):
    return self

  def __exit__(self, *exc):
    self.close()


def _verify_files(folder: pathlib.Path, files: Mapping[str, Mapping], verify: str) -> None:
  for name, info in files.items():
    _verify_file(folder / name, info, verify)


def _verify_file(path: pathlib.Path, info: Mapping, verify: str) -> None:
  if not path.is_file():
    raise DatasetError(f"{path} is missing (the manifest lists it)")
  size = path.stat().st_size
  if size != info["bytes"]:
    raise DatasetError(f"{path} has {size} bytes, the manifest expects {info['bytes']}: the file is truncated or "
                       "was modified")
  if verify == "full":
    digest = sha256_file(path)
    if digest != info["sha256"]:
      raise DatasetError(f"{path} is corrupted: sha256 {digest} differs from the manifest's {info['sha256']}")


def _load_npy(path: pathlib.Path, info: Mapping) -> np.ndarray:
  try:
    array = np.load(path, mmap_mode="r", allow_pickle=False)
  except (ValueError, OSError, EOFError) as e:
    raise DatasetError(f"{path} cannot be read as .npy (corrupted header?): {e}") from None
  if list(array.shape) != list(info["shape"]) or array.dtype.str != info["dtype"]:
    raise DatasetError(f"{path} holds {array.dtype.str} {list(array.shape)}, the manifest expects "
                       f"{info['dtype']} {info['shape']}")
  return array


class ChunkedArray:
  """Read-only view of one array over all chunks of a task: shape (total episodes, ...).

  Chunk files are opened (memory-mapped) on first use. `gather(episodes, steps)` reads arbitrary
  (episode, step) pairs without loading whole chunks; `np.asarray(x)` loads everything. Chunks
  shorter than shape[1] along axis 1 read as zero-padded.
  """

  def __init__(self, loaders: list[Callable[[], np.ndarray]], counts: list[int], shape: tuple[int, ...],
               dtype: np.dtype):
    self._loaders, self._arrays = loaders, [None] * len(loaders)
    self._offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    self.shape, self.dtype = (int(self._offsets[-1]),) + tuple(shape), np.dtype(dtype)

  def _padded(self, part: np.ndarray) -> np.ndarray:
    missing = self.shape[1] - part.shape[1] if self.ndim > 1 else 0
    return np.pad(part, [(0, 0), (0, missing)] + [(0, 0)] * (part.ndim - 2)) if missing > 0 else part

  def __len__(self) -> int:
    return self.shape[0]

  @property
  def ndim(self) -> int:
    return len(self.shape)

  def chunk(self, i: int) -> np.ndarray:
    if self._arrays[i] is None:
      self._arrays[i] = self._loaders[i]()
    return self._arrays[i]

  def __array__(self, dtype=None, copy=None):
    parts = [self._padded(np.asarray(self.chunk(i))) for i in range(len(self._loaders))]
    out = np.concatenate(parts) if parts else np.zeros(self.shape, self.dtype)
    return out.astype(dtype) if dtype is not None else out

  def gather(self, episodes: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """x[episodes, steps] for broadcastable int arrays, e.g. episodes [B, 1] and steps [B, h] -> [B, h, ...]."""
    episodes, steps = np.broadcast_arrays(np.asarray(episodes, np.int64), np.asarray(steps, np.int64))
    if episodes.size and (episodes.min() < 0 or episodes.max() >= len(self)):
      raise IndexError(f"episode index out of range 0..{len(self) - 1}")
    out = np.zeros(episodes.shape + self.shape[2:], self.dtype)
    which = np.searchsorted(self._offsets, episodes, side="right") - 1
    for i in np.unique(which):
      part = self.chunk(int(i))
      mask = (which == i) & (steps < part.shape[1])  # steps past a trimmed chunk stay zero
      out[mask] = part[episodes[mask] - self._offsets[i], steps[mask]]
    return out


class Dataset:
  """A dataset folder opened for reading (see the module docstring for the layout and checks)."""

  def __init__(self, root: pathlib.Path, manifest: dict, verify: str):
    self.root, self.manifest, self._verify = root, manifest, verify

  @classmethod
  def open(cls, root: str | os.PathLike, verify: str = "full", allow_incomplete: bool = False) -> "Dataset":
    if verify not in VERIFY_MODES:
      raise ValueError(f"verify must be one of {VERIFY_MODES}, got {verify!r}")
    root = pathlib.Path(root)
    if not root.is_dir():
      raise DatasetError(f"{root} is not a dataset folder (it does not exist)")
    manifest = _read_json(root / MANIFEST)
    if manifest.get("format") != FORMAT or manifest.get("schema_version") != SCHEMA_VERSION:
      raise DatasetError(f"{root / MANIFEST}: format {manifest.get('format')!r} schema "
                         f"{manifest.get('schema_version')!r} is not {FORMAT!r} schema {SCHEMA_VERSION}")
    if not manifest["complete"] and not allow_incomplete:
      raise DatasetError(f"{root} is incomplete (generation was interrupted): re-run the command that made it to "
                         "finish, or pass allow_incomplete=True")
    for task, entry in manifest["tasks"].items():
      for chunk in entry["chunks"]:
        _verify_files(root / task / chunk["name"], chunk["files"], "size" if verify == "lazy" else verify)
    return cls(root, manifest, verify)

  @property
  def config(self) -> dict:
    return self.manifest["config"]

  @property
  def tasks(self) -> tuple[str, ...]:
    """Task names in generation order (the manifest's JSON object keys are sorted)."""
    return tuple(self.manifest["task_order"])

  def task_meta(self, task: str) -> dict:
    return self._entry(task)["meta"]

  def totals(self, task: str) -> dict:
    return self._entry(task)["totals"]

  def num_episodes(self, task: str) -> int:
    return sum(c["episodes"] for c in self._entry(task)["chunks"])

  def array_names(self, task: str) -> tuple[str, ...]:
    chunks = self._entry(task)["chunks"]
    return tuple(n[:-len(".npy")] for n in chunks[0]["files"]) if chunks else ()

  def _entry(self, task: str) -> dict:
    if task not in self.manifest["tasks"]:
      raise ValueError(f"dataset {self.root} has no task {task!r}; it has {', '.join(self.tasks)}")
    return self.manifest["tasks"][task]

  def array(self, task: str, name: str) -> ChunkedArray:
    """The named array of every episode of `task`, chunks memory-mapped lazily."""
    chunks = self._entry(task)["chunks"]
    if not chunks:
      raise ValueError(f"dataset {self.root} has no episodes of task {task!r}")
    file = f"{name}.npy"
    if file not in chunks[0]["files"]:
      raise ValueError(f"dataset {self.root} has no array {name!r}; it has {', '.join(self.array_names(task))}")

    def loader(chunk):
      path, info = self.root / task / chunk["name"] / file, chunk["files"][file]
      if self._verify == "lazy":
        _verify_file(path, info, "full")
      return _load_npy(path, info)

    info = chunks[0]["files"][file]
    tail = list(info["shape"][1:])
    meta = self.task_meta(task)
    if name in meta.get("step_arrays", ()):
      tail[0] = meta["max_steps"]
    return ChunkedArray([lambda c=c: loader(c) for c in chunks], [c["episodes"] for c in chunks], tuple(tail),
                        np.dtype(info["dtype"]))

  def load(self, task: str, name: str) -> np.ndarray:
    """The whole array in memory (for the small per-episode and per-step arrays)."""
    return np.asarray(self.array(task, name))
