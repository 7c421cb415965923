"""Task registry and the paper's nine task groups (InstructRL, appendix table of task groups)."""

import importlib
import pkgutil

from mjx_instruct.tasks.base import Task

GROUPS: dict[str, tuple[str, ...]] = {
    "Planning": ("basketball_in_hoop", "put_rubbish_in_bin", "meat_off_grill", "meat_on_grill",
                 "change_channel", "tv_on", "tower3", "push_buttons", "stack_wine"),
    "Tools": ("slide_block_to_target", "reach_and_drag", "take_frame_off_hanger", "water_plants",
              "hang_frame_on_hanger", "scoop_with_spatula", "place_hanger_on_rack", "move_hanger",
              "sweep_to_dustpan", "take_plate_off_colored_dish_rack", "screw_nail"),
    "Long term": ("wipe_desk", "stack_blocks", "take_shoes_out_of_box", "slide_cabinet_open_and_place_cups"),
    "Rotation-invariant": ("reach_target", "push_button", "lamp_on", "lamp_off", "push_buttons",
                           "pick_and_lift", "take_lid_off_saucepan"),
    "Motion planner": ("toilet_seat_down", "close_laptop_lid", "open_box", "open_drawer", "close_drawer",
                       "close_box", "phone_on_base", "toilet_seat_up", "put_books_on_bookshelf"),
    "Multimodal": ("pick_up_cup", "turn_tap", "lift_numbered_block", "beat_the_buzz", "stack_cups"),
    "Precision": ("take_usb_out_of_computer", "play_jenga", "insert_onto_square_peg",
                  "take_umbrella_out_of_umbrella_stand", "insert_usb_in_computer", "straighten_rope",
                  "pick_and_lift_small", "put_knife_on_chopping_board", "place_shape_in_shape_sorter",
                  "take_toilet_roll_off_stand", "put_umbrella_in_umbrella_stand", "setup_checkers"),
    "Screw": ("turn_oven_on", "change_clock", "open_window", "open_wine_bottle"),
    "Visual-Occlusion": ("close_microwave", "close_fridge", "close_grill", "open_grill", "unplug_charger",
                         "press_switch", "take_money_out_safe", "open_microwave", "put_money_in_safe",
                         "open_door", "close_door", "open_fridge", "open_oven", "plug_charger_in_power_supply"),
}
# push_buttons sits in two groups in the paper's table, so 75 entries name 74 tasks.
PAPER_TASKS = tuple(dict.fromkeys(t for group in GROUPS.values() for t in group))
# The 14 multi-variation tasks of the paper's ablations (encoder scaling, fusion, history, feature selection);
# five of them are not among the 74.
ABLATION_TASKS = ("stack_wine", "open_drawer", "meat_off_grill", "put_item_in_drawer", "turn_tap",
                  "put_groceries_in_cupboard", "place_shape_in_shape_sorter", "light_bulb_in", "close_jar",
                  "stack_blocks", "put_money_in_safe", "insert_onto_square_peg", "stack_cups", "place_cups")

_REGISTRY: dict[str, type[Task]] = {}


def register(cls: type[Task]) -> type[Task]:
  if cls.name in _REGISTRY:
    raise ValueError(f"task {cls.name!r} registered twice")
  _REGISTRY[cls.name] = cls
  return cls


def _load_builtin_tasks() -> None:
  """Imports every module of `mjx_instruct.tasks.suite`, which runs their @register decorators."""
  from mjx_instruct.tasks import suite
  for module in pkgutil.iter_modules(suite.__path__):
    importlib.import_module(f"{suite.__name__}.{module.name}")


def available_tasks() -> tuple[str, ...]:
  _load_builtin_tasks()
  return tuple(sorted(_REGISTRY))


def make_task(name: str) -> Task:
  _load_builtin_tasks()
  if name not in _REGISTRY:
    raise ValueError(f"unknown task {name!r}; available: {', '.join(sorted(_REGISTRY))}")
  return _REGISTRY[name]()


def tasks_with_tuned_instructions() -> tuple[str, ...]:
  """Tasks with "tuned_short" / "tuned_long" instructions: the paper's push_buttons and stack_blocks, and ours."""
  return tuple(name for name in available_tasks() if _REGISTRY[name].tuned_instructions is not Task.tuned_instructions)


def groups_of(name: str) -> tuple[str, ...]:
  return tuple(g for g, tasks in GROUPS.items() if name in tasks)

