import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct.models import bert as bert_lib
from mjx_instruct.models import clip as clip_lib
from mjx_instruct.models import features as feat
from mjx_instruct.models import fusion
from mjx_instruct.models import m3ae
from mjx_instruct.models import pretrain

TINY_M3AE = dict(width=32, depth=2, heads=2, vocab_size=64)
TINY_CLIP = dict(image_width=32, image_depth=2, image_heads=2, text_width=24, text_depth=3, text_heads=2,
                 embed_dim=16, vocab_size=64)
TINY_BERT = bert_lib.BertConfig(vocab_size=128, width=24, depth=2, heads=2, intermediate=48, max_positions=16)
IMAGE, LENGTH = 32, 8


def key(seed):
  # rbg keys compile much faster than threefry on XLA:CPU (see test_models_m3ae.py).
  return jax.random.key(seed, impl="rbg")


def _inputs(batch=3, seed=0):
  rng = np.random.default_rng(seed)
  images = jnp.asarray(rng.integers(0, 256, (batch, IMAGE, IMAGE, 3)), jnp.uint8)
  lengths = np.array([3, 8, 5, 4][:batch])
  padding = jnp.asarray(np.arange(LENGTH)[None] >= lengths[:, None], jnp.float32)
  tokens = jnp.where(padding > 0, 0, jnp.asarray(rng.integers(1, 64, (batch, LENGTH)), jnp.int32))
  return images, tokens, padding


# --- CLIP ---------------------------------------------------------------------------------------


def test_clip_named_configs():
  for name, size in [("B/16", "base"), ("B/32", "base"), ("L/16", "large")]:
    width, depth, _ = m3ae.SIZES[size]
    config = clip_lib.clip_config(name)
    assert (config.image_width, config.image_depth, config.patch_size) == (width, depth, int(name[-2:]))
  config = clip_lib.clip_config("B/16")
  shapes = jax.eval_shape(lambda: clip_lib.init_clip(jax.random.PRNGKey(0), config, 256, 77))
  spec = jax.ShapeDtypeStruct
  out = jax.eval_shape(lambda p, i, t, m: clip_lib.encode_multiscale(p, i, t, m, config=config), shapes,
                       spec((2, 256, 256, 3), jnp.uint8), spec((2, 77), jnp.int32), spec((2, 77), jnp.float32))
  assert out.shape == (2, 12 * 768 + 12 * 512)


def test_clip_embeddings_features_and_padding():
  config = clip_lib.clip_config("tiny/16", **TINY_CLIP)
  params = jax.jit(lambda k: clip_lib.init_clip(k, config, IMAGE, LENGTH))(key(0))
  images, tokens, padding = _inputs()
  image_emb, text_emb, scale = jax.jit(clip_lib.CLIP(config).apply)({"params": params}, images, tokens, padding)
  assert image_emb.shape == text_emb.shape == (3, 16)
  np.testing.assert_allclose(jnp.linalg.norm(text_emb, axis=-1), 1.0, rtol=1e-5)
  assert float(scale) == pytest.approx(1 / 0.07, rel=1e-5)
  encode = jax.jit(lambda t, m: clip_lib.encode_multiscale(params, images, t, m, config=config))
  features = encode(tokens, padding)
  assert features.shape == (3, 2 * 32 + 3 * 24)
  np.testing.assert_allclose(encode(jnp.where(padding > 0, 5, tokens), padding), features, atol=1e-6)
  last = jax.jit(lambda: clip_lib.encode_multiscale(params, images, tokens, padding, config=config, selection="last"))()
  np.testing.assert_allclose(last, np.concatenate([features[:, 32:64], features[:, -24:]], 1), atol=1e-5)


def test_contrastive_loss_treats_repeated_captions_as_positives():
  emb = jnp.eye(4)[:, :4]
  tokens = jnp.array([[1, 2, 0], [3, 4, 0], [1, 2, 0], [5, 0, 0]])
  padding = (tokens == 0).astype(jnp.float32)
  perfect = jnp.stack([emb[0], emb[1], emb[0], emb[3]])  # rows 0 and 2 share a caption and an image
  loss, metrics = clip_lib.contrastive_loss(perfect, perfect, jnp.asarray(100.0), tokens, padding)
  # Two equally good matches for rows 0 and 2: the best achievable loss is log 2 for those rows.
  assert float(loss) == pytest.approx(np.log(2) / 2, rel=1e-3)
  assert float(metrics["accuracy"]) == 1.0
  shuffled, _ = clip_lib.contrastive_loss(perfect, perfect[::-1], jnp.asarray(100.0), tokens, padding)
  assert float(shuffled) > 10 * float(loss)


def test_clip_pretraining_step_reduces_loss():
  config = clip_lib.clip_config("tiny/16", **dict(TINY_CLIP, image_depth=1, text_depth=1))
  images, tokens, padding = _inputs(batch=4, seed=2)
  batches = iter([(images, tokens, padding)] * 15)
  optimizer = pretrain.make_optimizer(pretrain.OptimizerConfig(learning_rate=2e-3, weight_decay=0.0))
  _, _, history = pretrain.pretrain(pretrain.clip_objective(config), optimizer, batches, 15, key(0), log_every=1)
  assert history[-1]["loss"] < 0.5 * history[0]["loss"] and history[-1]["accuracy"] == 1.0


# --- BERT ---------------------------------------------------------------------------------------


def test_add_cls_sep():
  tokens = jnp.array([[5, 6, 0, 0], [7, 8, 9, 10]])
  padding = (tokens == 0).astype(jnp.float32)
  ids, new_padding = bert_lib.add_cls_sep(tokens, padding)
  np.testing.assert_array_equal(ids, [[101, 5, 6, 102, 0, 0], [101, 7, 8, 9, 10, 102]])
  np.testing.assert_array_equal(new_padding, [[0, 0, 0, 0, 1, 1], [0, 0, 0, 0, 0, 0]])


def test_bert_shapes_and_padding_invariance():
  params = jax.jit(lambda k: bert_lib.init_bert(k, TINY_BERT, LENGTH + 2))(key(0))
  _, tokens, padding = _inputs()
  encode = jax.jit(lambda t, m: bert_lib.encode_multiscale(params, t, m, config=TINY_BERT))
  features = encode(tokens, padding)
  assert features.shape == (3, 2 * 24)
  np.testing.assert_allclose(encode(jnp.where(padding > 0, 9, tokens), padding), features, atol=1e-6)
  with pytest.raises(ValueError):
    bert_lib.Bert(TINY_BERT).apply({"params": params}, jnp.zeros((1, 17), jnp.int32), jnp.zeros((1, 17)))


# --- fusion and the unified feature interface ---------------------------------------------------


def test_film_starts_as_identity_and_then_uses_text():
  config = m3ae.m3ae_config("tiny/16", **TINY_M3AE)
  encoder = jax.jit(lambda k: m3ae.init_m3ae_encoder(k, config, IMAGE, LENGTH))(key(0))
  images, tokens, padding = _inputs()
  vision, text = fusion.separate_layer_stacks(encoder, images, tokens, padding, config=config)
  assert vision.shape == text.shape == (3, 2, 32)
  film = fusion.init_film(key(1), 2, 32)
  np.testing.assert_allclose(fusion.FiLM(2, 32).apply({"params": film}, vision, text), vision.reshape(3, -1))
  film = jax.tree.map(lambda p: p + 0.1, film)
  modulated = fusion.FiLM(2, 32).apply({"params": film}, vision, text)
  assert not np.allclose(modulated, vision.reshape(3, -1))
  concat = fusion.concat_multiscale(encoder, images, tokens, padding, config=config)
  np.testing.assert_allclose(concat, jnp.concatenate([vision.reshape(3, -1), text.reshape(3, -1)], -1), atol=1e-6)


VARIANTS = [
    ("m3ae", True), ("m3ae", False), ("concat", True), ("film", True), ("film", False),
    ("clip", True), ("clip", False), ("bert", True), ("bert", False),
]


@pytest.mark.parametrize("encoder,use_instruction", VARIANTS)
def test_feature_encoder_dims(encoder, use_instruction):
  config = feat.FeatureConfig(encoder=encoder, model="tiny/16", use_instruction=use_instruction)
  overrides = TINY_CLIP if encoder == "clip" else TINY_M3AE
  encoder_ = feat.FeatureEncoder(config, bert_config=TINY_BERT, **overrides)
  params = jax.eval_shape(lambda: encoder_.init(jax.random.PRNGKey(0), IMAGE, LENGTH))
  images, tokens, padding = _inputs()
  out = jax.eval_shape(encoder_, params, images, tokens, padding)
  assert out.shape == (3, encoder_.feature_dim)
  cameras = jax.eval_shape(encoder_.encode_cameras, params, jnp.zeros((2, 4, 3, IMAGE, IMAGE, 3), jnp.uint8),
                           tokens[:2], padding[:2])
  assert cameras.shape == (2, 4, 3, encoder_.feature_dim)


def test_frozen_encoder_gets_no_gradient_and_flags():
  images, tokens, padding = _inputs()

  def grad_norms(config, params=None):
    encoder = feat.FeatureEncoder(config, bert_config=TINY_BERT, **TINY_M3AE)
    params = params or jax.jit(lambda k: encoder.init(k, IMAGE, LENGTH))(key(0))
    grads = jax.jit(jax.grad(lambda p: jnp.sum(encoder(p, images, tokens, padding) ** 2)))(params)
    total = lambda tree: float(sum(jnp.abs(g).sum() for g in jax.tree.leaves(tree)))
    return encoder, params, {name: total(tree) for name, tree in grads.items()}

  frozen, params, grads = grad_norms(feat.FeatureConfig(encoder="m3ae", model="tiny/16"))
  assert not frozen.trainable and grads["m3ae"] == 0.0
  tuned, _, grads = grad_norms(feat.FeatureConfig(encoder="m3ae", model="tiny/16", finetune=True), params)
  assert tuned.trainable and grads["m3ae"] > 0.0
  scratch = feat.FeatureEncoder(feat.FeatureConfig(encoder="m3ae", model="tiny/16", pretrained=False), **TINY_M3AE)
  assert scratch.trainable
  bert_rl, _, grads = grad_norms(feat.FeatureConfig(encoder="bert", model="tiny/16"))
  assert bert_rl.trainable and grads["bert"] == 0.0 and grads["vision"] > 0.0
  with pytest.raises(ValueError):
    feat.FeatureEncoder(feat.FeatureConfig(encoder="resnet"))


def test_grid_pooling_averages_each_cell_of_the_patch_grid_and_ignores_cls_and_text():
  from mjx_instruct.models import transformer as tfm
  rows, width = 4, 2
  patches = np.arange(rows * rows, dtype=np.float32).reshape(1, rows * rows, 1).repeat(width, axis=2)
  patches[..., 1] *= -1
  hidden = [jnp.concatenate([jnp.full((1, 1, width), 100.0), patches * (block + 1), jnp.full((1, 3, width), -50.0)],
                            axis=1) for block in range(2)]  # [CLS], 16 patches, 3 text tokens
  out = np.asarray(tfm.grid_pooled_layers(hidden, (1,), rows, 2))
  # Cell (0, 0) holds patches 0, 1, 4, 5; (0, 1) 2, 3, 6, 7; (1, 0) 8, 9, 12, 13; (1, 1) 10, 11, 14, 15.
  expected = 2 * np.array([[2.5, -2.5], [4.5, -4.5], [10.5, -10.5], [12.5, -12.5]])
  np.testing.assert_allclose(out, expected.reshape(1, -1))
  assert tfm.grid_pooled_layers(hidden, (0, 1), rows, 4).shape == (1, 2 * 16 * width)
  with pytest.raises(ValueError, match="must divide the image's 4 x 4 patches"):
    tfm.grid_pooled_layers(hidden, (0,), rows, 3)


@pytest.mark.parametrize("use_instruction", [True, False])
def test_m3ae_grid_features_extend_the_papers_mean_pooled_ones(use_instruction):
  images, tokens, padding = _inputs()
  encoders = {grid: feat.FeatureEncoder(feat.FeatureConfig(model="tiny/8", use_instruction=use_instruction,
                                                           grid=grid), **TINY_M3AE) for grid in (0, 2)}
  params = encoders[0].init(key(0), IMAGE, LENGTH)  # the grid adds no parameters
  mean, gridded = (np.asarray(jax.jit(encoders[g])(params, images, tokens, padding)) for g in (0, 2))
  assert gridded.shape == (3, encoders[2].feature_dim) == (3, 2 * 32 * 5) and np.isfinite(gridded).all()
  np.testing.assert_allclose(gridded[:, :mean.shape[1]], mean, rtol=1e-5, atol=1e-6)
  first_cell, second_cell = (gridded[:, mean.shape[1] + 32 * k:mean.shape[1] + 32 * (k + 1)] for k in (0, 1))
  assert not np.allclose(first_cell, second_cell)  # block 0's top-left and top-right cells
  with pytest.raises(ValueError, match="must divide"):  # 32 px at patch 8 is 4 x 4 patches
    feat.FeatureEncoder(feat.FeatureConfig(model="tiny/8", grid=3), **TINY_M3AE)(params, images, tokens, padding)
  with pytest.raises(ValueError, match="encoder='m3ae' only"):
    feat.FeatureEncoder(feat.FeatureConfig(encoder="clip", model="tiny/8", grid=2), **TINY_CLIP)
