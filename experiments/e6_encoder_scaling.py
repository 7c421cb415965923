"""Experiment 6 (the paper's Figure 5b): multi-task success on the 14 ablation tasks as the encoder grows
(B/32, B/16, L/16, H/16 at paper scale; the scale's `encoder_sizes` otherwise), the policy fixed.
InstructRL and CLIP-RL start from encoders pretrained at each size; "From scratch" trains each size with
the policy.

    python -m experiments.e6_encoder_scaling --scale gpu --budget-minutes 10   # re-run until it exits 0
"""

import sys

from experiments import common
from mjx_instruct.tasks import registry

METHODS = ("InstructRL", "CLIP-RL", "From scratch")


def cells(scale, seeds):
  tasks = common.tasks_or_smoke(scale, registry.ABLATION_TASKS)
  return [common.Cell(key=f"{m}-{size}-s{seed}", row=m, column=size, method=m,
                      train_tasks=tasks, eval_tasks=tasks, demos=common.Demos(tasks=tasks), encoder_model=size,
                      seed=seed)
          for size in scale.encoder_sizes for m in METHODS for seed in seeds]


EXPERIMENT = common.Experiment(
    name="e6_encoder_scaling", title="Multi-task success on the 14 ablation tasks vs encoder size (paper Fig. 5b)",
    cells=cells, figure="lines",
    paper_note="The paper plots this without printing numbers.")

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
