"""lamp_off: press the lamp's push button to switch the light off (RLBench `lamp_off`).

The scene, placement, expert and success test of `lamp_on`; the bulb starts white and turns
black once the button is pressed. Variations: 1. Success: the plate moved down more than 3 mm.
"""

from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import lamp_on


@register
class LampOff(lamp_on.LampOn):
  name = "lamp_off"
  light_before, light_after = lamp_on.LIGHT_ON, lamp_on.LIGHT_OFF

  def instructions(self, variation):
    self.check_variation(variation)
    return ("turn off the light", "press the button to turn off the lamp", "press the light switch",
            "turn the lamp off", "close the gripper and press on the button until the light turns off")
