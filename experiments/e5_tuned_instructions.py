"""Experiment 5 (the paper's Table 2): default vs tuned short vs tuned long instructions, BERT-RL / CLIP-RL /
InstructRL, one policy per (method, task, instruction style).

The paper's second task is light_bulb_in, whose tuned templates it does not print; we use stack_blocks,
whose templates it does (its Table 3). Like the paper, CLIP-RL gets no long-instruction row (CLIP's text
tower takes 77 tokens). Instructions are tokenised to 128 tokens here (the paper: 77 short, 256 long).

    python -m experiments.e5_tuned_instructions --scale gpu --budget-minutes 10   # re-run until it exits 0
"""

import sys

from experiments import common

TASKS = ("push_buttons", "stack_blocks")
STYLES = {"default": "Default", "tuned_short": "Tuned Short", "tuned_long": "Tuned Long"}
METHODS = ("BERT-RL", "CLIP-RL", "InstructRL")
TEXT_LENGTH = 128
PAPER = {"BERT-RL": (41.3, 43.1, 46.1), "CLIP-RL": (45.4, 51.2, None), "InstructRL": (52.6, 53.2, 63.7)}


def cells(scale, seeds):
  out = []
  # The smoke scale's task (reach_target) has tuned templates of ours that fit the scale's text
  # length, so its run shares the other experiments' compiled programs.
  smoke = bool(scale.smoke_tasks)
  for task in scale.smoke_tasks[:1] or scale.only_tasks or TASKS:
    for style, label in STYLES.items():
      for m in METHODS:
        if m == "CLIP-RL" and style == "tuned_long":
          continue
        out += [common.Cell(key=f"{m}-{task}-{style}-s{seed}", row=m, column=f"{task} {label}",
                            method=m, train_tasks=(task,), eval_tasks=(task,), seed=seed,
                            demos=common.Demos(tasks=(task,), instructions=style,
                                               text_length=None if smoke else TEXT_LENGTH))
                for seed in seeds]
  return out


EXPERIMENT = common.Experiment(
    name="e5_tuned_instructions", title="Default vs tuned instructions (paper Table 2)", cells=cells,
    paper={m: {f"push_buttons {label}": v for label, v in zip(STYLES.values(), values) if v is not None}
           for m, values in PAPER.items()},
    paper_note="Paper numbers: its push_buttons columns (its light_bulb_in columns have no counterpart here).")

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
