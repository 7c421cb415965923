"""Experiment 2 (the paper's Figure 4): multi-task success on the 74 tasks by group; one policy per method
trained on every task and evaluated on each.

    python -m experiments.e2_multi_task --scale gpu --budget-minutes 10   # re-run until it exits 0
"""

import sys

from experiments import common
from mjx_instruct.tasks import registry

METHODS = ("InstructRL", "CLIP-RL")


def cells(scale, seeds):
  tasks = common.tasks_or_smoke(scale, registry.PAPER_TASKS)
  return [common.Cell(key=f"{m}-s{seed}", row=m, column="all", method=m, train_tasks=tasks,
                      eval_tasks=tasks, demos=common.Demos(tasks=tasks), seed=seed)
          for m in METHODS for seed in seeds]


EXPERIMENT = common.Experiment(
    name="e2_multi_task", title="Multi-task success on the 74 tasks by group (paper Fig. 4)", cells=cells,
    table=lambda results: common.group_table(results, registry.GROUPS),
    paper_note="The paper shows this as a bar chart only (no numbers in its text).")

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
