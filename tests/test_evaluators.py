"""The evaluators: save/load round trips, label texts, the classifier's split rule, and tiny
training runs on a few real Bandai takes that lower the loss and resume exactly."""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np
import pytest
import torch

from smoogpt import skeleton as sk
from smoogpt.data import Take
from smoogpt.eval.retrieval import (LabelTexts, RetrievalConfig, TextMotionRetrieval,
                                    cached_sentence_embeddings, info_nce, join_part_texts)
from smoogpt.evaluators.encoders import pad_batch, window_starts
from smoogpt.evaluators.style_classifier import StyleClassifier, StyleClassifierConfig, classifier_split
from smoogpt.tokenizer import PartTokenizer
from tests.conftest import convert_bandai1_takes
from smoogpt.train.loop import CHECKPOINT_FILE, CURVE_FILE
from smoogpt.train.evaluators import (EvaluatorTrainConfig, RetrievalBatches, RetrievalTrainConfig, StyleTrainConfig,
                                      load_retrieval_recipe, load_style_recipe, train_retrieval,
                                      train_style_classifier)


TINY_RETRIEVAL = RetrievalConfig(d_model=32, layers=1, heads=2, ff_dim=64, dropout=0.1,
                                 num_down=1, latent_dim=32, text_hidden=64, max_frames=40)
TINY_CLASSIFIER = dict(d_model=32, layers=1, heads=2, ff_dim=64, dropout=0.1, num_down=1,
                       crop_frames=40)


class HashEncoder:
    """A stand-in for the sentence encoder: a fixed random unit vector per text (sha256 seed),
    so training tests need not load all-MiniLM-L6-v2."""

    fingerprint = "hash-encoder-v1"

    def __init__(self):
        self.calls = 0

    def encode(self, texts):
        self.calls += 1
        rows = []
        for text in texts:
            seed = int(hashlib.sha256(text.encode()).hexdigest()[:8], 16)
            v = np.random.default_rng(seed).normal(size=384)
            rows.append(v / np.linalg.norm(v))
        return np.asarray(rows, dtype=np.float32).reshape(len(rows), 384)


# Bandai-1 takes (its archive is 7 MB, quick to scan): 6 labels, 4 styles, 5 contents.
REAL_TAKES = ("walk_normal_001", "run_sad_001", "bow_happy_001", "bye_sad_001",
              "dash_tired_001", "walk-back_sad_001", "bow_angry_001", "bye_angry_001")


@pytest.fixture(scope="module")
def real_takes(tmp_path_factory):
    """A few real Bandai-1 takes as `Take`s (split "train"), converted like the dataset build."""
    return convert_bandai1_takes({name: "train" for name in REAL_TAKES}, tmp_path_factory.mktemp("bandai1"))


def _random_features(lengths, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.normal(size=(n, sk.FEATURE_DIM)).astype(np.float32) for n in lengths]


# --- pieces ---------------------------------------------------------------------------------
def test_pad_batch_repeats_last_frame_and_masks_it():
    a, b = np.ones((3, 2)), np.arange(10.0).reshape(5, 2)
    x, mask = pad_batch([a, b], multiple=4)
    assert x.shape == (2, 8, 2) and mask.sum(1).tolist() == [3, 5]
    assert (x[0, 3:] == 1).all() and (x[1, 5:] == b[-1]).all()


def test_window_starts_cover_the_clip():
    assert window_starts(30, 40) == [0]
    starts = window_starts(100, 40)
    assert starts[0] == 0 and starts[-1] == 60 and all(b - a <= 20 for a, b in zip(starts, starts[1:]))


def test_info_nce_masks_same_label_negatives():
    """Orthogonal unit pairs, logits s on the diagonal and 0 elsewhere: a row's loss is
    log(1 + (k - 1) e^-s) for k candidates, and masking a same-label pair removes one."""
    text = torch.eye(4)
    motion = text.clone()
    scale = torch.tensor(2.0)
    masked = info_nce(motion, text, scale, torch.tensor([0, 0, 1, 2]))
    unmasked = info_nce(motion, text, scale)
    k = torch.tensor([3.0, 3.0, 4.0, 4.0])
    assert float(masked) == pytest.approx(
        float(torch.log1p((k - 1) * torch.exp(-scale)).mean()), rel=1e-5)
    assert float(unmasked) == pytest.approx(float(torch.log1p(3 * torch.exp(-scale))), rel=1e-5)


def test_label_texts_combine_aliases_and_phrases():
    texts = LabelTexts({"walk": ("walking", "a person walks")},
                       {"normal": ("", "normally"), "old": ("like an old man",)})
    assert texts.texts("walk", "normal") == ("a person walks", "a person walks normally",
                                             "walking", "walking normally")
    assert texts.canonical("walk", "old") == "walking like an old man"
    assert texts.sample("walk", "old", np.random.default_rng(0)) in texts.texts("walk", "old")


def test_shipped_label_texts_cover_every_bandai_label():
    texts = LabelTexts()
    for content in ("walk", "walk-turn-left", "raise-up-right-hand", "dance-short"):
        for style in ("normal", "old", "elderly", "masculinity", "chimpira"):
            options = texts.texts(content, style)
            assert len(options) >= 20 and all(t == t.strip() and "  " not in t for t in options)


def test_join_part_texts_orders_and_labels_parts():
    parts = {"right_leg": "stands in place", "root": "stays in one spot",
             "left_arm": "waves the left hand "}
    assert join_part_texts(parts) == ("root: stays in one spot; left arm: waves the left hand; "
                                      "right leg: stands in place")


def test_retrieval_batches_draw_part_texts_at_the_configured_share():
    features = _random_features([30, 50, 70])
    labels = np.array([0, 0, 1])
    label_rows = [np.array([0, 1]), np.array([2])]
    embeddings = np.arange(6 * 384, dtype=np.float32).reshape(6, 384)
    take_rows = np.array([3, 4, 5])
    for share, allowed in ((1.0, {3, 4, 5}), (0.0, {0, 1, 2})):
        cfg = RetrievalTrainConfig(batch_size=32, min_seconds=1.0, max_seconds=2.0,
                                   part_text_share=share)
        batches = RetrievalBatches(features, labels, label_rows, embeddings, cfg, 2, take_rows)
        x, mask, text, groups = batches.batch(7)
        rows = set((text[:, 0] // 384).astype(int).tolist())
        assert rows <= allowed and x.shape[1] % 2 == 0 and mask.any(1).all()
        again = batches.batch(7)
        assert np.array_equal(again[0], x) and np.array_equal(again[2], text)  # pure in step


def test_sentence_embedding_cache_encodes_each_text_once(tmp_path):
    encoder = HashEncoder()
    path = tmp_path / "emb.npz"
    first = cached_sentence_embeddings(["b", "a"], encoder, path)
    again = cached_sentence_embeddings(["a", "c", "b"], encoder, path)
    assert np.array_equal(first[0], again[2]) and np.array_equal(first[1], again[0])
    assert encoder.calls == 2           # the second call encoded only "c"
    assert np.array_equal(cached_sentence_embeddings(["c"], HashEncoder(), path)[0], again[1])


def test_classifier_split_rule():
    def take(i, dataset, style, split):
        return Take(f"dataset-{dataset}_walk_{style}_{i:03d}", dataset, "walk", style, split,
                    np.zeros((1, sk.FEATURE_DIM)), np.zeros((1, sk.NUM_JOINTS, 3)))
    takes = ([take(i, 2, "elderly", "heldout_test") for i in range(10)]
             + [take(i, 1, "old", "heldout_test") for i in range(3)]
             + [take(0, 2, "normal", "train"), take(1, 2, "normal", "val"),
                take(2, 2, "normal", "test"), take(0, 1, "happy", "val")])
    split = classifier_split(takes)
    test_ids = {t.take_id for t in split["test"]}
    assert sum("elderly" in t for t in test_ids) == 2 and sum("old_" in t for t in test_ids) == 1
    assert "dataset-2_walk_normal_002" in test_ids
    assert [t.take_id for t in split["val"]] == ["dataset-2_walk_normal_001"]
    assert "dataset-1_walk_happy_000" in {t.take_id for t in split["train"]}  # Bandai-1 val trains
    assert classifier_split(list(reversed(takes)))["test"] == split["test"]  # order-free


def test_shipped_recipes_load():
    model, train = load_retrieval_recipe("configs/retrieval.json")
    assert model.latent_dim == 256 and train.threads == 1
    fields, train = load_style_recipe("configs/style_classifier.json")
    assert "labels" not in fields and train.mirror


# --- save / load ------------------------------------------------------------------------------
def test_retrieval_save_load_round_trip(tmp_path):
    torch.manual_seed(0)
    model = TextMotionRetrieval(TINY_RETRIEVAL, np.full(sk.FEATURE_DIM, 0.5), np.full(sk.FEATURE_DIM, 2.0))
    model.save_pretrained(tmp_path)
    loaded = TextMotionRetrieval.from_pretrained(tmp_path)
    assert loaded.config == model.config
    assert torch.equal(loaded.mean, model.mean) and torch.equal(loaded.std, model.std)
    for name, tensor in model.state_dict().items():
        expected = tensor if name in ("mean", "std", "log_scale") else tensor.half().float()
        assert torch.equal(loaded.state_dict()[name], expected), name
    motions = _random_features([37, 90])          # 90 > max_frames: windowed
    model.load_state_dict(loaded.state_dict())    # same fp16-rounded weights
    a, b = model.encode_motion(motions), loaded.encode_motion(motions)
    assert a.shape == (2, 32) and np.allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-5)
    assert np.allclose(a, b, atol=1e-6)
    sentences = HashEncoder().encode(["x", "y", "z"])
    assert np.allclose(model.project_sentences(sentences), loaded.project_sentences(sentences), atol=1e-6)


def test_classifier_save_load_round_trip(tmp_path):
    torch.manual_seed(0)
    config = StyleClassifierConfig(labels=("happy", "normal", "old"), **TINY_CLASSIFIER)
    model = StyleClassifier(config)
    model.save_pretrained(tmp_path)
    loaded = StyleClassifier.from_pretrained(tmp_path)
    assert loaded.config == config and loaded.labels == ("happy", "normal", "old")
    model.load_state_dict(loaded.state_dict())
    motions = _random_features([12, 40, 130], seed=1)
    labels_a, probs_a = model.predict(motions)
    labels_b, probs_b = loaded.predict(motions)
    assert labels_a == labels_b and probs_a.shape == (3, 3)
    assert np.allclose(probs_a, probs_b, atol=1e-6) and np.allclose(probs_a.sum(1), 1.0, atol=1e-5)


def test_loading_a_wrong_folder_is_a_clear_error(tmp_path):
    from smoogpt.errors import InputError

    with pytest.raises(InputError, match="not a saved"):
        TextMotionRetrieval.from_pretrained(tmp_path)
    StyleClassifier(StyleClassifierConfig(labels=("a", "b"), **TINY_CLASSIFIER)).save_pretrained(tmp_path)
    with pytest.raises(InputError, match="smoogpt-text-motion-retrieval"):
        TextMotionRetrieval.from_pretrained(tmp_path)


def test_encode_text_with_the_real_sentence_encoder():
    model = TextMotionRetrieval(TINY_RETRIEVAL)
    emb = model.encode_text(["a person walks forward angrily", "waving the left hand"])
    assert emb.shape == (2, 32) and np.allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)


# --- training on real takes -------------------------------------------------------------------
def _mean_loss(history, first: bool, n: int = 5) -> float:
    losses = [h["loss"] for h in history]
    return float(np.mean(losses[:n] if first else losses[-n:]))


def test_retrieval_training_lowers_the_loss_and_resumes_exactly(real_takes, tmp_path):
    train_cfg = RetrievalTrainConfig(steps=30, batch_size=16, lr=3e-3, warmup_steps=0,
                                     val_every=1000, checkpoint_every=15, log_every=1,
                                     min_seconds=1.0, max_seconds=2.0)
    takes = {"train": real_takes}
    # One text per label ("walk sad"), so 30 steps suffice to tie the random hash vectors
    # to the motions.
    texts = LabelTexts({t.content: (t.content,) for t in real_takes},
                       {t.style: (t.style,) for t in real_takes})
    common = dict(takes=takes, sentence_encoder=HashEncoder(), eval_splits=(), label_texts=texts)
    full = train_retrieval(TINY_RETRIEVAL, train_cfg, tmp_path / "full",
                           export_dir=tmp_path / "export", **common)
    history = torch.load(tmp_path / "full" / CHECKPOINT_FILE, weights_only=False)["history"]
    assert _mean_loss(history, True) > 1.3 * _mean_loss(history, False)
    assert (tmp_path / "full" / CURVE_FILE).is_file() and full.export_dir is not None

    train_retrieval(TINY_RETRIEVAL, train_cfg, tmp_path / "split", max_steps=15, **common)
    resumed = train_retrieval(TINY_RETRIEVAL, train_cfg, tmp_path / "split", **common)
    assert resumed.step == 30
    exported = TextMotionRetrieval.from_pretrained(tmp_path / "export").state_dict()
    split_state = torch.load(tmp_path / "split" / CHECKPOINT_FILE, weights_only=False)["model"]
    for name, tensor in split_state.items():   # the export is fp16: compare rounded weights
        expected = tensor if name in ("mean", "std", "log_scale") else tensor.half().float()
        assert torch.equal(exported[name], expected), name


def test_style_classifier_training_lowers_the_loss(real_takes, tmp_path):
    """Labels the network can learn from a few takes (locomotion "tired", gestures "happy");
    one take is held back as the classifier-test set."""
    from smoogpt.data import LOCOMOTION_CONTENTS

    takes = [replace(t, style="tired" if t.content in LOCOMOTION_CONTENTS else "happy",
                     split="test" if i == 0 else "train") for i, t in enumerate(real_takes)]
    train_cfg = StyleTrainConfig(steps=30, batch_size=16, lr=3e-3, warmup_steps=0,
                                 val_every=1000, checkpoint_every=30, log_every=1,
                                 label_smoothing=0.0)
    result = train_style_classifier(TINY_CLASSIFIER, train_cfg, tmp_path / "run", takes=takes,
                                    export_dir=tmp_path / "export")
    history = torch.load(tmp_path / "run" / CHECKPOINT_FILE, weights_only=False)["history"]
    assert _mean_loss(history, True) > 1.3 * _mean_loss(history, False)
    assert result.validity["takes"] == 1 and (tmp_path / "run" / "confusion.png").is_file()
    clf = StyleClassifier.from_pretrained(tmp_path / "export")
    assert clf.labels == ("happy", "tired")
    assert result.validity["accuracy"] in (0.0, 1.0)


def test_generated_form_is_one_rigid_motion_of_the_take_length(real_takes):
    """What the classifier is also trained and checked on: a real take through a tokenizer as
    a generator ships it — same length, finite, every bone one length in every frame."""
    from smoogpt.motion.representation import joints_from_features
    from tests.tiny import tiny_tokenizer

    take = real_takes[0]
    generated = tiny_tokenizer().reconstruct_as_generated(take.features)
    assert generated.shape == take.features.shape and np.isfinite(generated).all()
    joints = joints_from_features(generated)
    bones = np.linalg.norm(joints[:, 1:] - joints[:, list(sk.PARENTS[1:])], axis=-1)
    assert float((bones.max(0) - bones.min(0)).max()) < 1e-4
    assert not np.allclose(generated, take.features, atol=1e-3)   # an untrained tokenizer changes it


def test_style_classifier_trains_on_generated_forms_and_reports_them(real_takes, tmp_path):
    """With generated_form_tokenizer, the test measurement is repeated on the test takes as that
    tokenizer ships them, with its fingerprint; a folder that is not a tokenizer is refused."""
    from smoogpt.data import LOCOMOTION_CONTENTS
    from smoogpt.errors import InputError
    from tests.tiny import tiny_tokenizer

    tokenizer = tiny_tokenizer()
    tokenizer.save_pretrained(tmp_path / "tokenizer")
    takes = [replace(t, style="tired" if t.content in LOCOMOTION_CONTENTS else "happy",
                     split="test" if i == 0 else "train") for i, t in enumerate(real_takes)]
    common = dict(steps=4, batch_size=8, lr=3e-3, warmup_steps=0, val_every=1000, checkpoint_every=4)
    cfg = StyleTrainConfig(**common, generated_form_tokenizer=str(tmp_path / "tokenizer"))
    result = train_style_classifier(TINY_CLASSIFIER, cfg, tmp_path / "run", takes=takes)
    generated = result.validity["generated_form"]
    assert generated["takes"] == 1 and generated["accuracy"] in (0.0, 1.0)
    assert generated["tokenizer"] == PartTokenizer.from_pretrained(tmp_path / "tokenizer").fingerprint()
    with pytest.raises(InputError, match="not a part-tokenizer folder"):
        train_style_classifier(TINY_CLASSIFIER, StyleTrainConfig(**common, generated_form_tokenizer=str(tmp_path / "nope")),
                               tmp_path / "run2", takes=takes)


def test_a_seen_styles_only_classifier_never_learns_a_heldout_style(real_takes, tmp_path):
    """The pipeline's own recogniser (seen_styles_only) drops the held-out styles' takes."""
    takes = [replace(t, style=("old", "sad", "happy")[i % 3], split="test" if i == 0 else "train")
             for i, t in enumerate(real_takes)]
    cfg = StyleTrainConfig(steps=2, batch_size=4, warmup_steps=0, val_every=1000, checkpoint_every=2,
                           mirror=False, seen_styles_only=True)
    train_style_classifier(TINY_CLASSIFIER, cfg, tmp_path / "run", takes=takes, export_dir=tmp_path / "export")
    assert StyleClassifier.from_pretrained(tmp_path / "export").labels == ("happy", "sad")


def test_train_config_rejects_bad_values():
    from smoogpt.errors import InputError

    with pytest.raises(InputError):
        EvaluatorTrainConfig(steps=0)
    with pytest.raises(InputError, match="unknown"):
        RetrievalTrainConfig.from_dict({"stepz": 3})
