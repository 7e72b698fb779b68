"""Retrieval from the part-motion memory: six part texts and a length → six real token
streams that do what the texts say.

    retriever = Retriever(memory, encoder)
    result = retriever.retrieve(parts, length=30, seed=0, style="feminine")
    result.tokens          # {part: int64 (length,)}
    result.sources         # per part: take id, first token, score — what was used and why

How (coherent sources first; issue #18 measured why: a whole-body window chosen by its six
texts gave recognisable styles 0.83 of the time, each part from its own best match 0.38):
1. **Clause agreement.** Every requested part text is split into clauses
   (`smoogpt.text.composition.split_clauses`). A memory clause *matches* a requested one
   when the sentence encoder puts them close (cosine ≥ `MATCH_SIMILARITY`) *and* they carry
   the same graded words (`value_words`: slow / fast, short / long, left / right, forward /
   backward, numbers...): "moves forward slowly" and "moves forward quickly" are close for
   the encoder, but not a match, and neither are "short steps" and "very short steps" (the
   grade modifiers `GRADE_MODIFIERS` must agree) or "raises the hand" and "holds the hand
   raised" (`clause_words`). A window's part score is the share of requested clauses
   it matches (recall), plus a smaller share for its own clauses the request names
   (precision), minus a penalty for each of its action clauses the request does not name
   (a turn, a stop, a gesture, a kick: a bow should not come with a turn), plus a pinch of
   raw similarity as a tie-breaker.
   **The style's clauses first.** A composed text says how the style moves in some clauses and
   repeats the content template's neutral take in the rest ("moderate swing"); given which are
   the style's (`emphasis`, marked by `smoogpt.text.composition.style_clauses`), those weigh
   STYLE_CLAUSE_WEIGHT, the content's actions 1 and its qualities CONTENT_QUALITY_WEIGHT, in a
   part's recall and in its share of the whole-body score; a window's own clauses then disagree
   with the request only on the slots it speaks of (a feminine walk's crossing feet are no fault
   when the text says nothing of the feet). This is how the texts alone pick a style's windows:
   bench all's text-seen prompts with the style prior off, SRA-L 0.37 → 0.70. With a memory
   style named (the prior), every clause weighs alike as before.
2. **One body.** The window with the highest summed score over the six parts gives the
   whole body, among those whose root travels and turns as the root text says and whose
   legs move in the gait the leg texts name (walks / runs / stands...). Windows within
   `TIE_MARGIN` of the best are ties, and the seed picks; when the request names a style the
   memory records (`style`), its best windows within `STYLE_MARGIN` of the best win instead:
   the part texts of a composed "feminine walk" fit many normal walks as well as the
   feminine ones, and a real feminine walk is what was asked for. Among those, the windows
   of the content the request was grounded to (`content`, when the memory records it) win
   while they score within `CONTENT_MARGIN` of that best: the six texts of a held-out
   style's "guide" fit a bow as well as a guide's own takes, and the content is what the
   sentence asked for. (The pipeline asks for it only with `GenerationConfig.content_prior`,
   off by default: bench all measured no gain from it.)
3. **Parts that contradict it** (recall below 1 where another window does better for that
   part: an edited arm, a style's arm pose) come from the best window for that part alone;
   arms and legs that swing with the steps are phase-aligned to the body's foot contacts.
   When the body's window is not of the asked style, its backbone and arms also come from
   the asked style's windows wherever one fits their text as well (`STYLE_PARTS`): an
   uploaded style motion then lends its arms and posture to a body the memory gave.
4. **Length.** The streams are read on from the window's start through its take; a take
   that ends too early is looped at the point whose code vectors are closest to its end.

Written by hand: retrieval over clause-level body-part texts is this project's own design.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy import sparse

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.memory.store import GROUPS, PartMemory, part_group
from smoogpt.text.clause_values import angle_band, value_words

MATCH_SIMILARITY = 0.8
# Words that make another grade of a quality ("very short", "slightly bent"): a clause matches
# a request only with the same ones.
GRADE_MODIFIERS = frozenset({"very", "slight", "strong"})
SLOT_MISMATCH = 0.15            # a clause of another slot counts this much less similar
RECALL_WEIGHT, PRECISION_WEIGHT, SIMILARITY_WEIGHT = 1.0, 0.3, 0.05
TIE_MARGIN = 0.05               # of a whole-body score (six parts, at most ~1.35 each)
# The named style's windows are taken while they score this close to the best (a third of a
# whole-body score's range): measured on bench all's text-seen prompts, SRA-L 0.27 at 0.05, 0.60
# at 2, 0.80 at 4, with bench fidelity's prompt suite (0.90) and read-back (0.50 → 0.49) unchanged.
STYLE_MARGIN = 4.0
# The grounded content's windows are taken while they score this close to the best (style
# first): about one arm's or the backbone's whole score, parts that are replaced anyway where
# the content's window contradicts them; the root (weight 3) and legs (1.5 each) still decide.
CONTENT_MARGIN = 1.0
REPLACE_GAIN = 0.34             # a part is replaced when another window's recall beats it by this
PHASE_SEARCH = 4                # tokens either way when aligning an arm to the legs' steps
# A window clause that does something the request does not name (a turn, a stop, a gesture,
# a kick) contradicts it: each costs this much.
UNNAMED_ACTION_PENALTY = 0.5
ACTION_SLOTS = {"root": ("travel", "turn", "stay", "hop", "stop_start"), "backbone": ("bow", "twist"),
                "arm": ("gesture",), "leg": ("kick", "locomotion", "stand")}
# The root's travel and turns are the content: they weigh most in the whole-body score.
PART_WEIGHTS = {"root": 3.0, "backbone": 1.0, "left_arm": 1.0, "right_arm": 1.0, "left_leg": 1.5, "right_leg": 1.5}
# Root and legs always come from the body's window (one gait, planted feet); these may not.
REPLACEABLE = ("backbone", "left_arm", "right_arm")
# ...and come from the asked style's windows when the body's is of another and they fit as well.
STYLE_PARTS = True
ACTION_WEIGHT = 3.0
# With the clauses a style brought to a composed text marked (`emphasis`): they weigh this much,
# the content's actions 1, the content's qualities (its neutral take's arm swing) this little.
STYLE_CLAUSE_WEIGHT, CONTENT_QUALITY_WEIGHT = 3.0, 0.25
# ...the content's own actions keep weight 1; its travel and steps weigh as its qualities (their
# pace and step length are the neutral take's; where it goes and its gait are kept anyway, by
# `_must_travel` and `_must_keep_gait`).
CONTENT_KEPT_SLOTS = frozenset({"turn", "stay", "hop", "stop_start", "bow", "twist", "gesture", "kick", "stand"})
# The clauses that make a part carry the content's action (a gesture, a kick, a bow).
CONTENT_ACTIONS = {"root": (), "backbone": ("bow",), "arm": ("gesture",), "leg": ("kick",)}
CLAUSE_CACHE_SIZE = 20000     # clause embeddings kept (a few MB)
TRAVEL_MARGIN = 0.25           # of a root score: travels as asked, nearly as cleanly as the best
CONTINUE_MARGIN = 0.5           # a take is read past its window while its next windows score this close

_RAISES = re.compile(r"^(?:raises|lifts)\b")
_HOLDS = re.compile(r"^(?:holds|keeps)\b")


def clause_words(clause: str) -> frozenset[str]:
    """`value_words`, and for an arm whether the hand is raised (starts low) or held up: a
    request to raise the hand is met by a window that starts with it down."""
    words = value_words(clause)
    if _RAISES.search(clause):
        words |= {"raise"}
    elif _HOLDS.search(clause):
        words |= {"hold"}
    return words


_PACE_WORDS = re.compile(r"\s*\b(at an? (?:steady|even|moderate|slow|fast|quick|normal) pace|at full speed|"
                         r"very quickly|very fast|very slowly|quickly|slowly|fast)\b")


_TRAVEL = re.compile(r"\b(?:moves|travels|goes)\s+(?:diagonally\s+)?(forward and to the (?:left|right)|backward and to the "
                     r"(?:left|right)|forward to the (?:left|right)|backward to the (?:left|right)|sideways to the "
                     r"(?:left|right)|to the (?:left|right)|forwards?|backwards?|ahead)")
_STAY = re.compile(r"\b(?:stays in (?:place|one spot)|remains in place|does not leave the spot|stays still)\b")
_TURN_SIDE = re.compile(r"\bturns (?:around )?(?:to the )?(left|right)\b(?: by about (\d+) degrees)?|"
                        r"\bturns about (\d+) degrees to the (left|right)")


def travel_signature(clause: str) -> frozenset:
    """What a root clause says about where the body goes: {("travel", direction)},
    {("stay",)} (it does not leave its spot) and/or {("turn", side, angle band)} (empty for
    anything else)."""
    out = set()
    if _STAY.search(clause) is not None:
        out.add(("stay",))
    if (m := _TRAVEL.search(clause)) is not None:
        direction = m.group(1).replace("ahead", "forward").replace("forwards", "forward")
        direction = direction.replace("backwards", "backward").replace("sideways ", "")
        direction = re.sub(r"^(forward|backward) to the", r"\1 and to the", direction)
        out.add(("travel", direction))
    for m in _TURN_SIDE.finditer(clause):
        side = m.group(1) or m.group(4)
        angle = m.group(2) or m.group(3)
        out.add(("turn", side, angle_band(int(angle)) if angle else "deg~90"))
    return frozenset(out)


_GAIT = re.compile(r"\b(walks|runs|jogs|hops|skips|marches|stands|kicks)\b")
_SAME_GAIT = {"jogs": "runs"}


def gait_signature(clause: str) -> frozenset:
    """The gait a leg clause names: {"walks"}, {"runs"} ("jogs" too), {"stands"}... (empty
    when it names none)."""
    return frozenset(_SAME_GAIT.get(m.group(1), m.group(1)) for m in _GAIT.finditer(clause))


def clause_weights(part: str, requested: list, emphasis: tuple[str, ...] | None) -> np.ndarray:
    """(Q,) how much each requested clause counts in a part's recall: all alike without
    `emphasis`; with it (the clauses a style brought to a composed text,
    `smoogpt.text.composition.style_clauses`), those weigh STYLE_CLAUSE_WEIGHT, the content's
    actions (turns, gestures, kicks, bows: CONTENT_KEPT_SLOTS) 1, and the content's qualities,
    travel and steps CONTENT_QUALITY_WEIGHT: they are what the content template's neutral take did."""
    if emphasis is None:
        return np.ones(len(requested), dtype=np.float32)
    return np.array([STYLE_CLAUSE_WEIGHT if c.text in emphasis else 1.0 if c.slot in CONTENT_KEPT_SLOTS
                      else CONTENT_QUALITY_WEIGHT for c in requested], dtype=np.float32)


def satisfies(have: frozenset[str], want: frozenset[str]) -> bool:
    """A memory clause with graded words `have` can stand for a requested one with `want`
    when it says at least what was asked: "walks backward with normal steps" stands for
    "walks with normal steps" (direction not asked), not for "walks with short steps"."""
    return want <= have


@dataclass
class Retrieved:
    tokens: dict[str, np.ndarray]
    sources: dict[str, dict] = field(default_factory=dict)
    score: float = 0.0

    def to_json(self) -> dict:
        return {"score": round(self.score, 3), "sources": self.sources}


class Retriever:
    """Scores memory windows against part texts; see the module docstring."""

    def __init__(self, memory: PartMemory, encoder, tokenizer=None, whole_actions: bool = False,
                 held_contents: tuple[str, ...] = ()):
        self.memory = memory
        # An open shard's takes are labelled segments, each one whole action (a squat down and up):
        # a window shorter than the clip grows over the rest of its segment; then it loops (another
        # roll, another arm circle), unless its content ends somewhere else than it began
        # (`held_contents`: lying down stays down, a climb stays up), which holds its last code.
        self.whole_actions = whole_actions
        self.held_contents = frozenset(held_contents)
        self.encoder = encoder
        self.tokenizer = tokenizer
        if encoder.fingerprint != memory.encoder_fingerprint:
            raise InputError("the part-motion memory's clause embeddings come from another sentence encoder; "
                             "rebuild it with `python -m smoogpt memory build`")
        self._embeddings = {g: memory.clause_embeddings[g].astype(np.float32) for g in GROUPS}
        # Graded words as bit masks: "says at least what was asked" is (have & want) == want.
        self._bits: dict[str, int] = {}
        self._values = {g: np.array([self._mask(clause_words(c)) for c in memory.clauses[g]], dtype=np.uint64)
                        for g in GROUPS}
        self._grade_bits = np.uint64(self._mask(GRADE_MODIFIERS))
        self._action = {g: np.isin(memory.clause_slots[g], ACTION_SLOTS[g]) for g in GROUPS}
        self._matrix = {}
        self._counts = {}
        for p in sk.PART_NAMES:
            offsets, ids = memory.window_clauses[p]
            rows = np.repeat(np.arange(memory.num_windows), np.diff(offsets))
            size = len(memory.clauses[part_group(p)])
            self._matrix[p] = sparse.csr_matrix((np.ones(len(ids), dtype=np.float32), (rows, ids)),
                                                shape=(memory.num_windows, size))
            self._counts[p] = np.maximum(np.diff(offsets), 1).astype(np.float32)
        self._take_styles = memory.take_styles[memory.window_take]
        self._take_contents = memory.take_contents[memory.window_take]
        self._take_latents = {}
        self._clause_vectors: dict[str, np.ndarray] = {}
        self._signatures: list[frozenset] | None = None
        self._gaits: dict[str, list[frozenset]] = {}

    def _encode(self, clauses: list[str]) -> np.ndarray:
        """Clause embeddings, each clause encoded once (lexicon and template clauses recur)."""
        missing = list(dict.fromkeys(c for c in clauses if c not in self._clause_vectors))
        if missing:
            if len(self._clause_vectors) > CLAUSE_CACHE_SIZE:
                self._clause_vectors.clear()
            self._clause_vectors.update(zip(missing, self.encoder.encode(missing)))
        if not clauses:
            return np.zeros((0, self._embeddings["root"].shape[1]), np.float32)
        return np.stack([self._clause_vectors[c] for c in clauses]).astype(np.float32)

    def _mask(self, words: frozenset[str]) -> int:
        mask = 0
        for word in words:
            if word not in self._bits:
                if len(self._bits) >= 64:
                    raise InputError("more than 64 graded words: widen the value mask")
                self._bits[word] = 1 << len(self._bits)
            mask |= self._bits[word]
        return mask

    # -- scoring ------------------------------------------------------------------------------
    def part_scores(self, part: str, text: str, vectors: np.ndarray | None = None,
                    emphasis: tuple[str, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(total score (W,), recall (W,)) of every window's `part` against `text`. emphasis:
        the clauses of `text` a style brought (`clause_weights`); None: all weigh alike."""
        from smoogpt.text.composition import split_clauses

        memory, group = self.memory, part_group(part)
        requested = split_clauses(part, text)
        if not requested:   # the text leaves the part open ("moves as the content needs")
            ones = np.ones(memory.num_windows, dtype=np.float32)
            return ones * RECALL_WEIGHT, ones
        weights = clause_weights(part, requested, emphasis)
        if vectors is None:
            vectors = self._encode([c.text for c in requested])
        sims = self._embeddings[group] @ vectors.T                                   # (U, Q)
        slots = memory.clause_slots[group]
        values = self._values[group]
        for q, clause in enumerate(requested):
            sims[slots != clause.slot, q] -= SLOT_MISMATCH
            want = np.uint64(self._mask(clause_words(clause.text)))
            says_less = (values & want) != want
            # "very short steps" is another grade than "short steps", not more of it
            other_grade = (values & self._grade_bits) != (want & self._grade_bits)
            sims[says_less | other_grade, q] = np.minimum(sims[says_less | other_grade, q], MATCH_SIMILARITY - 0.01)
        matches = (sims >= MATCH_SIMILARITY).astype(np.float32)
        matrix = self._matrix[part]
        per_query = np.asarray(matrix @ matches) > 0                                 # (W, Q)
        mean_sim = np.asarray(matrix @ np.clip(sims, 0, None)).mean(axis=1) / self._counts[part]
        recall = per_query @ weights / weights.sum()
        named = matches.max(axis=1)                                                  # (U,) some request matches it
        if emphasis is None:
            precision = (matrix @ named) / self._counts[part]
            unnamed_actions = matrix @ (self._action[group] & (named == 0)).astype(np.float32)
        else:
            # A style's window says more than a composed text (a feminine walk's crossing feet):
            # only its clauses on the slots the text speaks of can disagree with it.
            spoken = np.isin(slots, [c.slot for c in requested]) | (named > 0)
            precision = (matrix @ named) / np.maximum(matrix @ spoken.astype(np.float32), 1.0)
            unnamed_actions = matrix @ (self._action[group] & ~spoken).astype(np.float32)
        total = (RECALL_WEIGHT * recall + PRECISION_WEIGHT * precision + SIMILARITY_WEIGHT * mean_sim
                 - UNNAMED_ACTION_PENALTY * unnamed_actions)
        return total.astype(np.float32), recall.astype(np.float32)

    def score(self, parts: dict[str, str], emphasis: dict[str, tuple[str, ...]] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        from smoogpt.text.composition import split_clauses

        texts = [(p, c.text) for p in sk.PART_NAMES for c in split_clauses(p, parts[p])]
        vectors = self._encode([t for _, t in texts])
        totals, recalls, row = {}, {}, 0
        for p in sk.PART_NAMES:
            n = sum(1 for q, _ in texts if q == p)
            totals[p], recalls[p] = self.part_scores(p, parts[p], vectors[row:row + n] if n else None,
                                                     None if emphasis is None else tuple(emphasis.get(p, ())))
            row += n
        return totals, recalls

    def action_windows(self, part: str, text: str) -> np.ndarray | None:
        """(W,) bool: the windows whose `part` matches every content-action clause of `text` (a
        bow of the backbone, a gesture of an arm, a kick of a leg), or None when the text names
        no action or no window does it (then nothing is required)."""
        from smoogpt.text.composition import split_clauses

        actions = [c.text for c in split_clauses(part, text or "") if c.slot in CONTENT_ACTIONS[part_group(part)]]
        if not actions:
            return None
        _, recall = self.part_scores(part, ", ".join(actions))
        matched = recall >= 1.0 - 1e-6
        return matched if matched.any() else None

    # -- choosing ---------------------------------------------------------------------------------
    def _pick(self, scores: np.ndarray, rng: np.random.Generator, styles: tuple[str, ...],
              contents: tuple[str, ...] = (), style_margin: float | None = None) -> int:
        """The window to use: the preferred style's best within `style_margin` of the best, then
        the preferred content's best within CONTENT_MARGIN of that, then the seed among ties."""
        style_margin = STYLE_MARGIN if style_margin is None else style_margin   # read at call time
        best = float(scores.max())
        if not np.isfinite(best):
            raise InputError("no memory window is left to retrieve from")
        allowed = np.isfinite(scores)
        for style in styles:   # in order of preference
            styled = allowed & (scores >= best - style_margin) & (self._take_styles == style)
            if styled.any():   # the style's best windows are the ties
                allowed, best = styled, float(scores[styled].max())
                break
        for content in contents:
            mine = allowed & (scores >= best - CONTENT_MARGIN) & (self._take_contents == content)
            if mine.any():
                allowed, best = mine, float(scores[mine].max())
                break
        return int(rng.choice(np.flatnonzero(allowed & (scores >= best - TIE_MARGIN))))

    def retrieve(self, parts: dict[str, str], length: int, seed: int = 0,
                 style: str | tuple[str, ...] | None = None, only: tuple[str, ...] | None = None,
                 exclude_take: str | None = None, content: str | tuple[str, ...] | None = None,
                 require_content: str | None = None, style_margin: float | None = None,
                 emphasis: dict[str, tuple[str, ...]] | None = None) -> Retrieved:
        """Six token streams of `length` tokens for six part texts (see the module docstring).
        style: a memory style label preferred within STYLE_MARGIN of the best, or several in
        order of preference (an upload's own windows, then the style it is nearest to); None:
        no prior. content: a memory content label (or several, in order) preferred among
        windows within CONTENT_MARGIN, after the style; None: no prior. only: retrieve just
        these parts, each from its own best window (partial regeneration). exclude_take: a take id none of whose windows may be used (the
        language model's training references come from other takes than their target).
        require_content: a memory content label every part must come from, when the memory holds
        it (the pipeline asks it for a content only the open sources' shards hold — a jump, a
        squat — whose windows the part texts alone do not single out). style_margin: how far
        below the best the named style's windows still win (the pipeline's style strength
        scales it: 0 gives the style no weight). emphasis: per part, the clauses of `parts` a
        style brought (`smoogpt.text.composition.style_clauses`): they weigh most in the scores,
        the content's qualities least (`clause_weights`); None: every clause alike."""
        if length < 1:
            raise InputError(f"length must be at least one token, got {length}")
        from smoogpt.text.path_clauses import retrieval_parts

        # A path no take walks (a circle, steps or a turn on the spot) is made from a gait the
        # memory has (smoogpt.refine.paths): ask for that gait.
        parts = retrieval_parts(parts)
        rng = np.random.default_rng(seed)
        wanted = (style,) if isinstance(style, str) else tuple(style or ())
        styles = tuple(s for s in wanted if s in self.memory.styles)
        contents = tuple(c for c in ((content,) if isinstance(content, str) else tuple(content or ()))
                         if c in self._take_contents)
        if styles:
            # The named style's windows carry the style; among them every clause counts alike
            # (measured: weighing the style's clauses there kept exhausted's hunched backbone,
            # which reads as elderly; text-seen SRA-L 0.93 → 0.83).
            emphasis = None
        totals, recalls = self.score(parts, emphasis)
        if require_content is not None and (self._take_contents == require_content).any():
            foreign = self._take_contents != require_content
            totals = {p: np.where(foreign, -np.inf, t).astype(np.float32) for p, t in totals.items()}
            recalls = {p: np.where(foreign, -1.0, r).astype(np.float32) for p, r in recalls.items()}
        if exclude_take is not None:
            banned = self.memory.take_ids[self.memory.window_take] == exclude_take
            if banned.all():
                raise InputError(f"excluding take {exclude_take!r} leaves no window to retrieve from")
            totals = {p: np.where(banned, -np.inf, t).astype(np.float32) for p, t in totals.items()}
            recalls = {p: np.where(banned, -1.0, r).astype(np.float32) for p, r in recalls.items()}
        weights = self.part_weights(parts, emphasis)
        body = sum(weights[p] * totals[p] for p in sk.PART_NAMES)
        locomotion = sum(weights[p] * totals[p] for p in ("root", "left_leg", "right_leg"))
        if only is not None:
            tokens, sources = {}, {}
            for p in only:
                w = self._pick(self._best_for(p, totals, recalls, locomotion, self.action_windows(p, parts[p])), rng, styles,
                               contents, style_margin)
                tokens[p] = self._read_streams(w, length, body=body)[p]
                sources[p] = self._source(w, totals[p][w], recalls[p][w], "best window for this part")
            return Retrieved(tokens, sources, float(np.mean([totals[p].max() for p in only])))
        actions = {p: self.action_windows(p, parts[p]) for p in sk.PART_NAMES}
        scores = self._must_match(parts, recalls, self._must_keep_gait(parts, self._must_travel(parts, body)))
        if actions["backbone"] is not None:
            # a bow is done by the whole body (hips back, knees): the body comes from a bowing window
            kept = np.where(actions["backbone"], scores, -np.inf)
            scores = kept if np.isfinite(kept).any() else scores
        w = self._pick(scores, rng, styles, contents, style_margin)
        tokens = self._read_streams(w, length, body=body)
        sources = {p: self._source(w, totals[p][w], recalls[p][w], "whole-body window") for p in sk.PART_NAMES}
        for p in REPLACEABLE:
            missing_action = actions[p] is not None and not actions[p][w]
            body_text = self.memory.window_text(w, p)
            if float(recalls[p].max()) - float(recalls[p][w]) >= REPLACE_GAIN or missing_action:
                candidates = self._best_for(p, totals, recalls, locomotion, actions[p])
                why = f"replaced: the body's window says \"{body_text}\""
            else:
                candidates = self._style_part(p, w, styles, totals, recalls, locomotion, actions[p])
                if candidates is None:
                    continue
                why = f"the asked style's own, fitting the text as well as the body's \"{body_text}\""
            other = self._pick(candidates, rng, styles, contents, style_margin)
            shift = self._phase_shift(w, other, length) if p.endswith("_arm") else 0
            tokens[p] = self._read_streams(other, length, shift, body=body)[p]
            sources[p] = self._source(other, totals[p][other], recalls[p][other],
                                      why + (f"; phase-aligned by {shift} tokens" if shift else ""))
        return Retrieved(tokens, sources, float(body[w]))

    def _style_part(self, part: str, body_window: int, styles: tuple[str, ...], totals: dict, recalls: dict,
                    locomotion: np.ndarray, action: np.ndarray | None) -> np.ndarray | None:
        """Scores for taking `part` from the most preferred style's windows when the body's
        window is of another style and one of them fits the part's text at least as well
        (an upload's arms on a body the memory gave), or None: the asked style's own motion
        for the parts it shapes."""
        if not STYLE_PARTS or not styles or self._take_styles[body_window] == styles[0]:
            return None
        mine = self._take_styles == styles[0]
        if action is not None:
            mine &= action
        fits = mine & (recalls[part] >= float(recalls[part][body_window]) - 1e-6)
        if not fits.any():
            return None
        return np.where(fits, locomotion + totals[part], -np.inf)

    def _must_travel(self, parts: dict[str, str], body: np.ndarray) -> np.ndarray:
        """Body scores with every window removed whose root does not travel the way the root
        text says (direction, staying on the spot and turns, read by `travel_signature`; the
        pace is a quality that pace control edits) while some window does: a style's posture
        must not pull a backward walk forward, or a turn straight, and a root edited to
        "stays in place" must not walk off with legs that still say "walks". Among those, the
        roots that do least else (fewest other travels and turns) are kept."""
        from smoogpt.text.composition import split_clauses

        want = set()
        for clause in split_clauses("root", parts["root"] or ""):
            want |= travel_signature(clause.text)
        if not want:
            return body
        windows = self._root_signatures()
        # among the windows still allowed (an excluded take's are -inf already)
        fits = np.fromiter((want <= have for have in windows), bool, len(windows)) & np.isfinite(body)
        if not fits.any():
            return body
        extra = np.fromiter((len(have - want) for have in windows), float, len(windows))
        fewest = extra[fits].min()
        return np.where(fits & (extra <= fewest), body, -np.inf)

    def _must_keep_gait(self, parts: dict[str, str], body: np.ndarray) -> np.ndarray:
        """Body scores with every window removed whose legs do not move in the gait the leg
        texts name (walks, runs, stands, hops...) while some window does: the style prior
        must not answer a sad walk with a sad run."""
        from smoogpt.text.composition import split_clauses

        scores = body
        for p in ("left_leg", "right_leg"):
            want = frozenset().union(*(gait_signature(c.text) for c in split_clauses(p, parts[p] or "")))
            if not want:
                continue
            fits = np.fromiter((want <= have for have in self._leg_gaits(p)), bool, len(scores))
            if (fits & np.isfinite(scores)).any():
                scores = np.where(fits, scores, -np.inf)
        return scores

    def _leg_gaits(self, part: str) -> list[frozenset]:
        if part not in self._gaits:
            table = [gait_signature(c) for c in self.memory.clauses[part_group(part)]]
            offsets, ids = self.memory.window_clauses[part]
            self._gaits[part] = [frozenset().union(*(table[i] for i in ids[offsets[w]:offsets[w + 1]]))
                                 for w in range(self.memory.num_windows)]
        return self._gaits[part]

    def _root_signatures(self) -> list[frozenset]:
        if self._signatures is None:
            table = [travel_signature(c) for c in self.memory.clauses["root"]]
            offsets, ids = self.memory.window_clauses["root"]
            self._signatures = [frozenset().union(*(table[i] for i in ids[offsets[w]:offsets[w + 1]]))
                                for w in range(self.memory.num_windows)]
        return self._signatures

    @staticmethod
    def _must_match(parts: dict[str, str], recalls: dict, body: np.ndarray) -> np.ndarray:
        """Body scores with every window removed that matches a kicking leg less well than the
        best window does: legs cannot be swapped in from another window (one gait, planted
        feet), so a kick must come with its body, even one that steps about."""
        from smoogpt.text.composition import split_clauses

        scores = body.copy()
        for p in ("left_leg", "right_leg"):
            if any(c.slot == "kick" for c in split_clauses(p, parts[p] or "")):
                allowed = np.isfinite(scores)
                best = float(recalls[p][allowed].max()) if allowed.any() else 0.0
                if best > 0:
                    scores[recalls[p] < best - 1e-6] = -np.inf
        return scores

    @staticmethod
    def part_weights(parts: dict[str, str], emphasis: dict[str, tuple[str, ...]] | None = None) -> dict[str, float]:
        """PART_WEIGHTS, with every part whose text names the content's action (a gesture, a
        kick, a bow) weighing as much as the root: the content lives in those parts. With
        `emphasis` (the clauses a style brought), each part weighs as much more as its clauses
        do on average (`clause_weights`), the whole body's weight unchanged: a part the style
        shapes decides more than an arm that only says what the content's neutral take did."""
        from smoogpt.text.composition import split_clauses

        weights = dict(PART_WEIGHTS)
        for p in sk.PART_NAMES:
            if any(c.slot in CONTENT_ACTIONS[part_group(p)] for c in split_clauses(p, parts[p] or "")):
                weights[p] = max(weights[p], ACTION_WEIGHT)
        if emphasis is not None:
            means = {}
            for p in sk.PART_NAMES:
                requested = split_clauses(p, parts[p] or "")
                means[p] = float(clause_weights(p, requested, tuple(emphasis.get(p, ()))).mean()) if requested else 1.0
            scale = sum(weights.values()) / sum(weights[p] * means[p] for p in sk.PART_NAMES)
            weights = {p: weights[p] * means[p] * scale for p in sk.PART_NAMES}
        return weights

    @staticmethod
    def _best_for(part: str, totals: dict, recalls: dict, locomotion: np.ndarray,
                  action: np.ndarray | None = None) -> np.ndarray:
        """Scores for taking `part` alone: windows that match it best, ranked by how well their
        root and legs match the request too (a replaced arm comes from a similar gait). With
        `action` (the windows doing the part's content action, `action_windows`), only those."""
        recall = recalls[part] if action is None else np.where(action, recalls[part], -1.0)
        best = float(recall.max())
        return np.where(recall >= best - 1e-6, locomotion + totals[part], -np.inf)

    def _source(self, window: int, total: float, recall: float, why: str) -> dict:
        m = self.memory
        take = int(m.window_take[window])
        return {"take": str(m.take_ids[take]), "style": str(m.take_styles[take]), "start_token": int(m.window_start[window]),
                "window": int(window), "score": round(float(total), 3), "recall": round(float(recall), 3), "why": why}

    # -- reading streams ------------------------------------------------------------------------
    def _span(self, window: int, body: np.ndarray | None) -> tuple[int, int]:
        """(first, end) tokens of the window's take that may be read: the window, extended
        through the take's following windows while they score within CONTINUE_MARGIN of it
        (the rest of a take is undescribed: a walk may turn after its window)."""
        m = self.memory
        take, start = int(m.window_take[window]), int(m.window_start[window])
        end = start + int(m.window_length[window])
        if body is None:
            return start, end
        following = np.flatnonzero((m.window_take == take) & (m.window_start > start))
        for other in following[np.argsort(m.window_start[following])]:
            if body[other] < body[window] - CONTINUE_MARGIN:
                break
            end = max(end, int(m.window_start[other] + m.window_length[other]))
        return start, end

    def _read_streams(self, window: int, length: int, shift: int = 0,
                      body: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Six streams of `length` tokens from the window's readable span (`_span`, moved by
        `shift` within its take); a span shorter than `length` loops at the point whose code
        vectors are closest to its end."""
        m = self.memory
        take = int(m.window_take[window])
        streams = m.take_tokens(take)
        n = len(streams[sk.PART_NAMES[0]])
        first, end = self._span(window, body)
        first, end = int(np.clip(first + shift, 0, n - 1)), int(np.clip(end + shift, 1, n))
        if self.whole_actions and end - first < length:
            end = min(n, first + length)
            first = max(0, end - length)
        if end - first >= length:
            return {p: s[first:first + length] for p, s in streams.items()}
        span = {p: s[first:end] for p, s in streams.items()}
        if self.whole_actions and str(m.take_contents[take]) in self.held_contents:
            index = np.minimum(np.arange(length), end - first - 1)
            return {p: s[index] for p, s in span.items()}
        k = self._loop_point(take, first, span)
        order = list(range(end - first))
        while len(order) < length:
            order += list(range(k + 1, end - first)) if k + 1 < end - first else list(range(end - first))
        index = np.asarray(order[:length])
        return {p: s[index] for p, s in span.items()}

    def _loop_point(self, take: int, first: int, span: dict[str, np.ndarray]) -> int:
        """Where a span continues after its end (cached per span; 0 without a tokenizer)."""
        key = (take, first, len(span[sk.PART_NAMES[0]]))
        if key not in self._take_latents:
            if self.tokenizer is None or key[2] < 2:
                self._take_latents[key] = 0
            else:
                with torch.no_grad():
                    latents = self.tokenizer.latents({p: torch.from_numpy(s) for p, s in span.items()})
                flat = torch.cat([latents[p] for p in ("root", "left_leg", "right_leg")], dim=-1).cpu().numpy()
                self._take_latents[key] = loop_point(flat)
        return self._take_latents[key]

    def _phase_shift(self, body_window: int, other_window: int, length: int) -> int:
        """Tokens to shift `other_window` so its left-foot contacts line up with the body
        window's (0 when either does not step)."""
        m = self.memory

        def contacts(window):
            return m.take_contacts(int(m.window_take[window]))[:, 0].astype(np.float32), int(m.window_start[window])

        body, body_start = contacts(body_window)
        other, other_start = contacts(other_window)
        span = min(length, len(body) - body_start)
        target = body[body_start:body_start + span]
        if span < 4 or target.std() == 0:
            return 0
        best, best_shift = -np.inf, 0
        for shift in range(-PHASE_SEARCH, PHASE_SEARCH + 1):
            start = other_start + shift
            if start < 0 or start + span > len(other) or other[start:start + span].std() == 0:
                continue
            agreement = float(np.mean(other[start:start + span] == target))
            if agreement > best + 1e-9:
                best, best_shift = agreement, shift
        return best_shift


def loop_point(latents: np.ndarray) -> int:
    """Index k (in the first 3/4 of a stream of code vectors) closest to the last vector:
    continuing at k + 1 after the end makes the smallest jump."""
    upto = max(1, (3 * len(latents)) // 4)
    return int(np.argmin(np.linalg.norm(latents[:upto] - latents[-1], axis=1)))
