"""Training corpus of the SMooGPT language model: JSONL records of its four tasks, per split.

    records = build_corpus(takes, CorpusConfig())      # list of dicts (schema below)
    write_corpus(records, out_dir)                     # out_dir/{split}.jsonl + stats.json

Record schema (one JSON object per line; `smoogpt.lm.prompts` turns them into prompts):
- reason from text:   {"task": "reason", "source": "text", "global", "target_parts"}
- reason from motion: {"task": "reason", "source": "motion", "token_sources", "window", "target_parts"}
- compose:            {"task": "compose", "content_parts", "style_parts", "target_parts"}
- generate:           {"task": "generate", "global", "parts", "token_sources", "window"}
- pre-training:       {"task": "part_text", "part", "token_sources", "window", "text"}
every record also has "split" and "meta" (take ids, content, style, kind, heldout).
`token_sources` maps each part to the take whose token stream fills it, `window` is
[start, end) in 20-fps frames (multiples of the tokenizer's 4-frame step), so the motion
side is read from the part tokenizer at training time (the tokenizer may be retrained
without rebuilding the corpus).

Supervision is real wherever it can be: part texts are the kinematic describer's texts of
the very window whose tokens the record uses; a composition's answer is the describer's
text of a real take of that content in that style, its content input a `normal` take of
the content, its style input the lexicon entry or the describer's text of a take of that
style with another content. Recombination records splice part streams of different takes
(root and legs from a locomotion take, the arms from a take raising or waving the hands,
sometimes the backbone from a styled walk) with the matching part texts, so the generator
sees part combinations the recordings never show together. Rule-composed records add
compositions whose answer the clause rules of smoogpt.text.composition write (most styled
takes are described with the same words as their normal take, so the real pairs alone
teach a composer to copy the content). Gait-variant records pair the describer's texts
with the train walks replayed with shorter strides or a slower tempo
(`smoogpt.data.gait_variant_takes`): motion → part texts and the part-text pairs (root and
legs only where just the stride changed), because no walk a model may train on is slow.

Held-out-styles protocol: a take of a held-out style only ever appears in `heldout_test`
records; training records never contain its motion or its describer output, nor a
held-out style's lexicon entry.
"""

from __future__ import annotations

import json
import logging
import random
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from smoogpt import skeleton as sk
from smoogpt.paths import ASSETS_DIR
from smoogpt.data import (HELDOUT_STYLES, LOCOMOTION_CONTENTS, Take, gait_variant_takes,
                          parse_gait_variant_id)
from smoogpt.text.describer import describe
from smoogpt.text.composition import compose_parts
from smoogpt.text.lexicon import load_content_lexicon, load_style_lexicon, normalise_phrase

log = logging.getLogger(__name__)

STYLE_PHRASES_PATH = ASSETS_DIR / "corpus" / "style_phrases.json"
TOKEN_STEP = 4  # frames per motion token (the tokenizer's temporal downsampling)

# Gerund phrases for the arm contents, used to write compositional sentences
# ("a person walks forward while raising the right hand").
ARM_ACTION_PHRASES = {
    "raise-up-right-hand": ["raising the right hand", "with the right hand raised", "holding the right arm up",
                            "lifting the right arm above the head"],
    "raise-up-left-hand": ["raising the left hand", "with the left hand raised", "holding the left arm up",
                           "lifting the left arm above the head"],
    "raise-up-both-hands": ["raising both hands", "with both arms raised", "holding both arms up",
                            "lifting both hands above the head"],
    "wave-right-hand": ["waving the right hand", "waving with the right hand", "waving the right arm",
                        "giving a wave with the right hand"],
    "wave-left-hand": ["waving the left hand", "waving with the left hand", "waving the left arm",
                       "giving a wave with the left hand"],
    "wave-both-hands": ["waving both hands", "waving with both hands", "waving both arms",
                        "waving both hands in the air"],
}
ARM_PARTS = ("left_arm", "right_arm")
LOCOMOTION_PARTS = ("root", "left_leg", "right_leg")


@dataclass(frozen=True)
class CorpusConfig:
    """How many records of each kind to make; all sampling is seeded."""

    seed: int = 0
    max_window_frames: int = 192          # 9.6 s: longer takes are cut into several windows
    min_window_frames: int = 24           # windows shorter than 1.2 s are dropped
    text_paraphrases: int = 3             # global-text → part-text records per window
    compose_per_take: int = 2             # composition records per styled take
    recombinations: int = 4000            # spliced generate records (train); val/test get 5% each
    rule_compositions: int = 12000        # rule-composed records (train); val/test/heldout_test get 5% each
    part_text_windows: int = 1            # pre-training windows per take (× 6 parts)
    gait_variants: bool = False           # slowed / shorter-stepped walks (smoogpt.data.GAIT_VARIANTS; docs/lm.md)


def _windows(num_frames: int, cfg: CorpusConfig) -> list[tuple[int, int]]:
    """Windows [start, end) covering a take, token aligned."""
    usable = (num_frames // TOKEN_STEP) * TOKEN_STEP
    if usable < cfg.min_window_frames:
        return []
    windows, start = [], 0
    while start + cfg.min_window_frames <= usable:
        end = min(start + cfg.max_window_frames, usable)
        windows.append((start, end))
        if end == usable:
            break
        start = end
    return windows


class _Descriptions:
    """Describer output per (take, window, seed), computed once."""

    def __init__(self, takes: dict[str, Take]):
        self.takes = takes
        self._cache: dict[tuple, dict] = {}

    def __call__(self, take_id: str, window: tuple[int, int], seed: int) -> dict:
        key = (take_id, window, seed)
        if key not in self._cache:
            start, end = window
            self._cache[key] = describe(self.takes[take_id].joints[start:end + 1], seed=seed, max_words=None)
        return self._cache[key]


def _style_phrases(styles_lexicon) -> dict[str, list[str]]:
    phrases = json.loads(STYLE_PHRASES_PATH.read_text())
    phrases.pop("_about", None)
    for label in list(phrases):
        entry = styles_lexicon.lookup(label)
        if entry is not None:  # the lexicon's own aliases add more ways to say it
            phrases[label] = list(dict.fromkeys(phrases[label] + [f"like {a}" if " " in a else a
                                                                  for a in entry.aliases[:4]]))
    return phrases


def _content_phrases(contents_lexicon) -> dict[str, list[str]]:
    return {entry.name: list(entry.aliases) or [entry.definition] for entry in contents_lexicon}


def _global_text(rng: random.Random, content_phrases: list[str], style_phrases: list[str]) -> str:
    content = rng.choice(content_phrases).rstrip(".")
    style = rng.choice(style_phrases)
    return f"{content} {style}".strip()


def build_corpus(takes: list[Take], cfg: CorpusConfig = CorpusConfig(), progress: bool = True) -> list[dict]:
    """Make every record from converted takes (all splits). See the module docstring."""
    rng = random.Random(cfg.seed)
    by_id = {t.take_id: t for t in takes}
    describe_window = _Descriptions(by_id)
    styles = load_style_lexicon()
    contents = load_content_lexicon()
    style_phrases = _style_phrases(styles)
    content_phrases = _content_phrases(contents)
    records: list[dict] = []

    windows = {t.take_id: _windows(len(t.features), cfg) for t in takes}
    by_group: dict[tuple, list[Take]] = defaultdict(list)
    for take in takes:
        by_group[(take.dataset, take.content, take.style)].append(take)

    def meta(take: Take, kind: str, **extra) -> dict:
        return {"kind": kind, "take_id": take.take_id, "content": take.content, "style": take.style,
                "dataset": take.dataset, "heldout": take.style in HELDOUT_STYLES, **extra}

    iterator = tqdm(takes, desc="corpus", unit="take", disable=not progress)
    for take in iterator:
        split = take.split
        for w_index, window in enumerate(windows[take.take_id]):
            sources = {part: take.take_id for part in sk.PART_NAMES}
            base = describe_window(take.take_id, window, seed=w_index)
            cphrases = content_phrases.get(take.content, [take.content.replace("-", " ")])
            sphrases = style_phrases.get(take.style, [take.style])
            for k in range(cfg.text_paraphrases):
                desc = describe_window(take.take_id, window, seed=w_index + 101 * k)
                records.append({"task": "reason", "source": "text",
                                "global": _global_text(rng, cphrases, sphrases),
                                "target_parts": desc["parts"], "split": split, "meta": meta(take, "label_text")})
            if take.style != "normal" and w_index == 0:
                # A style said on its own ("like an old man"): answered with a take in that style,
                # which is what the composer receives as style parts at inference time.
                records.append({"task": "reason", "source": "text", "global": rng.choice([p for p in sphrases if p]),
                                "target_parts": base["parts"], "split": split, "meta": meta(take, "style_text")})
            records.append({"task": "reason", "source": "motion", "token_sources": sources, "window": list(window),
                            "target_parts": base["parts"], "split": split, "meta": meta(take, "motion")})
            records.append({"task": "generate", "global": _global_text(rng, cphrases, sphrases),
                            "parts": base["parts"], "token_sources": sources, "window": list(window),
                            "split": split, "meta": meta(take, "take")})
            if w_index < cfg.part_text_windows:
                for part in sk.PART_NAMES:
                    records.append({"task": "part_text", "part": part, "token_sources": sources,
                                    "window": list(window), "text": base["parts"][part], "split": split,
                                    "meta": meta(take, "part_text")})
        records.extend(_compose_records(take, windows, by_group, describe_window, styles, rng, cfg))

    if cfg.gait_variants:
        variants = gait_variant_takes(takes)
        by_id.update({t.take_id: t for t in variants})
        windows.update({t.take_id: _windows(len(t.features), cfg) for t in variants})
        for take in tqdm(variants, desc="gait variants", unit="take", disable=not progress):
            records.extend(_gait_variant_records(take, windows[take.take_id], describe_window, cfg))
    records.extend(_recombination_records(takes, windows, describe_window, content_phrases, rng, cfg))
    records.extend(_rule_compose_records(takes, windows, describe_window, styles, rng, cfg))
    _check_heldout_protocol(records, by_id)
    return records


def _gait_variant_records(take: Take, windows, describe_window, cfg: CorpusConfig) -> list[dict]:
    """Motion ↔ part-text pairs of a slowed or shorter-stepped walk. A stride change leaves
    the arms and the backbone as recorded, so only root and legs get records then; the
    global sentence ("walks like an active person") no longer fits, so no generate record."""
    _, stride, tempo = parse_gait_variant_id(take.take_id)
    parts = sk.PART_NAMES if tempo != 1.0 else LOCOMOTION_PARTS
    meta = {"kind": "gait_variant", "take_id": take.take_id, "content": take.content, "style": take.style,
            "dataset": take.dataset, "heldout": False, "stride": stride, "tempo": tempo}
    out = []
    for w_index, window in enumerate(windows[:cfg.part_text_windows]):
        sources = {part: take.take_id for part in sk.PART_NAMES}
        desc = describe_window(take.take_id, window, seed=w_index)
        out.append({"task": "reason", "source": "motion", "token_sources": sources, "window": list(window),
                    "target_parts": desc["parts"], "split": take.split, "meta": meta})
        out.extend({"task": "part_text", "part": part, "token_sources": sources, "window": list(window),
                    "text": desc["parts"][part], "split": take.split, "meta": meta} for part in parts)
    return out


def _compose_records(take, windows, by_group, describe_window, styles, rng, cfg) -> list[dict]:
    """Content = a normal take of the same content, style = lexicon or another content in that style."""
    if take.style == "normal" or not windows[take.take_id]:
        return []
    split = take.split
    heldout = take.style in HELDOUT_STYLES
    usable = lambda t: windows[t.take_id] and (heldout or t.style not in HELDOUT_STYLES) and (
        t.split == split if split != "heldout_test" else t.split != "heldout_test")
    normals = [t for t in by_group.get((take.dataset, take.content, "normal"), []) if windows[t.take_id]
               and (t.split == split or split == "heldout_test")]
    if not normals:
        return []
    other_contents = [t for (d, c, s), group in by_group.items() if d == take.dataset and s == take.style
                      and c != take.content for t in group if usable(t)]
    entry = styles.lookup(take.style)
    out = []
    for k in range(cfg.compose_per_take):
        content_take = rng.choice(normals)
        content_parts = describe_window(content_take.take_id, windows[content_take.take_id][0], seed=k)["parts"]
        use_lexicon = entry is not None and (k % 2 == 0 or not other_contents)
        if use_lexicon:
            style_parts, style_kind = dict(entry.parts), "lexicon"
        elif other_contents:
            style_take = rng.choice(other_contents)
            style_parts = describe_window(style_take.take_id, windows[style_take.take_id][0], seed=k)["parts"]
            style_kind = f"describer:{style_take.take_id}"
        else:
            continue
        target = describe_window(take.take_id, windows[take.take_id][0], seed=k)["parts"]
        out.append({"task": "compose", "content_parts": content_parts, "style_parts": style_parts,
                    "target_parts": target, "split": split,
                    "meta": {"kind": "compose", "take_id": take.take_id, "content": take.content,
                             "style": take.style, "dataset": take.dataset, "heldout": heldout,
                             "content_take": content_take.take_id, "style_input": style_kind}})
    return out


def _is_heldout_entry(entry) -> bool:
    names = {normalise_phrase(entry.name)} | {normalise_phrase(a) for a in entry.aliases}
    return bool(names & {normalise_phrase(s) for s in HELDOUT_STYLES})


def _rule_compose_records(takes, windows, describe_window, styles, rng, cfg) -> list[dict]:
    """Composition records whose target the clause rules write (smoogpt.text.composition).

    Content = a normal take's texts; style = a lexicon entry (7 in 10) or a styled take's
    texts. Held-out styles (entries and takes) only appear in heldout_test records, whose
    contents are test-split normal takes."""
    entries = list(styles)
    out = []
    plan = (("train", cfg.rule_compositions), ("val", cfg.rule_compositions // 20),
            ("test", cfg.rule_compositions // 20), ("heldout_test", cfg.rule_compositions // 20))
    for split, count in plan:
        heldout = split == "heldout_test"
        content_split = "test" if heldout else split
        normals = [t for t in takes if t.split == content_split and t.style == "normal" and windows[t.take_id]]
        style_takes = [t for t in takes if windows[t.take_id] and t.style != "normal"
                       and (t.style in HELDOUT_STYLES) == heldout and (heldout or t.split == split)]
        style_entries = [e for e in entries if _is_heldout_entry(e) == heldout
                         and normalise_phrase(e.name) != "normal"]
        if not normals or not (style_takes or style_entries):
            continue
        for _ in range(count):
            content_take = rng.choice(normals)
            seed = rng.randrange(1000)
            window = rng.choice(windows[content_take.take_id])
            content_parts = describe_window(content_take.take_id, window, seed)["parts"]
            if style_entries and (not style_takes or rng.random() < 0.7):
                entry = rng.choice(style_entries)
                style_parts, style_input, style = dict(entry.parts), f"lexicon:{entry.name}", entry.name
            else:
                style_take = rng.choice(style_takes)
                style_parts = describe_window(style_take.take_id, windows[style_take.take_id][0], seed)["parts"]
                style_input, style = f"describer:{style_take.take_id}", style_take.style
            out.append({"task": "compose", "content_parts": content_parts, "style_parts": style_parts,
                        "target_parts": compose_parts(content_parts, style_parts), "split": split,
                        "meta": {"kind": "rule_compose", "take_id": content_take.take_id,
                                 "content": content_take.content, "style": style, "dataset": content_take.dataset,
                                 "heldout": heldout, "content_take": content_take.take_id,
                                 "style_input": style_input}})
    return out


def _recombination_records(takes, windows, describe_window, content_phrases, rng, cfg) -> list[dict]:
    """Spliced generate/reason records: locomotion from one take, arms from another."""
    out = []
    for split, count in (("train", cfg.recombinations), ("val", cfg.recombinations // 20),
                         ("test", cfg.recombinations // 20)):
        pool = [t for t in takes if t.split == split and windows[t.take_id]]
        walkers = [t for t in pool if t.content in LOCOMOTION_CONTENTS]
        arm_takes = [t for t in pool if t.content in ARM_ACTION_PHRASES]
        styled_walks = [t for t in walkers if t.style != "normal"]
        if not walkers or not arm_takes:
            continue
        for _ in range(count):
            body, arms = rng.choice(walkers), rng.choice(arm_takes)
            spine = rng.choice(styled_walks) if styled_walks and rng.random() < 0.3 else body
            length = min(windows[t.take_id][0][1] for t in (body, arms, spine))
            window = (0, length)
            sources = {p: body.take_id for p in LOCOMOTION_PARTS}
            sources.update({p: arms.take_id for p in ARM_PARTS})
            sources["backbone"] = spine.take_id
            seed = rng.randrange(1000)
            parts = {p: describe_window(sources[p], window, seed)["parts"][p] for p in sk.PART_NAMES}
            gerund = rng.choice(ARM_ACTION_PHRASES[arms.content])
            walk_phrase = rng.choice(content_phrases.get(body.content, [body.content])).rstrip(".")
            global_text = f"{walk_phrase} while {gerund}" if not gerund.startswith("with") else f"{walk_phrase} {gerund}"
            meta = {"kind": "recombination", "token_sources": sources, "content": f"{body.content}+{arms.content}",
                    "style": body.style, "heldout": False}
            out.append({"task": "generate", "global": global_text, "parts": parts, "token_sources": sources,
                        "window": list(window), "split": split, "meta": meta})
            out.append({"task": "reason", "source": "text", "global": global_text, "target_parts": parts,
                        "split": split, "meta": meta})
    return out


def _check_heldout_protocol(records: list[dict], takes: dict[str, Take]) -> None:
    """No training record may carry motion or describer output of a held-out-style take."""
    for record in records:
        if record["split"] == "heldout_test":
            continue
        ids = set(record.get("token_sources", {}).values()) | {record["meta"].get("take_id")}
        ids |= {record["meta"].get("content_take")}
        style_input = record["meta"].get("style_input", "")
        if style_input.startswith("describer:"):
            ids.add(style_input.split(":", 1)[1])
        leaked = [i for i in ids if i in takes and takes[i].style in HELDOUT_STYLES]
        if leaked:
            raise AssertionError(f"held-out take {leaked[0]} leaked into a {record['split']} record")
        if style_input.startswith("lexicon:") and normalise_phrase(style_input.split(":", 1)[1]) in {
                normalise_phrase(s) for s in HELDOUT_STYLES}:
            raise AssertionError(f"held-out style entry {style_input} leaked into a {record['split']} record")


def corpus_stats(records: list[dict]) -> dict:
    """Examples per task and split, text lengths in words, vocabulary size."""
    per_task_split = Counter((r["task"] + ("/" + r["source"] if r["task"] == "reason" else ""), r["split"])
                             for r in records)
    texts = []
    for r in records:
        for key in ("global", "text"):
            if r.get(key):
                texts.append(r[key])
        for key in ("target_parts", "parts", "content_parts", "style_parts"):
            if r.get(key):
                texts.extend(r[key].values())
    lengths = sorted(len(t.split()) for t in texts)
    vocabulary = {w.strip(",.").lower() for t in texts for w in t.split()}
    return {
        "records": len(records),
        "per_task_split": {f"{task}|{split}": n for (task, split), n in sorted(per_task_split.items())},
        "text_words": {"median": lengths[len(lengths) // 2], "p90": lengths[int(len(lengths) * 0.9)],
                       "max": lengths[-1]} if lengths else {},
        "distinct_texts": len(set(texts)),
        "vocabulary_words": len(vocabulary),
    }


def write_corpus(records: list[dict], out_dir: Path) -> dict:
    """Write out_dir/{split}.jsonl (one record per line) and stats.json; return the stats."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    by_split: dict[str, list[dict]] = defaultdict(list)
    for record in records:
        by_split[record["split"]].append(record)
    for split, items in by_split.items():
        with open(out_dir / f"{split}.jsonl", "w") as f:
            for item in items:
                f.write(json.dumps(item) + "\n")
    stats = corpus_stats(records)
    (out_dir / "stats.json").write_text(json.dumps(stats, indent=1))
    return stats


def read_corpus(path: Path) -> list[dict]:
    """Read one split's JSONL file."""
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]
