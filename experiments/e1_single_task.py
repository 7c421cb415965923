"""Experiment 1 (the paper's Figure 3): single-task success on the 74 tasks by group, InstructRL vs CLIP-RL
vs BERT-RL vs training from scratch. One policy per (method, task, seed).

    python -m experiments.e1_single_task --scale gpu --budget-minutes 10   # re-run until it exits 0
"""

import sys

from experiments import common
from mjx_instruct.tasks import registry

METHODS = ("InstructRL", "CLIP-RL", "BERT-RL", "From scratch")


def cells(scale, seeds):
  return [common.Cell(key=f"{m}-{task}-s{seed}", row=m, column=task, method=m, train_tasks=(task,),
                      eval_tasks=(task,), demos=common.Demos(tasks=(task,)), seed=seed)
          for task in common.tasks_or_smoke(scale, registry.PAPER_TASKS) for m in METHODS for seed in seeds]


EXPERIMENT = common.Experiment(
    name="e1_single_task", title="Single-task success on the 74 tasks by group (paper Fig. 3)", cells=cells,
    table=lambda results: common.group_table(results, registry.GROUPS),
    paper_note="The paper shows this as a bar chart only (no numbers in its text), so there are none to print "
               "beside ours.")

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
