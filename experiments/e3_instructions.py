"""Experiment 3 (the paper's Table 1): success with and without instructions on 10 tasks, single-task.

    python -m experiments.e3_instructions --scale gpu --budget-minutes 10   # re-run until it exits 0
"""

import sys

from experiments import common

TASKS = ("pick_and_lift", "pick_up_cup", "push_button", "put_knife_on_chopping_board", "put_money_in_safe",
         "reach_target", "slide_block_to_target", "stack_wine", "take_money_out_safe",
         "take_umbrella_out_of_umbrella_stand")
METHODS = ("CLIP-RL w/o inst", "CLIP-RL", "InstructRL w/o inst", "InstructRL")
PAPER_ROWS = {
    "CLIP-RL w/o inst": (78.3, 65.1, 87.6, 42, 44.5, 98.9, 52.9, 28.9, 41.2, 45.1, 58.5),
    "CLIP-RL": (80.4, 72.4, 95.2, 72.1, 62.1, 100, 56.8, 56.5, 69.1, 78.8, 74.3),
    "InstructRL w/o inst": (75.9, 61.2, 85.3, 48.9, 48.9, 98.7, 54.5, 29.5, 43.2, 47.8, 59.4),
    "InstructRL": (97.8, 84.5, 99.5, 84.5, 98.7, 100, 97.5, 93.2, 89.8, 92.94, 93.8),
}


def cells(scale, seeds):
  return [common.Cell(key=f"{m}-{task}-s{seed}", row=m, column=task, method=m, train_tasks=(task,),
                      eval_tasks=(task,), demos=common.Demos(tasks=(task,)), seed=seed)
          for task in common.tasks_or_smoke(scale, TASKS) for m in METHODS for seed in seeds]


EXPERIMENT = common.Experiment(
    name="e3_instructions", title="With vs without instructions on 10 tasks (paper Table 1)", cells=cells,
    table=lambda results: common.cell_table(results, average=True),
    paper={row: dict(zip((*TASKS, "Avg."), values)) for row, values in PAPER_ROWS.items()})

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
