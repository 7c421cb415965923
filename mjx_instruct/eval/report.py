"""Evaluation reports: success per task / variation with 95% Wilson CIs, seen vs unseen instructions,
mean episode length; JSON, a markdown table, GIFs of a few episodes.

Seen/unseen: a dataset manifest may hold "seen_instructions": {task: [[variation, paraphrase], ...]}
(the instructions its demonstrations used). Episodes whose (variation, paraphrase) is not listed
count as unseen. Without that key the split is not reported.
"""

from __future__ import annotations

import json
import os

import numpy as np

from mjx_instruct.eval import stats
from mjx_instruct.sim import image_io


def seen_mask(manifest: dict | None, task: str, variation: np.ndarray, paraphrase: np.ndarray) -> np.ndarray | None:
  split = (manifest or {}).get("seen_instructions", {})
  if task not in split:
    return None
  seen = {(int(v), int(p)) for v, p in split[task]}
  return np.asarray([(int(v), int(p)) in seen for v, p in zip(variation, paraphrase)], bool)


def task_summary(task: str, results: dict, manifest: dict | None = None) -> dict:
  success = np.asarray(results["success"], bool)
  summary = stats.summarize(success)
  summary.update(
      mean_length=float(np.mean(results["length"])),
      mean_length_success=float(np.mean(results["length"][success])) if success.any() else None,
      invalid_actions=int(np.sum(results["invalid"])),
      per_variation={str(k): v for k, v in stats.grouped(success, results["variation"]).items()},
      episodes_per_s=len(success) / max(results["run_s"], 1e-9), compile_s=results["compile_s"],
      act_compile_s=results["act_compile_s"])
  seen = seen_mask(manifest, task, results["variation"], results["paraphrase"])
  if seen is not None:
    summary["seen"] = stats.summarize(success[seen])
    summary["unseen"] = stats.summarize(success[~seen])
  return summary


def _pct(summary: dict | None) -> str:
  if not summary or not summary["episodes"]:
    return "-"
  return f"{100 * summary['success']:.1f} [{100 * summary['ci_low']:.1f}, {100 * summary['ci_high']:.1f}]"


def markdown_table(report: dict[str, dict[str, dict]]) -> str:
  """report: {agent: {task: task_summary}} -> one row per (task, agent)."""
  lines = ["| task | agent | success % [95% CI] | episodes | mean length | seen % | unseen % |",
           "|---|---|---|---|---|---|---|"]
  for agent, tasks in report.items():
    for task, s in tasks.items():
      lines.append(f"| {task} | {agent} | {_pct(s)} | {s['episodes']} | {s['mean_length']:.2f} | "
                   f"{_pct(s.get('seen'))} | {_pct(s.get('unseen'))} |")
  return "\n".join(lines)


def write_gifs(out_dir: str, task: str, frames: np.ndarray, results: dict, instructions: list[str]) -> list[str]:
  """frames uint8 [T+1, G, K, H, W, 3] -> <out_dir>/<task>_ep<i>.gif (cameras side by side)."""
  os.makedirs(out_dir, exist_ok=True)
  paths = []
  for g in range(frames.shape[1]):
    length = int(results["length"][g])
    strip = [np.concatenate(list(frames[t, g]), axis=1) for t in range(length + 1)]
    outcome = "success" if results["success"][g] else "fail"
    path = os.path.join(out_dir, f"{task}_ep{g}_{outcome}.gif")
    image_io.save_gif(path, strip, fps=2)
    paths.append(path)
  with open(os.path.join(out_dir, f"{task}_episodes.json"), "w") as f:
    json.dump([{"gif": os.path.basename(p), "instruction": instructions[g]} for g, p in enumerate(paths)], f, indent=2)
  return paths


def check_new(out_dir: str) -> None:
  """Raises unless out_dir holds no report yet (results are never overwritten)."""
  for name in ("results.json", "results.md"):
    if os.path.exists(path := os.path.join(out_dir, name)):
      raise ValueError(f"{path} already exists; pass a new --out folder (results are never overwritten)")


def write_report(out_dir: str, report: dict, meta: dict) -> tuple[str, str]:
  """Writes results.json ({"meta", "results"}) and results.md; refuses to overwrite existing files."""
  check_new(out_dir)
  os.makedirs(out_dir, exist_ok=True)
  json_path, md_path = os.path.join(out_dir, "results.json"), os.path.join(out_dir, "results.md")
  with open(json_path, "w") as f:
    json.dump({"meta": meta, "results": report}, f, indent=2)
  with open(md_path, "w") as f:
    f.write(markdown_table(report) + "\n")
  return json_path, md_path
