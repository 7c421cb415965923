"""Instruction styles: the paper's tuned templates (step by step, complete) and the default style's first
paraphrase alone, selectable per env and per dataset."""

import pytest

from mjx_instruct import cli
from mjx_instruct.data import demos
from mjx_instruct.tasks import env as env_lib
from mjx_instruct.tasks import registry
from mjx_instruct.tasks.base import INSTRUCTION_STYLES


@pytest.mark.parametrize("name", registry.tasks_with_tuned_instructions())
def test_tuned_instructions_are_longer_and_name_every_step(name):
  task = registry.make_task(name)
  for v in range(task.variation_count):
    default = task.instructions_in_style(v, "default")
    short, long = (task.instructions_in_style(v, s) for s in ("tuned_short", "tuned_long"))
    assert len(short) >= 2 and len(set(short)) == len(short) and len(set(long)) == len(long)
    mean = lambda texts: sum(map(len, texts)) / len(texts)
    assert mean(short) > mean(default) and mean(long) > mean(short)
    assert all("{" not in t for t in short + long)


def test_push_buttons_tuned_text_follows_the_colour_order():
  task = registry.make_task("push_buttons")
  v = task.variation_count - 1
  names = task.colour_names(v)
  text = task.instructions_in_style(v, "tuned_long")[0]
  positions = [text.index(f"closer to {c} button") for c in names]
  assert positions == sorted(positions) and len(names) == 3


def test_env_and_dataset_config_select_the_style():
  env = env_lib.make("push_buttons", render=False, instructions="tuned_short")
  assert env.instruction(4, 1) == env.task.tuned_instructions(4, "tuned_short")[1]
  assert list(env.paraphrase_counts) == [2] * env.variation_count
  with pytest.raises(ValueError, match="no 'tuned_long' instructions; use instructions='default'"):
    env_lib.make("pick_and_lift", render=False, instructions="tuned_long")
  with pytest.raises(ValueError, match="unknown instruction style 'tuned'"):
    demos.DemoConfig(tasks=("push_buttons",), per_task=1, instructions="tuned")
  # Demos of a style draw its paraphrases: reach_target has three default ones, two tuned ones.
  tuned = demos.DemoConfig(tasks=("reach_target",), per_task=1, instructions="tuned_short")
  assert demos.task_metadata(tuned, "reach_target", 0)["paraphrase_counts"] == [2] * 20
  assert list(demos.make_env("reach_target", 32, False, "tuned_short").paraphrase_counts) == [2] * 20
  assert list(demos.make_env("reach_target", 32, False).paraphrase_counts) == [3] * 20
  first = demos.make_env("reach_target", 32, False, "default_first")
  assert list(first.paraphrase_counts) == [1] * 20 and first.instructions(5) == first.task.instructions(5)[:1]
  assert "instructions" not in demos.DemoConfig(tasks=("push_buttons",), per_task=1).to_json()
  assert demos.DemoConfig(tasks=("push_buttons",), per_task=1, instructions="tuned_long").to_json()[
      "instructions"] == "tuned_long"


def test_the_demos_command_offers_every_style():
  for style in INSTRUCTION_STYLES:  # argparse checks the choice before --help exits
    with pytest.raises(SystemExit) as exit_:
      cli.main(["demos", "--instructions", style, "--help"])
    assert exit_.value.code == 0, style
  with pytest.raises(SystemExit) as exit_:
    cli.main(["demos", "--instructions", "tuned", "--help"])
  assert exit_.value.code == 2
