"""The part-motion memory: real part token streams of the `train` takes, with what the
describer says of every window of them.

    memory = PartMemory.build(load_takes("train"), tokenizer, encoder)   # python -m smoogpt memory build
    memory.save("assets/memory")
    memory = PartMemory.load("assets/memory", tokenizer)                 # refuses a foreign tokenizer

What is stored (codes and texts only: no features, joints or BVH):
- per take: its id, content, style, dataset, its six token streams (uint16) and, per token,
  whether each foot is on the ground (the describer's contacts, sampled at the token's
  first frame; used to phase-align a swapped arm with the legs' steps);
- windows: (take, first token, tokens) of up to `WINDOW_SECONDS` every `STRIDE_SECONDS`
  (a take shorter than a window is one window);
- per window and part, the clauses of the describer's text of that very window as the
  tokenizer decodes it (what retrieval will hand out: the shipped tokenizer loses a kick,
  for one, and a text that promised it would be a lie), in canonical wording (the same
  motion gives the same words), as indices into one table of unique
  clauses per part group, with the clause's slot (`smoogpt.text.composition`'s grammar)
  and its sentence-encoder embedding (fp16).
The tokenizer's fingerprint is recorded; loading with another tokenizer is refused, since
the codes would mean other motion.

Built from the Bandai Namco Research Motion Dataset 1 and 2 (Bandai Namco Research Inc.,
CC BY-NC 4.0): non-commercial use only.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from smoogpt import skeleton as sk
from smoogpt.errors import InputError

FORMAT_NAME = "smoogpt-part-memory"
FORMAT_VERSION = 1
WINDOW_SECONDS = 4.0
STRIDE_SECONDS = 1.0
MIN_WINDOW_SECONDS = 1.6
GROUPS = ("root", "backbone", "arm", "leg")
ARRAYS_FILE = "memory.npz"
# The take id and style label of a request's uploaded style motion among the candidates.
UPLOAD_TAKE = "uploaded style motion"
UPLOAD_STYLE = "upload"
META_FILE = "memory.json"
BANDAI_SOURCE = ("Bandai Namco Research Motion Dataset 1 and 2 (Bandai Namco Research Inc., CC BY-NC 4.0); "
                 "train takes only; codes and texts only; non-commercial use")


def part_group(part: str) -> str:
    return "arm" if part.endswith("_arm") else "leg" if part.endswith("_leg") else part


class MemoryRefused(InputError):
    """A memory folder that cannot be used (missing, another format, another tokenizer)."""


@dataclass
class PartMemory:
    """See the module docstring. Arrays (N takes, W windows, K tokens in all):

    take_ids, take_contents, take_styles: (N,) str; take_offsets: (N + 1,) int64 into the
    token axis; codes: {part: (K,) uint16}; contacts: (K, 2) bool (left, right);
    window_take, window_start, window_length: (W,) int32 (tokens, start relative to its take);
    clauses: {group: (U_g,) str}; clause_slots: {group: (U_g,) str};
    clause_embeddings: {group: (U_g, D) float16};
    window_clauses: {part: (offsets (W + 1,) int32, ids (M,) int32)} into its group's table.
    """

    take_ids: np.ndarray
    take_contents: np.ndarray
    take_styles: np.ndarray
    take_offsets: np.ndarray
    codes: dict
    contacts: np.ndarray
    window_take: np.ndarray
    window_start: np.ndarray
    window_length: np.ndarray
    clauses: dict
    clause_slots: dict
    clause_embeddings: dict
    window_clauses: dict
    tokenizer_fingerprint: str
    encoder_fingerprint: str
    frames_per_token: int

    # -- sizes and access ----------------------------------------------------------------
    @property
    def num_windows(self) -> int:
        return len(self.window_take)

    @property
    def styles(self) -> tuple[str, ...]:
        return tuple(sorted(set(self.take_styles.tolist())))

    def take_tokens(self, take: int) -> dict[str, np.ndarray]:
        start, stop = int(self.take_offsets[take]), int(self.take_offsets[take + 1])
        return {p: self.codes[p][start:stop].astype(np.int64) for p in sk.PART_NAMES}

    def take_contacts(self, take: int) -> np.ndarray:
        start, stop = int(self.take_offsets[take]), int(self.take_offsets[take + 1])
        return self.contacts[start:stop]

    def window_text(self, window: int, part: str) -> str:
        offsets, ids = self.window_clauses[part]
        table = self.clauses[part_group(part)]
        return ", ".join(str(table[i]) for i in ids[offsets[window]:offsets[window + 1]])

    def window_tokens(self, window: int) -> dict[str, np.ndarray]:
        take, start, length = int(self.window_take[window]), int(self.window_start[window]), int(self.window_length[window])
        tokens = self.take_tokens(take)
        return {p: t[start:start + length] for p, t in tokens.items()}

    def check_tokenizer(self, tokenizer) -> None:
        if tokenizer.code_fingerprint() != self.tokenizer_fingerprint:
            raise MemoryRefused("the part-motion memory was built with another part tokenizer (fingerprint "
                               f"{self.tokenizer_fingerprint[:12]}, this one {tokenizer.code_fingerprint()[:12]}): its codes "
                               "would decode to other motion; rebuild it with `python -m smoogpt memory build`")

    # -- building --------------------------------------------------------------------------
    @classmethod
    def build(cls, takes, tokenizer, encoder, progress: bool = True, train_only: bool = True) -> "PartMemory":
        """From `smoogpt.data.Take`s of the train split (any other split is refused; a request's
        own uploaded motion comes through `from_motion`, which is never saved)."""
        from smoogpt.motion.representation import joints_from_features
        from smoogpt.text.composition import split_clauses
        from smoogpt.text.describer import describe
        from smoogpt.motion.kinematics import foot_contacts

        takes = list(takes)
        if not takes:
            raise InputError("no takes to build the memory from")
        wrong = sorted({t.split for t in takes if t.split != "train"})
        if wrong and train_only:
            raise InputError(f"the memory holds train takes only; got takes of {wrong}")
        r = tokenizer.downsample
        window_tokens = int(round(WINDOW_SECONDS * sk.FPS / r))
        stride = int(round(STRIDE_SECONDS * sk.FPS / r))
        min_tokens = int(round(MIN_WINDOW_SECONDS * sk.FPS / r))
        codes = {p: [] for p in sk.PART_NAMES}
        contacts, offsets, kept = [], [0], []
        windows: list[tuple[int, int, int]] = []
        table = {g: {} for g in GROUPS}            # group → clause text → index
        slots = {g: [] for g in GROUPS}
        window_ids = {p: [] for p in sk.PART_NAMES}
        for take in tqdm(takes, desc="memory", disable=not progress, dynamic_ncols=True):
            n = len(take.features) // r
            if n < min_tokens:
                continue
            with torch.no_grad():
                tokens = tokenizer.encode(take.features[:n * r])
                decoded = joints_from_features(tokenizer.decode(tokens).cpu().numpy())
            index = len(kept)
            kept.append(take)
            for p in sk.PART_NAMES:
                codes[p].append(tokens[p].cpu().numpy().astype(np.uint16))
            feet = foot_contacts(decoded)
            contacts.append(np.stack([feet["left"][::r], feet["right"][::r]], axis=1)[:n])
            offsets.append(offsets[-1] + n)
            starts = list(range(0, max(1, n - window_tokens + 1), stride)) if n > window_tokens else [0]
            for start in starts:
                length = min(window_tokens, n - start)
                frames = decoded[start * r:(start + length) * r]
                texts = describe(frames, canonical=True, max_words=None)["parts"]
                windows.append((index, start, length))
                for p in sk.PART_NAMES:
                    group = part_group(p)
                    ids = []
                    for clause in split_clauses(p, texts[p]):
                        if clause.text not in table[group]:
                            table[group][clause.text] = len(table[group])
                            slots[group].append(clause.slot)
                        ids.append(table[group][clause.text])
                    window_ids[p].append(ids)
        clauses = {g: np.array(list(table[g]), dtype=str) for g in GROUPS}
        embeddings = {g: encoder.encode(list(clauses[g])).astype(np.float16) for g in GROUPS}
        window_clauses = {}
        for p, lists in window_ids.items():
            offs = np.zeros(len(lists) + 1, dtype=np.int32)
            offs[1:] = np.cumsum([len(x) for x in lists])
            window_clauses[p] = (offs, np.array([i for x in lists for i in x], dtype=np.int32))
        w = np.array(windows, dtype=np.int32).reshape(-1, 3)
        return cls(np.array([t.take_id for t in kept]), np.array([t.content for t in kept]),
                   np.array([t.style for t in kept]), np.array(offsets, dtype=np.int64),
                   {p: np.concatenate(c) for p, c in codes.items()}, np.concatenate(contacts).astype(bool),
                   w[:, 0], w[:, 1], w[:, 2], clauses, {g: np.array(slots[g], dtype=str) for g in GROUPS},
                   embeddings, window_clauses, tokenizer.code_fingerprint(), encoder.fingerprint, r)

    @classmethod
    def from_motion(cls, features: np.ndarray, tokenizer, encoder, take_id: str = UPLOAD_TAKE,
                    style: str = UPLOAD_STYLE) -> "PartMemory | None":
        """The windows of one motion of a request (an uploaded style motion, retargeted to
        (T, 263) features), described and tokenised as `build` does the train takes: candidates
        for that request only, never saved. None when it is shorter than one window."""
        from types import SimpleNamespace

        take = SimpleNamespace(take_id=take_id, content=style, style=style, split="request",
                               features=np.asarray(features, dtype=np.float32))
        if len(take.features) // tokenizer.downsample < int(round(MIN_WINDOW_SECONDS * sk.FPS / tokenizer.downsample)):
            return None
        return cls.build([take], tokenizer, encoder, progress=False, train_only=False)

    def merged(self, other: "PartMemory") -> "PartMemory":
        """This memory with `other`'s takes and windows after its own (clause tables united);
        both must come from one tokenizer and sentence encoder."""
        if (other.tokenizer_fingerprint, other.encoder_fingerprint, other.frames_per_token) != \
                (self.tokenizer_fingerprint, self.encoder_fingerprint, self.frames_per_token):
            raise MemoryRefused("the two memories come from different tokenizers or sentence encoders")
        clauses, slots, embeddings, remap = {}, {}, {}, {}
        for g in GROUPS:
            index = {str(c): i for i, c in enumerate(self.clauses[g])}
            new = [i for i, c in enumerate(other.clauses[g]) if str(c) not in index]
            remap[g] = np.array([index.get(str(c), -1) for c in other.clauses[g]], dtype=np.int32)
            remap[g][new] = len(self.clauses[g]) + np.arange(len(new), dtype=np.int32)
            clauses[g] = np.concatenate([self.clauses[g], other.clauses[g][new]]).astype(str)
            slots[g] = np.concatenate([self.clause_slots[g], other.clause_slots[g][new]]).astype(str)
            embeddings[g] = np.concatenate([self.clause_embeddings[g], other.clause_embeddings[g][new]])
        window_clauses = {}
        for p in sk.PART_NAMES:
            offs_a, ids_a = self.window_clauses[p]
            offs_b, ids_b = other.window_clauses[p]
            window_clauses[p] = (np.concatenate([offs_a, offs_b[1:] + offs_a[-1]]).astype(np.int32),
                                 np.concatenate([ids_a, remap[part_group(p)][ids_b]]).astype(np.int32))
        n_takes = len(self.take_ids)
        return PartMemory(
            np.concatenate([self.take_ids, other.take_ids]), np.concatenate([self.take_contents, other.take_contents]),
            np.concatenate([self.take_styles, other.take_styles]),
            np.concatenate([self.take_offsets, other.take_offsets[1:] + self.take_offsets[-1]]),
            {p: np.concatenate([self.codes[p], other.codes[p]]) for p in sk.PART_NAMES},
            np.concatenate([self.contacts, other.contacts]),
            np.concatenate([self.window_take, other.window_take + n_takes]).astype(np.int32),
            np.concatenate([self.window_start, other.window_start]).astype(np.int32),
            np.concatenate([self.window_length, other.window_length]).astype(np.int32),
            clauses, slots, embeddings, window_clauses, self.tokenizer_fingerprint, self.encoder_fingerprint,
            self.frames_per_token)

    # -- files -------------------------------------------------------------------------------
    def save(self, directory: str | Path, source: str | None = None) -> Path:
        """Write the memory; `source` names the data it was built from and its licence (default:
        the Bandai Namco train takes, CC BY-NC 4.0)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        arrays = {"take_offsets": self.take_offsets, "contacts": self.contacts, "window_take": self.window_take,
                  "window_start": self.window_start, "window_length": self.window_length}
        arrays.update({f"codes/{p}": c for p, c in self.codes.items()})
        for g in GROUPS:
            arrays[f"clause_embeddings/{g}"] = self.clause_embeddings[g]
        for p, (offs, ids) in self.window_clauses.items():
            arrays[f"window_clauses/{p}/offsets"] = offs
            arrays[f"window_clauses/{p}/ids"] = ids
        np.savez_compressed(directory / ARRAYS_FILE, **arrays)
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "tokenizer_fingerprint": self.tokenizer_fingerprint,
                "encoder_fingerprint": self.encoder_fingerprint, "frames_per_token": self.frames_per_token,
                "window_seconds": WINDOW_SECONDS, "stride_seconds": STRIDE_SECONDS,
                "takes": {"ids": self.take_ids.tolist(), "contents": self.take_contents.tolist(),
                          "styles": self.take_styles.tolist()},
                "clauses": {g: {"texts": self.clauses[g].tolist(), "slots": self.clause_slots[g].tolist()}
                            for g in GROUPS},
                "source": source or BANDAI_SOURCE}
        (directory / META_FILE).write_text(json.dumps(meta, ensure_ascii=False) + "\n")
        return directory

    @classmethod
    def load(cls, directory: str | Path, tokenizer=None) -> "PartMemory":
        """Read a saved memory; with `tokenizer`, refuse it unless it was built with that one."""
        directory = Path(directory)
        if not (directory / META_FILE).is_file() or not (directory / ARRAYS_FILE).is_file():
            raise MemoryRefused(f"{directory} is not a part-motion memory (no {META_FILE} and {ARRAYS_FILE}); "
                               "build one with `python -m smoogpt memory build`")
        meta = json.loads((directory / META_FILE).read_text())
        if meta.get("format") != FORMAT_NAME or meta.get("version") != FORMAT_VERSION:
            raise MemoryRefused(f"{directory} holds {meta.get('format')} v{meta.get('version')}, "
                               f"not {FORMAT_NAME} v{FORMAT_VERSION}")
        with np.load(directory / ARRAYS_FILE, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        memory = cls(
            np.array(meta["takes"]["ids"]), np.array(meta["takes"]["contents"]), np.array(meta["takes"]["styles"]),
            arrays["take_offsets"], {p: arrays[f"codes/{p}"] for p in sk.PART_NAMES}, arrays["contacts"],
            arrays["window_take"], arrays["window_start"], arrays["window_length"],
            {g: np.array(meta["clauses"][g]["texts"], dtype=str) for g in GROUPS},
            {g: np.array(meta["clauses"][g]["slots"], dtype=str) for g in GROUPS},
            {g: arrays[f"clause_embeddings/{g}"] for g in GROUPS},
            {p: (arrays[f"window_clauses/{p}/offsets"], arrays[f"window_clauses/{p}/ids"]) for p in sk.PART_NAMES},
            meta["tokenizer_fingerprint"], meta["encoder_fingerprint"], int(meta["frames_per_token"]))
        if tokenizer is not None:
            memory.check_tokenizer(tokenizer)
        return memory
