"""Language-model corpus from real takes: every task, valid records, windows on the token
grid, recombination across takes, and the held-out-styles protocol."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import pytest

from smoogpt import skeleton as sk
from smoogpt.data import Take
from smoogpt.lm.prompts import examples_from_record, InMemoryTokenSource, validate_record
from smoogpt.lm.motion_tokens import MotionVocab
from smoogpt.motion.representation import features_from_joints, joints_from_features
from smoogpt.motion.retarget import load_motion_joints
from smoogpt.data import GAIT_VARIANTS, HELDOUT_STYLES, gait_variant_takes, parse_gait_variant_id
from smoogpt.text.composition import compose_parts
from smoogpt.text.corpus import TOKEN_STEP, CorpusConfig, build_corpus, read_corpus, write_corpus

SPLITS = {  # take → split, shaped like the real dataset: the old walk is a held-out style
    "dataset-1_walk_normal_001": "train", "dataset-2_walk_normal_001": "train",
    "dataset-2_walk-turn-left_normal_001": "train", "dataset-2_raise-up-right-hand_normal_001": "train",
    "dataset-2_wave-left-hand_normal_001": "train", "dataset-1_walk-back_normal_001": "test",
    "dataset-1_walk_old_001": "heldout_test",
}


@pytest.fixture(scope="module")
def takes(bandai_files):
    out = []
    for take_id, split in SPLITS.items():
        dataset, content, style = int(take_id[8]), *take_id.split("_")[1:3]
        features = features_from_joints(load_motion_joints(bandai_files[take_id]))
        out.append(Take(take_id, dataset, content, style, split, features, joints_from_features(features)))
    return out


@pytest.fixture(scope="module")
def records(takes):
    return build_corpus(takes, CorpusConfig(recombinations=40, rule_compositions=60, gait_variants=True),
                        progress=False)


def test_every_task_is_present_and_valid(records):
    kinds = Counter((r["task"], r.get("source")) for r in records)
    for kind in [("reason", "text"), ("reason", "motion"), ("compose", None), ("generate", None), ("part_text", None)]:
        assert kinds[kind] > 0, kind
    for record in records:
        validate_record(record)
        for key in ("target_parts", "parts", "content_parts", "style_parts"):
            if key in record:
                assert set(record[key]) == set(sk.PART_NAMES) and all(record[key].values())


def test_windows_sit_on_the_token_grid_inside_their_takes(records, takes):
    lengths = {t.take_id: len(t.features) for t in takes + gait_variant_takes(takes)}
    for record in records:
        if "window" not in record:
            continue
        start, end = record["window"]
        assert start % TOKEN_STEP == 0 and end % TOKEN_STEP == 0 and end > start
        for take_id in record["token_sources"].values():
            assert end <= lengths[take_id]


def test_records_resolve_to_prompts(records, takes):
    vocab = MotionVocab()
    source = InMemoryTokenSource({t.take_id: {p: [i % 512 for i in range(len(t.features) // TOKEN_STEP)]
                                              for p in sk.PART_NAMES} for t in takes + gait_variant_takes(takes)})
    for record in records[:200]:
        for example in examples_from_record(record, source, vocab):
            assert example.input and example.target


def test_recombination_splices_parts_of_different_takes(records):
    spliced = [r for r in records if r["meta"]["kind"] == "recombination" and r["task"] == "generate"]
    assert spliced
    for record in spliced:
        sources = record["token_sources"]
        assert sources["root"] == sources["left_leg"] == sources["right_leg"]
        assert sources["left_arm"] == sources["right_arm"] != sources["root"]
        assert " while " in record["global"] or " with " in record["global"]


def test_gait_variants_pair_slowed_walks_with_their_own_texts(records, takes):
    variant_records = [r for r in records if r["meta"]["kind"] == "gait_variant"]
    walks = {t.take_id for t in takes if t.split == "train" and t.content in ("walk", "walk-turn-left")}
    sources = {parse_gait_variant_id(r["meta"]["take_id"])[0] for r in variant_records}
    assert sources == walks                                     # train walks only: no test, no held-out take
    assert {r["split"] for r in variant_records} == {"train"}
    assert {r["task"] for r in variant_records} == {"reason", "part_text"}   # no global sentence fits them
    for record in variant_records:
        assert set(record["token_sources"].values()) == {record["meta"]["take_id"]}
        if record["task"] == "part_text" and record["meta"]["tempo"] == 1.0:
            assert record["part"] in ("root", "left_leg", "right_leg")   # a stride change leaves the arms as recorded
    per_variant = Counter((r["meta"]["stride"], r["meta"]["tempo"]) for r in variant_records if r["task"] == "reason")
    assert set(per_variant) == set(GAIT_VARIANTS)
    halved = [r["target_parts"] for r in variant_records if r["task"] == "reason" and r["meta"]["stride"] == 0.5]
    assert sum("short" in parts["left_leg"] for parts in halved) >= len(halved) / 2
    off = build_corpus(takes, CorpusConfig(recombinations=0, rule_compositions=0), progress=False)   # the default
    assert not any(r["meta"]["kind"] == "gait_variant" for r in off)


def test_composition_targets_are_real_styled_takes(records, takes):
    compose = [r for r in records if r["task"] == "compose" and r["meta"]["kind"] == "compose"]
    assert compose
    styles = {t.take_id: t.style for t in takes}
    for record in compose:
        assert styles[record["meta"]["take_id"]] != "normal"
        assert styles[record["meta"]["content_take"]] == "normal"


def test_heldout_style_never_reaches_training(records):
    for record in records:
        touches_old = "dataset-1_walk_old_001" in set(record.get("token_sources", {}).values()) | {
            record["meta"].get("take_id"), record["meta"].get("content_take")}
        if touches_old:
            assert record["split"] == "heldout_test"
    assert any(r["split"] == "heldout_test" and r["task"] == "compose" for r in records)


def test_rule_compositions_follow_the_rules_and_hold_out_styles(takes):
    # The fixture's only test take is too short for a window: make a longer normal take the
    # test split's, so held-out compositions (test contents x held-out styles) exist.
    takes = [replace(t, split="test") if t.take_id == "dataset-2_walk-turn-left_normal_001" else t for t in takes]
    records = build_corpus(takes, CorpusConfig(recombinations=0, rule_compositions=200), progress=False)
    styles = {t.take_id: t.style for t in takes}
    ruled = [r for r in records if r["meta"]["kind"] == "rule_compose"]
    assert {r["split"] for r in ruled} == {"train", "test", "heldout_test"}
    for record in ruled:
        assert record["target_parts"] == compose_parts(record["content_parts"], record["style_parts"])
        assert styles[record["meta"]["content_take"]] == "normal"
        kind, name = record["meta"]["style_input"].split(":", 1)
        heldout = (styles[name] if kind == "describer" else name.lower()) in HELDOUT_STYLES
        assert heldout == (record["split"] == "heldout_test"), record["meta"]
    # Seven in ten style inputs are lexicon entries (the composer's inputs at inference).
    assert sum(r["meta"]["style_input"].startswith("lexicon:") for r in ruled) > len(ruled) / 2


def test_deterministic_and_round_trips_through_jsonl(records, takes, tmp_path):
    again = build_corpus(takes, CorpusConfig(recombinations=40, rule_compositions=60, gait_variants=True), progress=False)
    assert again == records
    stats = write_corpus(records, tmp_path)
    assert stats["records"] == len(records) and stats["vocabulary_words"] > 20
    assert {p.stem for p in tmp_path.glob("*.jsonl")} == {r["split"] for r in records}
    reread = [r for path in sorted(tmp_path.glob("*.jsonl")) for r in read_corpus(path)]
    assert sorted(map(repr, reread)) == sorted(map(repr, records))
