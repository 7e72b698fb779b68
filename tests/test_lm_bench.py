"""The LM benchmark's measurements on a tiny untrained pipeline and a synthetic walk: the
numbers are what their definitions say (targets agree with themselves, the tokenizer floor
is the error of decoding the real tokens, token accuracy of the real tokens is 1)."""

from __future__ import annotations

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.data import Take
from smoogpt.eval.bench import lm as lm_bench
from smoogpt.lm.prompts import InMemoryTokenSource
from smoogpt.motion.representation import features_from_joints, joints_from_features
from smoogpt.render.synthetic import synthetic_walk
from smoogpt.text.describer import describe


@pytest.fixture(scope="module")
def walk(pipeline):  # noqa: F811
    features = features_from_joints(synthetic_walk(161)).astype(np.float32)[:160]
    take = Take("synthetic_walk", 1, "walk", "normal", "test", features, joints_from_features(features))
    tokens = {p: c.cpu().numpy() for p, c in pipeline.tokenizer.encode(features).items()}
    source = InMemoryTokenSource({take.take_id: tokens})
    texts = describe(features[:80])
    sources = {p: take.take_id for p in sk.PART_NAMES}
    meta = {"take_id": take.take_id, "content": "walk", "style": "normal", "kind": "take"}
    records = {
        "reason_motion": {"task": "reason", "source": "motion", "token_sources": sources, "window": [0, 80],
                          "target_parts": texts["parts"], "split": "test", "meta": meta},
        "compose": {"task": "compose", "content_parts": texts["parts"], "style_parts": texts["parts"],
                    "target_parts": texts["parts"], "split": "test", "meta": meta},
        "generate": {"task": "generate", "global": None, "parts": texts["parts"], "token_sources": sources,
                     "window": [0, 80], "split": "test", "meta": meta},
    }
    return take, source, records, texts


def test_part_text_quality_of_an_untrained_model(pipeline, walk):  # noqa: F811
    take, source, records, texts = walk
    result = lm_bench.part_text_quality(pipeline, [records["reason_motion"], records["compose"]], source,
                                        progress=False)
    assert result["n"] == 2 and set(result["chrf"]) == set(sk.PART_NAMES)
    assert all(0.0 <= v <= 100.0 for v in result["chrf"].values())
    # the describer's texts of a walk say it moves forward: the targets pass their own check
    assert result["property_agreement_targets"]["share"] == 1.0
    assert result["property_agreement_targets"]["per_property"] == {"moving forward": 1.0}


def test_generation_quality_floor_is_the_tokenizer_error(pipeline, walk):  # noqa: F811
    take, source, records, _ = walk
    result = lm_bench.generation_quality(pipeline, [records["generate"]], source, {take.take_id: take},
                                         progress=False)
    assert result["n"] == 1 and 0.0 <= result["token_accuracy_mean"] <= 1.0
    real = source.tokens(take.take_id)
    _, joints = lm_bench._decode(pipeline, {p: real[p][:20] for p in sk.PART_NAMES})
    floor = lm_bench._root_aligned_mpjpe_mm(joints, take.joints[:80])
    assert result["mpjpe_root_aligned_mm_tokenizer_floor"] == pytest.approx(floor)
    assert result["mpjpe_root_aligned_mm"] > 0


def test_root_aligned_mpjpe_ignores_translation():
    joints = synthetic_walk(30)
    assert lm_bench._root_aligned_mpjpe_mm(joints, joints + np.array([1.0, 0.0, 2.0])) == pytest.approx(0.0)
    shifted = joints.copy()
    shifted[:, 5] += np.array([0.0, 0.01, 0.0])
    assert lm_bench._root_aligned_mpjpe_mm(joints, shifted) == pytest.approx(10.0 / sk.NUM_JOINTS)


def test_speed_reports_every_stage(pipeline):  # noqa: F811
    result = lm_bench.speed(pipeline, repeats=1, seconds=1.0)
    assert result["runs"] == len(lm_bench.SPEED_PROMPTS)
    assert {"reason", "compose", "generate_tokens", "decode", "total"} <= set(result["median_seconds"])
    assert result["end_to_end_ratio"] == pytest.approx(result["end_to_end_median_seconds"] / 1.0)


def test_examples_are_drawn_and_tabulated(pipeline, tmp_path):  # noqa: F811
    examples = lm_bench.write_examples(pipeline, tmp_path, seconds=1.0,
                                       prompts=(("a person walks forward", "old"),))
    assert (tmp_path / examples[0]["strip"]).stat().st_size > 1000
    assert examples[0]["style_source"] == "lexicon" and examples[0]["grounded_to"] == "Old"
    markdown = lm_bench.examples_markdown(examples, image_prefix="lm_examples/")
    assert "![example 1](lm_examples/example_1.png)" in markdown
    assert markdown.count("\n| ") == 1 + len(sk.PART_NAMES)   # header + one row per part


def test_style_effect_sets_generated_beside_real_walks(pipeline):  # noqa: F811
    from smoogpt.motion.kinematics import measure

    real_walk = synthetic_walk(121)
    rows = lm_bench.style_effect_probe(pipeline, seconds=1.0, seeds=2, real_walks={"normal": [real_walk]},
                                       probes=(("normal", "normal"), ("old", "old")), composers=("rules",),
                                       progress=False)
    assert [(r["style"], r["composer"], r["pace_control"]) for r in rows] == [
        ("normal", None, True), ("old", "rules", True), ("old", "rules", False)]   # old also without pace control
    assert rows[0]["real"]["speed"] == pytest.approx(measure(real_walk).summary()["speed"])
    assert rows[1]["real"] is None and rows[1]["real_takes"] == 0      # no old walks given
    assert set(rows[1]["generated"]) == set(lm_bench.STYLE_MEASURES) and rows[1]["seeds"] == 2
    markdown = lm_bench.to_markdown({"splits": {}, "combinations": [], "style_effect": rows,
                                     "speed": lm_bench.speed(pipeline, repeats=1, seconds=1.0)})
    assert "| old | rules | " in markdown and "| old | rules, no pace control | " in markdown and " / –" in markdown


def test_pace_probe_measures_each_text_pair(pipeline):  # noqa: F811
    from smoogpt.motion.kinematics import measure

    probes = lm_bench.PACE_PROBES[:2]
    rows = lm_bench.pace_probe(pipeline, seconds=1.0, seeds=2, probes=probes)
    assert [(r["root"], r["legs"]) for r in rows] == list(probes)
    parts = {"root": probes[0][0], **lm_bench.PACE_WALK_PARTS, "left_leg": probes[0][1], "right_leg": probes[0][1]}
    for key, control in (("model", False), ("controlled", True)):
        expected = np.mean([measure(pipeline.generate(parts, seconds=1.0, seed=s, pace_control=control).joints
                                    ).summary()["speed"] for s in range(2)])
        assert rows[0][key]["speed"] == pytest.approx(expected)   # the seeded pipeline, mean of seeds
    markdown = lm_bench.to_markdown({"splits": {}, "combinations": [], "pace": rows,
                                     "speed": lm_bench.speed(pipeline, repeats=1, seconds=1.0)})
    assert f"| {probes[0][0]} | {probes[0][1]} | " in markdown


def test_text_sensitivity_counts_distinct_streams(pipeline, walk):  # noqa: F811
    _, _, records, texts = walk
    other = dict(texts["parts"], left_arm="holds the left arm raised above the head, keeps it up")
    result = lm_bench.text_sensitivity(pipeline, [records["generate"], {"parts": other}], length=8)
    assert set(result) == {"left_arm"}          # the only part with two distinct texts
    row = result["left_arm"]
    assert row["texts"] == 2 and row["distinct_stream_share"] in (0.5, 1.0)
    assert (row["mean_disagreement"] == 0.0) == (row["distinct_stream_share"] == 0.5)


def test_content_reasoning_reads_every_content_in_both_modes(pipeline):  # noqa: F811
    from smoogpt.text.lexicon import load_content_lexicon

    entries = list(load_content_lexicon())
    rows = lm_bench.content_reasoning(pipeline, aliases_per_content=1)
    assert [r["candidates"] for r in rows] == [1, "content"]
    for row in rows:
        assert row["sentences"] == len(entries)
        assert row["gait_sentences"] == sum(e.locomotion for e in entries)
        assert 0 <= row["gait_right"] <= row["gait_sentences"] and row["content_checks"]["checks"] > 0
