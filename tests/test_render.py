"""Tests of mjx_instruct.sim.render (ray-cast renderer) and image_io, on a small table-top scene.

Images are 48 x 64 (not square, so an aspect-ratio mistake shows). Projections and rays
are computed here independently with a pinhole model in numpy; depths are checked against
C MuJoCo's mj_ray.
"""

import mjx_instruct  # noqa: F401  (before jax: sets the XLA CPU flag)

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx
from PIL import Image

from mjx_instruct.sim.image_io import save_gif, save_png
from mjx_instruct.sim.render import Renderer, camera_frame_rays

H, W = 48, 64
CAMERAS = ["front", "side", "overhead"]
# Object name -> (colour class, centre at qpos0). Placed so no object hides another in any camera.
OBJECTS = {
    "red_box": ("red", (0.18, 0.12, 0.45)),
    "blue_sphere": ("blue", (-0.18, 0.15, 0.44)),
    "green_capsule": ("green", (-0.15, -0.15, 0.43)),
    "yellow_cylinder": ("yellow", (0.2, -0.18, 0.46)),
}

SCENE_XML = f"""
<mujoco>
  <asset><material name="floor_mat" rgba="0.55 0.6 0.65 1"/></asset>
  <worldbody>
    <light directional="true" dir="-0.3 0.5 -1"/>
    <geom name="floor" type="plane" size="0 0 0.1" material="floor_mat"/>
    <geom name="table" type="box" size="0.5 0.4 0.02" pos="0 0 0.38" rgba="0.75 0.6 0.45 1"/>
    <body name="red_box" pos="{' '.join(map(str, OBJECTS['red_box'][1]))}"><freejoint/>
      <geom name="red_box" type="box" size="0.05 0.04 0.05" euler="0 0 30" rgba="1 0 0 1"/></body>
    <body name="blue_sphere" pos="{' '.join(map(str, OBJECTS['blue_sphere'][1]))}"><freejoint/>
      <geom name="blue_sphere" type="sphere" size="0.04" rgba="0 0 1 1"/></body>
    <body name="green_capsule" pos="{' '.join(map(str, OBJECTS['green_capsule'][1]))}"><freejoint/>
      <geom name="green_capsule" type="capsule" size="0.03 0.06" euler="0 90 0" rgba="0 1 0 1"/></body>
    <body name="yellow_cylinder" pos="{' '.join(map(str, OBJECTS['yellow_cylinder'][1]))}"><freejoint/>
      <geom name="yellow_cylinder" type="cylinder" size="0.04 0.06" rgba="1 1 0 1" contype="0" conaffinity="0"/>
    </body>
    <geom name="ellipsoid" type="ellipsoid" size="0.06 0.03 0.04" pos="0 0.28 0.44" euler="0 20 30" rgba="0 1 1 1"
      contype="0" conaffinity="0"/>
    <geom name="wall" type="plane" size="0.4 0.2 0.1" pos="0 0.75 0.7" zaxis="0 -1 0" rgba="0.6 0.7 0.6 1"
      contype="0" conaffinity="0"/>
    <!-- Neither may be drawn: group 3 is hidden, alpha 0 is invisible. Both cover the table centre. -->
    <geom name="group3_sphere" type="sphere" size="0.1" pos="0 0 0.5" group="3" rgba="1 0 1 1"/>
    <geom name="transparent_sphere" type="sphere" size="0.1" pos="0 0 0.5" rgba="1 0 1 0"/>
    <camera name="front" pos="0 -1.2 1.0" xyaxes="1 0 0 0 0.6 0.8" fovy="50"/>
    <camera name="side" pos="1.1 0 0.9" xyaxes="0 1 0 -0.5 0 0.866"/>
    <body name="rig" pos="0 0 1.3"><joint name="rig_x" type="slide" axis="1 0 0"/>
      <geom type="sphere" size="0.01" group="3"/>
      <camera name="overhead" xyaxes="1 0 0 0 1 0" fovy="60"/></body>
  </worldbody>
</mujoco>"""


@pytest.fixture(scope="module")
def model():
  return mujoco.MjModel.from_xml_string(SCENE_XML)


@pytest.fixture(scope="module")
def forward(model):
  """jit(vmap-able) qpos -> mjx.Data with geom and camera poses."""
  mx = mjx.put_model(model)
  return jax.jit(lambda qpos: mjx.camlight(mx, mjx.kinematics(mx, mjx.make_data(mx).replace(qpos=qpos))))


@pytest.fixture(scope="module")
def renderer(model):
  return Renderer.create(model, CAMERAS, height=H, width=W)


@pytest.fixture(scope="module")
def render(renderer):
  return jax.jit(renderer.render)


@pytest.fixture(scope="module")
def data0(model, forward):
  return forward(jnp.asarray(model.qpos0, jnp.float32))


@pytest.fixture(scope="module")
def image0(model, render, data0):
  rgb, depth = render(data0, jnp.asarray(model.geom_rgba))
  return np.asarray(rgb), np.asarray(depth)


def _cam_pose(model, qpos, cam):
  """Camera position and rotation (columns = camera axes in world) from C MuJoCo."""
  d = mujoco.MjData(model)
  d.qpos[:] = qpos
  mujoco.mj_forward(model, d)
  cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam)
  return d, d.cam_xpos[cam_id].copy(), d.cam_xmat[cam_id].reshape(3, 3).copy(), model.cam_fovy[cam_id]


def _focal_px(fovy_deg):
  return (H / 2) / np.tan(np.deg2rad(fovy_deg) / 2)


def _project(point, cam_pos, cam_mat, fovy):
  """Pinhole projection of a world point to (row, col) pixel indices, row 0 at the top."""
  x, y, z = cam_mat.T @ (np.asarray(point) - cam_pos)
  assert z < 0, "point is behind the camera"
  f = _focal_px(fovy)
  return int(np.floor(H / 2 - f * y / -z)), int(np.floor(W / 2 + f * x / -z))


def _colour_class(rgb):
  r, g, b = (float(c) for c in rgb)
  if r > 1.5 * max(g, b):
    return "red"
  if g > 1.5 * max(r, b):
    return "green"
  if b > 1.5 * max(r, g):
    return "blue"
  if min(r, g) > 1.5 * b:
    return "yellow"
  return "other"


def _object_qpos(model, name):
  return model.jnt_qposadr[model.body(name).jntadr[0]]


def test_shapes_and_dtypes(renderer, image0):
  rgb, depth = image0
  assert renderer.ncam == 3
  assert rgb.shape == (3, H, W, 3) and rgb.dtype == np.uint8
  assert depth.shape == (3, H, W) and depth.dtype == np.float32
  assert np.all(depth > 0) and np.all(depth <= renderer.far)


def test_hidden_geoms_are_not_drawn(model, renderer):
  drawn = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in renderer.geom_ids}
  assert {"floor", "table", "ellipsoid", "wall", *OBJECTS} <= drawn
  assert not drawn & {"group3_sphere", "transparent_sphere"}


@pytest.mark.parametrize("cam", CAMERAS)
def test_objects_appear_where_their_centres_project(model, image0, cam):
  rgb, _ = image0
  _, cam_pos, cam_mat, fovy = _cam_pose(model, model.qpos0, cam)
  for name, (colour, centre) in OBJECTS.items():
    row, col = _project(centre, cam_pos, cam_mat, fovy)
    assert 0 <= row < H and 0 <= col < W, f"{name} projects outside the {cam} image"
    seen = _colour_class(rgb[CAMERAS.index(cam), row, col])
    assert seen == colour, f"{cam} camera, pixel {(row, col)} of {name}: {rgb[CAMERAS.index(cam), row, col]}"


def test_depth_matches_mj_ray(model, image0):
  """Every pixel's depth equals C MuJoCo's mj_ray along the same pixel-centre ray, except on silhouettes."""
  _, depth = image0
  far = 10.0
  rows, cols = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
  for c, cam in enumerate(CAMERAS):
    d, cam_pos, cam_mat, fovy = _cam_pose(model, model.qpos0, cam)
    f = _focal_px(fovy)
    expected = np.empty((H, W))
    hit_geom = np.empty((H, W), dtype=int)
    geomid = np.zeros(1, dtype=np.int32)
    for i, j in zip(rows.ravel(), cols.ravel()):
      # Camera-frame direction with z = -1, so mj_ray's distance (in units of |vec|) is the depth.
      vec = cam_mat @ np.array([(j + 0.5 - W / 2) / f, -(i + 0.5 - H / 2) / f, -1.0])
      dist = mujoco.mj_ray(model, d, cam_pos, vec, np.array([1, 1, 1, 0, 0, 0], np.uint8), 1, -1, geomid)
      expected[i, j] = dist if 0 <= dist < far else far
      hit_geom[i, j] = geomid[0] if 0 <= dist < far else -1
    # A pixel is interior if its 3x3 neighbourhood shows a single geom (or all sky).
    padded = np.pad(hit_geom, 1, mode="edge")
    neighbours = np.stack([padded[1 + di : 1 + di + H, 1 + dj : 1 + dj + W] for di in (-1, 0, 1) for dj in (-1, 0, 1)])
    interior = np.all(neighbours == hit_geom, axis=0) & (np.abs(expected - far) > 0.01)
    assert interior.mean() > 0.8, f"{cam}: too few interior pixels to compare"
    assert len(set(hit_geom[interior].tolist())) >= 6, f"{cam}: comparison covers too few geoms"
    error = np.abs(depth[c] - expected)[interior]
    assert error.max() < 1e-3, f"{cam}: depth differs from mj_ray by up to {error.max():.2e} m"


def test_depth_and_rays_give_surface_points(model, renderer, image0):
  """camera_frame_rays * depth lands on the sphere's surface at the pixel of its centre."""
  _, depth = image0
  rays = camera_frame_rays(renderer)
  assert rays.shape == (3, H, W, 3)
  centre = np.asarray(OBJECTS["blue_sphere"][1])
  for c, cam in enumerate(CAMERAS):
    _, cam_pos, cam_mat, fovy = _cam_pose(model, model.qpos0, cam)
    row, col = _project(centre, cam_pos, cam_mat, fovy)
    point = cam_pos + cam_mat @ (rays[c, row, col] * depth[c, row, col])
    assert abs(np.linalg.norm(point - centre) - 0.04) < 1e-3, cam


def test_per_env_colours(model, render, data0, image0):
  rgb0, depth0 = image0
  _, cam_pos, cam_mat, fovy = _cam_pose(model, model.qpos0, "front")
  row, col = _project(OBJECTS["red_box"][1], cam_pos, cam_mat, fovy)
  box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "red_box")

  blue_box = model.geom_rgba.copy()
  blue_box[box] = (0, 0, 1, 1)
  rgb, depth = render(data0, jnp.asarray(blue_box))
  rgb = np.asarray(rgb)
  assert _colour_class(rgb[0, row, col]) == "blue"
  changed = np.any(rgb != rgb0, axis=-1)
  assert changed.any() and changed.mean() < 0.2, "only the box's pixels (and no others) should change"
  np.testing.assert_allclose(np.asarray(depth), depth0, rtol=1e-6, atol=1e-6)

  hidden_box = model.geom_rgba.copy()
  hidden_box[box, 3] = 0
  _, depth = render(data0, jnp.asarray(hidden_box))
  assert np.asarray(depth)[0, row, col] > depth0[0, row, col] + 0.03, "alpha 0 must hide the box"


def test_default_colours_equal_model_colours(model, renderer, data0, image0):
  # The renderer is a leafless pytree, so it can also be passed through jit as an argument.
  rgb, depth = jax.jit(lambda r, d: r.render(d))(renderer, data0)
  np.testing.assert_array_equal(np.asarray(rgb), image0[0])
  # jit may fuse the ray-plane arithmetic differently from the eager call: depth agrees to float32 rounding.
  np.testing.assert_allclose(np.asarray(depth), image0[1], rtol=1e-6, atol=1e-6)


def test_vmap_matches_single_calls(model, forward, render, renderer):
  rng = np.random.default_rng(0)
  qpos = np.tile(model.qpos0, (4, 1))
  for name in OBJECTS:
    adr = _object_qpos(model, name)
    qpos[:, adr : adr + 2] += rng.uniform(-0.05, 0.05, (4, 2))
  qpos[:, model.jnt_qposadr[model.joint("rig_x").id]] = [-0.1, 0.0, 0.05, 0.1]
  data = jax.vmap(forward)(jnp.asarray(qpos, jnp.float32))
  rgba = np.tile(model.geom_rgba, (4, 1, 1))
  rgba[:, model.geom("red_box").id, :3] = rng.uniform(0, 1, (4, 3))
  rgba = jnp.asarray(rgba)

  rgb_batch, depth_batch = jax.jit(jax.vmap(renderer.render))(data, rgba)
  assert rgb_batch.shape == (4, 3, H, W, 3) and depth_batch.shape == (4, 3, H, W)
  for e in range(4):
    rgb, depth = render(jax.tree.map(lambda x: x[e], data), rgba[e])
    # vmap may fuse float arithmetic differently: allow rounding-level differences.
    assert np.mean(np.asarray(rgb_batch[e]) != np.asarray(rgb)) < 1e-3
    np.testing.assert_allclose(np.asarray(depth_batch[e]), np.asarray(depth), atol=1e-5)
  # Different envs really are different images (the moving camera and objects show).
  assert np.any(np.asarray(rgb_batch[0, 2]) != np.asarray(rgb_batch[3, 2]))


def test_bad_arguments(model):
  with pytest.raises(ValueError, match="front"):
    Renderer.create(model, ["front", "no_such_camera"])
  with pytest.raises(ValueError, match="non-empty"):
    Renderer.create(model, [])
  for size in (8, 513):
    with pytest.raises(ValueError, match="16..512"):
      Renderer.create(model, ["front"], height=size)
    with pytest.raises(ValueError, match="16..512"):
      Renderer.create(model, ["front"], width=size)
  with pytest.raises(ValueError, match="backend"):
    Renderer.create(model, ["front"], backend="opengl")
  renderer = Renderer.create(model, ["front"], height=16, width=16)
  with pytest.raises(ValueError, match="ngeom"):
    renderer.render(mjx.make_data(model), jnp.ones((3, 4)))


def test_mesh_geoms_are_rejected():
  mesh_xml = """
  <mujoco>
    <asset><mesh name="tetra" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/></asset>
    <worldbody>
      <geom name="pyramid" type="mesh" mesh="tetra"/>
      <geom name="collision_only" type="mesh" mesh="tetra" group="3"/>
      <camera name="cam" pos="0 0 3"/>
    </worldbody>
  </mujoco>"""
  model = mujoco.MjModel.from_xml_string(mesh_xml)
  with pytest.raises(ValueError, match="pyramid") as error:
    Renderer.create(model, ["cam"])
  assert "collision_only" not in str(error.value)


def test_warp_backend_without_warp_names_the_extra(model, monkeypatch):
  from mujoco.mjx import warp as mjx_warp

  monkeypatch.setattr(mjx_warp, "WARP_INSTALLED", False)
  with pytest.raises(ImportError, match=r'pip install "mjx-instruct\[warp\]"'):
    Renderer.create(model, ["front"], backend="warp")


def test_image_io_round_trip(tmp_path, image0):
  rgb = image0[0][0]
  save_png(tmp_path / "frame.png", rgb)
  np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "frame.png").convert("RGB")), rgb)

  frames = [image0[0][c] for c in range(3)]
  save_gif(tmp_path / "clip.gif", frames, fps=5)
  with Image.open(tmp_path / "clip.gif") as gif:
    assert gif.n_frames == 3 and gif.size == (W, H)
    assert gif.info["duration"] == 200
  with pytest.raises(ValueError):
    save_png(tmp_path / "bad.png", np.zeros((4, 4)))


@pytest.mark.slow
def test_warp_backend_matches_jax_backend(model, forward):
  """MJX-Warp's renderer behind the same API: same shapes, depths and object colours (skipped without warp-lang)."""
  pytest.importorskip("warp")
  qpos = np.tile(model.qpos0, (2, 1))
  qpos[1, model.jnt_qposadr[model.joint("rig_x").id]] = 0.1
  data = jax.vmap(forward)(jnp.asarray(qpos, jnp.float32))
  rgba = np.tile(model.geom_rgba, (2, 1, 1))
  rgba[1, model.geom("red_box").id] = (0, 0, 1, 1)
  rgba = jnp.asarray(rgba)
  warp_renderer = Renderer.create(model, CAMERAS, height=H, width=W, backend="warp", warp_nworld=2)
  rgb, depth = jax.jit(jax.vmap(warp_renderer.render))(data, rgba)
  assert rgb.shape == (2, 3, H, W, 3) and rgb.dtype == jnp.uint8
  assert depth.shape == (2, 3, H, W) and depth.dtype == jnp.float32
  _, jax_depth = jax.jit(jax.vmap(Renderer.create(model, CAMERAS, height=H, width=W).render))(data, rgba)
  assert np.mean(np.abs(np.asarray(depth) - np.asarray(jax_depth)) < 1e-3) > 0.99
  _, cam_pos, cam_mat, fovy = _cam_pose(model, model.qpos0, "front")
  for name, (colour, centre) in OBJECTS.items():
    row, col = _project(centre, cam_pos, cam_mat, fovy)
    assert _colour_class(np.asarray(rgb)[0, 0, row, col]) == colour, name
  row, col = _project(OBJECTS["red_box"][1], cam_pos, cam_mat, fovy)
  assert _colour_class(np.asarray(rgb)[1, 0, row, col]) == "blue"
