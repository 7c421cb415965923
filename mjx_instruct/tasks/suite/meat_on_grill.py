"""meat_on_grill: put the chicken or the steak on the grill (RLBench `meat_on_grill`; its scene model is
not public, so this follows the task definition).

The grill and meats of `meat_off_grill`; both meats start on the side area beside the grill (on the
side nearer the workspace centre line), one behind the other 12 cm apart, jittered, in random order. Variations: 2
(chicken, steak). The expert grasps the meat top-down, lifts it over the grill and lets go 1 cm
above the grate's centre. Success: the chosen meat's centre is over the grate (inside its
footprint, less than 4 cm above it), and nothing is grasped. (The paper's table misprints the
template as "take the ... on the grill"; RLBench's strings are used.)
"""

import jax
import jax.numpy as jnp

from mjx_instruct.sim import transforms
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import meat_off_grill as grill_lib


@register
class MeatOnGrill(grill_lib.GrillTask):
  name = "meat_on_grill"

  def instructions(self, variation):
    m = grill_lib.MEATS[self.check_variation(variation)]
    return f"put the {m} on the grill", f"pick up the {m} and place it on the grill", f"grill the {m}"

  def sample(self, rng, variation, init):
    rng_grill, rng_order, rng_jit, rng_yaw = jax.random.split(rng, 4)
    episode, grill, quat, area, side = grill_lib.place_grill(self.scene, rng_grill, init)
    order = jnp.where(jax.random.bernoulli(rng_order), 1.0, -1.0)
    jitter = jax.random.uniform(rng_jit, (2, 2), minval=-0.015, maxval=0.015)
    # On the side area, one behind the other along the grill's x and lying along it, so the fingers
    # closing across one meat stay clear of the other.
    local = jnp.array([[0.06, 0.0], [-0.06, 0.0]]) * jnp.array([order, 1.0]) + jitter
    local = local + jnp.array([0.0, side * grill_lib.SIDE_OFFSET])
    heights = jnp.asarray([grill_lib.MEAT_REST[m] for m in grill_lib.MEATS])
    centres = jax.vmap(lambda xy, h: grill + transforms.quat_rotate(quat, jnp.append(xy, h)))(local, heights)
    yaws = grill_lib.yaw_of(quat) + jax.random.uniform(rng_yaw, (2,), minval=-0.2, maxval=0.2)
    episode = self.place_meats(episode, centres, yaws)
    spot = grill + transforms.quat_rotate(quat, jnp.array([0.0, 0.0, grill_lib.GRATE_TOP]))
    return episode.replace(task=grill_lib.GrillState(grill=grill, grill_quat=quat, meat=centres, meat_yaw=yaws,
                                                     area=area, grate_spot=spot))

  def evaluate(self, d, episode):
    s = episode.task
    local = transforms.quat_rotate(transforms.quat_conj(s.grill_quat),
                                   self.meat_centre(d, episode.variation) - s.grate_spot)
    inside = jnp.all(jnp.abs(local[:2]) <= jnp.asarray(grill_lib.GRILL_HALF) - 0.01) & (local[2] > 0) & (local[2] < 0.04)
    return inside & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    return self.move_plan(episode, episode.variation, episode.task.grate_spot)
