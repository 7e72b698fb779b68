"""Decoding that can only produce well-formed answers, with a KV cache.

    texts = generate_part_texts(lm, [reason_text_prompt(g), compose_prompt(c, s)])  # batched
    texts[0]["left_arm"]                                   # six part texts per prompt
    tokens = generate_motion(lm, [generate_prompt(parts, 30)], length=30)
    tokens["root"].shape                                   # (B, 30) codes per part
    tokens = generate_motion(lm, prompts, 30, fixed={"root": root_codes})  # keep root as is
    generate_motion(lm, prompts, 30, temperature=0.8, top_k=50, seed=1)     # sampled
    generate_text(lm, [part_to_text_prompt(...)]);  generate_part_motion(lm, prompts, "root", 30)

Part-text answers follow a small state machine over the generated prefix: `Root:` is
forced first; inside a part only text pieces are allowed (no motion tokens, tags, labels or
special ids, and no piece with ':', '<', '>' or '_', so no reserved word can be spelled out
of pieces); the next label — always the next one in order — or, after `Right Leg:`, </s>
becomes allowed once the part has a piece with content, and is forced after
`max_part_tokens`. Motion answers have a fixed shape: the answer string for N template codes
is tokenized once into a template whose code positions are the only free slots, each
restricted to its own part's K codes, so every stream has exactly N tokens of the right
part and the labels, tags and separators come out bit-exact. Fixed parts (partial
regeneration) are written into the template and forced like the structure.

A hand-written loop rather than `generate()` + a LogitsProcessor: it takes a per-call
`torch.Generator` (seeded sampling without touching the global RNG), and it feeds every run
of forced tokens (structure, fixed parts) to the decoder in one cached forward instead of
one step each. temperature 0 is greedy; otherwise softmax(logits / temperature) restricted
to the allowed ids and, with top_k > 0, to the k most likely of them.
"""

from __future__ import annotations

import inspect
import logging
import time
from contextlib import contextmanager

import torch

from smoogpt.errors import InputError
from smoogpt.skeleton import PART_NAMES

log = logging.getLogger(__name__)

def _cache_keyword(t5) -> str:
    """transformers 5 names the decoder cache argument `cache`, 4.x `past_key_values`."""
    return "cache" if "cache" in inspect.signature(type(t5).forward).parameters else "past_key_values"


@contextmanager
def _inference(lm):
    was_training = lm.training
    lm.eval()
    try:
        with torch.inference_mode():
            yield
    finally:
        lm.train(was_training)


class _Session:
    """One batch of prompts: the encoder run once, then cached decoder forwards."""

    def __init__(self, lm, prompts: list[str]):
        if not prompts:
            raise InputError("no prompts to decode")
        self.lm = lm
        # Each distinct prompt is encoded once: a reranked reasoning call decodes the same six
        # prompts several times (sampled candidates), and the encoder was a third of its time.
        unique = list(dict.fromkeys(prompts))
        enc = lm.encode_inputs(unique)
        outputs = lm.t5.get_encoder()(input_ids=enc["input_ids"], attention_mask=enc["attention_mask"])
        if len(unique) < len(prompts):
            rows = torch.tensor([unique.index(p) for p in prompts], device=enc["input_ids"].device)
            outputs.last_hidden_state = outputs.last_hidden_state.index_select(0, rows)
            enc["attention_mask"] = enc["attention_mask"].index_select(0, rows)
        self.attention_mask = enc["attention_mask"]
        self.encoder_outputs = outputs
        self.cache = None
        self.cache_kw = _cache_keyword(lm.t5)
        self.forwards = 0
        self.batch = len(prompts)

    def feed(self, tokens: torch.Tensor) -> torch.Tensor:
        """tokens (B, k) appended to the decoder input → logits (B, V) for the next token."""
        out = self.lm.t5(encoder_outputs=self.encoder_outputs, attention_mask=self.attention_mask,
                         decoder_input_ids=tokens.to(self.lm.device), use_cache=True,
                         **{self.cache_kw: self.cache})
        self.cache = out.cache if hasattr(out, "cache") else out.past_key_values
        self.forwards += 1
        return out.logits[:, -1].float()


def _generator(seed: int | None, device: torch.device) -> torch.Generator | None:
    if seed is None:
        return None
    return torch.Generator(device=device).manual_seed(int(seed))


def _choose(logits: torch.Tensor, allowed: torch.Tensor | None, temperature: float, top_k: int,
            generator: torch.Generator | None) -> torch.Tensor:
    """logits (B, C), allowed (B, C) bool or None (all) → chosen indices (B,)."""
    if allowed is not None:
        logits = logits.masked_fill(~allowed, float("-inf"))
    if temperature <= 0:
        return logits.argmax(-1)
    logits = logits / temperature
    if top_k > 0 and top_k < logits.shape[-1]:
        kth = torch.topk(logits, top_k, dim=-1).values[:, -1:]
        logits = logits.masked_fill(logits < kth, float("-inf"))
    probs = torch.softmax(logits, dim=-1)
    return torch.multinomial(probs, 1, generator=generator).squeeze(1)


def _check_sampling(temperature: float, top_k: int) -> None:
    if temperature < 0 or top_k < 0:
        raise InputError(f"temperature and top_k must be non-negative, got {temperature}, {top_k}")


# --- text answers -------------------------------------------------------------------------
def _decode_segments(lm, prompts: list[str], labels: list[int], max_segment_tokens: int,
                     temperature: float, top_k: int, seed: int | None
                     ) -> tuple[list[list[list[int]]], int]:
    """Constrained text decoding → (per prompt, per segment, the text piece ids; the number
    of decoder forwards).

    labels: the label id opening each segment (the six part labels), or [] for a single
    unlabelled segment ended by </s>."""
    if max_segment_tokens < 1:
        raise InputError(f"max tokens per part must be at least 1, got {max_segment_tokens}")
    _check_sampling(temperature, top_k)
    ids = lm.ids
    text_mask, content_mask = ids.answer_mask.to(lm.device), ids.content_mask.to(lm.device)
    segments_total = max(1, len(labels))
    session = _Session(lm, prompts)
    batch, vocab_size = session.batch, ids.size
    generator = _generator(seed, lm.device)
    segment = [0 if not labels else -1] * batch   # -1: before the first label
    count = [0] * batch
    content = [False] * batch
    done = [False] * batch
    pieces: list[list[list[int]]] = [[[] for _ in range(segments_total)] for _ in range(batch)]
    feed = torch.full((batch, 1), ids.decoder_start_id, dtype=torch.long)

    def next_id(row: int) -> int:
        s = segment[row] + 1
        return labels[s] if s < len(labels) else ids.eos_id

    while not all(done):
        logits = session.feed(feed)
        allowed = torch.zeros((batch, vocab_size), dtype=torch.bool, device=lm.device)
        for row in range(batch):
            if done[row]:
                allowed[row, ids.pad_id] = True
            elif segment[row] < 0 or count[row] >= max_segment_tokens:
                allowed[row, labels[0] if segment[row] < 0 else next_id(row)] = True
            elif not content[row] and count[row] == max_segment_tokens - 1:
                allowed[row] = content_mask
            else:
                allowed[row] = text_mask
                if content[row]:
                    allowed[row, next_id(row)] = True
        chosen = _choose(logits, allowed, temperature, top_k, generator).cpu()
        for row in range(batch):
            if done[row]:
                continue
            token = int(chosen[row])
            if token == ids.eos_id:
                done[row] = True
            elif labels and (segment[row] < 0 or token == next_id(row)):
                segment[row] += 1
                count[row], content[row] = 0, False
            else:
                pieces[row][segment[row]].append(token)
                count[row] += 1
                content[row] = content[row] or bool(content_mask[token])
        feed = chosen[:, None]
    log.debug("text decoding: %d prompts, %d decoder forwards", batch, session.forwards)
    return pieces, session.forwards


def _segment_text(lm, piece_ids: list[int]) -> str:
    text = lm.tokenizer.decode(piece_ids, skip_special_tokens=True)
    return " ".join(text.split()).strip(" ,")


def generate_part_texts(lm, prompts: list[str], max_part_tokens: int = 64,
                        temperature: float = 0.0, top_k: int = 0,
                        seed: int | None = None) -> list[dict[str, str]]:
    """Six part texts per prompt (reason and compose answers), in one batch.

    Each text is non-empty, made of text pieces only, at most max_part_tokens pieces."""
    labels = [lm.ids.label_ids[p] for p in PART_NAMES]
    with _inference(lm):
        rows, _ = _decode_segments(lm, list(prompts), labels, max_part_tokens, temperature,
                                   top_k, seed)
    return [{p: _segment_text(lm, row[i]) for i, p in enumerate(PART_NAMES)} for row in rows]


def generate_text(lm, prompts: list[str], max_tokens: int = 64, temperature: float = 0.0,
                  top_k: int = 0, seed: int | None = None) -> list[str]:
    """One free text per prompt (pre-training's part motion → part text), text pieces only."""
    with _inference(lm):
        rows, _ = _decode_segments(lm, list(prompts), [], max_tokens, temperature, top_k, seed)
    return [_segment_text(lm, row[0]) for row in rows]


# --- motion answers -----------------------------------------------------------------------
def _template(lm, parts: tuple[str, ...], length: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Token ids of the answer for `length` template codes per part → (ids (L,), the part index
    (into PART_NAMES) of each code slot, -1 elsewhere (L,))."""
    template_codes = {p: [0] * length for p in parts}
    text = lm.vocab.format_motion(template_codes) if len(parts) == len(PART_NAMES) else \
        lm.vocab.format_stream(parts[0], template_codes[parts[0]])
    ids = torch.tensor(lm.tokenizer(text)["input_ids"], dtype=torch.long)
    slot_part = lm.ids.part_of_id[ids]
    for i, part in enumerate(PART_NAMES):
        slots = int((slot_part == i).sum())
        if slots not in (0, length):
            raise InputError(f"the motion template has {slots} slots for {part}, expected {length}")
    return ids, slot_part


def _fixed_codes(fixed: dict | None, parts: tuple[str, ...], batch: int, length: int,
                 vocab) -> dict[str, torch.Tensor]:
    out = {}
    for part, codes in (fixed or {}).items():
        if part not in parts:
            raise InputError(f"fixed part {part!r} is not one of the generated parts {list(parts)}")
        t = torch.as_tensor(codes).long().cpu()
        if t.ndim == 1:
            t = t[None].expand(batch, -1)
        if t.shape != (batch, length):
            raise InputError(f"fixed tokens of {part} must have shape ({length},) or "
                             f"({batch}, {length}), got {tuple(t.shape)}")
        if int(t.min()) < 0 or int(t.max()) >= vocab.codebook_sizes[part]:
            raise InputError(f"fixed tokens of {part} must lie in [0, "
                             f"{vocab.codebook_sizes[part]})")
        out[part] = t
    return out


def _decode_template(lm, prompts: list[str], parts: tuple[str, ...], length: int,
                     fixed: dict | None, temperature: float, top_k: int,
                     seed: int | None) -> dict[str, torch.Tensor]:
    if int(length) <= 0:
        raise InputError(f"the motion length must be at least one token, got {length}")
    _check_sampling(temperature, top_k)
    length = int(length)
    ids = lm.ids
    template, slot_part = _template(lm, parts, length)
    if len(template) > lm.config.max_target_length:
        log.warning("a %d-token answer (%d codes per part) is longer than the %d tokens the "
                    "model was configured for", len(template), length, lm.config.max_target_length)
    batch = len(prompts)
    fixed_codes = _fixed_codes(fixed, parts, batch, length, lm.vocab)
    out = template[None].repeat(batch, 1)                 # (B, L) answer ids
    free = slot_part >= 0
    for part, codes in fixed_codes.items():
        where = slot_part == PART_NAMES.index(part)
        out[:, where] = ids.code_ids[part][codes]
        free &= ~where
    if bool(free.any()):
        session = _Session(lm, prompts)
        generator = _generator(seed, lm.device)
        code_ids = {p: ids.code_ids[p].to(lm.device) for p in parts}
        feed = torch.full((batch, 1), ids.decoder_start_id, dtype=torch.long)
        for pos in range(len(template)):
            if not free[pos]:
                feed = torch.cat([feed, out[:, pos:pos + 1]], dim=1)
                continue
            part = PART_NAMES[int(slot_part[pos])]
            logits = session.feed(feed)[:, code_ids[part]]           # (B, K_part)
            code = _choose(logits, None, temperature, top_k, generator).cpu()
            out[:, pos] = ids.code_ids[part][code]
            feed = out[:, pos:pos + 1]
        log.debug("motion decoding: %d prompts × %d tokens, %d decoder forwards", batch,
                  len(template), session.forwards)
    result = {}
    for part in parts:
        where = slot_part == PART_NAMES.index(part)
        result[part] = ids.code_of_id[out[:, where]]
    return result


def generate_motion(lm, prompts: list[str], length: int, fixed: dict | None = None,
                    temperature: float = 0.0, top_k: int = 0,
                    seed: int | None = None) -> dict[str, torch.Tensor]:
    """Six synchronised token streams per prompt: {part: LongTensor (B, length)} of codes.

    fixed: {part: codes (length,) or (B, length)} kept exactly (forced); the other parts
    are generated conditioned on them wherever they come earlier in the answer."""
    with _inference(lm):
        return _decode_template(lm, list(prompts), PART_NAMES, length, fixed, temperature,
                                top_k, seed)


def generate_part_motion(lm, prompts: list[str], part: str, length: int,
                         temperature: float = 0.0, top_k: int = 0,
                         seed: int | None = None) -> torch.Tensor:
    """One part's stream per prompt (pre-training's part text → part motion): (B, length)."""
    if part not in PART_NAMES:
        raise InputError(f"unknown part {part!r}; parts are {list(PART_NAMES)}")
    with _inference(lm):
        return _decode_template(lm, list(prompts), (part,), length, None, temperature, top_k,
                                seed)[part]


# --- speed ----------------------------------------------------------------------------------
def decoding_speed(lm, length: int = 30, batch: int = 1, repeats: int = 3) -> dict:
    """Wall time (best of `repeats`) of greedy cached decoding on lm's device.

    → {"motion_ms_per_token", "text_ms_per_token", ...}: a motion answer of `length` codes
    per part (ms per generated code token; structure tokens are fed in chunks), and six
    part texts of at most 16 pieces each (ms per decoder step)."""
    from smoogpt.lm.prompts import generate_prompt, reason_text_prompt

    parts = {p: "moves forward slowly" for p in PART_NAMES}
    motion_prompts = [generate_prompt(parts, length)] * batch
    text_prompts = [reason_text_prompt("a person walks forward slowly")] * batch
    generate_motion(lm, motion_prompts, length)                      # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        generate_motion(lm, motion_prompts, length)
        times.append(time.perf_counter() - start)
    motion_s = min(times)
    labels = [lm.ids.label_ids[p] for p in PART_NAMES]
    text_times, text_steps = [], 0
    with _inference(lm):
        for _ in range(repeats):
            start = time.perf_counter()
            _, text_steps = _decode_segments(lm, text_prompts, labels, 16, 0.0, 0, None)
            text_times.append(time.perf_counter() - start)
    generated = len(PART_NAMES) * length
    return {
        "device": str(lm.device), "threads": torch.get_num_threads(), "batch": batch,
        "parameters": lm.num_parameters(), "motion_length": length,
        "motion_seconds": motion_s, "motion_tokens": generated,
        "motion_ms_per_token": 1000 * motion_s / generated,
        "text_seconds": min(text_times), "text_steps": text_steps,
        "text_ms_per_token": 1000 * min(text_times) / text_steps,
    }
