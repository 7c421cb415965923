"""push_buttons: press 1-3 coloured buttons in the order the instruction gives (RLBench `push_buttons`).

Three static buttons with distinct COLORS18 bases, resampled at least 14 cm apart (RLBench: 10 cm;
wider so the closed fingers never graze a neighbour). The paper's 200 variations (RLBench caps at
50) are 200 distinct colour sequences: the 18 single colours, then 91 ordered pairs and 91 ordered
triples drawn once with a fixed seed. Buttons not in the sequence get other random colours.
Success is ordered: each listed button must be pressed after the ones before it. Stricter than
RLBench: pressing any button out of turn (unlisted or early) fails the episode, so the order in the
instruction matters.
"""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import TABLE_Z, SceneObjects
from mjx_instruct.tasks import colors, fixtures, placement
from mjx_instruct.tasks.base import Task, action, gripper_wordings, pad_plan
from mjx_instruct.tasks.registry import register

SPAWN_LOW, SPAWN_HIGH = (0.0, -0.27), (0.38, 0.27)
NUM_BUTTONS = 3
VARIATIONS = 200


def _sequences() -> tuple[np.ndarray, np.ndarray]:
  """(200, 3) colour indices into COLORS18 (-1 past the end) and (200,) sequence lengths."""
  rng = np.random.default_rng(0)
  colours = range(len(colors.COLOR18_NAMES))
  pairs = list(itertools.permutations(colours, 2))
  triples = list(itertools.permutations(colours, 3))
  pairs = [pairs[i] for i in rng.permutation(len(pairs))[:91]]
  triples = [triples[i] for i in rng.permutation(len(triples))[:91]]
  seqs = [(c,) for c in colours] + [s for pair in zip(pairs, triples) for s in pair]
  assert len(seqs) == VARIATIONS and len(set(seqs)) == VARIATIONS
  table = np.full((VARIATIONS, NUM_BUTTONS), -1, np.int32)
  for v, seq in enumerate(seqs):
    table[v, :len(seq)] = seq
  return table, np.array([len(seq) for seq in seqs], np.int32)


SEQUENCES, SEQUENCE_LENGTHS = _sequences()


@struct.dataclass
class ButtonsState:
  positions: jax.Array  # (3, 3) button bases; button k is the k-th to press (if k < n)
  num_presses: jax.Array  # () int32, 1..3
  progress: jax.Array   # () int32, buttons pressed in order so far
  wrong: jax.Array      # () bool, a button was pressed out of turn


@register
class PushButtons(Task):
  name = "push_buttons"
  variation_count = VARIATIONS
  max_steps = 8

  def objects(self):
    return SceneObjects(worldbody="".join(fixtures.button_xml(f"button{k}") for k in range(NUM_BUTTONS)))

  def setup(self, scene):
    super().setup(scene)
    self._plates = jnp.array([scene.joint_qpos(f"button{k}_plate") for k in range(NUM_BUTTONS)])
    self._plate_geoms = jnp.array([scene.geom_id(f"button{k}_plate") for k in range(NUM_BUTTONS)])

  def colour_names(self, variation: int) -> list[str]:
    v = self.check_variation(variation)
    return [colors.COLOR18_NAMES[i] for i in SEQUENCES[v, :SEQUENCE_LENGTHS[v]]]

  def instructions(self, variation):
    names = self.colour_names(variation)
    push = "push the {} button".format(names[0]) + "".join(f", then push the {c} button" for c in names[1:])
    press = "press the {} button".format(names[0]) + "".join(f", then press the {c} button" for c in names[1:])
    base = f"push down the button with the {names[0]} base" + "".join(f", then the {c} one" for c in names[1:])
    return push, press, base

  def tuned_instructions(self, variation, style):
    """The paper's Table 4 templates, in two wordings (the gripper / the robot's gripper)."""
    names = self.colour_names(variation)
    if style == "tuned_short":
      def text(gripper):
        out = f"move {gripper} close to the {names[0]} button, then push the {names[0]} button"
        for k, c in enumerate(names[1:], start=1):
          lead = "finally" if k == len(names) - 1 else "after that"
          out += f", {lead}, move {gripper} close to the {c} button to push the {c} button"
        return out
    else:
      def text(gripper):
        out = f"move {gripper} closer to {names[0]} button, then push {names[0]} button down"
        for prev, c in zip(names, names[1:]):
          out += (f", after pushing {prev} button, pull {gripper} up and move {gripper} closer to {c} button, "
                  f"then push {c} button down")
        return out
    return gripper_wordings(text, style)

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw, rng_col = jax.random.split(rng, 3)
    xy = placement.sample_separated(rng_xy, NUM_BUTTONS, SPAWN_LOW, SPAWN_HIGH, 0.14)
    pos = jnp.concatenate([xy, jnp.full((NUM_BUTTONS, 1), TABLE_Z)], axis=1)
    yaw = jax.random.uniform(rng_yaw, (NUM_BUTTONS,), minval=-jnp.pi, maxval=jnp.pi)
    bodies = jnp.array([self.scene.body_id(f"button{k}") for k in range(NUM_BUTTONS)])
    sequence, count = jnp.asarray(SEQUENCES)[variation], jnp.asarray(SEQUENCE_LENGTHS)[variation]
    # Buttons past the sequence take random colours not in it (and not each other's).
    scores = jax.random.uniform(rng_col, (len(colors.COLOR18_NAMES),))
    scores = jnp.where(jnp.any(jnp.arange(len(scores))[:, None] == sequence[None], axis=1), -1.0, scores)
    fillers = jnp.argsort(-scores)[:NUM_BUTTONS]
    triple = jnp.where(jnp.arange(NUM_BUTTONS) < count, sequence, fillers)
    bases = jnp.array([self.scene.geom_id(f"button{k}_base") for k in range(NUM_BUTTONS)])
    rgba = init.geom_rgba.at[bases, :3].set(jnp.asarray(colors.COLOR18_RGB)[triple])
    return init.replace(
        body_pos=init.body_pos.at[bodies].set(pos),
        body_quat=init.body_quat.at[bodies].set(jax.vmap(transforms.yaw_quat)(yaw)), geom_rgba=rgba,
        task=ButtonsState(positions=pos, num_presses=count.astype(jnp.int32),
                          progress=jnp.int32(0), wrong=jnp.bool_(False)))

  def evaluate(self, d, episode):
    s = episode.task
    pressed = fixtures.button_pressed(d, self._plates)           # (3,)
    index = jnp.arange(NUM_BUTTONS)
    due = (index == s.progress) & (s.progress < s.num_presses)
    done_before = index < s.progress
    wrong = s.wrong | jnp.any(pressed & ~due & ~done_before)
    progress = s.progress + jnp.any(pressed & due).astype(jnp.int32)
    lit = done_before | (pressed & due)
    rgba = episode.geom_rgba.at[self._plate_geoms].set(
        jnp.where(lit[:, None], fixtures.PRESSED_RGBA, episode.geom_rgba[self._plate_geoms]))
    task = s.replace(progress=progress, wrong=wrong)
    return (progress >= s.num_presses) & ~wrong, episode.replace(task=task, geom_rgba=rgba)

  def expert(self, episode):
    s = episode.task
    steps = []
    for k in range(NUM_BUTTONS):
      # Buttons past the last requested one repeat the final press, so the plan keeps a fixed shape.
      base = s.positions[jnp.minimum(k, s.num_presses - 1)]
      steps += [action(base + jnp.array([0, 0, 0.083]), 0.0),
                action(base + jnp.array([0, 0, fixtures.press_height()]), 0.0)]
    return pad_plan(steps, self.max_steps)
