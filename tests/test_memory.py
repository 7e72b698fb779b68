"""The part-motion memory and retrieval on real Bandai takes with the shipped tokenizer:
build / save / load, refusal of another tokenizer, one coherent body, replaced and
phase-aligned parts, the style prior and the gait it keeps, looping, and the retrieval
generator's partial regeneration."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from smoogpt import skeleton as sk
from smoogpt.memory import MemoryRefused, PartMemory, Retriever
from smoogpt.memory.retrieval import loop_point
from smoogpt.text.clause_values import value_words
from smoogpt.text.describer import describe, says_direction
from tests.conftest import convert_bandai1_takes

REPO = Path(__file__).resolve().parents[1]
TAKES = {"walk_normal_001": "train", "walk-back_sad_001": "train", "bye_normal_001": "train",
         "run_sad_001": "train"}


@pytest.fixture(scope="module")
def tokenizer():
    from smoogpt.tokenizer.model import PartTokenizer

    return PartTokenizer.from_pretrained(REPO / "assets" / "tokenizer").eval()


@pytest.fixture(scope="module")
def encoder():
    from smoogpt.text.grounding import SentenceEncoder

    return SentenceEncoder()


@pytest.fixture(scope="module")
def takes(tmp_path_factory):
    return convert_bandai1_takes(TAKES, tmp_path_factory.mktemp("memory_takes"))


@pytest.fixture(scope="module")
def shifted_walk(takes):
    """The walk again, starting 8 frames (2 tokens) later: the same steps out of phase."""
    walk = next(t for t in takes if t.content == "walk")
    return replace(walk, take_id="dataset-1_walk_normal_001-shifted", features=walk.features[8:],
                   joints=walk.joints[8:])


@pytest.fixture(scope="module")
def memory(takes, tokenizer, encoder):
    return PartMemory.build(takes, tokenizer, encoder, progress=False)


def test_build_save_load_round_trip_holds_codes_and_texts_only(memory, tokenizer, tmp_path):
    assert set(memory.take_contents) == {t.split("_")[0] for t in TAKES} and memory.num_windows >= len(TAKES)
    folder = memory.save(tmp_path / "memory")
    loaded = PartMemory.load(folder, tokenizer)
    for p in sk.PART_NAMES:
        assert loaded.codes[p].dtype == np.uint16 and np.array_equal(loaded.codes[p], memory.codes[p])
    assert loaded.window_text(0, "root") == memory.window_text(0, "root")
    with np.load(folder / "memory.npz", allow_pickle=False) as z:
        floats = [k for k in z.files if np.issubdtype(z[k].dtype, np.floating)]
    assert floats and all(k.startswith("clause_embeddings/") for k in floats)      # no features or joints
    walk = next(i for i, c in enumerate(memory.take_contents) if c == "walk")
    start = int(memory.take_offsets[walk])
    assert memory.contacts[start:int(memory.take_offsets[walk + 1])].any(axis=0).all()   # both feet step


def test_window_texts_are_the_describers_of_the_decoded_window(memory, takes, tokenizer):
    """Texts say what retrieval hands out: the window as the tokenizer decodes it."""
    from smoogpt.motion.representation import joints_from_features

    window = next(w for w in range(memory.num_windows) if memory.take_contents[memory.window_take[w]] == "walk-back")
    take = next(t for t in takes if t.content == "walk-back")
    r = memory.frames_per_token
    start, length = int(memory.window_start[window]), int(memory.window_length[window])
    n = len(take.features) // r
    with torch.no_grad():
        decoded = joints_from_features(tokenizer.decode(tokenizer.encode(take.features[:n * r])).numpy())
    expected = describe(decoded[start * r:(start + length) * r], canonical=True)["parts"]
    assert memory.window_text(window, "root") == expected["root"]
    assert says_direction(memory.window_text(window, "root"), "backward")


def test_memory_refuses_another_tokenizer_and_other_splits(memory, tokenizer, takes, encoder, tmp_path):
    from smoogpt.tokenizer.model import PartTokenizer

    folder = memory.save(tmp_path / "memory")
    torch.manual_seed(1)
    other = PartTokenizer(tokenizer.config, tokenizer.mean, tokenizer.std)       # same shape, other weights
    with pytest.raises(MemoryRefused, match="another part tokenizer"):
        PartMemory.load(folder, other)
    with pytest.raises(MemoryRefused, match="not a part-motion memory"):
        PartMemory.load(tmp_path)
    with pytest.raises(Exception, match="train takes only"):
        PartMemory.build([replace(takes[0], split="test")], tokenizer, encoder, progress=False)


def test_value_words_keep_graded_distinctions():
    assert value_words("moves forward slowly") != value_words("moves forward quickly")
    assert value_words("moves ahead at a steady pace") == value_words("moves forward at a moderate pace")
    assert value_words("turns left by about 90 degrees") != value_words("turns right by about 90 degrees")


def test_a_grade_modifier_makes_another_grade_and_a_raise_is_not_a_hold(memory, encoder, tokenizer):
    from smoogpt.memory.retrieval import clause_words

    retriever = Retriever(memory, encoder, tokenizer)
    back = [w for w in range(memory.num_windows) if memory.take_contents[memory.window_take[w]] == "walk-back"]
    assert all("very short steps" in memory.window_text(w, "left_leg") for w in back)
    _, very = retriever.part_scores("left_leg", "walks backward with very short steps")
    _, plain = retriever.part_scores("left_leg", "walks backward with short steps")
    assert very[back].min() == 1.0 and plain[back].max() == 0.0      # "very short" is not "short"
    assert "raise" in clause_words("raises the right hand above the head")
    assert "raise" not in clause_words("holds the right hand raised above the head")


def _texts(memory, content: str) -> dict[str, str]:
    window = next(w for w in range(memory.num_windows) if memory.take_contents[memory.window_take[w]] == content)
    return {p: memory.window_text(window, p) for p in sk.PART_NAMES}


def test_one_coherent_body_for_a_take_own_texts(memory, encoder, tokenizer):
    retriever = Retriever(memory, encoder, tokenizer)
    result = retriever.retrieve(_texts(memory, "walk-back"), length=12, seed=0)
    takes = {src["take"] for src in result.sources.values()}
    assert takes == {"dataset-1_walk-back_sad_001"}, result.sources
    assert all(len(t) == 12 for t in result.tokens.values())


def test_a_contradicted_arm_comes_from_another_window_and_the_legs_stay(memory, encoder, tokenizer):
    retriever = Retriever(memory, encoder, tokenizer)
    parts = _texts(memory, "walk")
    wave = _texts(memory, "bye")["right_arm"]          # the bye's arm, as the tokenizer decodes it
    assert "swing" in parts["right_arm"] and "swing" not in wave
    result = retriever.retrieve({**parts, "right_arm": wave}, length=12, seed=0)
    src = result.sources
    assert src["root"]["take"] == src["left_leg"]["take"] == src["right_leg"]["take"] == "dataset-1_walk_normal_001"
    assert src["right_arm"]["take"] == "dataset-1_bye_normal_001" and src["right_arm"]["why"].startswith("replaced")


@pytest.fixture(scope="module")
def style_takes(takes, tmp_path_factory):
    """A normal walk, a sad walk and a sad run."""
    sad_walk = convert_bandai1_takes({"walk_sad_001": "train"}, tmp_path_factory.mktemp("style_takes"))
    return [t for t in takes if t.take_id in ("dataset-1_walk_normal_001", "dataset-1_run_sad_001")] + sad_walk


def test_the_named_style_wins_within_the_style_margin(style_takes, tokenizer, encoder, monkeypatch):
    """Texts both walks fit, the sad one better: asked for "normal", the normal walk answers
    (it scores within STYLE_MARGIN of the sad one); without a style, or with a margin too
    narrow for the difference, the best-scoring sad walk does."""
    import smoogpt.memory.retrieval as retrieval

    memory = PartMemory.build(style_takes, tokenizer, encoder, progress=False)
    retriever = Retriever(memory, encoder, tokenizer)
    walk = {**_texts(memory, "walk"), "root": "moves forward", "left_leg": "walks, leg straight",
            "right_leg": "walks, leg straight"}
    body = lambda **kw: retriever.retrieve(walk, length=12, seed=0, **kw).sources["root"]["take"]
    assert body(style="normal") == "dataset-1_walk_normal_001"
    assert body() == "dataset-1_walk_sad_001"
    monkeypatch.setattr(retrieval, "STYLE_MARGIN", 0.05)
    assert body(style="normal") == "dataset-1_walk_sad_001"


def test_a_part_the_asked_style_fits_as_well_comes_from_that_style(style_takes, tokenizer, encoder, monkeypatch):
    """The normal walk's own texts asked in the sad style: the body stays the normal walk (no
    sad window scores close), but the backbone text "upright, head up", which the sad walk
    fits as well, takes the sad walk's backbone; with STYLE_PARTS off it stays the body's."""
    import smoogpt.memory.retrieval as retrieval

    memory = PartMemory.build([t for t in style_takes if t.content == "walk"], tokenizer, encoder, progress=False)
    retriever = Retriever(memory, encoder, tokenizer)
    walk = {**_texts(memory, "walk"), "backbone": "upright, head up"}
    sources = retriever.retrieve(walk, length=12, seed=0, style="sad").sources
    assert sources["root"]["take"] == sources["left_arm"]["take"] == "dataset-1_walk_normal_001"
    assert sources["backbone"]["take"] == "dataset-1_walk_sad_001"
    assert sources["backbone"]["why"].startswith("the asked style's own")
    monkeypatch.setattr(retrieval, "STYLE_PARTS", False)
    assert retriever.retrieve(walk, length=12, seed=0, style="sad").sources["backbone"]["take"] == \
        "dataset-1_walk_normal_001"


def test_the_style_prior_keeps_the_gait_the_legs_name(style_takes, tokenizer, encoder, monkeypatch):
    """With no sad walk in the memory, asking for a sad walk gets the normal walk, however
    wide the style margin: the sad run does not move as the leg texts say."""
    import smoogpt.memory.retrieval as retrieval

    memory = PartMemory.build([t for t in style_takes if t.take_id != "dataset-1_walk_sad_001"],
                              tokenizer, encoder, progress=False)
    monkeypatch.setattr(retrieval, "STYLE_MARGIN", 100.0)
    walk = _texts(memory, "walk")
    assert "walks" in walk["left_leg"]
    found = Retriever(memory, encoder, tokenizer).retrieve(walk, length=12, seed=0, style="sad")
    assert {s["take"] for p, s in found.sources.items() if p in ("root", "left_leg", "right_leg")} == \
        {"dataset-1_walk_normal_001"}


def test_the_grounded_content_wins_within_the_content_margin_after_the_style(takes, shifted_walk, tokenizer,
                                                                             encoder, monkeypatch):
    """The walk and its twin relabelled as another content ("stroll") and style score alike:
    asked for a content, its take answers whatever the seed; a content the memory does not
    hold changes nothing; the asked style comes before the content. The same walk two tokens
    later scores 1.8 lower for the first window's texts: its content wins only with a margin
    that wide."""
    import smoogpt.memory.retrieval as retrieval

    walk = next(t for t in takes if t.content == "walk")
    twin = replace(walk, take_id="dataset-1_walk_normal_001-twin", content="stroll", style="happy")
    retriever = Retriever(PartMemory.build([walk, twin], tokenizer, encoder, progress=False), encoder, tokenizer)
    texts = _texts(retriever.memory, "walk")
    body = lambda seed, **kw: retriever.retrieve(texts, length=12, seed=seed, **kw).sources["root"]["take"]
    seeds = range(6)
    assert {body(s, content="stroll") for s in seeds} == {twin.take_id}
    assert {body(s, content="walk") for s in seeds} == {walk.take_id}
    assert [body(s, content="jump") for s in seeds] == [body(s) for s in seeds]
    assert {body(s, content="stroll", style="normal") for s in seeds} == {walk.take_id}

    later = replace(shifted_walk, content="stroll")
    retriever = Retriever(PartMemory.build([walk, later], tokenizer, encoder, progress=False), encoder, tokenizer)
    texts = _texts(retriever.memory, "walk")
    assert body(0, content="stroll") == walk.take_id
    monkeypatch.setattr(retrieval, "CONTENT_MARGIN", 2.5)
    assert body(0, content="stroll") == later.take_id


def test_a_swinging_arm_is_phase_aligned_to_the_legs(takes, shifted_walk, tokenizer, encoder):
    walk = next(t for t in takes if t.content == "walk")
    memory = PartMemory.build([walk, shifted_walk], tokenizer, encoder, progress=False)
    retriever = Retriever(memory, encoder, tokenizer)
    first = next(w for w in range(memory.num_windows) if memory.window_take[w] == 0 and memory.window_start[w] == 5)
    second = next(w for w in range(memory.num_windows) if memory.window_take[w] == 1 and memory.window_start[w] == 5)
    # The shifted take is 2 tokens ahead: its token k is the walk's token k + 2.
    assert retriever._phase_shift(first, second, 12) == -2
    assert retriever._phase_shift(first, first, 12) == 0


def test_streams_longer_than_the_take_loop_at_a_close_point(memory, encoder, tokenizer):
    retriever = Retriever(memory, encoder, tokenizer)
    bye = next(i for i, c in enumerate(memory.take_contents) if c == "bye")
    n = int(memory.take_offsets[bye + 1] - memory.take_offsets[bye])
    window = next(w for w in range(memory.num_windows) if memory.window_take[w] == bye)
    streams = retriever._read_streams(window, 3 * n)
    take_root = memory.take_tokens(bye)["root"]
    assert len(streams["root"]) == 3 * n and np.array_equal(streams["root"][:n - int(memory.window_start[window])],
                                                            take_root[int(memory.window_start[window]):])
    line = np.concatenate([np.zeros((5, 2)), np.ones((5, 2))])
    assert loop_point(np.vstack([line, [[0.0, 0.0]]])) == 0


def test_retrieval_generator_in_the_pipeline_keeps_unedited_parts(memory, encoder, tokenizer):
    from smoogpt.lm.model import SMooGPTLanguageModel
    from smoogpt.pipeline import SMooGPT
    from smoogpt.text.grounding import ContentGrounder
    from smoogpt.text.lexicon import load_content_lexicon, load_style_lexicon

    lm = SMooGPTLanguageModel.from_pretrained(REPO / "assets" / "lm").eval()
    pipeline = SMooGPT(lm, tokenizer, load_style_lexicon(),
                       content_grounder=ContentGrounder(load_content_lexicon(), encoder), memory=memory)
    parts = _texts(memory, "walk")
    first = pipeline.generate(parts, seconds=2.0, seed=0, use_diffusion=False)
    assert first.generator == "retrieval" and first.retrieval["sources"]["root"]["take"] == "dataset-1_walk_normal_001"
    edited = {**parts, "right_arm": _texts(memory, "bye")["right_arm"]}
    second = pipeline.generate(edited, seed=0, keep_tokens=first.tokens, regenerate=["right_arm"], use_diffusion=False)
    for p in sk.PART_NAMES:
        if p != "right_arm":
            assert np.array_equal(first.tokens[p], second.tokens[p])
    assert second.retrieval["sources"]["right_arm"]["take"] == "dataset-1_bye_normal_001"
    bones = np.linalg.norm(first.joints - first.joints[:, [max(q, 0) for q in sk.PARENTS]], axis=-1)[:, 1:]
    assert bones.std(axis=0).max() < 1e-4                   # one rigid skeleton
    with pytest.raises(Exception, match="generator must be one of"):
        pipeline.generate(parts, seconds=2.0, generator="oracle")


def test_a_request_motion_joins_the_memory_as_its_own_take(memory, takes, tokenizer, encoder):
    """An uploaded style motion's windows (PartMemory.from_motion) are appended to the memory
    for that request: its tokens and window texts are read back unchanged, the memory's own
    are untouched, and a motion shorter than one window gives none."""
    from smoogpt.memory.store import UPLOAD_STYLE, UPLOAD_TAKE

    upload = next(t for t in takes if t.content == "bye")
    own = PartMemory.from_motion(upload.features, tokenizer, encoder)
    assert own is not None and list(own.take_ids) == [UPLOAD_TAKE] and own.styles == (UPLOAD_STYLE,)
    merged = memory.merged(own)
    assert merged.num_windows == memory.num_windows + own.num_windows
    assert len(merged.take_ids) == len(memory.take_ids) + 1
    for w in range(own.num_windows):
        for p in sk.PART_NAMES:
            assert merged.window_text(memory.num_windows + w, p) == own.window_text(w, p)
        assert all(np.array_equal(merged.window_tokens(memory.num_windows + w)[p], own.window_tokens(w)[p])
                   for p in sk.PART_NAMES)
    for w in range(memory.num_windows):
        assert merged.window_text(w, "left_arm") == memory.window_text(w, "left_arm")
    assert PartMemory.from_motion(upload.features[:20], tokenizer, encoder) is None
    # Retrieval over the merged memory finds the upload for its own texts, as a tie-winning style.
    retriever = Retriever(merged, encoder, tokenizer)
    parts = {p: own.window_text(0, p) for p in sk.PART_NAMES}
    found = retriever.retrieve(parts, length=10, seed=0, style=UPLOAD_STYLE)
    assert all(source["take"] == UPLOAD_TAKE for source in found.sources.values())


def test_an_excluded_take_is_never_retrieved(memory, encoder, tokenizer):
    retriever = Retriever(memory, encoder, tokenizer)
    parts = _texts(memory, "walk")
    kept = retriever.retrieve(parts, length=12, seed=0)
    assert kept.sources["root"]["take"] == "dataset-1_walk_normal_001"
    without = retriever.retrieve(parts, length=12, seed=0, exclude_take="dataset-1_walk_normal_001")
    assert "dataset-1_walk_normal_001" not in {src["take"] for src in without.sources.values()}
    assert all(len(t) == 12 for t in without.tokens.values())


def test_edit_pairs_take_references_from_other_takes_and_align_the_answer(takes, shifted_walk, tokenizer, encoder):
    """Leave-one-take-out references: no record's reference comes from its own take, and the
    answer is read where its steps line up with the reference's (the shifted walk is 2 tokens
    ahead, so the walk's answer starts 2 tokens later and then matches the reference)."""
    from smoogpt.lm.prompts import InMemoryTokenSource, edit_examples, validate_record
    from smoogpt.lm.motion_tokens import MotionVocab
    from smoogpt.memory.pairs import edit_records

    memory = PartMemory.build(list(takes) + [shifted_walk], tokenizer, encoder, progress=False)
    records = edit_records(memory, Retriever(memory, encoder, tokenizer), max_tokens=12, progress=False)
    assert len(records) >= len(takes)
    for record in records:
        validate_record(record)
        own = record["token_sources"]["root"]
        assert own not in record["meta"]["reference_takes"].values(), record["meta"]
    window = next(w for w in range(memory.num_windows) if memory.window_start[w] == 5
                  and memory.take_ids[memory.window_take[w]] == "dataset-1_walk_normal_001")
    walk = next(r for r in records if r["meta"]["memory_window"] == window)
    assert walk["meta"]["reference_takes"]["left_leg"] == "dataset-1_walk_normal_001-shifted"
    source = InMemoryTokenSource({str(t): memory.take_tokens(i) for i, t in enumerate(memory.take_ids)},
                                 tokenizer_fingerprint=memory.tokenizer_fingerprint)
    vocab = MotionVocab.from_tokenizer_config(REPO / "assets" / "tokenizer")
    examples = edit_examples(walk, source, vocab)
    answers = {e.part: vocab.parse_stream(e.target, e.part) for e in examples}
    unshifted = source.tokens("dataset-1_walk_normal_001")
    length = len(answers["root"])

    def agreement(streams):
        return np.mean([np.mean(streams[p][:length] == np.asarray(walk["references"][p])) for p in sk.PART_NAMES])

    assert walk["meta"]["phase_shift"] != 0
    assert agreement(answers) > agreement({p: unshifted[p][5:5 + length] for p in sk.PART_NAMES}) + 0.2
    legs = next(e for e in examples if e.part == "left_leg")
    assert "Reference: <left_leg>" in legs.input and legs.length == length
    foreign = {**walk, "meta": {**walk["meta"], "tokenizer": "0" * 64}}
    with pytest.raises(Exception, match="other|another|rebuild"):
        edit_examples(foreign, source, vocab)


def test_rag_generator_edits_the_retrieved_streams_and_keeps_fixed_parts(memory, encoder, tokenizer):
    from smoogpt.lm.model import SMooGPTLanguageModel
    from smoogpt.pipeline import SMooGPT
    from smoogpt.text.grounding import ContentGrounder
    from smoogpt.text.lexicon import load_content_lexicon, load_style_lexicon

    lm = SMooGPTLanguageModel.from_pretrained(REPO / "assets" / "lm").eval()
    pipeline = SMooGPT(lm, tokenizer, load_style_lexicon(),
                       content_grounder=ContentGrounder(load_content_lexicon(), encoder), memory=memory)
    parts = _texts(memory, "walk")
    if "edit_part" not in (lm.trained_tasks or ()):
        # a model never trained on the edit task is not offered as the rag generator
        assert "rag" not in pipeline.available_generators and "retrieval" in pipeline.available_generators
        with pytest.raises(Exception, match="trained on the edit task"):
            pipeline.generate(parts, seconds=2.0, seed=0, generator="rag")
        lm.trained_tasks = ("edit_part",)       # the mechanics below hold for any model
    assert "rag" in pipeline.available_generators
    first = pipeline.generate(parts, seconds=2.0, seed=0, generator="rag", use_diffusion=False)
    assert first.generator == "rag" and first.retrieval["sources"]["root"]["take"] == "dataset-1_walk_normal_001"
    assert {len(t) for t in first.tokens.values()} == {pipeline.num_tokens(2.0)}
    again = pipeline.generate(parts, seconds=2.0, seed=0, generator="rag", use_diffusion=False)
    assert all(np.array_equal(first.tokens[p], again.tokens[p]) for p in sk.PART_NAMES)   # seeded
    second = pipeline.generate(parts, seed=1, keep_tokens=first.tokens, regenerate=["left_arm"],
                               generator="rag", use_diffusion=False)
    assert all(np.array_equal(first.tokens[p], second.tokens[p]) for p in sk.PART_NAMES if p != "left_arm")


@pytest.fixture(scope="module")
def shipped():
    from smoogpt.pipeline import SMooGPT

    return SMooGPT.from_pretrained()


@pytest.mark.parametrize("style", ["feminine", "youthful"])
def test_without_the_style_prior_the_clauses_a_style_brought_pick_its_windows(shipped, style):
    """On the shipped memory a composed walk × style's texts fit a normal (or exhausted) walk as
    well as the style's own windows when every clause counts alike; weighing the clauses the
    style brought above the content's neutral qualities picks a window of that style, with no
    style label given (issue 35). With the label, the prior decides as before."""
    from smoogpt.pipeline import GenerationConfig
    from smoogpt.text.composition import style_clauses

    content = shipped.reason_content("a person walks forward", seed=0)
    reasoned = shipped.reason_style(style, seed=0)
    composed = shipped.compose(content.parts, reasoned.parts, seed=0)
    brought = style_clauses(composed, content.parts, reasoned.parts)
    assert "chest lifted" in brought["backbone"]
    # the content's own words are not the style's: its neutral take's swing, its travel
    assert "moves forward at a moderate pace" not in brought["root"]
    assert all(c not in brought["left_leg"] for c in ("walks with short steps",))
    retriever, length = shipped.retriever, shipped.num_tokens(4.0)
    for seed in (0, 1, 2):
        assert retriever.retrieve(composed, length, seed=seed).sources["root"]["style"] != style
        assert retriever.retrieve(composed, length, seed=seed, emphasis=brought).sources["root"]["style"] == style
    labelled = retriever.retrieve(composed, length, seed=0, style=style)
    assert retriever.retrieve(composed, length, seed=0, style=style, emphasis=brought).sources == labelled.sources
    # the pipeline marks the clauses itself: stylize with the prior off gets the style's window
    made = shipped.stylize(content="a person walks forward", style=style, seconds=4.0, seed=0,
                           config=GenerationConfig(style_prior=False))
    assert made.generation.retrieval["sources"]["root"]["style"] == style
