"""Investigation (not in the paper): does one policy for several tasks do worse than single-task policies
only because it sees fewer windows of each task?

e7's multi-task policy on open_drawer + turn_tap scored 39% on open_drawer, where e3's and e8's single-task
policies scored 64%, after the same number of steps and batch. With N tasks in the mix, each task gets
1/N of the windows. This trains the multi-task policy again with N times the steps and, separately, with
N times the batch (each task then gets as many windows as a single-task run, in as many steps), beside the
single-task policies, also trained N times as long, and the multi-task default.

    python -m experiments.multitask_budget --scale cpu --budget-minutes 60   # re-run until it exits 0
"""

import sys

from experiments import common

TASKS = ("open_drawer", "turn_tap")


def cells(scale, seeds):
  tasks = common.tasks_or_smoke(scale, TASKS)
  n = len(tasks)
  multi = [("multi-task", ()), (f"multi-task, {n}x steps", (f"steps={n * scale.train_steps}",)),
           (f"multi-task, {n}x batch", (f"global_batch={n * scale.batch}",))]
  out = [common.Cell(key=f"{row}-s{seed}", row=row, column="all tasks", method="InstructRL", train_tasks=tasks,
                     eval_tasks=tasks, demos=common.Demos(tasks=tasks), overrides=overrides, seed=seed)
         for row, overrides in multi for seed in seeds]
  # Single-task cells train on the same demos file (every task's demos), on one task's windows; their
  # longer run tells whether the multi-task policy gains from the other tasks or only from more steps.
  single = [("single-task", "", ()), (f"single-task, {n}x steps", f"-{n}x", (f"steps={n * scale.train_steps}",))]
  out += [common.Cell(key=f"single-{task}{suffix}-s{seed}", row=row, column=task, method="InstructRL",
                      train_tasks=(task,), eval_tasks=(task,), demos=common.Demos(tasks=tasks), overrides=overrides,
                      seed=seed)
          for row, suffix, overrides in single for task in tasks for seed in seeds]
  return out


def table(results):
  """One column per task (and their average), whichever cells evaluated it."""
  tasks = dict.fromkeys(t for r in results for t in r["tasks"])
  return common.group_table(results, {t: (t,) for t in tasks})


EXPERIMENT = common.Experiment(
    name="multitask_budget", title="Multi-task vs single-task policies at equal windows per task (investigation)",
    cells=cells, table=table,
    paper_note="Not in the paper: it trains its multi-task policies for the same 100k steps as its single-task ones.")

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
