"""The evaluation suite: protocol builders and the retrieval baseline on real Bandai-1 takes,
R-Precision against a text bank on known cases, exact reuse of shared reasoning, and a quick
`bench all` run on a tiny untrained pipeline with the shipped evaluators (shape, keys and
row names of the results; no thresholds: the tiny models' motion is meaningless)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.data import HELDOUT_STYLES, LOCOMOTION_CONTENTS, Take
from smoogpt.errors import InputError
from smoogpt.eval import protocols
from smoogpt.eval.bench import suite, suite_report
from smoogpt.eval.baselines import RetrievalBaseline, using_baseline
from smoogpt.eval.methods import method_names, run_method
from tests.conftest import convert_bandai1_takes


REPO = Path(__file__).resolve().parents[1]
EVALUATORS = REPO / "assets" / "evaluators"
# Bandai-1 takes with the splits the benchmark reads: seen styles in train/test, held-out
# styles (old, giant) only in heldout_test, as in the real dataset.
SPLIT_OF = {
    "walk_normal_001": "train", "walk_sad_001": "train", "run_angry_001": "train",
    "bow_happy_001": "train", "run_sad_001": "train", "walk_happy_001": "train",
    "walk_angry_001": "test", "walk_angry_002": "test", "bow_sad_001": "test",
    "run_happy_001": "test", "walk_normal_002": "test",
    "walk_old_001": "heldout_test", "run_old_001": "heldout_test",
    "bow_giant_001": "heldout_test", "walk_giant_001": "heldout_test",
}


@pytest.fixture(scope="module")
def takes(tmp_path_factory) -> list[Take]:
    """The SPLIT_OF takes converted like the dataset build (BVH → 20 fps features, joints)."""
    return convert_bandai1_takes(SPLIT_OF, tmp_path_factory.mktemp("bandai1"))


@pytest.fixture(scope="module")
def encoder():
    from smoogpt.text.grounding import SentenceEncoder

    return SentenceEncoder()


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    """A tiny untrained pipeline, built like tests/test_pipeline.py's. Its part texts are
    capped at 16 pieces: untrained, it writes every text to the cap, and two sets of six
    48-piece texts overflow the 512-token compose prompt (a trained model stops earlier)."""
    from tests.tiny import tiny_pipeline

    model = tiny_pipeline(tmp_path_factory.mktemp("tok"))
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("smoogpt.pipeline.MAX_PART_TOKENS", 16)
        yield model


# --- protocols ------------------------------------------------------------------------------
def test_prompts_follow_the_protocol_rules(takes):
    prompts = protocols.build_prompts(takes, per_seed=2, seeds=(0, 1, 2))
    by_id = {t.take_id: t for t in takes}
    assert set(prompts) == set(protocols.PROTOCOLS)
    for name, found in prompts.items():
        assert [p.seed for p in found] == [0, 0, 1, 1, 2, 2], name
        for p in found:
            real = by_id[p.real_take_id]
            assert (real.content, real.style, real.dataset) == (p.content, p.style, p.dataset)
            assert real.split == ("heldout_test" if p.kind == "heldout" else "test")
            assert (p.style in HELDOUT_STYLES) == (p.kind == "heldout") and p.style != "normal"
            assert p.content_text in protocols.content_sentences(p.content)
            assert protocols.MIN_SECONDS <= p.seconds <= protocols.MAX_SECONDS
            assert abs(p.seconds * sk.FPS / 4 - round(p.seconds * sk.FPS / 4)) < 1e-9  # whole tokens
            if p.guidance == "text":
                assert p.style_text == protocols.user_style_text(p.style) and p.reference_take_id is None
            else:
                reference = by_id[p.reference_take_id]
                assert p.style_text is None and reference.style == p.style
                # every label here has a take of its style with another content
                assert reference.content != p.content
                assert reference.split != "test" or p.kind == "seen"
    # text and motion protocols of one kind and seed ask for the same labels and phrasings
    for kind in ("seen", "heldout"):
        text, motion = prompts[f"text-{kind}"], prompts[f"motion-{kind}"]
        assert [(p.seed, p.label, p.content_text, p.real_take_id) for p in text] == \
               [(p.seed, p.label, p.content_text, p.real_take_id) for p in motion]
    # half locomotion: with 2 per seed, one walk/run and one bow label whenever both exist
    for p_seed in (0, 1, 2):
        seen = [p for p in prompts["text-seen"] if p.seed == p_seed]
        assert sorted(p.locomotion for p in seen) == [False, True]
    assert protocols.build_prompts(takes, per_seed=2, seeds=(0, 1, 2)) == prompts   # pure


def test_seen_reference_falls_back_to_train_and_heldout_stays_heldout(takes):
    prompts = protocols.build_prompts(takes, per_seed=10, seeds=(0,))
    by_id = {t.take_id: t for t in takes}
    walk_angry = next(p for p in prompts["motion-seen"] if p.label == ("walk", "angry"))
    # test has no angry take of another content, so the reference comes from train
    assert walk_angry.reference_take_id == "dataset-1_run_angry_001"
    assert {by_id[p.reference_take_id].split for p in prompts["motion-heldout"]} == {"heldout_test"}
    assert {p.label for p in prompts["text-seen"]} == {("walk", "angry"), ("bow", "sad"), ("run", "happy")}


def test_draw_labels_balances_locomotion():
    moving = [(1, c, s) for c in ("walk", "run") for s in ("a", "b", "c")]
    other = [(1, c, s) for c in ("bow", "guide") for s in ("a", "b", "c")]
    rng = np.random.default_rng(0)
    for count, expected in ((4, 2), (3, 2), (1, 1)):
        chosen = protocols.draw_labels(moving + other, count, rng)
        assert len(set(chosen)) == count
        assert sum(c in LOCOMOTION_CONTENTS for _, c, _ in chosen) == expected
    only_one = protocols.draw_labels(moving[:1] + other, 4, rng)
    assert sum(c in LOCOMOTION_CONTENTS for _, c, _ in only_one) == 1 and len(only_one) == 4
    assert protocols.draw_labels(moving, 50, rng) == sorted(moving)


def test_lengths_and_user_texts():
    assert protocols.clip_seconds([100]) == 5.0
    assert protocols.clip_seconds([10, 20]) == 2.0 and protocols.clip_seconds([500]) == 6.0
    assert protocols.clip_seconds([97]) == 4.8            # 4.85 s → whole 0.2 s tokens
    assert protocols.user_style_text("not-confident") == "not confident"
    assert protocols.content_sentences("byebye")          # no "a person" alias: longer aliases
    features = np.arange(200 * 3).reshape(200, 3)
    assert np.array_equal(protocols.centre_crop(features, 2.0), features[80:120])
    assert protocols.centre_crop(features, 20.0) is features


# --- retrieval baseline -----------------------------------------------------------------------
def test_retrieval_baseline_returns_the_nearest_training_take(takes, encoder):
    baseline = RetrievalBaseline([t for t in takes if t.split == "train"], encoder=encoder)
    assert baseline.retrieve("a person walks forward sadly").label == ("walk", "sad")
    assert baseline.retrieve("a person runs forward in an angry way").label == ("run", "angry")
    assert baseline.retrieve("a person bows happily").label == ("bow", "happy")
    assert "retrieval" in method_names()
    with using_baseline(baseline):
        result = run_method("retrieval", None, content="a person walks forward", style="sad",
                            seconds=2.0, seed=0)
        with pytest.raises(InputError):
            run_method("retrieval", None, content="a person walks forward",
                       style_motion=np.zeros((40, sk.FEATURE_DIM)), seconds=2.0)
    walk_sad = next(t for t in takes if t.take_id == "dataset-1_walk_sad_001")
    assert result.method == "retrieval" and result.parts is None
    assert result.global_text == "a person walks forward in a sad way"
    assert np.array_equal(result.features, protocols.centre_crop(walk_sad.features, 2.0))
    assert result.joints.shape == (40, sk.NUM_JOINTS, 3)
    with pytest.raises(ValueError, match="train"):
        RetrievalBaseline(takes, encoder=encoder)   # test and held-out takes would leak answers


# --- scoring pieces ---------------------------------------------------------------------------
def test_r_precision_against_bank_known_cases():
    bank = np.eye(10)
    own = np.arange(10)
    assert suite.r_precision_against_bank(bank, own, bank, (1, 3), pool_size=8) == {1: 1.0, 3: 1.0}
    # each motion opposite its own text: every distractor (distance √2) beats it (distance 2)
    assert suite.r_precision_against_bank(-bank, own, bank, (1, 3), pool_size=8) == {1: 0.0, 3: 0.0}
    # same draw keys → same pools, whatever the order of the motions
    mixed = bank[[3, 1, 2]] * 0.5 + bank[[4, 5, 6]] * 0.5
    a = suite.r_precision_against_bank(mixed, [3, 1, 2], bank, (1,), 5, seed=1, draw_keys=[7, 8, 9])
    b = suite.r_precision_against_bank(mixed[::-1], [2, 1, 3], bank, (1,), 5, seed=1, draw_keys=[9, 8, 7])
    assert a == b
    with pytest.raises(ValueError):
        suite.r_precision_against_bank(bank, own, bank[:4], pool_size=8)


def test_style_families_merge_only_same_style_names():
    assert suite.style_family("elderly") == suite.style_family("old") == "old"
    assert suite.style_family("exhausted") == "tired" and suite.style_family("angry") == "angry"


def test_shared_reasoning_gives_the_same_answers_once(pipeline):
    shared = suite.with_shared_reasoning(pipeline)
    calls = []
    original = type(pipeline).reason_with_model     # what reason_content asks without a grounded reasoner

    def counting(self, *args, **kwargs):
        calls.append(1)
        return original(self, *args, **kwargs)

    shared.reason_with_model = suite._memoized(counting.__get__(shared))
    first = shared.reason_content("a person walks forward", seed=0)
    again = shared.reason_content("a person walks forward", seed=0)
    assert len(calls) == 1 and again == first
    assert first == pipeline.reason_content("a person walks forward", seed=0)
    content, style = first.parts, pipeline.reason_style("old").parts
    assert shared.compose(content, style) == pipeline.compose(content, style)
    assert "reason" not in vars(pipeline) and "compose" not in vars(pipeline)


# --- the whole run ----------------------------------------------------------------------------
ROW_KEYS = {"method", "protocol", "sra_l", "sra_l_ci", "sra", "sra_ci", "mm_dist", "mm_dist_ci",
            "r_precision_top3", "r_precision_top3_ci", "clip_score", "clip_score_ci", "fs_ratio",
            "fs_ratio_ci", "n", "n_per_seed", "seeds", "failed", "per_seed"}


@pytest.fixture(scope="module")
def evaluators():
    from smoogpt.eval.retrieval import TextMotionRetrieval
    from smoogpt.evaluators.style_classifier import StyleClassifier

    return (TextMotionRetrieval.from_pretrained(EVALUATORS / "retrieval"),
            StyleClassifier.from_pretrained(EVALUATORS / "style_classifier"))


def test_quick_bench_on_a_tiny_pipeline(pipeline, takes, encoder, evaluators, tmp_path):
    retrieval, classifier = evaluators
    retrieval.sentence_encoder = encoder
    # 2 s references: the tiny text tokenizer spends several pieces per motion token
    config = suite.BenchConfig(per_seed=2, seeds=(0, 1, 2), latency_prompts=1, reference_seconds=2.0)
    results = suite.run_benchmark(pipeline, retrieval, classifier, takes, config, encoder=encoder,
                                  quick=True, progress=False)
    written = suite_report.write_outputs(results, tmp_path / "results.json", tmp_path / "results.md")
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["quick"] is True
    rows = {(r["method"], r["protocol"]): r for r in data["rows"]}
    text_methods = {"real", "smoogpt", "smoogpt-no-constraints", "smoogpt-no-compose", "global-text", "retrieval"}
    for protocol in protocols.PROTOCOLS:
        expected = text_methods if protocol.startswith("text") else text_methods - {"global-text", "retrieval"}
        assert {m for m, p in rows if p == protocol} == expected, protocol
    for row in data["rows"]:
        assert ROW_KEYS <= set(row)
        assert row["method"] in suite.METHODS and row["protocol"] in protocols.PROTOCOLS
        assert row["n"] + row["failed"] == 2 * 3 and row["n_per_seed"] == 2
        assert 0 <= row["sra"] <= 1 and 0 <= row["r_precision_top3"] <= 1 and row["mm_dist"] >= 0
        assert len(row["per_seed"]["sra"]) == len(row["seeds"])
        assert ("sra_heldout" in row) == row["protocol"].endswith("heldout")
    # no diffusion head and no stage-2-only LM here: both rows reported missing, with reasons
    missing = {m["method"]: m for m in data["missing"]}
    assert {"smoogpt-no-pretrain", "smoogpt-no-diffusion"} <= set(missing)
    assert not {"smoogpt-no-pretrain", "smoogpt-no-diffusion"} & {m for m, _ in rows}
    assert "--no-pretrain-lm" in missing["smoogpt-no-pretrain"]["reason"]
    assert set(data["evaluators"]) >= {"retrieval_r_precision_top3_real", "style_accuracy_real",
                                       "style_accuracy_generated_form"}
    generated = data["evaluators"]["style_accuracy_generated_form"]
    assert 0 <= generated["all"] <= 1 and 0 <= generated["locomotion"] <= 1
    assert {"text style", "motion style", "global-text", "retrieval"} <= set(data["latency"]["stages"])
    # the real row is the real takes themselves: retrieval of real sad/angry/happy takes is
    # scored on the same prompts as the methods, and the retrieval baseline's answers are noted
    assert rows[("retrieval", "text-seen")]["retrieved"]
    markdown = (tmp_path / "results.md").read_text()
    for table in suite.TABLES:
        assert table.title in markdown and (tmp_path / f"results_{table.name}.png").stat().st_size > 0
    assert "smoogpt-no-pretrain" in markdown and "## Discussion" in markdown and "quick run" in markdown
    assert "as the tokenizer and rigid fit ship them" in markdown
    assert set(written) >= {"json", "markdown", "figure_text", "figure_motion", "figure_ablations", "figure_confusion"}
    assert "## Style confusion of generated motions" in markdown and "results_confusion.png" in markdown
    assert {t["name"] for t in data["targets"]} >= {f"{p} SRA-L of smoogpt minus smoogpt-no-constraints"
                                                    for p in protocols.PROTOCOLS} | {
        "text-heldout: generated elderly walks the style classifier reads as elderly or old"}


def test_the_confusion_matrix_counts_what_the_classifier_read():
    row = {"predicted_styles_locomotion": {"elderly->old": 2, "elderly->masculine": 1, "active->active": 3}}
    asked, said, counts = suite_report.confusion_of(row)
    assert asked == ["active", "old"] and said == ["active", "old", "masculinity"]   # families merged
    assert counts.tolist() == [[3, 0, 0], [0, 2, 1]]


def test_ablation_rows_run_when_their_models_are_given(pipeline, takes, encoder, evaluators):
    """With a diffusion head loaded and a second language model given, the
    smoogpt-no-diffusion and smoogpt-no-pretrain rows are measured instead of missing."""
    import copy

    from tests.tiny import tiny_head

    retrieval, classifier = evaluators
    retrieval.sentence_encoder = encoder
    with_head = copy.copy(pipeline)
    with_head.diffusion = tiny_head(pipeline.tokenizer)
    with_head.diffusion.adapter_steps.fill_(1)   # as if its style adapter were trained (motion protocols)
    config = suite.BenchConfig(per_seed=1, seeds=(0, 1), latency_prompts=0, reference_seconds=2.0)
    results = suite.run_benchmark(with_head, retrieval, classifier, takes, config, encoder=encoder,
                                  no_pretrain_pipeline=with_head, progress=False)
    rows = {(r["method"], r["protocol"]) for r in results["rows"]}
    for method in ("smoogpt-no-pretrain", "smoogpt-no-diffusion"):
        assert {(method, p) for p in protocols.PROTOCOLS} <= rows
    assert not {"smoogpt-no-pretrain", "smoogpt-no-diffusion"} & {m["method"] for m in results["missing"]}
    assert results["diffusion_head"] is True
    # the same models twice answer identically: the paired differences are exactly zero
    same = [c for c in results["comparisons"] if c["baseline"] == "smoogpt-no-pretrain"]
    assert same and all(c["difference"] == 0 for c in same)


def test_bench_all_command_is_registered():
    from smoogpt.cli import build_parser

    args = build_parser().parse_args(["bench", "all", "--quick", "--json", "x.json",
                                      "--no-pretrain-lm", "runs/lm2"])
    assert args.quick and args.json == Path("x.json") and args.no_pretrain_lm == Path("runs/lm2")
    assert args.func.__name__ == "run_bench_all"


def test_every_method_gets_a_bar_of_its_own_colour(tmp_path):
    """A figure per table with every method the suite knows (eleven: more than tab10's colours)."""
    rows = [{"method": m, "protocol": p, **{k: 0.5 for k in suite.TABLE_METRICS},
             **{f"{k}_ci": 0.1 for k in suite.TABLE_METRICS}} for m in suite.METHODS for p in protocols.PROTOCOLS]
    figures = suite_report.plot_tables({"rows": rows, "quick": False}, tmp_path, "results")
    assert set(figures) == {t.name for t in suite.TABLES} and all(p.stat().st_size > 0 for p in figures.values())
    assert len(suite.METHODS) > 10
