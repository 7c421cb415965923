"""Dataset splits: train/validation by episode seed, generalisation splits by variation and paraphrase.

Every stored episode belongs to exactly one split, decided from its (task, seed, variation,
paraphrase) by the rule stored in the dataset manifest:
  * `unseen_variation`: its variation is held out for its task (e.g. some push_buttons colour orders),
  * `unseen_paraphrase`: else, its instruction paraphrase index is held out for its task,
  * `validation`: else, `seed mod 10^6 < validation_fraction * 10^6` (episode seeds are uniform 64-bit
    hashes, so this picks a seed-level random fraction),
  * `train`: the rest.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

import numpy as np

SPLITS = ("train", "validation", "unseen_variation", "unseen_paraphrase")
_SEED_BUCKETS = 1_000_000
RULE = ("unseen_variation if the variation is held out, else unseen_paraphrase if the paraphrase is held out, "
        "else validation if seed % 1000000 < validation_fraction * 1000000, else train")


def _freeze(mapping: Mapping[str, Iterable[int]] | None) -> tuple[tuple[str, tuple[int, ...]], ...]:
  return tuple(sorted((task, tuple(sorted({int(i) for i in ids}))) for task, ids in (mapping or {}).items() if ids))


@dataclasses.dataclass(frozen=True)
class SplitConfig:
  """Which episodes go where. Held-out indices are per task; tasks not named hold out nothing."""
  validation_fraction: float = 0.1
  heldout_variations: tuple[tuple[str, tuple[int, ...]], ...] = ()
  heldout_paraphrases: tuple[tuple[str, tuple[int, ...]], ...] = ()

  def __post_init__(self):
    if not 0.0 <= self.validation_fraction < 1.0:
      raise ValueError(f"validation_fraction must be in [0, 1), got {self.validation_fraction}")

  @classmethod
  def create(cls, validation_fraction: float = 0.1, heldout_variations: Mapping[str, Iterable[int]] | None = None,
             heldout_paraphrases: Mapping[str, Iterable[int]] | None = None) -> "SplitConfig":
    return cls(validation_fraction=float(validation_fraction), heldout_variations=_freeze(heldout_variations),
               heldout_paraphrases=_freeze(heldout_paraphrases))

  @classmethod
  def from_json(cls, obj: Mapping) -> "SplitConfig":
    return cls.create(obj["validation_fraction"], obj["heldout_variations"], obj["heldout_paraphrases"])

  def to_json(self) -> dict:
    return {"validation_fraction": self.validation_fraction,
            "heldout_variations": {t: list(v) for t, v in self.heldout_variations},
            "heldout_paraphrases": {t: list(v) for t, v in self.heldout_paraphrases},
            "rule": RULE}

  def variations_of(self, task: str) -> tuple[int, ...]:
    return dict(self.heldout_variations).get(task, ())

  def paraphrases_of(self, task: str) -> tuple[int, ...]:
    return dict(self.heldout_paraphrases).get(task, ())

  def check(self, variation_counts: Mapping[str, int], paraphrase_counts: Mapping[str, int]) -> None:
    """Raises ValueError for held-out indices of tasks not generated or out of range."""
    for kind, table, limits in (("variation", self.heldout_variations, variation_counts),
                                ("paraphrase", self.heldout_paraphrases, paraphrase_counts)):
      for task, ids in table:
        if task not in limits:
          raise ValueError(f"held-out {kind}s name task {task!r}, which is not among the generated tasks "
                           f"{sorted(limits)}")
        bad = [i for i in ids if not 0 <= i < limits[task]]
        if bad:
          raise ValueError(f"held-out {kind}s {bad} of task {task!r} are outside 0..{limits[task] - 1}")

  def assign(self, task: str, seeds: np.ndarray, variations: np.ndarray, paraphrases: np.ndarray) -> np.ndarray:
    """Split index (into SPLITS) per episode: uint8 [N] from seeds uint64 [N], variations / paraphrases int [N]."""
    seeds = np.asarray(seeds, np.uint64)
    split = np.zeros(seeds.shape, np.uint8)
    validation = (seeds % np.uint64(_SEED_BUCKETS)) < np.uint64(round(self.validation_fraction * _SEED_BUCKETS))
    split[validation] = SPLITS.index("validation")
    split[np.isin(paraphrases, self.paraphrases_of(task))] = SPLITS.index("unseen_paraphrase")
    split[np.isin(variations, self.variations_of(task))] = SPLITS.index("unseen_variation")
    return split


def parse_heldout(specs: Iterable[str] | None) -> dict[str, list[int]]:
  """Parses CLI specs like "push_buttons:0-19,150" (one task each) into {task: [indices]}."""
  out: dict[str, list[int]] = {}
  for spec in specs or ():
    task, sep, body = spec.partition(":")
    if not sep or not task or not body:
      raise ValueError(f"held-out spec {spec!r} must look like TASK:0-9,12 (a task, a colon, indices or ranges)")
    ids = out.setdefault(task, [])
    for part in body.split(","):
      lo, dash, hi = part.partition("-")
      try:
        ids.extend(range(int(lo), int(hi) + 1) if dash else [int(lo)])
      except ValueError:
        raise ValueError(f"held-out spec {spec!r}: {part!r} is not an index or a range like 3-7") from None
  return out
