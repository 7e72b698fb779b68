"""The open contents' evaluator and `bench all`'s open-contents section: the shipped open
evaluator ranks real open test segments well above chance, no HDM05 (CC BY-SA) segment reaches
its training data, and the section's record has the shape docs/results_open.json documents."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smoogpt.data.clips import SourceMissingError
from smoogpt.data.open_contents import open_content_segments
from smoogpt.errors import InputError
from smoogpt.eval.bench import open_contents_suite as O
from smoogpt.eval.retrieval import LabelTexts, TextMotionRetrieval, training_data_record
from smoogpt.paths import ASSETS_DIR
from smoogpt.train import evaluators as E

OPEN_EVALUATOR = ASSETS_DIR / "evaluators" / "retrieval-open"
# Sources whose test segments hold several open contents; converted into a temporary cache from
# ../shared/data when the lead's .cache/smoogpt-open is not there.
FALLBACK_SOURCES = ("deepmimic", "cmu-m21", "cmu-expmap", "hdm05")


@pytest.fixture(scope="module")
def open_cache(tmp_path_factory):
    """None (the default open cache, when built) or a temporary cache of FALLBACK_SOURCES."""
    try:
        open_content_segments("test", shard="open")
        open_content_segments("test", shard="hdm05")
        return None
    except SourceMissingError:
        from smoogpt.data.open_sources import build_source

        folder = tmp_path_factory.mktemp("smoogpt-open")
        for source in FALLBACK_SOURCES:
            build_source(source, folder, progress=False)
        return folder


@pytest.fixture(scope="module")
def evaluator():
    return TextMotionRetrieval.from_pretrained(OPEN_EVALUATOR)


def one_segment_per_content(segments):
    first = {}
    for s in segments:
        first.setdefault(s.content, s)
    return [first[c] for c in sorted(first)]


def test_the_open_evaluator_ranks_real_open_test_segments_well_above_chance(open_cache, evaluator):
    segments = one_segment_per_content(open_content_segments("test", shard="open", cache_dir=open_cache))
    contents = [s.content for s in segments]
    assert len(contents) >= 5
    texts = LabelTexts()
    bank = evaluator.encode_text([texts.canonical(c, "normal") for c in contents])
    ranks = O.bank_ranks(evaluator.encode_motion([s.features for s in segments]), np.arange(len(contents)), bank)
    # Chance: top-3 = 3 / len(contents) (at most 0.6 here), mean rank (len - 1) / 2.
    assert np.mean(ranks < 3) >= 0.8, dict(zip(contents, ranks.tolist()))
    assert np.mean(ranks) < 0.5 * (len(contents) - 1) / 2


def test_no_hdm05_segment_reaches_the_open_evaluator_training_set(open_cache):
    hdm05_train = open_content_segments("train", shard="hdm05", cache_dir=open_cache)
    assert hdm05_train, "the filter must be exercised on a cache that holds HDM05 segments"
    takes = E.open_retrieval_takes(open_cache)
    assert takes["train"] and takes["test"]
    used = {t.take_id for split in takes.values() for t in split}
    assert not {t.source for split in takes.values() for t in split} & {"hdm05"}
    assert not used & {t.take_id for t in hdm05_train}
    meta = json.loads((OPEN_EVALUATOR / "config.json").read_text())
    assert "CMU" in meta["license"] and "DeepMimic" in meta["license"]
    assert "no Bandai Namco or HDM05 data" in meta["license"]
    if open_cache is None:   # the shipped evaluator learnt from exactly today's open train segments
        assert meta["trained_on"] == training_data_record(takes["train"])


def test_a_share_alike_segment_that_reaches_the_open_data_is_refused(monkeypatch, open_cache):
    hdm05 = open_content_segments("train", shard="hdm05", cache_dir=open_cache)[:1]
    monkeypatch.setattr("smoogpt.data.open_contents.open_content_segments",
                        lambda split, shard, cache_dir=None: hdm05)
    with pytest.raises(InputError, match="share-alike"):
        E.open_retrieval_takes(open_cache)


def test_the_open_recipe_trains_on_the_open_shard_only():
    model_cfg, train_cfg = E.load_retrieval_recipe("configs/retrieval_open.json")
    assert train_cfg.data == "open" and train_cfg.part_text_share == 0
    with pytest.raises(InputError, match="data must be one of"):
        E.RetrievalTrainConfig(data="hdm05")


def test_the_section_record_has_its_documented_shape(open_cache, evaluator, tmp_path):
    from smoogpt.pipeline import SMooGPT

    open_segments = one_segment_per_content(open_content_segments("test", shard="open", cache_dir=open_cache))[:4]
    hdm05_segments = open_content_segments("test", shard="hdm05", cache_dir=open_cache)[:2]
    pipeline = SMooGPT.from_pretrained()
    section = O.run_open_contents(pipeline, evaluator, seeds=(0, 1), seconds=2.0, progress=False,
                                  segments={"open": open_segments, "hdm05": hdm05_segments})
    json.dumps(section)                                     # JSON-able as written
    assert set(section["shards"]) == {"open", "hdm05"}
    opened, hdm = section["shards"]["open"], section["shards"]["hdm05"]
    assert opened["scored_by_evaluator"] and opened["pool_size"] == len(opened["contents"]) == 4
    for row in [*opened["per_content"].values(), opened["overall"]]:
        for group in ("real", "real_tokenized", "smoogpt"):
            assert {"n", "fs_ratio", "r_precision_top1", "r_precision_top3", "mm_dist"} <= set(row[group])
        assert 0 <= row["real"]["r_precision_top3"] <= 1 and "fs_ratio_to_real" in row
    assert opened["overall"]["smoogpt"]["n"] == 4 * 2 and opened["overall"]["real"]["n"] == 4
    # HDM05: FS-Ratio only, and said so.
    assert not hdm["scored_by_evaluator"] and hdm["note"] == O.HDM05_NOTE
    for row in [*hdm["per_content"].values(), hdm["overall"]]:
        assert "r_precision_top3" not in row["smoogpt"] and "r_precision_top3" not in row["real"]
    assert len(section["clips"]) == (4 + len(hdm["contents"])) * 2
    assert all({"shard", "content", "text", "seed", "known", "fs_ratio"} <= set(c) for c in section["clips"])
    assert [t["met"] for t in section["targets"]] and len(section["targets"]) == 3
    assert section["evaluator"]["unknown_contents"] == [] and section["evaluator"]["current"] is None
    # Seed 0 asks the canonical label text, another seed a paraphrase of the same label.
    texts = LabelTexts()
    first = section["clips"][0]
    assert first["seed"] == 0 and first["text"] == texts.canonical(first["content"], "normal")
    assert section["clips"][1]["text"] in texts.texts(first["content"], "normal")
    # Outputs, and the link block in the results page replaced, never repeated.
    results_md = tmp_path / "results.md"
    results_md.write_text("# results\n")
    for _ in range(2):
        written = O.write_open_outputs(section, tmp_path / "results_open.json", tmp_path / "results_open.md",
                                       results_markdown=results_md)
    assert written["figure"].is_file() and json.loads(written["json"].read_text())["shards"]
    assert results_md.read_text().count(O.LINK_BEGIN) == 1 and "results_open.md" in results_md.read_text()


def test_bench_all_can_run_the_open_section_alone():
    from pathlib import Path

    from smoogpt.cli import build_parser

    args = build_parser().parse_args(["bench", "all", "--tables", "open", "--json", "docs/results.json"])
    assert args.tables == ["open"] and args.open_retrieval == Path("assets/evaluators/retrieval-open")
    assert build_parser().parse_args(["bench", "all", "--json", "x.json"]).tables == ["paper", "open"]
