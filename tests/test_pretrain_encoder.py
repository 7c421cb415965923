"""Caption scenes and encoder pretraining: captions say what the layout holds, runs resume exactly."""

import dataclasses
import json
import os
import re

import jax
import numpy as np
import orbax.checkpoint as ocp
import pytest

from mjx_instruct import cli
from mjx_instruct.data import captions
from mjx_instruct.tasks import colors
from mjx_instruct.train import pretrain_encoder as pretrain_lib

pytestmark = pytest.mark.xdist_group("pretrain")

TINY = pretrain_lib.PretrainConfig(
    model="tiny/8", width=32, depth=2, heads=2, decoder_width=32, decoder_depth=1, decoder_heads=2,
    image_size=32, text_length=32, scenes=8, batch_size=4, text_batch_size=4, steps=4, warmup_steps=1,
    checkpoint_every=2, probe_scenes=30)


def scene():
  return captions.caption_scene(captions.CaptionSceneConfig(image_size=32))


def test_captions_name_every_object_and_images_show_them():
  layouts, images = scene().render_batch(jax.random.PRNGKey(3), 12)
  assert images.shape == (12, 3, 32, 32, 3) and images.dtype == np.uint8
  rng = np.random.default_rng(0)
  for i in range(12):
    text = captions.caption(layouts, i, rng)
    count = int(layouts.count[i])
    for slot in range(count):
      assert colors.COLOR_NAMES[int(layouts.colour[i, slot])] in text
    for slot in range(count, captions.MAX_OBJECTS):  # hidden objects are never mentioned
      assert not re.search(rf"\b{colors.COLOR_NAMES[int(layouts.colour[i, slot])]}\b", text)
  # Different layouts give different pictures.
  assert np.abs(images[0].astype(int) - images[1].astype(int)).mean() > 1.0


def test_single_object_scenes_and_probe_labels():
  layouts, _ = scene().render_batch(jax.random.PRNGKey(4), 16, max_count=1)
  assert np.all(np.asarray(layouts.count) == 1)
  labels = captions.probe_labels(layouts)
  y = np.asarray(layouts.position)[:, 0, 1]
  np.testing.assert_array_equal(labels["position"] == 2, y > captions.SPAWN_LOW[1] + 2 * (
      captions.SPAWN_HIGH[1] - captions.SPAWN_LOW[1]) / 3)
  with pytest.raises(ValueError, match="max_count"):
    scene().render_batch(jax.random.PRNGKey(4), 2, max_count=0)


def test_max_objects_limits_the_pretraining_scenes():
  from mjx_instruct.data.tokenizer import Tokenizer
  tokenizer = Tokenizer(length=TINY.text_length)
  relation_ids = np.unique(tokenizer(["left right than"])[0][0][:3])  # only captions of 2+ objects relate them
  holds_relation = lambda config: np.isin(
      pretrain_lib.make_caption_data(config, tokenizer, scene()).tokens, relation_ids).any(axis=1)
  assert holds_relation(dataclasses.replace(TINY, scenes=16)).any()
  assert not holds_relation(dataclasses.replace(TINY, scenes=16, max_objects=1)).any()


def test_texts_cut_to_the_token_length_are_counted_and_reported():
  from mjx_instruct.data.tokenizer import Tokenizer
  config = dataclasses.replace(TINY, scenes=16)
  counted = pretrain_lib.make_caption_data(config, Tokenizer(length=12), scene()).truncated
  assert counted["captions"] > 0 and counted["corpus"] > 0 and counted["longest"] > 12
  whole = pretrain_lib.make_caption_data(config, Tokenizer(length=counted["longest"]), scene()).truncated
  assert whole == {"captions": 0, "corpus": 0, "longest": counted["longest"]}


def test_instruction_corpus_holds_task_instructions():
  corpus = captions.instruction_corpus()
  assert "push the maroon button" in corpus and len(corpus) == len(set(corpus)) > 100


def test_resumed_pretraining_equals_uninterrupted_and_config_is_guarded(tmp_path):
  whole = pretrain_lib.pretrain_encoder(TINY, str(tmp_path / "whole"), log=lambda *_: None)
  logged = []
  assert pretrain_lib.pretrain_encoder(TINY, str(tmp_path / "staged"), stop_after=2, log=logged.append,
                                       progress=False) is None
  assert any(m.startswith("pretrain step 2/4: ") and "text_loss" in m for m in logged), logged
  assert any(m.startswith("cut to text_length=32 tokens: ") for m in logged), logged  # the corpus' longest need 39
  staged = pretrain_lib.pretrain_encoder(TINY, str(tmp_path / "staged"), log=lambda *_: None)
  _, a = pretrain_lib.load_encoder(str(tmp_path / "whole"))
  _, b = pretrain_lib.load_encoder(str(tmp_path / "staged"))
  jax.tree.map(lambda x, y: np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6), a, b)
  assert whole["probe"] == staged["probe"]
  check_policy_encoder_starts_from(str(tmp_path / "whole"))
  assert set(whole["probe"]) == {"pretrained", "random_init", "chance"}
  assert whole["grounding"] == staged["grounding"]
  for kind in ("colour", "shape"):
    assert set(whole["grounding"][kind]) == {"matched", "shuffled"}
    assert all(0.0 <= a <= 1.0 for a in whole["grounding"][kind].values())
  with pytest.raises(ValueError, match="different config"):
    pretrain_lib.pretrain_encoder(dataclasses.replace(TINY, steps=5), str(tmp_path / "whole"))
  # A run written before the masking fields existed still resumes under the defaults.
  config_path = tmp_path / "whole" / pretrain_lib.CONFIG_FILE
  old = {k: v for k, v in json.loads(config_path.read_text()).items() if not k.endswith("mask_ratio")}
  config_path.write_text(json.dumps(old))
  assert pretrain_lib.pretrain_encoder(TINY, str(tmp_path / "whole"), log=lambda *_: None)["probe"] == whole["probe"]
  with pytest.raises(ValueError, match="image_mask_ratio"):
    pretrain_lib.pretrain_encoder(dataclasses.replace(TINY, image_mask_ratio=0.5), str(tmp_path / "whole"))
  with pytest.raises(ValueError, match="not a finished pretraining run"):
    pretrain_lib.load_encoder(str(tmp_path / "missing"))



def check_policy_encoder_starts_from(run_dir):
  from mjx_instruct.train import config as config_lib
  from mjx_instruct.train.model import BCModel
  pretrain, loaded = pretrain_lib.load_encoder(run_dir)
  assert list(loaded) == [pretrain.objective]
  config = config_lib.apply_overrides(config_lib.get_config("debug"),
                                      pretrain.encoder_overrides() + [f"encoder.checkpoint={run_dir}"])
  _, frozen = BCModel.create(config, pretrain.image_size).initial_params(jax.random.key(1))
  for a, b in zip(jax.tree.leaves(frozen["encoder"]), jax.tree.leaves(loaded)):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
  # The run's encoder/ folder (raw parameters, no component key) names the same encoder.
  inner = config_lib.apply_overrides(config, [f"encoder.checkpoint={os.path.join(run_dir, pretrain_lib.ENCODER_DIR)}"])
  _, frozen_inner = BCModel.create(inner, pretrain.image_size).initial_params(jax.random.key(1))
  jax.tree.map(np.testing.assert_array_equal, frozen_inner, frozen)
  # A pytree that is not a component dict, or one of another width, is refused before training starts.
  raw = os.path.join(os.path.dirname(run_dir), f"{os.path.basename(run_dir)}-raw")
  checkpointer = ocp.StandardCheckpointer()
  checkpointer.save(raw, loaded[pretrain.objective])
  checkpointer.wait_until_finished()
  with pytest.raises(ValueError, match="not components of this encoder"):
    BCModel.create(config_lib.apply_overrides(config, [f"encoder.checkpoint={raw}"]),
                   pretrain.image_size).initial_params(jax.random.key(1))
  wider = config_lib.apply_overrides(config, [f"encoder.width={2 * (pretrain.width or 64)}"])
  with pytest.raises(ValueError, match="does not match the configured encoder"):
    BCModel.create(wider, pretrain.image_size).initial_params(jax.random.key(1))


def test_a_collapsed_clip_run_stops_with_the_fix_and_keeps_its_checkpoints(tmp_path, capsys):
  # The metrics of the tiny/16 run that collapsed at lr 1e-3 (experiments/RESULTS.md, e6), before and after.
  assert pretrain_lib.contrastive_collapse({"loss": 4.17124, "grad_norm": 0.237}, 64) is None
  assert pretrain_lib.contrastive_collapse({"loss": 4.15888, "grad_norm": 5.3e-5}, 64).startswith("loss 4.1589 is chance")
  assert pretrain_lib.contrastive_collapse({"loss": 4.15888, "grad_norm": 5.3e-5}, 32) is None  # not chance for 32
  out = tmp_path / "collapsing"
  config = dataclasses.replace(TINY, objective="clip", steps=100, checkpoint_every=25, learning_rate=0.1)
  settings = [a for k, v in dataclasses.asdict(config).items() for a in ("--set", f"{k}={v}")]
  assert cli.main(["pretrain", "--out", str(out)] + settings) == 1
  assert re.search(r"collapsed by step 50: loss 1.386\d is chance \(ln 4 = 1.3863\).*Lower learning_rate \(now 0.1",
                   capsys.readouterr().err)
  assert ocp.CheckpointManager(str(out / "checkpoints")).all_steps() == [25]  # step 50 collapsed: not saved
  assert not (out / "summary.json").exists()


def test_clip_rl_encoder_pretrains_on_the_same_pairs_and_loads_into_the_policy(tmp_path, capsys):
  out = str(tmp_path / "clip")
  wanted = dataclasses.replace(TINY, objective="clip", steps=2, width=None, depth=2, heads=2)
  settings = [f"{k}={v}" for k, v in dataclasses.asdict(wanted).items()]  # strings, None and floats alike
  assert cli.main(["pretrain", "--out", out] + [a for kv in settings for a in ("--set", kv)]) == 0
  assert "linear probe" in capsys.readouterr().out
  with open(os.path.join(out, pretrain_lib.CONFIG_FILE)) as f:
    assert pretrain_lib.PretrainConfig(**json.load(f)) == wanted
  with open(os.path.join(out, "summary.json")) as f:
    assert set(json.load(f)["probe"]) == {"pretrained", "random_init", "chance"}
  check_policy_encoder_starts_from(out)
  capsys.readouterr()
  assert cli.main(["pretrain", "--out", str(tmp_path / "bad"), "--set", "steps=none"]) == 2
  assert "steps: expected int, got 'none'" in capsys.readouterr().err
  assert not os.path.exists(tmp_path / "bad")
  with pytest.raises(ValueError, match="unknown objective"):
    pretrain_lib.PretrainConfig(objective="mae")
  with pytest.raises(ValueError, match="objective=clip is contrastive already"):
    pretrain_lib.PretrainConfig(objective="clip", contrastive_loss_weight=1.0)
  with pytest.raises(ValueError, match=r"max_objects must be in 1..3"):
    pretrain_lib.PretrainConfig(max_objects=4)


def test_m3ae_with_the_contrastive_term_pretrains_probes_and_loads_into_the_policy(tmp_path):
  out = str(tmp_path / "m3ae_itc")
  summary = pretrain_lib.pretrain_encoder(dataclasses.replace(TINY, contrastive_loss_weight=1.0, steps=2,
                                                              checkpoint_every=1), out, log=lambda *_: None)
  assert set(summary["probe"]) == {"pretrained", "random_init", "chance"} and "grounding" in summary
  with open(os.path.join(out, "metrics.jsonl")) as f:
    logged = [json.loads(line) for line in f]
  assert all(np.isfinite(row["contrastive_loss"]) and row["contrastive_loss"] > 0 for row in logged)
  check_policy_encoder_starts_from(out)  # the contrastive head is dropped with the decoder


def test_word_grounding_counts_masked_words_with_own_and_other_images():
  # Image b shows "scene b"; the stub reads words correctly only from its own caption's image.
  rows, length = 6, 5
  images = np.arange(rows, dtype=np.uint8)[:, None, None, None] * np.ones((1, 2, 2, 3), np.uint8)
  tokens = np.tile(np.array([7, 100, 8, 101, 0]), (rows, 1))
  padding = np.zeros((rows, length), np.float32)
  padding[:, -1] = 1.0  # padding positions are never counted, even where the id is a word

  def predict(images, tokens, padding, rng):
    own = images[:, 0, 0, 0] == np.arange(rows)
    masked = np.zeros(tokens.shape)
    masked[:, rng % 2::2] = 1.0  # a different masking per rng
    return np.where(own[:, None], tokens, -1), masked

  result = pretrain_lib.word_grounding(predict, images, tokens, padding, {100, 101, 0}, rngs=[0, 1])
  assert result == {"matched": 1.0, "shuffled": 0.0}
  none = pretrain_lib.word_grounding(predict, images, tokens, padding, {5}, rngs=[0])
  assert np.isnan(none["matched"]) and np.isnan(none["shuffled"])
