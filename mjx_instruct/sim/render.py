"""Batched camera rendering of MJX scenes: a pure-JAX ray caster, or MJX-Warp's renderer.

The JAX backend casts one ray per pixel and intersects it analytically with every drawn
primitive (plane, sphere, capsule, ellipsoid, cylinder, box), so it jit-compiles and
vmaps like the rest of MJX and runs on any JAX device without OpenGL. Shading is Lambert
with one directional light, ambient light, optional hard shadows, and a grey-white sky.

    renderer = Renderer.create(mj_model, ["front", "wrist"], height=128, width=128)
    rgb, depth = jax.jit(jax.vmap(renderer.render))(batched_data, batched_geom_rgba)
    # rgb: uint8 [B, ncam, H, W, 3]; depth: float32 [B, ncam, H, W] (metres along the camera axis)

Geoms are drawn when their group is 0, 1 or 2 (MuJoCo's default visible groups) and their
model alpha is not 0. Translucent alpha is drawn opaque. A per-env `geom_rgba` whose
alpha is 0 hides that geom in that env. As in MuJoCo, a geom with a material and the
default grey rgba (0.5, 0.5, 0.5, 1) takes the material's colour. Surfaces are seen from
outside only (back faces are culled, as in `mujoco.mj_ray` and MJX-Warp), so a camera that
sits inside a geom, such as a wrist camera inside the hand, sees through it.
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
_CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
_SUPPORTED_TYPES = (_PLANE, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX)

MIN_SIZE, MAX_SIZE = 16, 512
BACKENDS = ("jax", "warp")
# MuJoCo shows geom groups 0-2 by default; higher groups hold collision-only or debug geoms.
DRAWN_GROUPS = (0, 1, 2)
# MuJoCo's compiled default geom rgba: a geom with a material and this rgba shows the material's.
_DEFAULT_GEOM_RGBA = (0.5, 0.5, 0.5, 1.0)

# Travel direction of the light when the model has none: from above, behind-left of a
# camera looking along +y, slanted so vertical faces are not all equally dark.
DEFAULT_LIGHT_DIR = (0.3, 0.4, -1.0)
AMBIENT = 0.35
DIFFUSE = 0.65
# Share of the direct light that still reaches a shadowed point (MJX-Warp's default too),
# so shadows read as shadows without hiding the object's colour.
SHADOW_LIGHT_FRACTION = 0.3
SKY_HORIZON = (0.80, 0.81, 0.83)
SKY_ZENITH = (0.96, 0.96, 0.97)
# Hits closer than this are ignored (primary: metres along the camera axis; shadow: metres).
_NEAR = 1e-4
# Shadow rays start this far off the surface (metres) so a surface does not shadow itself.
_SHADOW_BIAS = 1e-3
_TINY = 1e-12


@dataclasses.dataclass(frozen=True)
class Renderer:
  """Static description of what to draw; a pytree with no leaves, so jit/vmap treat it as a constant.

  Every field is a Python scalar or tuple (hashable), extracted from the MjModel by `create`.
  """

  height: int
  width: int
  backend: str
  camera_ids: tuple[int, ...]
  camera_fovy: tuple[float, ...]  # vertical field of view, degrees
  geom_ids: tuple[int, ...]  # model indices of the drawn geoms
  geom_types: tuple[int, ...]  # mjtGeom of each drawn geom
  geom_sizes: tuple[tuple[float, float, float], ...]  # mjModel.geom_size of each drawn geom
  geom_matid: tuple[int, ...]  # [ngeom] model material of every geom (-1: none)
  model_rgba: tuple[tuple[float, float, float, float], ...]  # [ngeom] default colours
  material_rgba: tuple[tuple[float, float, float, float], ...]  # [nmat]
  light_dir: tuple[float, float, float]  # unit travel direction of the light, world frame
  shadows: bool
  far: float  # depth written where no geom is hit, and the farthest hit drawn (metres)
  warp_context_id: int  # key into _WARP_CONTEXTS for backend="warp", else -1

  @classmethod
  def create(
      cls,
      mj_model: mujoco.MjModel,
      cameras: Sequence[str],
      height: int = 128,
      width: int = 128,
      backend: str = "jax",
      *,
      shadows: bool = True,
      far: float = 10.0,
      light_dir: Sequence[float] | None = None,
      warp_nworld: int = 1,
  ) -> "Renderer":
    """Extracts what `render` needs from `mj_model`.

    Args:
      mj_model: the compiled model that the rendered `mjx.Data` belongs to.
      cameras: names of the cameras to render, in output order.
      height, width: image size in pixels, each in 16..512.
      backend: "jax" (ray caster below) or "warp" (MJX-Warp's renderer; needs warp-lang).
      shadows: cast a shadow ray per pixel (about doubles the JAX backend's cost).
      far: depth value for pixels that hit nothing; hits beyond it count as misses.
      light_dir: travel direction of the light in world coordinates; defaults to the
        model's first light at qpos0 if it has one, else DEFAULT_LIGHT_DIR. The JAX
        backend's lighting (this, AMBIENT, DIFFUSE) does not apply to "warp", which
        lights the scene with the model's lights and MuJoCo's headlight.
      warp_nworld: backend="warp" only: how many worlds each call renders, i.e. the
        size of the vmap around `render` (1 for an unbatched call). MJX-Warp fixes it.

    Raises:
      ValueError: bad size, backend or camera name, or a drawn geom the ray caster
        cannot draw (mesh, hfield, sdf).
      ImportError: backend="warp" without warp-lang.
    """
    for name, value in (("height", height), ("width", width)):
      if not isinstance(value, (int, np.integer)) or not MIN_SIZE <= value <= MAX_SIZE:
        raise ValueError(f"{name} must be an integer in {MIN_SIZE}..{MAX_SIZE}, got {value!r}")
    if backend not in BACKENDS:
      raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if not far > 0:
      raise ValueError(f"far must be positive, got {far!r}")
    camera_ids = _camera_ids(mj_model, cameras)
    for cam in camera_ids:
      name = cameras[camera_ids.index(cam)]
      if mj_model.cam_projection[cam] != mujoco.mjtProjection.mjPROJ_PERSPECTIVE:
        raise ValueError(f"camera {name!r} is not a perspective camera")
      if np.any(mj_model.cam_sensorsize[cam] > 0):
        raise ValueError(f"camera {name!r} sets sensorsize/focal intrinsics; only fovy cameras are supported")

    model_rgba = _effective_rgba(
        np.asarray(mj_model.geom_rgba), np.asarray(mj_model.geom_matid), np.asarray(mj_model.mat_rgba)
    )
    drawn = [
        g
        for g in range(mj_model.ngeom)
        if mj_model.geom_group[g] in DRAWN_GROUPS and model_rgba[g, 3] > 0
    ]
    if not drawn:
      raise ValueError(f"nothing to draw: no geom has group in {DRAWN_GROUPS} and alpha > 0")
    if backend == "jax":
      unsupported = [g for g in drawn if mj_model.geom_type[g] not in _SUPPORTED_TYPES]
      if unsupported:
        listing = ", ".join(
            f"{mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_GEOM, g) or f'geom {g}'}"
            f" ({mujoco.mjtGeom(mj_model.geom_type[g]).name})"
            for g in unsupported
        )
        raise ValueError(
            "the JAX renderer draws only planes, spheres, capsules, ellipsoids, cylinders and "
            f"boxes; these drawn geoms are not: {listing}. Give them group >= 3 or alpha 0 "
            'to hide them, or use backend="warp".'
        )

    if light_dir is None:
      light_dir = _model_light_dir(mj_model)
    light_dir = np.asarray(light_dir, dtype=np.float64)
    if light_dir.shape != (3,) or not np.linalg.norm(light_dir) > 0:
      raise ValueError(f"light_dir must be a non-zero 3-vector, got {light_dir!r}")
    light_dir = light_dir / np.linalg.norm(light_dir)

    warp_context_id = -1
    if backend == "warp":
      warp_context_id = _create_warp_context(mj_model, camera_ids, height, width, shadows, warp_nworld)

    return cls(
        height=int(height),
        width=int(width),
        backend=backend,
        camera_ids=tuple(camera_ids),
        camera_fovy=tuple(float(mj_model.cam_fovy[c]) for c in camera_ids),
        geom_ids=tuple(drawn),
        geom_types=tuple(int(mj_model.geom_type[g]) for g in drawn),
        geom_sizes=tuple(tuple(float(s) for s in mj_model.geom_size[g]) for g in drawn),
        geom_matid=tuple(int(i) for i in mj_model.geom_matid),
        model_rgba=_as_tuples(np.asarray(mj_model.geom_rgba)),
        material_rgba=_as_tuples(np.asarray(mj_model.mat_rgba)),
        light_dir=tuple(float(x) for x in light_dir),
        shadows=bool(shadows),
        far=float(far),
        warp_context_id=warp_context_id,
    )

  @property
  def ncam(self) -> int:
    return len(self.camera_ids)

  def render(self, d: mjx.Data, geom_rgba: jax.Array | None = None) -> tuple[jax.Array, jax.Array]:
    """Renders every camera of one env.

    Args:
      d: MJX data after kinematics (reads geom_xpos, geom_xmat, cam_xpos, cam_xmat).
      geom_rgba: [ngeom, 4] colours overriding the model's, e.g. per-env colours under
        vmap; alpha 0 hides a geom. Defaults to the model's colours.

    Returns:
      rgb: uint8 [ncam, H, W, 3], row 0 at the top of the image.
      depth: float32 [ncam, H, W], metres along each camera's viewing axis; `far` where
        nothing is hit.
    """
    rgba = jnp.asarray(self.model_rgba if geom_rgba is None else geom_rgba, jnp.float32)
    if rgba.shape != (len(self.model_rgba), 4):
      raise ValueError(f"geom_rgba must have shape (ngeom, 4) = {(len(self.model_rgba), 4)}, got {rgba.shape}")
    rgba = _effective_rgba(rgba, np.asarray(self.geom_matid), np.asarray(self.material_rgba, np.float32))
    if self.backend == "warp":
      return _render_warp(self, d, rgba)
    return _render_jax(self, d, rgba)


jax.tree_util.register_static(Renderer)


def _camera_ids(mj_model: mujoco.MjModel, cameras: Sequence[str]) -> list[int]:
  available = [mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_CAMERA, c) for c in range(mj_model.ncam)]
  if isinstance(cameras, str) or len(cameras) == 0:
    raise ValueError(f"cameras must be a non-empty list of camera names; available: {available}")
  unknown = [c for c in cameras if c not in available]
  if unknown:
    raise ValueError(f"unknown camera(s) {unknown}; the model has cameras {available}")
  return [available.index(c) for c in cameras]


def _effective_rgba(geom_rgba, geom_matid: np.ndarray, mat_rgba: np.ndarray):
  """MuJoCo's colour rule: a geom with a material and the default rgba shows the material's rgba.

  geom_rgba: [ngeom, 4] (numpy or jax); geom_matid: [ngeom]; mat_rgba: [nmat, 4]. Returns [ngeom, 4].
  """
  xp = np if isinstance(geom_rgba, np.ndarray) else jnp
  if mat_rgba.shape[0] == 0:
    return geom_rgba
  has_material = geom_matid >= 0
  material_colour = mat_rgba[np.where(has_material, geom_matid, 0)]
  uses_material = has_material[:, None] & xp.all(
      geom_rgba == xp.asarray(_DEFAULT_GEOM_RGBA, dtype=geom_rgba.dtype), axis=-1, keepdims=True
  )
  return xp.where(uses_material, material_colour.astype(geom_rgba.dtype), geom_rgba)


def _as_tuples(array: np.ndarray) -> tuple[tuple[float, ...], ...]:
  return tuple(tuple(float(x) for x in row) for row in array)


def _model_light_dir(mj_model: mujoco.MjModel) -> np.ndarray:
  if mj_model.nlight == 0:
    return np.asarray(DEFAULT_LIGHT_DIR)
  data = mujoco.MjData(mj_model)
  mujoco.mj_kinematics(mj_model, data)
  mujoco.mj_camlight(mj_model, data)
  return np.array(data.light_xdir[0])


# ----------------------------------------------------------------------------------------
# JAX backend
# ----------------------------------------------------------------------------------------


def camera_frame_rays(renderer: Renderer) -> np.ndarray:
  """Direction of each pixel's ray in its camera's frame, [ncam, H, W, 3], scaled to z = -1.

  MuJoCo cameras look along their -z axis with +y up and a vertical field of view; rays
  pass through pixel centres, row 0 at the top. Because z = -1, `rays * depth[..., None]`
  is the camera-frame point that `render` saw at each pixel (a point cloud).
  """
  h, w = renderer.height, renderer.width
  rows = 1.0 - 2.0 * (np.arange(h) + 0.5) / h  # +1 at the top edge
  cols = 2.0 * (np.arange(w) + 0.5) / w - 1.0
  rays = []
  for fovy in renderer.camera_fovy:
    half_height = np.tan(np.deg2rad(fovy) / 2)
    y, x = np.meshgrid(rows * half_height, cols * half_height * w / h, indexing="ij")
    rays.append(np.stack([x, y, -np.ones_like(x)], axis=-1))
  return np.stack(rays).astype(np.float32)


# Per-ray, per-geom work is written on 3-vectors stored as separate x, y, z arrays (Vec3)
# and uses no reductions over the vector axis, so every step is elementwise: XLA fuses a
# whole intersection test, and the min over the geoms after it, into one loop over
# [ngeom, npixel] instead of writing [ngeom, npixel, 3] intermediates to memory.
Vec3 = tuple[jax.Array, jax.Array, jax.Array]


def _split(v: jax.Array) -> Vec3:
  return v[..., 0], v[..., 1], v[..., 2]


def _dot(a: Sequence[jax.Array], b: Sequence[jax.Array]) -> jax.Array:
  """Dot product of 2- or 3-vectors given as component sequences."""
  total = a[0] * b[0]
  for x, y in zip(a[1:], b[1:]):
    total = total + x * y
  return total


def _to_local(mat: jax.Array, v: Vec3) -> Vec3:
  """mat^T v: world vector v into the frame of rotation mat [..., 3, 3]."""
  return tuple(mat[..., 0, i] * v[0] + mat[..., 1, i] * v[1] + mat[..., 2, i] * v[2] for i in range(3))


def _to_world(mat: jax.Array, v: jax.Array) -> jax.Array:
  """mat v for rotation matrices [..., 3, 3] and vectors [..., 3] (per-pixel work, not per geom)."""
  return mat[..., :, 0] * v[..., 0:1] + mat[..., :, 1] * v[..., 1:2] + mat[..., :, 2] * v[..., 2:3]


def _keep(valid: jax.Array, t: jax.Array) -> jax.Array:
  return jnp.where(valid & (t > _NEAR), t, jnp.inf)


def _entry_root(o: Sequence[jax.Array], d: Sequence[jax.Array], radius: jax.Array) -> tuple[jax.Array, jax.Array]:
  """Smaller root t of |o + t d| = radius for 2- or 3-vectors, and whether any root exists.

  Goes through the ray's closest approach to the centre rather than the textbook
  discriminant, which cancels catastrophically in float32 for small far-away spheres. The
  root is negative when the origin is inside, so `t > _NEAR` alone culls back faces.
  """
  a = jnp.maximum(_dot(d, d), _TINY)
  t_closest = -_dot(o, d) / a
  closest = [oi + t_closest * di for oi, di in zip(o, d)]
  gap2 = radius**2 - _dot(closest, closest)
  return t_closest - jnp.sqrt(jnp.maximum(gap2, 0.0) / a), gap2 >= 0


def _intersect_plane(o: Vec3, d: Vec3, size: Vec3) -> jax.Array:
  """Plane z = 0 seen from +z; size[0], size[1] are half-extents (0 means unbounded)."""
  valid = (d[2] < 0) & (o[2] > 0)
  t = -o[2] / jnp.where(valid, d[2], -1.0)
  for axis in (0, 1):
    valid &= (size[axis] <= 0) | (jnp.abs(o[axis] + t * d[axis]) <= size[axis])
  return _keep(valid, t)


def _intersect_sphere(o: Vec3, d: Vec3, size: Vec3) -> jax.Array:
  t, reaches = _entry_root(o, d, size[0])
  return _keep(reaches, t)


def _intersect_ellipsoid(o: Vec3, d: Vec3, size: Vec3) -> jax.Array:
  # Scaling space by 1/size turns the ellipsoid into a unit sphere and keeps t.
  t, reaches = _entry_root([oi / si for oi, si in zip(o, size)], [di / si for di, si in zip(d, size)], 1.0)
  return _keep(reaches, t)


def _cylinder_side(o: Vec3, d: Vec3, radius: jax.Array, half_length: jax.Array):
  """Entry into the infinite cylinder x^2 + y^2 = r^2: (t if it lies on |z| <= h else inf, z there, reaches)."""
  t, reaches = _entry_root(o[:2], d[:2], radius)
  z = o[2] + t * d[2]
  return _keep(reaches & (jnp.abs(z) <= half_length), t), z, reaches


def _intersect_capsule(o: Vec3, d: Vec3, size: Vec3) -> jax.Array:
  radius, half_length = size[0], size[1]
  t_side, z_side, reaches = _cylinder_side(o, d, radius, half_length)
  # A ray that enters the infinite cylinder beyond one end can only hit that end's cap.
  cap_z = jnp.where(z_side > 0, half_length, -half_length)
  t_cap, reaches_cap = _entry_root((o[0], o[1], o[2] - cap_z), d, radius)
  # Only the cap's outer hemisphere is capsule surface; the inner one lies inside the capsule.
  outer = jnp.sign(cap_z) * (o[2] + t_cap * d[2]) >= half_length
  return jnp.minimum(t_side, _keep(reaches & reaches_cap & outer, t_cap))


def _intersect_cylinder(o: Vec3, d: Vec3, size: Vec3) -> jax.Array:
  radius, half_length = size[0], size[1]
  t_side, _, _ = _cylinder_side(o, d, radius, half_length)
  # A ray can only enter through the cap that faces against its travel, from beyond it.
  cap_z = jnp.where(d[2] < 0, half_length, -half_length)
  beyond_cap = jnp.sign(cap_z) * o[2] > half_length
  t_cap = (cap_z - o[2]) / jnp.where(beyond_cap, d[2], -cap_z)
  radial2 = (o[0] + t_cap * d[0]) ** 2 + (o[1] + t_cap * d[1]) ** 2
  return jnp.minimum(t_side, _keep(beyond_cap & (radial2 <= radius**2), t_cap))


def _intersect_box(o: Vec3, d: Vec3, size: Vec3) -> jax.Array:
  """Slab test against the box |x_i| <= size_i; entry only, so rays from inside miss."""
  t_enter, t_exit = -jnp.inf, jnp.inf
  for oi, di, si in zip(o, d, size):
    inv_d = 1.0 / jnp.where(jnp.abs(di) < _TINY, _TINY, di)
    t_lo, t_hi = (-si - oi) * inv_d, (si - oi) * inv_d
    t_enter = jnp.maximum(t_enter, jnp.minimum(t_lo, t_hi))
    t_exit = jnp.minimum(t_exit, jnp.maximum(t_lo, t_hi))
  return _keep(t_enter <= t_exit, t_enter)


_INTERSECT = {
    _PLANE: _intersect_plane,
    _SPHERE: _intersect_sphere,
    _CAPSULE: _intersect_capsule,
    _ELLIPSOID: _intersect_ellipsoid,
    _CYLINDER: _intersect_cylinder,
    _BOX: _intersect_box,
}
# A sphere looks the same in every frame: intersect it in world axes and skip the rotation.
_ROTATION_INVARIANT = (_SPHERE,)


def _local_normal(geom_type: jax.Array, p: jax.Array, size: jax.Array) -> jax.Array:
  """Outward (unnormalised) normal at surface point p [..., 3] of a geom in its own frame."""
  radius, half_length = size[..., 0:1], size[..., 1:2]
  z_axis = jnp.zeros_like(p).at[..., 2].set(1.0)
  axial = jnp.clip(p[..., 2:3], -half_length, half_length)
  capsule = p - z_axis * axial
  side = p * jnp.array([1.0, 1.0, 0.0])
  on_cap = jnp.abs(p[..., 2:3]) - half_length > jnp.linalg.norm(side, axis=-1, keepdims=True) - radius
  cylinder = jnp.where(on_cap, z_axis * jnp.sign(p[..., 2:3]), side)
  # A box point lies on the face whose slab it is closest to leaving.
  face = jax.nn.one_hot(jnp.argmax(jnp.abs(p) - size, axis=-1), 3, dtype=p.dtype)
  box = face * jnp.sign(p)
  t = geom_type[..., None]
  return jnp.select(
      [t == _PLANE, t == _SPHERE, t == _CAPSULE, t == _ELLIPSOID, t == _CYLINDER],
      [z_axis, p, capsule, p / size**2, cylinder],
      box,
  )


@dataclasses.dataclass(frozen=True)
class _Scene:
  """Poses and colours of the drawn geoms of one env, [G, ...]."""

  pos: jax.Array  # [G, 3]
  mat: jax.Array  # [G, 3, 3]
  size: jax.Array  # [G, 3]
  rgba: jax.Array  # [G, 4]
  types: np.ndarray  # [G] static mjtGeom


def _fold_hits(scene: _Scene, origins: Vec3, dirs: Vec3, init, update):
  """Folds `update(carry, t, geom_index)` over the drawn geoms, t [N] being each geom's hit distance (inf: miss).

  origins, dirs: components of shape [N] or [1] (broadcast against each other). A
  lax.scan over the geoms of each type keeps the live data at O(N) per step: intersecting
  all geoms at once materialises [ngeom, N] intermediates, which on CPU fall out of cache
  (measured 10x slower) and on GPU would cost gigabytes at thousands of envs.
  """
  carry = init
  for geom_type in sorted(set(scene.types.tolist())):
    members = np.flatnonzero(scene.types == geom_type)

    def step(carry, geom, geom_type=geom_type):
      pos, mat, size, alpha, index = geom
      offset = tuple(oi - pos[i] for i, oi in enumerate(origins))
      if geom_type in _ROTATION_INVARIANT:
        o, d = offset, dirs
      else:
        o, d = _to_local(mat, offset), _to_local(mat, dirs)
      t = _INTERSECT[geom_type](o, d, _split(size))
      return update(carry, jnp.where(alpha > 0, t, jnp.inf), index), None

    geoms = (scene.pos[members], scene.mat[members], scene.size[members], scene.rgba[members, 3], jnp.asarray(members))
    carry, _ = jax.lax.scan(step, carry, geoms)
  return carry


def _closest_hit(scene: _Scene, origins: Vec3, dirs: Vec3) -> tuple[jax.Array, jax.Array]:
  """Nearest hit per ray: distance [N] (inf on a miss) and drawn-geom index [N]."""

  def nearer(best, t, index):
    closer = t < best[0]
    return jnp.where(closer, t, best[0]), jnp.where(closer, index, best[1])

  n = jnp.broadcast_shapes(origins[0].shape, dirs[0].shape)
  return _fold_hits(scene, origins, dirs, (jnp.full(n, jnp.inf), jnp.zeros(n, jnp.int32)), nearer)


def _occluded(scene: _Scene, origins: Vec3, dirs: Vec3) -> jax.Array:
  """Whether each ray hits anything, [N] bool."""
  n = jnp.broadcast_shapes(origins[0].shape, dirs[0].shape)
  return _fold_hits(scene, origins, dirs, jnp.zeros(n, bool), lambda hit, t, _: hit | (t < jnp.inf))


def _sky(dirs: jax.Array) -> jax.Array:
  """Background colour [N, 3] for world ray directions [N, 3]: grey at the horizon, white above."""
  up = jnp.clip(dirs[..., 2:3] / jnp.linalg.norm(dirs, axis=-1, keepdims=True), 0.0, 1.0)
  return jnp.asarray(SKY_HORIZON) + up * (jnp.asarray(SKY_ZENITH) - jnp.asarray(SKY_HORIZON))


def _render_camera(renderer: Renderer, scene: _Scene, cam_pos, cam_mat, local_dirs):
  """One camera: cam_pos [3], cam_mat [3, 3], local_dirs [P, 3] -> rgb float [P, 3], depth [P]."""
  dirs = _to_world(cam_mat[None], local_dirs)
  origin = cam_pos[None]
  t, geom = _closest_hit(scene, _split(origin), _split(dirs))
  hit = t < renderer.far
  t = jnp.where(hit, t, 0.0)  # keeps the hit-point arithmetic below finite on misses

  point = origin + t[:, None] * dirs
  mat = scene.mat[geom]
  local_point = jnp.stack(_to_local(mat, _split(point - scene.pos[geom])), axis=-1)
  normal = _to_world(mat, _local_normal(jnp.asarray(scene.types)[geom], local_point, scene.size[geom]))
  normal = normal / jnp.maximum(jnp.linalg.norm(normal, axis=-1, keepdims=True), _TINY)

  to_light = -jnp.asarray(renderer.light_dir, jnp.float32)
  direct = jnp.maximum(normal @ to_light, 0.0)
  if renderer.shadows:
    shadowed = _occluded(scene, _split(point + _SHADOW_BIAS * normal), _split(to_light[None]))
    direct = direct * jnp.where(shadowed, SHADOW_LIGHT_FRACTION, 1.0)
  colour = scene.rgba[geom, :3] * (AMBIENT + DIFFUSE * direct)[:, None]
  colour = jnp.where(hit[:, None], colour, _sky(dirs))
  return colour, jnp.where(hit, t, renderer.far)


def _render_jax(renderer: Renderer, d: mjx.Data, rgba: jax.Array) -> tuple[jax.Array, jax.Array]:
  geoms = np.asarray(renderer.geom_ids, dtype=np.int32)
  scene = _Scene(
      pos=jnp.asarray(d.geom_xpos, jnp.float32)[geoms],
      mat=jnp.asarray(d.geom_xmat, jnp.float32)[geoms],
      size=jnp.asarray(np.asarray(renderer.geom_sizes, np.float32).reshape(-1, 3)),
      rgba=rgba[geoms],
      types=np.asarray(renderer.geom_types, dtype=np.int32),
  )
  cams = np.asarray(renderer.camera_ids)
  h, w = renderer.height, renderer.width
  colour, depth = jax.vmap(lambda p, m, r: _render_camera(renderer, scene, p, m, r))(
      jnp.asarray(d.cam_xpos, jnp.float32)[cams],
      jnp.asarray(d.cam_xmat, jnp.float32)[cams],
      jnp.asarray(camera_frame_rays(renderer).reshape(renderer.ncam, h * w, 3)),
  )
  rgb = jnp.round(jnp.clip(colour, 0.0, 1.0) * 255).astype(jnp.uint8)
  return rgb.reshape(renderer.ncam, h, w, 3), depth.reshape(renderer.ncam, h, w).astype(jnp.float32)


# ----------------------------------------------------------------------------------------
# Warp backend
# ----------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _WarpContext:
  model: Any  # mjx.Model with impl="warp"
  data: Any  # mjx.Data with impl="warp" at qpos0; render() swaps in the caller's poses
  render_context: Any  # mjx render context (nworld fixed)


# MJX-Warp keeps its render buffers in a process-wide registry too; holding ours here keeps
# Renderer hashable and free of device arrays.
_WARP_CONTEXTS: dict[int, _WarpContext] = {}
_warp_ids = itertools.count()


def _create_warp_context(mj_model, camera_ids, height, width, shadows, nworld) -> int:
  from mujoco.mjx import warp as mjx_warp  # pylint: disable=import-outside-toplevel

  if not mjx_warp.WARP_INSTALLED:
    raise ImportError(
        'backend="warp" needs the warp-lang package: pip install "mjx-instruct[warp]" '
        '(or use backend="jax")'
    )
  data = mujoco.MjData(mj_model)
  mujoco.mj_kinematics(mj_model, data)
  mujoco.mj_camlight(mj_model, data)
  warp_data = mjx.make_data(mj_model, impl="warp")
  # Lights are not part of what render() receives; freeze them at their qpos0 pose.
  warp_data = warp_data.tree_replace({
      "_impl.light_xpos": jnp.asarray(data.light_xpos, jnp.float32),
      "_impl.light_xdir": jnp.asarray(data.light_xdir, jnp.float32),
  })
  render_context = mjx.create_render_context(
      mj_model,
      nworld=nworld,
      cam_res=(width, height),
      render_rgb=True,
      render_depth=True,
      use_textures=False,
      use_shadows=shadows,
      shadow_light_fraction=SHADOW_LIGHT_FRACTION,
      enabled_geom_groups=list(DRAWN_GROUPS),
      cam_active=list(camera_ids),
      background_color=(*SKY_HORIZON, 1.0),
  )
  key = next(_warp_ids)
  _WARP_CONTEXTS[key] = _WarpContext(mjx.put_model(mj_model, impl="warp"), warp_data, render_context)
  return key


def _render_warp(renderer: Renderer, d: mjx.Data, rgba: jax.Array) -> tuple[jax.Array, jax.Array]:
  ctx = _WARP_CONTEXTS[renderer.warp_context_id]
  rc = ctx.render_context.pytree()
  model = ctx.model.replace(geom_rgba=rgba)
  data = ctx.data.replace(**{
      name: jnp.asarray(getattr(d, name), jnp.float32) for name in ("geom_xpos", "geom_xmat", "cam_xpos", "cam_xmat")
  })
  data = mjx.refit_bvh(model, data, rc)
  rgb, depth, _ = mjx.render(model, data, rc)
  if rgb.ndim == 2:  # called outside vmap: MJX-Warp adds a world axis of size 1
    rgb, depth = rgb[0], depth[0]
  rgb = jnp.stack([mjx.get_rgb(rc, c, rgb) for c in renderer.camera_ids])
  # get_depth clips depth/scale to [0, 1]; scaling by `far` keeps metres and clips at far.
  depth = jnp.stack([mjx.get_depth(rc, c, depth, renderer.far)[..., 0] for c in renderer.camera_ids])
  depth = jnp.where(depth > 0, depth * renderer.far, renderer.far)  # Warp writes 0 where nothing is hit
  return jnp.round(rgb * 255).astype(jnp.uint8), depth
