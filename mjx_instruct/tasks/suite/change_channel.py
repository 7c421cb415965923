"""change_channel: point the remote at the television and press "+" or "-" (RLBench `change_channel`).

The scene of `tv_on` (a visual TV beyond the workspace, a free remote with power, "+" and "-"
spring buttons lying beside the line to the TV). Two variations: 0 turns the channel down (the
"-" button), 1 turns it up ("+"). Success: that button is pressed more than 3 mm and the remote
points at the TV (both end markers in their strips on the line to it, on the table).

The expert carries the remote to the pointing pose, sets it down and presses the button.
Differences from RLBench: RLBench's labels are swapped (its variation 0 says "minus"/"down" but
checks the "+" button, variation 1 the reverse); here the instruction and the checked button
agree, and the buttons are drawn with their signs.
"""

import jax.numpy as jnp

from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import tv_on

# Per variation: (direction, button word, index into tv_on.BUTTONS).
_CHANNEL = (("down", "minus", tv_on.BUTTONS.index("minus")), ("up", "plus", tv_on.BUTTONS.index("plus")))


@register
class ChangeChannel(tv_on.RemoteTask):
  name = "change_channel"
  variation_count = 2

  def button_of(self, variation):
    return jnp.asarray([b for _, _, b in _CHANNEL], jnp.int32)[variation]

  def instructions(self, variation):
    direction, button, _ = _CHANNEL[self.check_variation(variation)]
    return (f"turn the channel {direction}", f"change the television channel {direction}",
            f"point the remote at the tv and press the {button} button to turn the channel {direction}",
            f"using the tv remote, ensure it is facing the television and press the {button} button to increment the "
            f"channel {direction} by one",
            f"find the {button} button on the remote, rotate the remote such that it is pointed at the tv, then press "
            f"the button to change the channel {direction}")
