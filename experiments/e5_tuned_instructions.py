"""Experiment 5 (the paper's Table 2): default vs tuned short vs tuned long instructions, BERT-RL / CLIP-RL /
InstructRL, one policy per (method, task, instruction style).

The paper's second task is light_bulb_in, whose tuned templates it does not print; we use stack_blocks,
whose templates it does (its Table 3). Like the paper, CLIP-RL gets no long-instruction row (CLIP's text
tower takes 77 tokens). A task's instructions are tokenised to the scale's text length where all of its
styles fit, else to 128 tokens (push_buttons' long ones need 87; the paper: 77 short, 256 long).

Ours, not the paper's: a control column, InstructRL on the default style's first paraphrase alone. A tuned
style's two wordings barely differ, the default's paraphrases do; the control tells whether tuned
instructions help through their step-by-step detail or through naming each variation in one fixed way
(see experiments/instruction_probe.py).

    python -m experiments.e5_tuned_instructions --scale gpu --budget-minutes 10   # re-run until it exits 0
"""

import sys

from experiments import common
from mjx_instruct.data.tokenizer import Tokenizer
from mjx_instruct.tasks import registry

TASKS = ("push_buttons", "stack_blocks")
STYLES = {"default": "Default", "tuned_short": "Tuned Short", "tuned_long": "Tuned Long"}
METHODS = ("BERT-RL", "CLIP-RL", "InstructRL")
CONTROL = ("default_first", "Default, 1st paraphrase only", "InstructRL")  # (style, column label, method)
TEXT_LENGTH = 128
PAPER = {"BERT-RL": (41.3, 43.1, 46.1), "CLIP-RL": (45.4, 51.2, None), "InstructRL": (52.6, 53.2, 63.7)}


def cells(scale, seeds):
  out = []
  for task in scale.smoke_tasks[:1] or scale.only_tasks or TASKS:
    # Where the scale's length fits, the cells share the other experiments' encoders and compiled programs.
    text_length = None if _fits(task, scale.text_length) else TEXT_LENGTH
    runs = [(style, label, m) for style, label in STYLES.items() for m in METHODS
            if not (m == "CLIP-RL" and style == "tuned_long")] + [CONTROL]
    out += [common.Cell(key=f"{m}-{task}-{style}-s{seed}", row=m, column=f"{task} {label}",
                        method=m, train_tasks=(task,), eval_tasks=(task,), seed=seed,
                        demos=common.Demos(tasks=(task,), instructions=style, text_length=text_length))
            for style, label, m in runs for seed in seeds]
  return out


def _fits(task, length):
  env_task = registry.make_task(task)
  texts = [t for style in STYLES for v in range(env_task.variation_count)
           for t in env_task.instructions_in_style(v, style)]
  return Tokenizer(length=length).token_counts(texts).max() <= length


EXPERIMENT = common.Experiment(
    name="e5_tuned_instructions", title="Default vs tuned instructions (paper Table 2)", cells=cells,
    paper={m: {f"push_buttons {label}": v for label, v in zip(STYLES.values(), values) if v is not None}
           for m, values in PAPER.items()},
    paper_note="Paper numbers: its push_buttons columns (its light_bulb_in columns have no counterpart here).")

if __name__ == "__main__":
  sys.exit(common.main(EXPERIMENT))
