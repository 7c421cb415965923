"""Image-caption pairs rendered by the simulator, for pretraining the encoder ourselves.

No pretrained M3AE/CLIP weights can be downloaded here, so the encoder learns vision-language
alignment from scenes like the tasks': the Panda arm over the table with up to MAX_OBJECTS
primitive objects (cube, ball, bar) in the task colour table, at random places and yaws, the arm in
a random posture near its start pose, the gripper open or closed. A caption describes what is in
the image with templated sentences: the objects and their colours, how many there are, spatial
relations (left/right as the robot sees it: +y is the robot's left; "closer to the robot" along
x), and what the gripper is above and whether it is open.

Layouts are sampled and rendered in JAX (vmap over scenes); captions are written on the host from
the layout arrays. Every scene also carries probe labels (colour, shape and left/centre/right bin
of object 0), so a linear probe on frozen features can test what the encoder learned.

`instruction_corpus()` is the text-only corpus: every paraphrase of every implemented task's
variations, for M3AE's unpaired-text term.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjx_instruct.sim import robot
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.render import Renderer
from mjx_instruct.sim.scene import DEFAULT_CAMERAS, TABLE_Z, SceneObjects, build_scene
from mjx_instruct.tasks import colors, placement, registry

SHAPES = ("cube", "ball", "bar")
SHAPE_WORDS = {"cube": ("cube", "block", "box"), "ball": ("ball", "sphere"), "bar": ("bar", "rod", "stick")}
_SHAPE_GEOMS = {  # geom type, size, height of the centre above the table
    "cube": ("box", "0.025 0.025 0.025", 0.025),
    "ball": ("sphere", "0.027", 0.027),
    "bar": ("capsule", "0.016 0.04", 0.016),  # lying along the body's x axis (zaxis below)
}
MAX_OBJECTS = 3
SPAWN_LOW, SPAWN_HIGH = (0.0, -0.27), (0.38, 0.27)
POSITION_BINS = ("right", "centre", "left")  # y thirds of the spawn area, robot's view
_HIDDEN_Z = -1.0  # below the floor: out of every camera's view and shadow
RENDER_CHUNK = 64  # scenes per compiled render call
_NUMBERS = ("no", "one", "two", "three", "four")


@dataclasses.dataclass(frozen=True)
class CaptionSceneConfig:
  image_size: int = 64
  cameras: tuple[str, ...] = DEFAULT_CAMERAS
  arm_jitter_rad: float = 0.35  # uniform joint noise around the start pose
  shadows: bool = True


def _object_xml() -> str:
  bodies = []
  for slot in range(MAX_OBJECTS):
    for shape in SHAPES:
      kind, size, _ = _SHAPE_GEOMS[shape]
      axis = ' zaxis="1 0 0"' if shape == "bar" else ""
      bodies.append(f'<body name="obj{slot}_{shape}" pos="0 0 {_HIDDEN_Z}">'
                    f'<geom name="obj{slot}_{shape}" type="{kind}" size="{size}"{axis} {collision_attrs("visual")}/>'
                    f'</body>')
  return "".join(bodies)


@jax.tree_util.register_dataclass
@dataclasses.dataclass
class CaptionLayout:
  """One scene (leading batch axis under vmap)."""
  count: jax.Array     # () int32 objects shown, 1..MAX_OBJECTS; slots >= count are hidden
  shape: jax.Array     # (MAX_OBJECTS,) int32 index into SHAPES
  colour: jax.Array    # (MAX_OBJECTS,) int32 index into colors.COLORS, distinct
  position: jax.Array  # (MAX_OBJECTS, 3) object centres, world frame
  yaw: jax.Array       # (MAX_OBJECTS,)
  qpos: jax.Array      # (nq,) arm posture and finger opening
  gripper_open: jax.Array  # () bool
  tcp: jax.Array       # (3,) gripper centre after kinematics


class CaptionScene:
  """Samples, renders and captions random scenes. `render_batch(rng, n)` is the whole pipeline."""

  def __init__(self, config: CaptionSceneConfig = CaptionSceneConfig()):
    self.config = config
    self.scene = build_scene(SceneObjects(worldbody=_object_xml()))
    self.renderer = Renderer.create(self.scene.mj_model, config.cameras, config.image_size, config.image_size,
                                    shadows=config.shadows)
    self._bodies = np.array([[self.scene.body_id(f"obj{s}_{shape}") for shape in SHAPES]
                             for s in range(MAX_OBJECTS)])
    self._geoms = np.array([[self.scene.geom_id(f"obj{s}_{shape}") for shape in SHAPES]
                            for s in range(MAX_OBJECTS)])
    self._render_fn = jax.jit(jax.vmap(self._sample_and_render, in_axes=(0, None)))

  def _sample_and_render(self, rng: jax.Array, max_count: jax.Array) -> tuple[CaptionLayout, jax.Array]:
    """-> (layout, rgb uint8 [ncam, H, W, 3])."""
    keys = jax.random.split(rng, 7)
    count = jax.random.randint(keys[0], (), 1, max_count + 1)
    shape = jax.random.randint(keys[1], (MAX_OBJECTS,), 0, len(SHAPES))
    colour = jax.random.permutation(keys[2], len(colors.COLOR_NAMES))[:MAX_OBJECTS]
    xy = placement.sample_separated(keys[3], MAX_OBJECTS, SPAWN_LOW, SPAWN_HIGH, 0.1)
    yaw = jax.random.uniform(keys[4], (MAX_OBJECTS,), minval=-jnp.pi, maxval=jnp.pi)
    heights = jnp.asarray([_SHAPE_GEOMS[s][2] for s in SHAPES])[shape]
    position = jnp.concatenate([xy, (TABLE_Z + heights)[:, None]], axis=1)

    m, ids = self.scene.mj_model, self.scene.ids
    qpos = jnp.asarray(self.scene.home_qpos, jnp.float32)
    jitter = self.config.arm_jitter_rad
    arm = jnp.asarray(robot.HOME_QPOS) + jax.random.uniform(keys[5], (7,), minval=-jitter, maxval=jitter)
    gripper_open = jax.random.bernoulli(keys[6])
    fingers = jnp.where(gripper_open, robot.FINGER_MAX, 0.0) * jnp.ones(2)
    qpos = qpos.at[ids.arm_qpos].set(arm).at[ids.finger_qpos].set(fingers)

    shown = (jnp.arange(MAX_OBJECTS)[:, None] < count) & (jnp.arange(len(SHAPES))[None] == shape[:, None])
    half = yaw / 2
    quat = jnp.stack([jnp.cos(half), jnp.zeros_like(half), jnp.zeros_like(half), jnp.sin(half)], axis=-1)
    body_pos = jnp.asarray(m.body_pos, jnp.float32).at[self._bodies].set(
        jnp.where(shown[..., None], position[:, None], jnp.array([0.0, 0.0, _HIDDEN_Z])))
    body_quat = jnp.asarray(m.body_quat, jnp.float32).at[self._bodies].set(
        jnp.broadcast_to(quat[:, None], (MAX_OBJECTS, len(SHAPES), 4)))
    rgb = jnp.asarray(colors.COLOR_RGB)[colour]
    geom_rgba = jnp.asarray(m.geom_rgba, jnp.float32).at[self._geoms, :3].set(
        jnp.broadcast_to(rgb[:, None], (MAX_OBJECTS, len(SHAPES), 3)))
    geom_rgba = geom_rgba.at[self._geoms, 3].set(shown.astype(jnp.float32))

    mx = self.scene.mjx_model.replace(body_pos=body_pos, body_quat=body_quat)
    d = mjx.camlight(mx, mjx.kinematics(mx, mjx.make_data(mx).replace(qpos=qpos)))
    image, _ = self.renderer.render(d, geom_rgba)
    layout = CaptionLayout(count=count, shape=shape, colour=colour.astype(jnp.int32), position=position, yaw=yaw,
                           qpos=qpos, gripper_open=gripper_open, tcp=d.site_xpos[ids.tcp_site])
    return layout, image

  def render_batch(self, rng: jax.Array, num_scenes: int, max_count: int = MAX_OBJECTS
                   ) -> tuple[CaptionLayout, np.ndarray]:
    """num_scenes random scenes with 1..max_count objects -> (layouts with a leading axis,
    rgb uint8 [N, ncam, H, W, 3])."""
    if not 1 <= max_count <= MAX_OBJECTS:
      raise ValueError(f"max_count must be in 1..{MAX_OBJECTS}, got {max_count}")
    # Fixed-size chunks (the last one padded with repeats): pretraining's scenes, its probe and its grounding
    # check ask for different counts, and each count would otherwise compile the renderer again.
    keys = jax.random.split(rng, num_scenes)
    chunks = [jax.device_get(self._render_fn(keys[np.minimum(np.arange(start, start + RENDER_CHUNK), num_scenes - 1)],
                                             np.int32(max_count)))
              for start in range(0, num_scenes, RENDER_CHUNK)]
    return jax.tree.map(lambda *parts: np.concatenate(parts)[:num_scenes], *chunks)


def _name(layout: CaptionLayout, i: int, rng: np.random.Generator) -> str:
  shape = SHAPES[int(layout.shape[i])]
  return f"{colors.COLOR_NAMES[int(layout.colour[i])]} {rng.choice(SHAPE_WORDS[shape])}"


def _article(phrase: str) -> str:
  return "an" if phrase[0] in "aeiou" else "a"


def _join(items: list[str]) -> str:
  return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def caption(layout: CaptionLayout, index: int, rng: np.random.Generator) -> str:
  """A caption for scene `index` of a host-side batch of layouts; `rng` picks the templates."""
  one = jax.tree.map(lambda x: np.asarray(x)[index], layout)
  count = int(one.count)
  names = [_name(one, i, rng) for i in range(count)]
  sentences = []
  listing = _join([f"{_article(n)} {n}" for n in names])
  sentences.append(rng.choice([f"{listing} on the table", f"there is {listing} on the table",
                               f"the robot and {listing}", f"{listing} in front of the robot"]))
  if rng.random() < 0.5:
    sentences.append(rng.choice([f"there {'is' if count == 1 else 'are'} {_NUMBERS[count]} "
                                 f"object{'s' if count > 1 else ''}",
                                 f"{_NUMBERS[count]} object{'s' if count > 1 else ''} on the table"]))
  if count >= 2:
    i, j = rng.choice(count, 2, replace=False)
    dy = one.position[i, 1] - one.position[j, 1]
    dx = one.position[i, 0] - one.position[j, 0]
    if abs(dy) >= abs(dx):
      relation = "to the left of" if dy > 0 else "to the right of"
    else:
      relation = "farther from the robot than" if dx > 0 else "closer to the robot than"
    sentences.append(f"the {names[i]} is {relation} the {names[j]}")
  gaps = np.linalg.norm(one.position[:count, :2] - one.tcp[None, :2], axis=1)
  nearest = int(np.argmin(gaps))
  if gaps[nearest] < 0.08:
    sentences.append(rng.choice([f"the gripper is above the {names[nearest]}",
                                 f"the gripper is over the {names[nearest]}"]))
  if rng.random() < 0.5:
    sentences.append(f"the gripper is {'open' if one.gripper_open else 'closed'}")
  order = rng.permutation(len(sentences) - 1) + 1  # the listing stays first
  return "; ".join([sentences[0]] + [sentences[k] for k in order])


@functools.lru_cache(maxsize=4)
def caption_scene(config: CaptionSceneConfig = CaptionSceneConfig()) -> CaptionScene:
  """One scene per config and process, so its jitted renderer is traced and compiled once (pretraining,
  a resumed run and the probe all render through it)."""
  return CaptionScene(config)


def probe_labels(layout: CaptionLayout) -> dict[str, np.ndarray]:
  """Per scene: colour (20 classes), shape (3) and left/centre/right bin (3) of object 0 (render
  single-object scenes for probing, so that "object 0" is the only one in view)."""
  y = np.asarray(layout.position)[:, 0, 1]
  edges = np.linspace(SPAWN_LOW[1], SPAWN_HIGH[1], len(POSITION_BINS) + 1)[1:-1]
  return {"colour": np.asarray(layout.colour)[:, 0], "shape": np.asarray(layout.shape)[:, 0],
          "position": np.digitize(y, edges)}


PROBE_CLASSES = {"colour": len(colors.COLOR_NAMES), "shape": len(SHAPES), "position": len(POSITION_BINS)}


def instruction_corpus() -> list[str]:
  """Every paraphrase of every variation of every implemented task (sorted, unique)."""
  texts = set()
  for name in registry.available_tasks():
    task = registry.make_task(name)
    for v in range(task.variation_count):
      texts.update(task.instructions(v))
  return sorted(texts)
