"""Experiment 7 (the paper's Figure 6 and Tables 5-6): InstructRL ablations, multi-task on the 14 ablation
tasks: fusion (joint vs Concat vs FiLM), history length 1/2/4/8, and which encoder layers form the feature.

The paper's layer ablation uses a 24-block encoder (first/last eight = a third); with a D-block encoder we
take the first/last D // 3 blocks. Joint fusion, history 4 and all layers are one configuration (the
default): the runner trains it once and reports it in all three rows.

    python -m experiments.e7_ablations --scale gpu --budget-minutes 10   # re-run until it exits 0
"""

import sys

from experiments import common
from mjx_instruct.tasks import registry

PAPER = {"history 1": 55.1, "history 2": 56.2, "history 4": 58.1, "history 8": 60.3,
         "layers: last": 47.1, "layers: second to last": 46.3, "layers: last third": 48.4,
         "layers: first third": 45.1, "layers: all": 51.4}


def settings(scale):
  """(row, method, overrides) of every ablation."""
  depth = scale.encoder_depth or 12
  third = max(1, depth // 3)
  last_third = "last" if third == 1 else f"last:{third}"  # spelt as "last" so that the runner sees the twin
  out = [("fusion: joint (default)", "InstructRL", ()), ("fusion: Concat", "Concat", ()), ("fusion: FiLM", "FiLM", ())]
  out += [(f"history {h}", "InstructRL", (f"policy.context={h}",)) for h in (1, 2, 4, 8)]
  out += [(f"layers: {name}", "InstructRL", (f"encoder.features.selection={sel}",))
          for name, sel in (("last", "last"), ("second to last", "second_to_last"), ("last third", last_third),
                            ("first third", f"first:{third}"), ("all", "all"))]
  return out


def cells(scale, seeds):
  tasks = common.tasks_or_smoke(scale, registry.ABLATION_TASKS)
  return [common.Cell(key=f"{row}-s{seed}",
                      row=row, column=f"{len(tasks)}-task avg", method=method, train_tasks=tasks, eval_tasks=tasks,
                      demos=common.Demos(tasks=tasks), overrides=overrides, seed=seed)
          for row, method, overrides in settings(scale) for seed in seeds]


EXPERIMENT = common.Experiment(
    name="e7_ablations", title="Ablations on the 14 tasks: fusion, history length, feature layers (paper Fig. 6)",
    cells=cells, paper={row: {f"{len(registry.ABLATION_TASKS)}-task avg": v} for row, v in PAPER.items()},
    paper_note="The paper's fusion bars carry no numbers; its history and layer tables do. Rows \"fusion: joint "
               "(default)\", \"history 4\" and \"layers: all\" are one run (the default configuration).")

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
