"""Experiment 8 (the paper's appendix Table 7): InstructRL with 100 vs 10 demonstrations per task on 8 tasks,
single-task.

    python -m experiments.e8_sample_efficiency --scale gpu --budget-minutes 10   # re-run until it exits 0
"""

import sys

from experiments import common

TASKS = ("stack_blocks", "slide_block_to_target", "open_drawer", "push_buttons", "meat_off_grill",
         "put_money_in_safe", "stack_wine", "turn_tap")
PAPER = {"InstructRL 100 demos": (41, 89, 94, 89, 92, 75, 37, 83), "InstructRL 10 demos": (32, 78, 81, 61, 65, 42, 12, 68)}


def cells(scale, seeds):
  return [common.Cell(key=f"{task}-{n}-s{seed}", row=f"InstructRL {n} demos", column=task, method="InstructRL",
                      train_tasks=(task,), eval_tasks=(task,), demos=common.Demos(tasks=(task,), per_task=n), seed=seed)
          for task in common.tasks_or_smoke(scale, TASKS) for n in (100, 10) for seed in seeds]


EXPERIMENT = common.Experiment(
    name="e8_sample_efficiency", title="Sample efficiency: 100 vs 10 demos per task (paper Table 7)", cells=cells,
    paper={row: dict(zip(TASKS, v)) for row, v in PAPER.items()})

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
