"""Language model: token format, tokenizer, prompts, constrained decoding, training loop.

Everything runs on a tiny T5 (configs/lm_tiny.json) with a synthetic corpus and an
in-memory token source, on one CPU thread."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import torch

from smoogpt.errors import InputError
from smoogpt.lm import decoding
from smoogpt.lm.model import LMConfig, SMooGPTLanguageModel
from smoogpt.lm.motion_tokens import MotionTokenFormatError, MotionVocab
from smoogpt.lm.prompts import (MASK_TOKEN, CorpusError, compose_prompt, examples_from_record, format_part_texts, generate_prompt, load_corpus, mask_generate_inputs, parse_part_texts, part_to_text_prompt, reason_motion_prompt, reason_text_prompt, text_to_part_prompt, window_tokens)
from smoogpt.lm.text_tokenizer import (TokenIds, add_motion_tokens, load_text_tokenizer,
                                       train_text_tokenizer)
from smoogpt.skeleton import PART_NAMES
from smoogpt.lm.token_source import token_source_from_tokenizer
from smoogpt.train import lm as train_lm_module
from smoogpt.train.distributed import state_digest
from tests.tiny import TAKE_TOKENS, synthetic_corpus, synthetic_text, tiny_config

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "configs" / "lm_tiny.json"
@pytest.fixture(scope="module")
def corpus():
    return synthetic_corpus()


@pytest.fixture(scope="module")
def tokenizer(tmp_path_factory, corpus):
    records, _ = corpus
    texts = [t for r in records for k in ("target_parts", "parts", "content_parts", "style_parts")
             if k in r for t in r[k].values()] + [r["global"] for r in records if r.get("global")]
    return train_text_tokenizer(texts, tmp_path_factory.mktemp("lm_tok"), vocab_size=300)


@pytest.fixture(scope="module")
def untrained(tokenizer):
    torch.manual_seed(0)
    return SMooGPTLanguageModel.from_config(tiny_config(), tokenizer).eval()


# --- motion token format ------------------------------------------------------------------
def test_motion_format_round_trip_and_errors():
    vocab = MotionVocab()
    rng = np.random.default_rng(1)
    tokens = {p: rng.integers(0, 512, 7) for p in PART_NAMES}
    text = vocab.format_motion(tokens)
    assert text.startswith("Root: <root> root_")
    assert "</root>, Backbone: <backbone> backbone_" in text
    assert text.endswith("</right_leg>")
    back = vocab.parse_motion(text)
    assert all(np.array_equal(back[p], tokens[p]) for p in PART_NAMES)
    assert vocab.format_stream("left_arm", [0, 511]) == "<left_arm> left_arm_0 left_arm_511 </left_arm>"
    assert vocab.parse_token("right_leg_17") == ("right_leg", 17)

    with pytest.raises(MotionTokenFormatError, match="outside"):
        vocab.token("root", 512)
    with pytest.raises(MotionTokenFormatError, match="one length"):
        vocab.format_motion({**tokens, "root": tokens["root"][:3]})
    with pytest.raises(MotionTokenFormatError, match="belongs to backbone"):
        vocab.parse_stream("<root> root_1 backbone_2 </root>", "root")
    swapped = text.replace("Root:", "XX:", 1)
    with pytest.raises(MotionTokenFormatError, match="expected 'Root:'"):
        vocab.parse_motion(swapped)
    with pytest.raises(InputError):
        vocab.parse_motion(text + " extra")


def test_motion_vocab_follows_tokenizer_config():
    from smoogpt.tokenizer import TokenizerConfig

    small = MotionVocab.from_tokenizer_config(
        TokenizerConfig(codebook_sizes={p: 32 for p in PART_NAMES}))
    assert small.codebook_sizes == {p: 32 for p in PART_NAMES} and small.frames_per_token == 4
    assert len(small.all_tokens()) == 6 * 32 + 12 + 6
    assert MotionVocab.from_dict(small.to_dict()) == small
    with pytest.raises(MotionTokenFormatError):
        small.parse_token("root_32")


# --- part texts and prompts ---------------------------------------------------------------
def test_part_texts_round_trip_with_commas():
    parts = {p: f"the {p.replace('_', ' ')} swings forward, then back" for p in PART_NAMES}
    text = format_part_texts(parts)
    assert text.startswith("Root: the root swings forward, then back, Backbone: the backbone")
    assert parse_part_texts(text) == parts
    assert parse_part_texts("  Root: a,Backbone: b, Left Arm: c, Right Arm: d, Left Leg: e, "
                            "Right Leg:   f  g ") == dict(zip(PART_NAMES, "a b c d e".split() + ["f g"]))
    with pytest.raises(InputError, match="lack 'Left Leg:'"):
        parse_part_texts(text.replace("Left Leg:", "Leg:"))
    with pytest.raises(InputError, match="empty"):
        parse_part_texts(text.replace("Root: the root swings forward, then back", "Root: "))
    with pytest.raises(InputError, match="reserved word 'root_3'"):
        format_part_texts({**parts, "root": "moves like root_3"})
    with pytest.raises(InputError, match="exactly the parts"):
        format_part_texts({"root": "x"})
    masked = format_part_texts({**parts, "left_arm": None}, allow_mask=True)
    assert f"Left Arm: {MASK_TOKEN}," in masked


def test_prompt_shapes():
    vocab = MotionVocab()
    parts = {p: "moves" for p in PART_NAMES}
    assert reason_text_prompt("a person  walks") == \
        "Input: a person walks Task: Reason out the body-part texts of the described motion."
    tokens = {p: [1, 2] for p in PART_NAMES}
    assert reason_motion_prompt(tokens, vocab).startswith("Input: Root: <root> root_1 root_2 </root>")
    assert "pay attention to conflicts" in compose_prompt(parts, parts)
    assert " Style: Root: moves" in compose_prompt(parts, parts)
    prompt = generate_prompt(parts, 30, "a person walks")
    assert prompt.endswith("Global: a person walks Task: Generate the corresponding body-part "
                           "motions, 30 tokens per part.")
    assert part_to_text_prompt("left_leg", [5], vocab) == \
        "Input: <left_leg> left_leg_5 </left_leg> Task: Describe the Left Leg motion."
    assert text_to_part_prompt("root", "moves", 4).endswith("Generate the Root motion, 4 tokens.")
    with pytest.raises(InputError):
        generate_prompt(parts, 0)


def test_examples_resolve_windows_and_masking(corpus):
    records, source = corpus
    vocab = MotionVocab()
    record = {"task": "generate", "global": "g", "parts": {p: "moves" for p in PART_NAMES},
              "token_sources": {p: f"take_{i % 4}" for i, p in enumerate(PART_NAMES)},
              "window": [9, 26], "split": "train", "meta": {}}
    # frames [9, 26) → first token 9 // 4 = 2, (26 - 9) // 4 = 4 tokens
    tokens = window_tokens(record, source, vocab)
    for i, p in enumerate(PART_NAMES):
        assert np.array_equal(tokens[p], source.tokens(f"take_{i % 4}")[p][2:6])
    example, *part_wise = examples_from_record(record, source, vocab)
    assert example.length == 4 and vocab.parse_motion(example.target)["left_arm"].tolist() == \
        tokens["left_arm"].tolist()
    # the part-wise form: the global sentence → each part's own stream (take_{i % 4})
    assert [e.task for e in part_wise] == ["global_to_part"] * len(PART_NAMES)
    assert [e.part for e in part_wise] == list(PART_NAMES)
    left = part_wise[PART_NAMES.index("left_arm")]
    assert left.input == text_to_part_prompt("left_arm", "g", 4)
    assert vocab.parse_stream(left.target, "left_arm").tolist() == tokens["left_arm"].tolist()
    without_global = examples_from_record({**record, "global": None}, source, vocab)
    assert [e.task for e in without_global] == ["generate"]
    with pytest.raises(CorpusError, match="runs past"):
        window_tokens({**record, "window": [0, 4 * (TAKE_TOKENS + 1)]}, source, vocab)

    part_text = next(r for r in records if r["task"] == "part_text")
    to_text, to_part = examples_from_record(part_text, source, vocab)
    assert (to_text.task, to_part.task) == ("part_to_text", "text_to_part")
    assert to_text.target == part_text["text"] and to_part.input.startswith(f"Input: {part_text['text']}")

    masked = [mask_generate_inputs(record["parts"], "g", np.random.default_rng(s), 1.0)
              for s in range(40)]
    again = [mask_generate_inputs(record["parts"], "g", np.random.default_rng(s), 1.0)
             for s in range(40)]
    assert masked == again
    kinds = set()
    for parts, global_text in masked:
        hidden = sum(v is None for v in parts.values())
        kinds.add("global" if global_text is None else hidden)
        assert (global_text is None and hidden == 0) or (global_text == "g" and hidden in (1, 2, 6))
    assert kinds == {"global", 1, 2, 6}
    without_global = [mask_generate_inputs(record["parts"], None, np.random.default_rng(s), 1.0)
                      for s in range(40)]
    assert {sum(v is None for v in parts.values()) for parts, _ in without_global} == {1, 2}
    assert mask_generate_inputs(record["parts"], "g", np.random.default_rng(0), 0.0) == \
        (record["parts"], "g")


def test_corpus_loading_rejects_bad_and_heldout_records(tmp_path, corpus):
    records, _ = corpus
    path = tmp_path / "train.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in records) + "\n")
    assert len(load_corpus([tmp_path])) == len(records)
    bad = tmp_path / "bad" / "x.jsonl"
    bad.parent.mkdir()
    bad.write_text(json.dumps({**records[0], "target_parts": {"root": "x"}}) + "\n")
    with pytest.raises(CorpusError, match="x.jsonl:1: record target_parts"):
        load_corpus([bad])
    leaked = [dict(r) for r in records]
    leaked[3] = {**leaked[3], "meta": {"heldout": True}}
    with pytest.raises(CorpusError, match="heldout"):
        train_lm_module._split_records(leaked)


def test_edit_records_are_checked_and_make_one_example_per_part():
    from smoogpt.lm.prompts import InMemoryTokenSource, edit_part_prompt, validate_record

    vocab = MotionVocab()
    streams = {"take_a": {p: np.arange(10) + i for i, p in enumerate(PART_NAMES)}}
    record = {"task": "edit", "split": "train", "parts": {p: "moves as it likes" for p in PART_NAMES},
              "token_sources": {p: "take_a" for p in PART_NAMES}, "window": [8, 24],
              "references": {p: [5, 6, 7, 8] for p in PART_NAMES}, "meta": {"tokenizer": "f" * 64}}
    examples = examples_from_record(validate_record(record), InMemoryTokenSource(streams, "f" * 64), vocab)
    assert [e.task for e in examples] == ["edit_part"] * 6 and [e.part for e in examples] == list(PART_NAMES)
    root = examples[0]
    assert root.input == edit_part_prompt("root", "moves as it likes", [5, 6, 7, 8], vocab)
    assert "Reference: <root> root_5 root_6 root_7 root_8 </root>" in root.input and "4 tokens" in root.input
    assert vocab.parse_stream(root.target, "root").tolist() == [2, 3, 4, 5]      # window frames 8..24 → tokens 2..5
    for broken in ({**record, "references": {**record["references"], "root": [1, 2]}},
                   {**record, "references": {**record["references"], "root": [-1, 2, 3, 4]}},
                   {**record, "references": {p: [1] for p in PART_NAMES[:5]}}):
        with pytest.raises(CorpusError, match="references"):
            validate_record(broken)
    with pytest.raises(CorpusError, match="rebuild"):
        examples_from_record(record, InMemoryTokenSource(streams, "0" * 64), vocab)
    with pytest.raises(InputError, match="empty"):
        edit_part_prompt("root", "walks", [], vocab)


# --- tokenizer ----------------------------------------------------------------------------
def test_tokenizer_save_load_and_single_id_motion_tokens(tokenizer, tmp_path):
    vocab = MotionVocab()
    words = vocab.all_tokens() + [MASK_TOKEN]
    ids = tokenizer(words, add_special_tokens=False)["input_ids"]
    assert all(len(i) == 1 for i in ids)
    assert len({i[0] for i in ids}) == len(words)
    tokenizer.save_pretrained(str(tmp_path))
    (tmp_path / "motion_vocab.json").write_text(json.dumps(vocab.to_dict()))
    loaded = load_text_tokenizer(tmp_path)
    sample = generate_prompt({p: "the arm swings forward, then back" for p in PART_NAMES}, 3) + \
        " " + vocab.format_motion({p: [0, 17, 511] for p in PART_NAMES})
    assert loaded(sample)["input_ids"] == tokenizer(sample)["input_ids"]
    answer = vocab.format_motion({p: [3, 4] for p in PART_NAMES})
    pieces = loaded.convert_ids_to_tokens(loaded(answer)["input_ids"])
    assert pieces[:5] == ["Root:", "<root>", "root_3", "root_4", "</root>"]
    assert pieces[-1] == "</s>"
    text = "the arm swings forward, then back"
    assert loaded.decode(loaded(text)["input_ids"], skip_special_tokens=True) == text
    # adding again is a no-op
    size = len(loaded)
    add_motion_tokens(loaded, vocab)
    assert len(loaded) == size


def test_token_ids_tables(tokenizer):
    vocab = MotionVocab()
    ids = TokenIds.build(tokenizer, vocab, size=len(tokenizer) + 5)
    for i, part in enumerate(PART_NAMES):
        codes = ids.code_ids[part]
        assert tokenizer.convert_ids_to_tokens(codes[17].item()) == f"{part}_17"
        assert torch.equal(ids.part_of_id[codes], torch.full((512,), i))
        assert torch.equal(ids.code_of_id[codes], torch.arange(512))
        assert not ids.text_mask[codes].any()
    assert not ids.text_mask[[ids.pad_id, ids.eos_id, ids.unk_id, ids.mask_id]].any()
    assert not ids.text_mask[len(tokenizer):].any()
    assert (ids.content_mask <= ids.answer_mask).all() and (ids.answer_mask <= ids.text_mask).all()
    # ':' is a piece (the prompts' "Input:"), but answers may not use it: no "Root:" from pieces
    colon = [i for i in torch.nonzero(ids.text_mask).flatten().tolist()
             if ":" in tokenizer.convert_ids_to_tokens(i)]
    assert colon and not ids.answer_mask[colon].any()
    comma = tokenizer.convert_tokens_to_ids(",")
    assert ids.answer_mask[comma] and not ids.content_mask[comma]


# --- constrained decoding -----------------------------------------------------------------
def test_untrained_model_still_answers_in_format(untrained):
    lm = untrained
    parts = {p: "the arm swings forward" for p in PART_NAMES}
    prompts = [reason_text_prompt("a person walks"), compose_prompt(parts, parts),
               reason_motion_prompt({p: [1, 2, 3] for p in PART_NAMES}, lm.vocab)]
    answers = decoding.generate_part_texts(lm, prompts, max_part_tokens=6)
    assert len(answers) == 3
    motion_ids = set(torch.nonzero(lm.ids.part_of_id >= 0).flatten().tolist())
    for answer in answers:
        assert list(answer) == list(PART_NAMES)
        assert all(answer.values())
        assert parse_part_texts(format_part_texts(answer)) == answer   # valid and reusable
        for text in answer.values():
            assert not set(lm.tokenizer(text, add_special_tokens=False)["input_ids"]) & motion_ids

    sampled = decoding.generate_part_texts(lm, prompts[:2], max_part_tokens=6, temperature=1.0,
                                           seed=5)
    assert sampled == decoding.generate_part_texts(lm, prompts[:2], max_part_tokens=6,
                                                   temperature=1.0, seed=5)
    assert all(parse_part_texts(format_part_texts(a)) == a for a in sampled)

    texts = decoding.generate_text(lm, [part_to_text_prompt("root", [4, 5], lm.vocab)], max_tokens=5)
    assert len(texts) == 1 and texts[0]


def test_untrained_model_generates_synchronised_streams(untrained):
    lm = untrained
    prompts = [generate_prompt({p: "moves" for p in PART_NAMES}, 7),
               generate_prompt({p: "stays" for p in PART_NAMES}, 7, "a person waits")]
    greedy = decoding.generate_motion(lm, prompts, 7)
    assert list(greedy) == list(PART_NAMES)
    for part in PART_NAMES:
        assert greedy[part].shape == (2, 7) and greedy[part].dtype == torch.long
        assert 0 <= int(greedy[part].min()) and int(greedy[part].max()) < 512
    # the answer these codes stand for parses back to them
    text = lm.vocab.format_motion({p: greedy[p][0] for p in PART_NAMES})
    assert all(lm.vocab.parse_motion(text)[p].tolist() == greedy[p][0].tolist() for p in PART_NAMES)

    first = decoding.generate_motion(lm, prompts, 7, temperature=1.0, top_k=50, seed=11)
    second = decoding.generate_motion(lm, prompts, 7, temperature=1.0, top_k=50, seed=11)
    other = decoding.generate_motion(lm, prompts, 7, temperature=1.0, top_k=50, seed=12)
    assert all(torch.equal(first[p], second[p]) for p in PART_NAMES)
    assert any(not torch.equal(first[p], other[p]) for p in PART_NAMES)

    single = decoding.generate_part_motion(lm, [text_to_part_prompt("left_arm", "lifts", 5)],
                                           "left_arm", 5)
    assert single.shape == (1, 5)
    with pytest.raises(InputError):
        decoding.generate_motion(lm, prompts, 0)


def test_partial_regeneration_keeps_fixed_parts_bit_identical(untrained):
    lm = untrained
    prompts = [generate_prompt({p: "moves" for p in PART_NAMES}, 6)] * 2
    first = decoding.generate_motion(lm, prompts, 6, temperature=1.0, seed=1)
    fixed = {"root": first["root"], "left_leg": first["left_leg"][0]}
    again = decoding.generate_motion(lm, prompts, 6, fixed=fixed, temperature=1.0, seed=2)
    assert torch.equal(again["root"], first["root"])
    assert torch.equal(again["left_leg"], first["left_leg"][0].expand(2, -1))
    assert any(not torch.equal(again[p], first[p]) for p in ("backbone", "left_arm", "right_arm"))
    everything = decoding.generate_motion(lm, prompts, 6, fixed={p: first[p] for p in PART_NAMES})
    assert all(torch.equal(everything[p], first[p]) for p in PART_NAMES)
    with pytest.raises(InputError, match="shape"):
        decoding.generate_motion(lm, prompts, 6, fixed={"root": first["root"][:, :3]})
    with pytest.raises(InputError, match=r"\[0, 512\)"):
        decoding.generate_motion(lm, prompts, 6, fixed={"root": torch.full((6,), 600)})


def test_kv_cache_matches_full_forward(untrained):
    """Greedy cached decoding picks what a full (uncached) forward would pick at each step."""
    lm = untrained
    prompt = generate_prompt({p: "moves" for p in PART_NAMES}, 3)
    codes = decoding.generate_motion(lm, [prompt], 3)
    answer = lm.vocab.format_motion({p: codes[p][0] for p in PART_NAMES})
    labels = lm.encode_targets([answer])
    with torch.no_grad():
        logits = lm(**lm.encode_inputs([prompt]), labels=labels).logits[0]
    for pos, token in enumerate(labels[0].tolist()):
        part = int(lm.ids.part_of_id[token])
        if part >= 0:
            allowed = lm.ids.code_ids[PART_NAMES[part]]
            assert allowed[logits[pos, allowed].argmax()].item() == token


# --- learning -----------------------------------------------------------------------------
def _teacher_forced_margin(lm, inputs, labels) -> float:
    """The smallest lead of the right answer token's logit over the best other token, over
    every answer position (teacher forcing). Above 0 the greedy decode is the answer; a
    clear lead makes that true on any CPU, whatever its BLAS kernels or thread count."""
    with torch.no_grad():
        logits = lm(**inputs, labels=labels).logits
    real = labels != -100
    right = logits.gather(-1, labels.clamp(min=0).unsqueeze(-1)).squeeze(-1)
    others = logits.scatter(-1, labels.clamp(min=0).unsqueeze(-1), float("-inf")).amax(-1)
    return float((right - others)[real].min())


# A lead of this many logits cannot flip between machines (float differences are ~1e-4).
OVERFIT_MARGIN = 2.0


def test_tiny_model_overfits_one_example_per_answer_kind(tokenizer):
    """The model can learn one reason answer and one motion answer exactly: trained until
    every answer token leads its runner-up by OVERFIT_MARGIN under teacher forcing, then
    greedy constrained decoding reproduces both. (An exact greedy decode after a fixed 80
    steps hinged on a near-tie — "bends" vs "bends backward" — and failed on another CPU.)"""
    torch.manual_seed(0)
    lm = SMooGPTLanguageModel.from_config(tiny_config(), tokenizer)
    vocab = lm.vocab
    target_parts = dict(zip(PART_NAMES, ["steps forward", "bends", "swings backward", "lifts",
                                         "steps", "stays"]))
    codes = {p: np.random.default_rng(3).integers(0, 512, 4) for p in PART_NAMES}
    prompts = [reason_text_prompt("a person walks slowly"),
               generate_prompt(target_parts, 4, "a person walks slowly")]
    answers = [format_part_texts(target_parts), vocab.format_motion(codes)]
    inputs, labels = lm.encode_inputs(prompts), lm.encode_targets(answers)
    # Counter-check: the same network before training fails the assertion below.
    assert _teacher_forced_margin(lm.eval(), inputs, labels) < 0
    optimizer = torch.optim.AdamW(lm.parameters(), lr=3e-3)
    margin = float("-inf")
    for step in range(400):
        lm.train()
        loss = lm(**inputs, labels=labels).loss
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if step % 10 == 9:
            margin = _teacher_forced_margin(lm.eval(), inputs, labels)
            if margin > 2 * OVERFIT_MARGIN:   # stop with room to spare
                break
    assert margin > OVERFIT_MARGIN, f"after {step + 1} steps the answers lead by only {margin:.2f}"
    assert decoding.generate_part_texts(lm, prompts[:1], max_part_tokens=8)[0] == target_parts
    motion = decoding.generate_motion(lm, prompts[1:], 4)
    assert all(motion[p][0].tolist() == codes[p].tolist() for p in PART_NAMES)


def test_save_load_round_trip(untrained, tmp_path):
    lm = untrained
    lm.save_pretrained(tmp_path / "lm")
    loaded = SMooGPTLanguageModel.from_pretrained(tmp_path / "lm")
    assert loaded.config == lm.config and loaded.vocab == lm.vocab
    assert loaded.trained_tasks is None                     # not recorded: not claimed
    lm.trained_tasks = ("edit_part", "text_to_part")
    lm.save_pretrained(tmp_path / "lm_tasks")
    assert SMooGPTLanguageModel.from_pretrained(tmp_path / "lm_tasks").trained_tasks == ("edit_part", "text_to_part")
    lm.trained_tasks = None
    for name, value in lm.t5.state_dict().items():
        assert torch.equal(loaded.t5.state_dict()[name], value.half().float()), name
    prompt = [generate_prompt({p: "moves" for p in PART_NAMES}, 4)]
    # fp16 weights: greedy picks may only differ where logits nearly tie; compare logits
    with torch.no_grad():
        a = lm(**lm.encode_inputs(prompt), labels=lm.encode_targets(["Root: x"])).logits
        b = loaded(**loaded.encode_inputs(prompt), labels=loaded.encode_targets(["Root: x"])).logits
    assert torch.allclose(a, b, atol=2e-2)
    with pytest.raises(InputError, match="not a saved"):
        SMooGPTLanguageModel.from_pretrained(tmp_path)


def test_from_init_extends_a_local_pretrained_t5(tmp_path, corpus):
    """A stand-in for Flan-T5: a small T5 and its own sentencepiece tokenizer on disk."""
    from transformers import T5ForConditionalGeneration, T5Tokenizer

    base_dir = tmp_path / "base"
    texts = [synthetic_text(np.random.default_rng(i)) for i in range(200)]
    trained = train_text_tokenizer(texts, tmp_path / "tok", vocab_size=200)
    pieces = [(trained.convert_ids_to_tokens(i), 0.0) for i in range(trained.vocab_size)
              if i < 150]
    base_tok = T5Tokenizer(vocab=pieces, extra_ids=4)
    base_tok.save_pretrained(str(base_dir))
    torch.manual_seed(0)
    base = T5ForConditionalGeneration(tiny_config().to_t5_config(len(base_tok), 0, 1))
    base.save_pretrained(str(base_dir))
    old_embeddings = base.get_input_embeddings().weight.detach().clone()

    lm = SMooGPTLanguageModel.from_init(base_dir)
    assert lm.t5.config.vocab_size >= len(lm.tokenizer) > len(base_tok)
    assert torch.equal(lm.t5.get_input_embeddings().weight[:len(base_tok)], old_embeddings)
    ids = lm.tokenizer(lm.vocab.all_tokens(), add_special_tokens=False)["input_ids"]
    assert all(len(i) == 1 and i[0] >= len(base_tok) for i in ids)
    sentinel = base_tok.convert_tokens_to_ids("<extra_id_0>")
    assert not lm.ids.text_mask[sentinel]
    answers = decoding.generate_part_texts(lm, [reason_text_prompt("a person walks")],
                                           max_part_tokens=3)
    assert list(answers[0]) == list(PART_NAMES)


def _tiny_recipe(dropout: float = 0.1):
    recipe = train_lm_module.load_lm_recipe(TINY)
    from dataclasses import replace
    return replace(recipe, model=replace(recipe.model, dropout_rate=dropout))


def test_train_lm_resumes_where_it_stopped_and_exports(tmp_path, corpus):
    records, source = corpus
    corpus_dir = tmp_path / "corpus"
    corpus_dir.mkdir()
    (corpus_dir / "all.jsonl").write_text("\n".join(json.dumps(r) for r in records) + "\n")
    recipe = _tiny_recipe()

    straight = train_lm_module.train_lm("pretrain", recipe, [corpus_dir], source, tmp_path / "a")
    part = train_lm_module.train_lm("pretrain", recipe, [corpus_dir], source, tmp_path / "b",
                                    max_steps=2)
    assert part.step == 2 and part.export_dir is None
    resumed = train_lm_module.train_lm("pretrain", recipe, [corpus_dir], source, tmp_path / "b")
    assert resumed.step == straight.step == 4
    log_a = json.loads((tmp_path / "a" / "log.json").read_text())
    log_b = json.loads((tmp_path / "b" / "log.json").read_text())
    assert [h["step"] for h in log_b["history"]] == [1, 2, 3, 4]
    losses_b = [h["loss"] for h in log_b["history"]]
    assert [h["loss"] for h in log_a["history"]] == pytest.approx(losses_b, rel=1e-5)
    assert (tmp_path / "b" / "loss_curve.png").stat().st_size > 0
    assert log_b["val_history"] and set(log_b["val_history"][-1]["val_loss_by_task"]) == \
        {"part_to_text", "text_to_part"}

    exported = SMooGPTLanguageModel.from_pretrained(resumed.export_dir)
    reference = SMooGPTLanguageModel.from_pretrained(straight.export_dir)
    assert state_digest(exported.t5) == state_digest(reference.t5)
    assert exported.trained_tasks == ("part_to_text", "text_to_part")     # the export says what it learned
    assert decoding.generate_part_motion(exported, [text_to_part_prompt("root", "moves", 3)],
                                         "root", 3).shape == (1, 3)

    # instruction tuning starts from the pre-training export and keeps its tokenizer
    tuned = train_lm_module.train_lm("instruct", recipe, [corpus_dir], source, tmp_path / "c",
                                     init=resumed.export_dir, max_steps=2)
    assert tuned.step == 2
    log_c = json.loads((tmp_path / "c" / "log.json").read_text())
    assert {h["task"] for h in log_c["history"]} <= {"reason_text", "reason_motion", "compose", "generate"}
    assert json.loads((tmp_path / "c" / "tokenizer" / "tokenizer.json").read_text()) == \
        json.loads((Path(resumed.export_dir) / "tokenizer.json").read_text())
    with pytest.raises(InputError, match="pretrain run"):
        train_lm_module.train_lm("instruct", recipe, [corpus_dir], source, tmp_path / "b")


def test_shipped_recipe_matches_the_defaults():
    recipe = train_lm_module.load_lm_recipe(REPO / "configs" / "lm.json")
    assert recipe.model == LMConfig()
    # instruction tuning at a lower rate than pre-training, as in the paper (2e-4 → 1e-4)
    assert recipe.instruct.lr < recipe.pretrain.lr
    # the shipped instruction mix: the part-wise tasks the pipeline calls, with the
    # pre-training tasks kept (part stream → text reasons about motions, text → stream generates)
    from smoogpt.lm.prompts import PART_INSTRUCT_TASKS
    first_tasks = set(PART_INSTRUCT_TASKS) - {"edit_part"}     # the edit task came with the memory
    assert set(recipe.instruct.mix) == first_tasks | {"part_to_text", "text_to_part"}
    assert recipe.instruct.decoder_dropout > 0
    assert set(recipe.pretrain.mix) == {"part_to_text", "text_to_part"}
    with pytest.raises(InputError, match="unknown LM train config keys"):
        train_lm_module.LMTrainConfig.from_dict({"stepz": 3})
    # The style-tuning run that made the shipped model: same architecture, generation weighted
    # up, balanced inputs, compositions kept in the mix.
    style = train_lm_module.load_lm_recipe(REPO / "configs" / "lm_style.json")
    assert style.model == recipe.model and style.instruct.balance_inputs > 0
    assert style.instruct.mix["text_to_part"] == max(style.instruct.mix.values())
    assert style.instruct.mix["compose_part"] > 0
    # The run that made the retrieval-conditioned model: the edit task weighted most, every
    # earlier task kept so the reasoner and composer keep what they know.
    rag = train_lm_module.load_lm_recipe(REPO / "configs" / "lm_rag.json")
    assert rag.model == recipe.model and rag.instruct.mix["edit_part"] == max(rag.instruct.mix.values())
    assert set(rag.instruct.mix) == set(PART_INSTRUCT_TASKS) | {"part_to_text", "text_to_part"}


def test_cli_registers_train_and_bench_lm():
    from smoogpt.cli import build_parser

    args = build_parser().parse_args(["train", "lm", "--stage", "instruct", "--corpus", "c",
                                      "--max-steps", "3"])
    assert args.stage == "instruct" and args.max_steps == 3 and args.func.__name__ == "run_train"
    args = build_parser().parse_args(["bench", "lm-decoding", "--checkpoint", "x"])
    assert args.func.__name__ == "run_bench"
    args = build_parser().parse_args(["bench", "lm", "--json", "x.json", "--per-task", "2"])
    assert args.func.__name__ == "run_quality_bench" and args.per_task == 2


def test_token_source_from_a_saved_part_tokenizer(tmp_path, monkeypatch):
    """Every take is encoded once, cached under the tokenizer's digest, then read back."""
    import smoogpt.data
    from smoogpt.data import Take
    from smoogpt.skeleton import FEATURE_DIM, NUM_JOINTS
    from smoogpt.tokenizer import PartTokenizer, TokenizerConfig

    model = json.loads((REPO / "configs" / "tokenizer_tiny.json").read_text())["model"]
    torch.manual_seed(0)
    part_tokenizer = PartTokenizer(TokenizerConfig.from_dict(model)).eval()
    part_tokenizer.save_pretrained(tmp_path / "tok")
    from smoogpt.render import synthetic_walk

    rng = np.random.default_rng(0)
    takes = {split: [Take(f"{split}_{i}", 1, "walk", "normal", split,
                          rng.normal(size=(18 + 4 * i, FEATURE_DIM)).astype(np.float32),
                          synthetic_walk(frames=18 + 4 * i).astype(np.float32)) for i in range(2)]
             for split in smoogpt.data.SPLITS}
    monkeypatch.setattr(smoogpt.data, "load_takes", lambda split, cache_dir=None: takes[split])
    source = token_source_from_tokenizer(tmp_path / "tok", token_cache=tmp_path / "c")
    saved = PartTokenizer.from_pretrained(tmp_path / "tok")
    for split_takes in takes.values():
        for take in split_takes:
            expected = saved.encode(take.features)
            got = source.tokens(take.take_id)
            assert all(np.array_equal(got[p], expected[p].numpy()) for p in PART_NAMES)
    # The gait variants of the train walks are encoded too (and only those).
    variants = smoogpt.data.gait_variant_takes(takes["train"])
    assert len(variants) == 2 * len(smoogpt.data.GAIT_VARIANTS)
    for variant in variants:
        expected = saved.encode(variant.features)
        assert all(np.array_equal(source.tokens(variant.take_id)[p], expected[p].numpy()) for p in PART_NAMES)
    assert not any("~" in take_id and not take_id.startswith("train_") for take_id in source._streams)
    assert len(list((tmp_path / "c").glob("tokens-*.npz"))) == 1

    def no_loading(split, cache_dir=None):
        raise AssertionError("the cache should have been used")

    monkeypatch.setattr(smoogpt.data, "load_takes", no_loading)
    cached = token_source_from_tokenizer(tmp_path / "tok", token_cache=tmp_path / "c")
    assert np.array_equal(cached.tokens("val_1")["root"], source.tokens("val_1")["root"])
    assert MotionVocab.from_tokenizer_config(tmp_path / "tok").codebook_sizes["root"] == 32


def test_decoder_dropout_masks_only_answer_positions(untrained):
    labels = untrained.encode_targets(["Root: moves, Backbone: upright, Left Arm: hangs, Right Arm: hangs, "
                                       "Left Leg: steps, Right Leg: steps", "Root: stays"])
    clean = untrained.t5._shift_right(labels)
    dropped = train_lm_module.drop_decoder_inputs(untrained, labels, 0.5, np.random.default_rng(0))
    changed = dropped != clean
    assert dropped[:, 0].eq(untrained.ids.decoder_start_id).all() and not changed[:, 0].any()
    assert dropped[changed].eq(untrained.ids.mask_id).all()
    answer_positions = labels.ne(-100).roll(1, dims=1)
    answer_positions[:, 0] = False
    assert not (changed & ~answer_positions).any()            # padding positions untouched
    share = changed.sum().item() / answer_positions.sum().item()
    assert 0.3 < share < 0.7
    assert torch.equal(train_lm_module.drop_decoder_inputs(untrained, labels, 0.0, np.random.default_rng(0)), clean)
    with pytest.raises(InputError, match="decoder_dropout"):
        train_lm_module.LMTrainConfig(decoder_dropout=1.0)


def test_shuffled_prompts_pair_answers_with_their_neighbours_prompts(corpus, untrained):
    """With one example per batch the shuffle is the identity; with four, answers meet other
    prompts and the (untrained, input-reading) model scores them differently."""
    records, source = corpus
    pool = train_lm_module.ExamplePool(records, ("part_to_text",), untrained, source)
    items = np.arange(min(8, len(pool)))
    own = train_lm_module.evaluate(untrained, pool, items, 4)
    alone = train_lm_module.evaluate(untrained, pool, items, 1, shuffle_prompts=True)
    assert alone["val_loss"] == pytest.approx(own["val_loss"], rel=1e-6)
    shuffled = train_lm_module.evaluate(untrained, pool, items, 4, shuffle_prompts=True)
    assert set(shuffled["val_loss_by_task"]) == {"part_to_text"}
    assert shuffled["val_loss"] != pytest.approx(own["val_loss"], rel=1e-6)


def test_balanced_sampling_draws_rare_inputs_more_often(corpus, untrained):
    records, source = corpus
    pool = train_lm_module.ExamplePool(records, ("text_to_part",), untrained, source)
    # Skew it as real part texts are skewed: one input shared by ten examples.
    pool.items += [pool.items[0]] * 9
    pool.input_keys += [pool.input_keys[0]] * 9
    pool.tokens += [pool.tokens[0]] * 9
    pool.by_task = {"text_to_part": np.arange(len(pool.items))}
    weights = train_lm_module.input_balance_weights(pool, 0.5)
    counts = Counter(pool.input_keys)
    for i, key in enumerate(pool.input_keys):
        assert weights[i] == pytest.approx(counts[key] ** -0.5)
    assert np.all(train_lm_module.input_balance_weights(pool, 0.0) == 1.0)
    # The sampler follows the weights: over many draws the inputs are flatter than the pool.
    sampler = train_lm_module.BatchSampler(pool, {"text_to_part": 1.0}, bucket_factor=10_000, seed=0,
                                           balance_inputs=1.0)
    drawn = Counter(pool.input_keys[i] for step in range(300) for i in sampler.batch(step, 0, 8)[1])
    common = counts.most_common(1)[0][0]
    assert drawn[common] / sum(drawn.values()) < counts[common] / len(pool.input_keys)
    with pytest.raises(InputError, match="balance_inputs"):
        train_lm_module.LMTrainConfig(balance_inputs=2.0)
