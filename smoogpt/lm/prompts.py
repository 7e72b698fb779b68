"""Prompts of SMooGPT's language model, the part-text answer format, and the training corpus.

The paper gives every task an input, a task sentence and an answer; here a prompt is the
encoder string `Input: <...> Task: <...>` and the answer is the decoder target:

    reason_text_prompt("a person walks like an old man")        → answer: part texts
    reason_motion_prompt({part: codes (N,)}, vocab)              → answer: part texts
    compose_prompt(content_parts, style_parts)                   → answer: part texts
    generate_prompt(parts, length=N, global_text=None)           → answer: six streams of N
    part_to_text_prompt(part, codes, vocab) / text_to_part_prompt(part, text, N)   (pre-training)
    edit_part_prompt(part, text, reference codes, vocab)         → answer: that part's stream,
                                                                   as long as the reference

Part texts are written `Root: <..>, Backbone: <..>, Left Arm: <..>, Right Arm: <..>,
Left Leg: <..>, Right Leg: <..>` (`format_part_texts`) and read back by `parse_part_texts`.
The labels are single vocabulary tokens, so they anchor the parse even when a part text
itself contains commas.

Corpus records (JSONL, one dict a line, written by the corpus builder) are turned into
(input, target) `Example`s by `examples_from_record`; token streams are looked up at that
point through a `TokenSource` (take id → {part: codes}), windows in frames become token
indices `frame // frames_per_token`. During instruction tuning the generate inputs are
randomly masked (the global text dropped, or one or two part texts replaced by `<mask>`)
so the model does not lean on one input.
"""

from __future__ import annotations

import json
import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Protocol

import numpy as np

from smoogpt.errors import InputError
from smoogpt.lm.motion_tokens import PART_LABEL_TOKENS, PART_SEPARATOR, MotionVocab, part_label
from smoogpt.skeleton import PART_LABELS, PART_NAMES

MASK_TOKEN = "<mask>"   # stands for a part text the model must do without
RESERVED_CHARACTERS = ":<>_"   # every reserved word (labels, tags, codes, <mask>) has one

REASON_TEXT_TASK = "Reason out the body-part texts of the described motion."
REASON_MOTION_TASK = "Reason out the body-part texts of the motion."
COMPOSE_TASK = ("Compose the content and style body-part texts into a unified conflict-free "
                "set of body-part texts; pay attention to conflicts.")
GENERATE_TASK = "Generate the corresponding body-part motions, {length} tokens per part."
PART_TO_TEXT_TASK = "Describe the {label} motion."
REASON_PART_TASK = "Reason out the {label} text of the described motion."
COMPOSE_PART_TASK = ("Compose the {label} text from the content and style texts; "
                     "pay attention to conflicts.")
TEXT_TO_PART_TASK = "Generate the {label} motion, {length} tokens."
EDIT_PART_TASK = "Edit the reference {label} motion to fit the text, {length} tokens."

# Example tasks and the kind of answer each expects (the decoder needed for it).
ANSWER_KINDS = {
    "reason_text": "part_texts", "reason_motion": "part_texts", "compose": "part_texts",
    "generate": "motion", "part_to_text": "text", "text_to_part": "part_motion",
    "reason_text_part": "text", "compose_part": "text", "global_to_part": "part_motion",
    "edit_part": "part_motion",
}
PRETRAIN_TASKS = ("part_to_text", "text_to_part")
# Part-wise instruction tasks: one part's answer per example (the six are decoded as a batch).
# Their short answers cannot be predicted without reading the prompt, which the six-part
# answers of the tasks above could largely be (see configs/lm.json).
PART_INSTRUCT_TASKS = ("reason_text_part", "compose_part", "global_to_part", "edit_part")
INSTRUCT_TASKS = ("reason_text", "reason_motion", "compose", "generate") + PART_INSTRUCT_TASKS
RECORD_TASKS = ("reason", "compose", "generate", "part_text", "edit")

_RESERVED = re.compile(
    r"(" + "|".join(re.escape(t) for t in PART_LABEL_TOKENS) + "|" + re.escape(MASK_TOKEN)
    + r"|</?(?:" + "|".join(PART_NAMES) + r")>|\b(?:" + "|".join(PART_NAMES) + r")_\d+\b)")


class CorpusError(InputError):
    """A corpus record is malformed or refers to token streams that do not exist."""


# --- text ---------------------------------------------------------------------------------
def normalize_text(text: str) -> str:
    """NFKC, whitespace runs collapsed to one space, stripped."""
    return " ".join(unicodedata.normalize("NFKC", str(text)).split())


def check_text(text, what: str) -> str:
    """A normalised non-empty text that contains no reserved word (part labels, part tags,
    motion tokens, <mask>), which would break the answer format."""
    if not isinstance(text, str):
        raise InputError(f"{what} must be a string, got {type(text).__name__}")
    norm = normalize_text(text)
    if not norm:
        raise InputError(f"{what} is empty")
    reserved = _RESERVED.search(norm)
    if reserved:
        raise InputError(f"{what} contains the reserved word {reserved.group(0)!r}: {norm!r}")
    return norm


def format_part_texts(parts: dict, allow_mask: bool = False) -> str:
    """{part: text} for the six parts → 'Root: ..., Backbone: ..., ..., Right Leg: ...'.

    With allow_mask, a part whose text is None is written as `<mask>`."""
    if not isinstance(parts, dict) or set(parts) != set(PART_NAMES):
        got = sorted(parts) if isinstance(parts, dict) else type(parts).__name__
        raise InputError(f"part texts need exactly the parts {list(PART_NAMES)}, got {got}")
    pieces = []
    for part in PART_NAMES:
        text = parts[part]
        if text is None and allow_mask:
            text = MASK_TOKEN
        else:
            text = check_text(text, f"the {PART_LABELS[part]} text")
        pieces.append(f"{part_label(part)} {text}")
    return PART_SEPARATOR.join(pieces)


_PART_TEXT_PATTERN = re.compile(
    r"^\s*" + r",\s*".join(re.escape(part_label(p)) + rf"\s*(?P<{p}>.*?)" for p in PART_NAMES)
    + r"\s*$", re.DOTALL)


def parse_part_texts(text: str) -> dict[str, str]:
    """Inverse of format_part_texts: → {part: text} for the six parts, in PART_NAMES order.

    Raises InputError naming the first label that is missing or out of order."""
    if not isinstance(text, str):
        raise InputError(f"part texts must be a string, got {type(text).__name__}")
    match = _PART_TEXT_PATTERN.match(text)
    if match is None:
        position = 0
        for label in PART_LABEL_TOKENS:
            found = text.find(label, position)
            if found < 0:
                raise InputError(f"part texts lack {label!r} (after position {position}); "
                                 f"expected 'Root: ..., Backbone: ..., ..., Right Leg: ...', "
                                 f"got {text[:80]!r}")
            position = found + len(label)
        raise InputError(f"part texts are not in the form 'Root: ..., Backbone: ..., ..., "
                         f"Right Leg: ...': {text[:80]!r}")
    out = {part: normalize_text(match[part]) for part in PART_NAMES}
    empty = [PART_LABELS[p] for p, t in out.items() if not t]
    if empty:
        raise InputError(f"part texts have an empty text for {', '.join(empty)}")
    return out


# --- prompts ------------------------------------------------------------------------------
def _prompt(content: str, task: str) -> str:
    return f"Input: {content} Task: {task}"


def reason_text_prompt(global_text: str) -> str:
    """Global text → (answer) six part texts."""
    return _prompt(check_text(global_text, "the global text"), REASON_TEXT_TASK)


def reason_motion_prompt(tokens: dict, vocab: MotionVocab) -> str:
    """Six token streams {part: codes (N,)} → (answer) six part texts."""
    return _prompt(vocab.format_motion(tokens), REASON_MOTION_TASK)


def compose_prompt(content_parts: dict, style_parts: dict) -> str:
    """Content part texts + style part texts → (answer) six composed part texts."""
    return _prompt(f"Content: {format_part_texts(content_parts)} "
                   f"Style: {format_part_texts(style_parts)}", COMPOSE_TASK)


def generate_prompt(parts: dict, length: int, global_text: str | None = None) -> str:
    """Six part texts (None = masked) [+ global text] → (answer) six streams of `length`."""
    if int(length) <= 0:
        raise InputError(f"the motion length must be at least one token, got {length}")
    content = format_part_texts(parts, allow_mask=True)
    if global_text is not None:
        content += f" Global: {check_text(global_text, 'the global text')}"
    return _prompt(content, GENERATE_TASK.format(length=int(length)))


def reason_part_prompt(global_text: str, part: str) -> str:
    """Global text → (answer) the text of one part."""
    return _prompt(check_text(global_text, "the global text"),
                   REASON_PART_TASK.format(label=PART_LABELS[_known_part(part)]))


def compose_part_prompt(content_parts: dict, style_parts: dict, part: str) -> str:
    """One part's content and style texts (+ the content's root text, which says whether
    the body travels) → (answer) that part's composed text."""
    part = _known_part(part)
    content = check_text(content_parts[part], f"the content {PART_LABELS[part]} text")
    style = check_text(style_parts[part], f"the style {PART_LABELS[part]} text")
    text = f"Content: {content} Style: {style}"
    if part != "root":
        text += f" Context: {check_text(content_parts['root'], 'the content Root text')}"
    return _prompt(text, COMPOSE_PART_TASK.format(label=PART_LABELS[part]))


def _known_part(part: str) -> str:
    if part not in PART_NAMES:
        raise InputError(f"unknown part {part!r}; parts are {list(PART_NAMES)}")
    return part


def part_to_text_prompt(part: str, codes, vocab: MotionVocab) -> str:
    """One part's stream → (answer) that part's text."""
    return _prompt(vocab.format_stream(part, codes), PART_TO_TEXT_TASK.format(label=PART_LABELS[part]))


def text_to_part_prompt(part: str, text: str, length: int) -> str:
    """One part's text → (answer) that part's stream of `length` tokens."""
    if part not in PART_NAMES:
        raise InputError(f"unknown part {part!r}; parts are {list(PART_NAMES)}")
    if int(length) <= 0:
        raise InputError(f"the motion length must be at least one token, got {length}")
    return _prompt(check_text(text, f"the {PART_LABELS[part]} text"),
                   TEXT_TO_PART_TASK.format(label=PART_LABELS[part], length=int(length)))


def edit_part_prompt(part: str, text: str, reference, vocab: MotionVocab) -> str:
    """One part's text and a reference stream of that part (real motion retrieved for the
    text, from another take) → (answer) the part's stream, as many tokens as the reference:
    the reference where it already does what the text says, changed where it does not."""
    part = _known_part(part)
    codes = np.asarray(reference).reshape(-1)
    if len(codes) == 0:
        raise InputError("the reference stream is empty")
    return _prompt(f"{check_text(text, f'the {PART_LABELS[part]} text')} Reference: "
                   f"{vocab.format_stream(part, codes)}",
                   EDIT_PART_TASK.format(label=PART_LABELS[part], length=len(codes)))


def template_texts() -> list[str]:
    """The fixed words of every prompt (for the text tokenizer's training text)."""
    return [REASON_TEXT_TASK, REASON_MOTION_TASK, COMPOSE_TASK,
            GENERATE_TASK.format(length=30), "Input: Task: Content: Style: Global:"] + [
        PART_TO_TEXT_TASK.format(label=PART_LABELS[p]) for p in PART_NAMES] + [
        TEXT_TO_PART_TASK.format(label=PART_LABELS[p], length=30) for p in PART_NAMES] + [
        REASON_PART_TASK.format(label=PART_LABELS[p]) for p in PART_NAMES] + [
        COMPOSE_PART_TASK.format(label=PART_LABELS[p]) + " Context:" for p in PART_NAMES] + [
        EDIT_PART_TASK.format(label=PART_LABELS[p], length=30) + " Reference:" for p in PART_NAMES]


# --- token streams of corpus records ------------------------------------------------------
class TokenSource(Protocol):
    """Part token streams of the dataset's takes."""

    def tokens(self, take_id: str) -> dict[str, np.ndarray]:
        """take id → {part: int codes (N,)}, six streams of one length."""


class InMemoryTokenSource:
    """A TokenSource over a dict {take_id: {part: codes (N,)}} (tests, small corpora)."""

    def __init__(self, streams: dict[str, dict], tokenizer_fingerprint: str | None = None):
        self.tokenizer_fingerprint = tokenizer_fingerprint   # of the tokenizer that made the codes
        self._streams = {}
        for take_id, parts in streams.items():
            if set(parts) != set(PART_NAMES):
                raise InputError(f"take {take_id!r} needs streams for {list(PART_NAMES)}")
            arrays = {p: np.asarray(parts[p], dtype=np.int64) for p in PART_NAMES}
            if len({len(a) for a in arrays.values()}) != 1:
                raise InputError(f"take {take_id!r} has streams of different lengths")
            self._streams[take_id] = arrays

    def tokens(self, take_id: str) -> dict[str, np.ndarray]:
        if take_id not in self._streams:
            raise CorpusError(f"no token streams for take {take_id!r}")
        return self._streams[take_id]

    def __contains__(self, take_id: str) -> bool:
        return take_id in self._streams


def window_tokens(record: dict, source: TokenSource, vocab: MotionVocab,
                  parts: Iterable[str] = PART_NAMES) -> dict[str, np.ndarray]:
    """The codes of `parts` for a record's `token_sources` and frame `window` [start, end):
    each part from its own take, token indices start//r ... start//r + (end-start)//r."""
    sources, window = record.get("token_sources"), record.get("window")
    if not isinstance(window, (list, tuple)) or len(window) != 2:
        raise CorpusError(f"record window must be [start_frame, end_frame], got {window!r}")
    start, end = int(window[0]), int(window[1])
    r = vocab.frames_per_token
    first, count = start // r, (end - start) // r
    if start < 0 or count <= 0:
        raise CorpusError(f"window {window} covers no whole token ({r} frames per token)")
    out = {}
    for part in parts:
        if not isinstance(sources, dict) or part not in sources:
            raise CorpusError(f"record token_sources lacks the part {part!r}")
        stream = np.asarray(source.tokens(sources[part])[part], dtype=np.int64)
        if first + count > len(stream):
            raise CorpusError(f"window {window} (tokens {first}..{first + count}) runs past the "
                              f"{len(stream)} tokens of take {sources[part]!r}")
        out[part] = stream[first:first + count]
    return out


# --- corpus records -----------------------------------------------------------------------
def _check_parts(record: dict, key: str) -> None:
    parts = record.get(key)
    if not isinstance(parts, dict) or set(parts) != set(PART_NAMES):
        got = sorted(parts) if isinstance(parts, dict) else type(parts).__name__
        raise CorpusError(f"record {key} must have exactly the parts {list(PART_NAMES)}, got {got}")


def validate_record(record: dict) -> dict:
    """Check a corpus record's keys for its task; returns it unchanged."""
    if not isinstance(record, dict):
        raise CorpusError(f"a corpus record must be a JSON object, got {type(record).__name__}")
    task = record.get("task")
    if task not in RECORD_TASKS:
        raise CorpusError(f"record task must be one of {RECORD_TASKS}, got {task!r}")
    if not isinstance(record.get("split"), str):
        raise CorpusError("record lacks its 'split'")
    if task == "reason":
        _check_parts(record, "target_parts")
        if record.get("source") == "text":
            if not isinstance(record.get("global"), str):
                raise CorpusError("a reason-from-text record needs a 'global' text")
        elif record.get("source") == "motion":
            _check_parts(record, "token_sources")
        else:
            raise CorpusError(f"reason record source must be 'text' or 'motion', got "
                              f"{record.get('source')!r}")
    elif task == "compose":
        for key in ("content_parts", "style_parts", "target_parts"):
            _check_parts(record, key)
    elif task == "edit":
        _check_parts(record, "parts")
        _check_parts(record, "token_sources")
        references = record.get("references")
        if not isinstance(references, dict) or set(references) != set(PART_NAMES):
            raise CorpusError(f"an edit record needs references for exactly the parts {list(PART_NAMES)}")
        lengths = {len(v) if isinstance(v, list) else -1 for v in references.values()}
        if len(lengths) != 1 or lengths.pop() <= 0 or not all(
                isinstance(c, int) and c >= 0 for v in references.values() for c in v):
            raise CorpusError("an edit record's references must be six non-empty lists of codes of one length")
    elif task == "generate":
        _check_parts(record, "parts")
        _check_parts(record, "token_sources")
        if record.get("global") is not None and not isinstance(record["global"], str):
            raise CorpusError("a generate record's 'global' must be a string or null")
    else:
        if record.get("part") not in PART_NAMES:
            raise CorpusError(f"a part_text record's part must be one of {PART_NAMES}, got "
                              f"{record.get('part')!r}")
        if not isinstance(record.get("text"), str):
            raise CorpusError("a part_text record needs its 'text'")
        if not isinstance(record.get("token_sources"), dict) or \
                record["part"] not in record["token_sources"]:
            raise CorpusError(f"a part_text record needs token_sources[{record['part']!r}]")
    return record


def corpus_files(paths: Iterable[str | Path]) -> list[Path]:
    """JSONL files named by `paths` (files, or folders whose *.jsonl are taken, sorted)."""
    files: list[Path] = []
    for path in paths:
        path = Path(path)
        if path.is_dir():
            found = sorted(path.glob("*.jsonl"))
            if not found:
                raise CorpusError(f"corpus folder {path} has no .jsonl files")
            files += found
        elif path.is_file():
            files.append(path)
        else:
            raise CorpusError(f"corpus path {path} does not exist")
    return files


def load_corpus(paths: Iterable[str | Path]) -> list[dict]:
    """Every validated record of the JSONL corpus files/folders, in file and line order."""
    records = []
    for file in corpus_files(paths):
        with file.open() as handle:
            for number, line in enumerate(handle, 1):
                if not line.strip():
                    continue
                try:
                    records.append(validate_record(json.loads(line)))
                except json.JSONDecodeError as error:
                    raise CorpusError(f"{file}:{number}: not valid JSON ({error})") from error
                except CorpusError as error:
                    raise CorpusError(f"{file}:{number}: {error}") from error
    return records


def record_texts(record: dict) -> list[str]:
    """All natural-language texts of a record (text tokenizer training)."""
    texts = []
    for key in ("global", "text"):
        if isinstance(record.get(key), str):
            texts.append(normalize_text(record[key]))
    for key in ("target_parts", "content_parts", "style_parts", "parts"):
        if isinstance(record.get(key), dict):
            texts += [normalize_text(t) for t in record[key].values() if isinstance(t, str)]
    return texts


def is_heldout(record: dict) -> bool:
    meta = record.get("meta")
    return isinstance(meta, dict) and bool(meta.get("heldout"))


# --- examples -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Example:
    """One (input, target) pair. `length` is N for motion answers; `part` for pre-training."""

    task: str
    input: str
    target: str
    length: int | None = None
    part: str | None = None

    @property
    def answer_kind(self) -> str:
        return ANSWER_KINDS[self.task]


def example_tasks(record: dict) -> tuple[str, ...]:
    """The example tasks `examples_from_record` makes from a record, in its order."""
    if record["task"] == "reason":
        return ("reason_text", "reason_text_part") if record.get("source") == "text" else ("reason_motion",)
    if record["task"] == "part_text":
        return PRETRAIN_TASKS
    if record["task"] == "compose":
        return ("compose", "compose_part")
    if record["task"] == "edit":
        return ("edit_part",)
    return ("generate", "global_to_part") if record.get("global") else ("generate",)


def mask_generate_inputs(parts: dict, global_text: str | None, rng: np.random.Generator,
                         mask_prob: float) -> tuple[dict, str | None]:
    """With probability mask_prob, drop the global text, mask one or two part texts, or mask
    all six part texts and keep only the global text (chosen uniformly among the options that
    exist); else return the inputs unchanged. The global-only inputs teach the same network
    the whole-body "global sentence → motion" task that the global-text baseline is run on."""
    if mask_prob <= 0 or rng.random() >= mask_prob:
        return parts, global_text
    options = (["global", "all"] if global_text is not None else []) + ["one", "two"]
    choice = options[int(rng.integers(len(options)))]
    if choice == "global":
        return parts, None
    if choice == "all":
        return {p: None for p in PART_NAMES}, global_text
    count = 1 if choice == "one" else 2
    masked = set(rng.choice(len(PART_NAMES), size=count, replace=False).tolist())
    return {p: (None if i in masked else parts[p]) for i, p in enumerate(PART_NAMES)}, global_text


def examples_from_record(record: dict, source: TokenSource | None, vocab: MotionVocab,
                         rng: np.random.Generator | None = None,
                         mask_prob: float = 0.0) -> list[Example]:
    """The training examples of one record: one per record, two for part_text records
    (motion → text and text → motion). rng/mask_prob drive the generate-input masking
    (no masking without rng)."""
    task = record["task"]
    if task == "reason" and record["source"] == "text":
        return [Example("reason_text", reason_text_prompt(record["global"]),
                        format_part_texts(record["target_parts"]))] + [
            Example("reason_text_part", reason_part_prompt(record["global"], p),
                    check_text(record["target_parts"][p], f"the {PART_LABELS[p]} text"), part=p)
            for p in PART_NAMES]
    if task == "reason":
        tokens = window_tokens(record, _need(source), vocab)
        return [Example("reason_motion", reason_motion_prompt(tokens, vocab),
                        format_part_texts(record["target_parts"]))]
    if task == "compose":
        return [Example("compose", compose_prompt(record["content_parts"], record["style_parts"]),
                        format_part_texts(record["target_parts"]))] + [
            Example("compose_part", compose_part_prompt(record["content_parts"], record["style_parts"], p),
                    check_text(record["target_parts"][p], f"the {PART_LABELS[p]} text"), part=p)
            for p in PART_NAMES]
    if task == "edit":
        return edit_examples(record, _need(source), vocab)
    if task == "generate":
        tokens = window_tokens(record, _need(source), vocab)
        length = len(tokens[PART_NAMES[0]])
        parts, global_text = record["parts"], record.get("global")
        if rng is not None:
            parts, global_text = mask_generate_inputs(parts, global_text, rng, mask_prob)
        examples = [Example("generate", generate_prompt(parts, length, global_text),
                            vocab.format_motion(tokens), length=length)]
        if record.get("global"):   # the unmasked record's global sentence, for the part-wise task
            examples += [Example("global_to_part", text_to_part_prompt(p, record["global"], length),
                                 vocab.format_stream(p, tokens[p]), length=length, part=p)
                         for p in PART_NAMES]
        return examples
    part = record["part"]
    codes = window_tokens(record, _need(source), vocab, parts=(part,))[part]
    text = check_text(record["text"], f"the {PART_LABELS[part]} text")
    return [Example("part_to_text", part_to_text_prompt(part, codes, vocab), text, part=part),
            Example("text_to_part", text_to_part_prompt(part, text, len(codes)),
                    vocab.format_stream(part, codes), length=len(codes), part=part)]


def edit_examples(record: dict, source: TokenSource, vocab: MotionVocab) -> list[Example]:
    """The six edit_part examples of an edit record: each part's text and its reference
    stream (stored with the record, retrieved from another take) → the target take's stream.
    The references' codes are only meaningful for the tokenizer that made them: a source
    whose tokenizer fingerprint differs from the record's is refused."""
    made_with = (record.get("meta") or {}).get("tokenizer")
    have = getattr(source, "tokenizer_fingerprint", None)
    if made_with and have and made_with != have:
        raise CorpusError(f"edit record references were made with tokenizer {made_with[:12]}, the token "
                          f"source is {have[:12]}: rebuild them with `python -m smoogpt memory pairs`")
    tokens = window_tokens(record, source, vocab)
    examples = []
    for part in PART_NAMES:
        reference = np.asarray(record["references"][part], dtype=np.int64)
        if len(reference) != len(tokens[part]):
            raise CorpusError(f"edit record reference of {len(reference)} tokens for a "
                              f"{len(tokens[part])}-token window")
        examples.append(Example("edit_part", edit_part_prompt(part, record["parts"][part], reference, vocab),
                                vocab.format_stream(part, tokens[part]), length=len(reference), part=part))
    return examples


def _need(source: TokenSource | None) -> TokenSource:
    if source is None:
        raise CorpusError("this record needs a token source to resolve its motion tokens")
    return source


__all__ = [
    "MASK_TOKEN", "ANSWER_KINDS", "PRETRAIN_TASKS", "INSTRUCT_TASKS", "CorpusError", "Example",
    "TokenSource", "InMemoryTokenSource", "normalize_text", "check_text", "format_part_texts",
    "parse_part_texts", "reason_text_prompt", "reason_motion_prompt", "compose_prompt",
    "generate_prompt", "edit_part_prompt", "edit_examples", "reason_part_prompt", "compose_part_prompt", "PART_INSTRUCT_TASKS", "part_to_text_prompt", "text_to_part_prompt", "template_texts",
    "window_tokens", "validate_record", "corpus_files", "load_corpus", "record_texts",
    "is_heldout", "example_tasks", "mask_generate_inputs", "examples_from_record",
]
