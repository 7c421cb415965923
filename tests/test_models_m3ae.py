import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct.models import m3ae
from mjx_instruct.models import pretrain

TINY = dict(width=32, depth=3, heads=2, decoder_width=32, decoder_depth=1, decoder_heads=2, vocab_size=64)
IMAGE, LENGTH = 32, 8


def key(seed):
  # rbg keys: XLA:CPU compiles threefry-based initialisers several times slower, and compile time
  # dominates these tests. The models accept any key implementation.
  return jax.random.key(seed, impl="rbg")


@pytest.fixture(scope="module")
def tiny():
  config = m3ae.m3ae_config("tiny/16", **TINY)
  return config, jax.jit(lambda k: m3ae.init_m3ae(k, config, IMAGE, LENGTH))(key(0))


def _inputs(batch=3, seed=0):
  rng = np.random.default_rng(seed)
  images = jnp.asarray(rng.integers(0, 256, (batch, IMAGE, IMAGE, 3)), jnp.uint8)
  tokens = jnp.asarray(rng.integers(1, 64, (batch, LENGTH)), jnp.int32)
  lengths = np.array([3, 8, 5][:batch])
  padding = jnp.asarray(np.arange(LENGTH)[None] >= lengths[:, None], jnp.float32)
  return images, jnp.where(padding > 0, 0, tokens), padding


@pytest.mark.parametrize("name", ["tiny/16", "small/16", "base/32", "base/16", "large/16", "huge/16", "huge/32"])
def test_every_named_config_shapes(name):
  config = m3ae.m3ae_config(name)
  size, patch = m3ae.parse_model_name(name)
  width, depth, heads = m3ae.SIZES[size]
  assert (config.width, config.depth, config.heads, config.patch_size) == (width, depth, heads, patch)
  # eval_shape traces without allocating: huge/16 has 670M encoder parameters.
  shapes = jax.eval_shape(lambda: m3ae.init_m3ae(jax.random.PRNGKey(0), config, 256, 64))
  assert shapes["encoder"]["patch_embed"]["kernel"].shape == (patch * patch * 3, width)
  assert shapes["decoder"]["image_head"]["kernel"].shape == (512, patch * patch * 3)
  spec = lambda shape, dtype: jax.ShapeDtypeStruct(shape, dtype)
  for image_size in (128, 256) if name == "base/16" else (256,):
    features = jax.eval_shape(
        lambda p, i, t, m: m3ae.encode_multiscale(p, i, t, m, config=config), shapes["encoder"],
        spec((2, image_size, image_size, 3), jnp.uint8), spec((2, 64), jnp.int32), spec((2, 64), jnp.float32))
    assert features.shape == (2, depth * width) and features.dtype == jnp.float32


def test_model_names():
  assert m3ae.parse_model_name("B/16") == ("base", 16)
  assert m3ae.parse_model_name("H/14") == ("huge", 14)
  assert m3ae.parse_model_name("large") == ("large", 16)
  assert m3ae.m3ae_config("B/32", dtype="bfloat16").dtype == "bfloat16"
  with pytest.raises(ValueError):
    m3ae.m3ae_config("XL/16")


def test_masked_forward_shapes(tiny):
  config, params = tiny
  images, tokens, padding = _inputs()
  forward = jax.jit(lambda *inputs: m3ae.M3AE(config).apply({"params": params}, *inputs, rngs={"masking": key(1)}))
  out = forward(images, tokens, padding)
  patches = (IMAGE // 16) ** 2
  assert out["pixels"].shape == out["target_pixels"].shape == (3, patches, 16 * 16 * 3)
  assert out["logits"].shape == (3, LENGTH, 64)
  np.testing.assert_array_equal(out["image_masked"].sum(1), patches - int(patches * 0.25))
  np.testing.assert_array_equal(out["text_masked"].sum(1), LENGTH - int(LENGTH * 0.25))
  assert set(jax.eval_shape(forward, None, tokens, padding)) == {"logits", "text_masked"}


def test_random_keep_is_a_permutation():
  keep_ids, restore, masked = m3ae.random_keep(key(0), 4, 10, 3)
  x = jnp.arange(40).reshape(4, 10)
  kept = jnp.take_along_axis(x, keep_ids, axis=1)
  dropped_ids = jnp.argsort(masked, axis=1, stable=True)[:, 3:]  # masked positions, in order
  rebuilt = jnp.take_along_axis(jnp.concatenate([kept, jnp.take_along_axis(x, dropped_ids, 1)], 1), restore, 1)
  # Gathering kept-then-dropped with `restore` must give back the original sequence for kept slots.
  np.testing.assert_array_equal(jnp.where(masked == 0, rebuilt, x), x)
  np.testing.assert_array_equal(masked.sum(1), 7)
  np.testing.assert_array_equal(jnp.take_along_axis(masked, keep_ids, 1), 0)
  assert len({tuple(r) for r in np.asarray(keep_ids)}) > 1  # differs across the batch


def test_padding_does_not_change_pooled_features(tiny):
  config, params = tiny
  encode = jax.jit(lambda i, t, m: m3ae.encode_multiscale(params["encoder"], i, t, m, config=config))
  images, tokens, padding = _inputs()
  base = encode(images, tokens, padding)
  garbage = jnp.where(padding > 0, 7, tokens)  # different ids under the padding
  np.testing.assert_allclose(encode(images, garbage, padding), base, atol=1e-6)
  longer = jnp.pad(tokens, ((0, 0), (0, 4)))
  longer_padding = jnp.pad(padding, ((0, 0), (0, 4)), constant_values=1.0)
  np.testing.assert_allclose(encode(images, longer, longer_padding), base, atol=1e-5)
  assert not np.allclose(encode(images, jnp.where(padding > 0, 0, tokens + 1), padding), base, atol=1e-3)


def test_feature_selection_slices_all_layers(tiny):
  config, params = tiny
  images, tokens, padding = _inputs()
  run = jax.jit(lambda selection, text: m3ae.encode_multiscale(
      params["encoder"], images, text, padding, config=config, selection=selection), static_argnums=0)
  every = run("all", tokens)
  width = config.width
  assert every.shape == (3, 3 * width)
  np.testing.assert_allclose(run("last", tokens), every[:, 2 * width:], atol=1e-6)
  np.testing.assert_allclose(run("second_to_last", tokens), every[:, width:2 * width], atol=1e-6)
  np.testing.assert_allclose(run("first:2", tokens), every[:, :2 * width], atol=1e-6)
  np.testing.assert_allclose(run("last:2", tokens), every[:, width:], atol=1e-6)
  image_only = run("all", None)
  assert image_only.shape == every.shape and not np.allclose(image_only, every)


def test_bfloat16_encoding_is_finite_and_close(tiny):
  config, params = tiny
  images, tokens, padding = _inputs()
  bf16 = m3ae.m3ae_config("tiny/16", **TINY, dtype="bfloat16")
  full = jax.jit(lambda: m3ae.encode_multiscale(params["encoder"], images, tokens, padding, config=config))()
  half = jax.jit(lambda: m3ae.encode_multiscale(params["encoder"], images, tokens, padding, config=bf16))()
  assert half.dtype == jnp.float32 and bool(jnp.all(jnp.isfinite(half)))
  np.testing.assert_allclose(half, full, atol=0.1, rtol=0.05)


def _synthetic_pairs(batch, seed):
  """Images: one coloured square on grey; captions name its colour and quadrant (fixed vocab ids)."""
  rng = np.random.default_rng(seed)
  colours = np.array([[220, 30, 30], [30, 200, 30], [30, 30, 220], [220, 220, 30]], np.uint8)
  while True:
    images = np.full((batch, IMAGE, IMAGE, 3), 128, np.uint8)
    tokens = np.zeros((batch, LENGTH), np.int32)
    padding = np.ones((batch, LENGTH), np.float32)
    for b in range(batch):
      colour, row, col = rng.integers(4), rng.integers(2), rng.integers(2)
      images[b, row * 16:(row + 1) * 16, col * 16:(col + 1) * 16] = colours[colour]
      caption = [10, 20 + colour, 30 + row, 40 + col, 11]
      tokens[b, :5], padding[b, :5] = caption, 0.0
    yield images, tokens, padding


def _synthetic_text(batch, seed):
  rng = np.random.default_rng(seed)
  while True:
    colour = rng.integers(4, size=batch)
    tokens = np.stack([np.full(batch, 12), 20 + colour, np.full(batch, 13), 20 + colour], 1).astype(np.int32)
    padding = np.pad(np.zeros((batch, 4), np.float32), ((0, 0), (0, LENGTH - 4)), constant_values=1.0)
    yield np.pad(tokens, ((0, 0), (0, LENGTH - 4))), padding


def test_pretraining_loss_decreases_on_synthetic_pairs():
  config = m3ae.m3ae_config("tiny/16", **TINY)
  optimizer = pretrain.make_optimizer(pretrain.OptimizerConfig(learning_rate=2e-3, warmup_steps=5, weight_decay=0.01))
  logged = []
  params, _, history = pretrain.pretrain(
      pretrain.m3ae_objective(config, np.arange(60)), optimizer, _synthetic_pairs(16, 0), num_steps=80,
      rng=key(0), text_batches=_synthetic_text(16, 1), on_step=lambda s, p, o, m: logged.append(s), log_every=4)
  assert logged == list(range(4, 81, 4))
  assert {"image_loss", "text_loss", "text_only_loss", "grad_norm"} <= set(history[-1])
  assert all(h["all_finite"] == 1.0 for h in history)
  mean = lambda rows, key: np.mean([h[key] for h in rows])
  # The text terms fall fastest; the masked-patch MSE is noisy at this size, so judge the total.
  assert mean(history[-3:], "loss") < 0.5 * mean(history[:3], "loss"), history
  assert mean(history[-3:], "text_loss") < 0.5 * mean(history[:3], "text_loss")
  assert set(params) == {"encoder", "decoder"}


def test_loss_terms_follow_paper_weights(tiny):
  config, params = tiny
  images, tokens, padding = _inputs()
  batch = {"images": images, "tokens": tokens, "padding_mask": padding,
           "text_tokens": tokens, "text_padding_mask": padding}
  loss, metrics = jax.jit(pretrain.m3ae_objective(config).loss)(params, batch, key(3))
  expected = metrics["image_loss"] + 0.5 * metrics["text_loss"] + 0.1 * metrics["text_only_loss"]
  np.testing.assert_allclose(loss, expected, rtol=1e-6)
  assert bool(jnp.isfinite(loss))


def test_contrastive_term_scores_unimodal_encodings_and_leaves_the_encoder_unchanged(tiny):
  plain_config, plain_params = tiny
  config = m3ae.m3ae_config("tiny/16", **TINY, contrastive_loss_weight=0.5, contrastive_dim=16)
  params = jax.jit(lambda k: m3ae.init_m3ae(k, config, IMAGE, LENGTH))(key(0))
  # Only a head is added, and it is dropped with the decoder: the encoder loads into the policy as before.
  assert set(params) == {"encoder", "decoder", "contrastive"}
  assert jax.tree.structure(params["encoder"]) == jax.tree.structure(plain_params["encoder"])
  images, tokens, padding = _inputs()
  out = m3ae.M3AE(config).apply({"params": params}, images, tokens, padding, rngs={"masking": key(3)})
  assert out["image_embedding"].shape == out["text_embedding"].shape == (3, 16)
  np.testing.assert_allclose(jnp.linalg.norm(out["text_embedding"], axis=-1), 1.0, rtol=1e-5)
  # The image embedding reads the whole image (not the masked view): other masking, same embedding.
  again = m3ae.M3AE(config).apply({"params": params}, images, tokens, padding, rngs={"masking": key(4)})
  np.testing.assert_allclose(again["image_embedding"], out["image_embedding"], rtol=1e-5, atol=1e-6)
  batch = {"images": images, "tokens": tokens, "padding_mask": padding}
  loss, metrics = jax.jit(pretrain.m3ae_objective(config).loss)(params, batch, key(3))
  expected = metrics["image_loss"] + 0.5 * metrics["text_loss"] + 0.5 * metrics["contrastive_loss"]
  np.testing.assert_allclose(loss, expected, rtol=1e-6)
  assert metrics["contrastive_loss"] > 0 and bool(jnp.isfinite(loss))
  # The caption alone drives the text embedding: pairing the images with other captions changes the loss.
  swapped = dict(batch, tokens=tokens[::-1], padding_mask=padding[::-1])
  _, other = jax.jit(pretrain.m3ae_objective(config).loss)(params, swapped, key(3))
  assert abs(float(other["contrastive_loss"]) - float(metrics["contrastive_loss"])) > 1e-6
  _, plain = jax.jit(pretrain.m3ae_objective(plain_config).loss)(plain_params, batch, key(3))
  assert "contrastive_loss" not in plain


def test_corpus_vocabulary_softmax_scores_the_same_targets(tiny):
  config, params = tiny
  images, tokens, padding = _inputs()
  batch = {"images": images, "tokens": tokens, "padding_mask": padding}
  full = jax.jit(pretrain.m3ae_objective(config).loss)
  _, reference = full(params, batch, key(3))
  # The whole vocabulary as the corpus is the full softmax.
  _, same = jax.jit(pretrain.m3ae_objective(config, np.arange(config.vocab_size)).loss)(params, batch, key(3))
  np.testing.assert_allclose(same["text_loss"], reference["text_loss"], rtol=1e-6)
  # The data's own ids: the same masked targets under a smaller normaliser, so each target's
  # log-probability rises and the loss falls; the pixels are untouched.
  vocabulary = pretrain.corpus_vocabulary(tokens)
  assert len(vocabulary) < config.vocab_size
  _, corpus = jax.jit(pretrain.m3ae_objective(config, vocabulary).loss)(params, batch, key(3))
  assert 0.0 < corpus["text_loss"] < reference["text_loss"]
  np.testing.assert_allclose(corpus["image_loss"], reference["image_loss"], rtol=1e-6)
  assert corpus["tokens_outside_vocabulary"] == 0 and np.isfinite(corpus["loss"])
  # A corpus that misses a token of the batch: NaN (the loop stops), and the metric says why.
  missing = vocabulary[vocabulary != tokens[0, 1]]
  _, wrong = jax.jit(pretrain.m3ae_objective(config, missing).loss)(params, batch, key(3))
  assert np.isnan(wrong["loss"]) and wrong["tokens_outside_vocabulary"] == np.sum(tokens == tokens[0, 1])
  x = jnp.asarray(np.random.default_rng(0).normal(size=(2, 5, config.decoder_width)), jnp.float32)
  head = m3ae.TokenHead(config.vocab_size)
  head_params = head.init(key(1), x)
  np.testing.assert_allclose(head.apply(head_params, x, jnp.asarray(vocabulary)),
                             head.apply(head_params, x)[..., vocabulary], rtol=1e-6)


def test_decay_mask_only_kernels(tiny):
  _, params = tiny
  mask = pretrain.decay_mask(params)
  flat = dict(jax.tree_util.tree_flatten_with_path(mask)[0])
  names = {tuple(k.key for k in path): v for path, v in flat.items()}
  assert names[("encoder", "transformer", "block_0", "attn", "qkv", "kernel")]
  assert not names[("encoder", "text_embed", "embedding")]
  assert not names[("encoder", "cls_token")]
  assert not names[("encoder", "transformer", "norm", "scale")]
  assert not any(v for k, v in names.items() if k[-1] == "bias")


def test_pretrain_stops_on_non_finite():
  # The loop's contract, on a one-parameter objective whose loss turns NaN at the second step.
  def loss(params, batch, rng):
    value = jnp.sum(params["w"] ** 2) * jnp.where(jnp.mean(batch["tokens"]) > 1, jnp.nan, 1.0)
    return value, {"loss": value}
  objective = pretrain.Objective(lambda rng, batch: {"w": jnp.ones(3)}, loss)
  batches = iter([(np.zeros((2, 4, 4, 3), np.uint8), np.full((2, 4), t), np.zeros((2, 4))) for t in (0, 2)])
  with pytest.raises(FloatingPointError, match="step 2"):
    pretrain.pretrain(objective, pretrain.make_optimizer(pretrain.OptimizerConfig()), batches, 2, key(0))
