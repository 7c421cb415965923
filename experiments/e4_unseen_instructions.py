"""Experiment 4 (the paper's Figure 5a): push_buttons with 10/50/100 demos per variation, success on
instructions seen and unseen in training. A quarter of the variations (every fourth colour order) is held
out of training, so its instructions are unseen; evaluation covers every variation.

    python -m experiments.e4_unseen_instructions --scale gpu --budget-minutes 10   # re-run until it exits 0
"""

import sys

from experiments import common
from mjx_instruct.tasks import registry

TASK = "push_buttons"
METHODS = ("CLIP-RL", "InstructRL")
DEMOS_PER_VARIATION = (10, 50, 100)
PAPER = {"CLIP-RL seen": (95.4, 98.7, 100), "InstructRL seen": (97.8, 100, 100),
         "CLIP-RL unseen": (76.8, 84.5, 85.4), "InstructRL unseen": (81.5, 89.4, 88.9)}


def cells(scale, seeds):
  task = common.tasks_or_smoke(scale, (TASK,))[0]
  heldout = ((task, tuple(range(0, registry.make_task(task).variation_count, 4))),)
  return [common.Cell(key=f"{m}-{n}-s{seed}", row=m, column=str(n), method=m, train_tasks=(task,),
                      eval_tasks=(task,), demos=common.Demos(tasks=(task,), per_variation=n, heldout_variations=heldout),
                      seed=seed)
          for n in DEMOS_PER_VARIATION for m in METHODS for seed in seeds]


def table(results):
  columns = [str(n) for n in DEMOS_PER_VARIATION if any(r["cell"]["column"] == str(n) for r in results)]
  rows = {}
  for part in ("seen", "unseen"):
    for m in METHODS:
      mine = [r for r in results if r["cell"]["row"] == m]
      rows[f"{m} {part}"] = {c: v for c in columns
                             if (v := common.pooled([r for r in mine if r["cell"]["column"] == c], part=part))}
  return columns, rows


EXPERIMENT = common.Experiment(
    name="e4_unseen_instructions", title="push_buttons: seen vs unseen instructions by demos per variation "
                                         "(paper Fig. 5a)", cells=cells, table=table, figure="lines",
    paper={row: dict(zip(map(str, DEMOS_PER_VARIATION), v)) for row, v in PAPER.items()})

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
