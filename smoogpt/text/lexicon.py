"""The style and content lexicons: named styles and contents with their aliases, a one-line
definition and (for styles) six body-part texts in the describer's controlled vocabulary.

    styles = load_style_lexicon()              # assets/lexicon/styles.json, validated
    entry = styles.lookup("like a zombie")     # exact match on a normalised name or alias
    entry.parts["left_arm"]                    # "extended forward, hand at chest height, ..."
    contents = load_content_lexicon()
    contents.lookup("walk-turn-left").locomotion  # True

A style's part texts describe only posture and dynamics, in the same phrasings the
kinematic describer writes, so that the composer can merge them with a content's part
texts. A part the style leaves alone carries `NEUTRAL_PART_TEXT`.

An entry's `source` names where the style or content comes from: one of `SOURCES`, or
several joined by "+" when a label occurs in more than one dataset and was merged into one
entry (Bandai-1 and Bandai-2 share "normal", "active" and "feminine"; Bandai-1 "old",
"angry" and "proud" are also 100STYLE names). `entry.sources` gives them as a tuple.

Lookup is exact after `normalise_phrase` (case, CamelCase, hyphens and underscores,
punctuation, a leading "like a" / "as a" / "as if", optionally after a subject and a motion
verb as in "someone walking like a", and a leading article); anything looser
is the job of `smoogpt.text.grounding`.
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, Iterable, Iterator, Mapping, Sequence, TypeVar

from smoogpt.paths import ASSETS_DIR
from smoogpt.errors import InputError
from smoogpt.skeleton import MIRROR_PARTS, PART_NAMES
from smoogpt.text.clause_grammar import NEUTRAL_PART_TEXT, SET_WORD_LIMIT

logger = logging.getLogger(__name__)

LEXICON_DIR = ASSETS_DIR / "lexicon"
DEFAULT_STYLE_LEXICON = LEXICON_DIR / "styles.json"
DEFAULT_CONTENT_LEXICON = LEXICON_DIR / "contents.json"

SOURCES: tuple[str, ...] = ("bandai-1", "bandai-2", "100style", "extra", "cmu", "deepmimic", "hdm05")
MAX_PART_SENTENCES = 2
MAX_PART_TEXT_CHARS = 200  # "one or two short sentences"
LEXICON_FORMAT_VERSION = 1

# "elbow bent" is the describer's sharpest elbow grade: below the 20th percentile of real
# walks (about 104 degrees, assets/lexicon/describer_calibration.json), and the constraints
# bend the arm that far. A hand-written entry says it only where its definition bends the
# arms: bent elbows or arms, pumping, or hands that hold, rest on, tuck or raise something.
BENT_ELBOW_CLAUSE = re.compile(r"\b(?:elbow bent|bent at the elbow)\b")
BENT_ELBOW_SUPPORT = re.compile(
    r"\belbows?\b|\bbent arms?\b|\barms? bent\b|\bpump|\bfold|\bwrap|\btuck|\bclasp|\bgrip|\bhold|"
    r"\bheld (?:up|together|forward|in front|in)\b|\bhands? (?:on|in|up|raised|resting|tucked|together|held)\b|"
    r"\bhands? hanging near|\braised\b|\bfists?\b|\bphone\b|\bguard\b|\bpaws\b|\bchop|\bwhirl|\bpound|"
    r"\bshield|\bforearms?\b|\brounded shapes\b")

_STYLE_KEYS = ("name", "aliases", "definition", "source", "parts")
_CONTENT_KEYS = ("name", "aliases", "definition", "source", "locomotion")

# Leading phrases people put before a style ("like a zombie", "as if drunk") or before any
# noun ("a happy person"); stripped so that the bare label matches. Longest first.
_LEADING_PHRASES = (
    "in the style of ", "in the manner of ", "as though ", "as if ", "like an ", "like a ",
    "like the ", "as an ", "as a ", "like ",
)
_LEADING_ARTICLES = ("an ", "a ", "the ")
# "a person walking like a zombie", "someone moves as if drunk": the subject and motion
# verb before a "like"/"as if" frame say nothing about the style, so they go too.
_MOTION_FRAME = re.compile(
    r"^(?:(?:a|an|the) )?(?:(?:person|man|woman|someone|somebody|character|guy|girl|boy) )?"
    r"(?:is )?(?:walk|walks|walking|move|moves|moving|run|runs|running|go|goes|going) "
    r"(?=(?:like|as if|as though|as a|as an|in the style of) )")
_CAMEL_LOWER_UPPER = re.compile(r"(?<=[a-z0-9])(?=[A-Z])")
_CAMEL_ACRONYM = re.compile(r"(?<=[A-Z])(?=[A-Z][a-z])")
_NON_WORD = re.compile(r"[^a-z0-9]+")


class LexiconError(ValueError):
    """A lexicon file or entry list breaks the lexicon's rules (see `validate_lexicon`)."""


def normalise_phrase(text: str) -> str:
    """The lookup key of a name, alias or query.

    "HandsInPockets", "hands-in-pockets", "Hands_in_Pockets!" → "hands in pockets";
    "like a Zombie", "a person walking like a zombie" → "zombie"; "as if drunk" → "drunk";
    "a happy person" → "happy person".
    Apostrophes are dropped ("i'm" → "im"); other punctuation separates words.
    """
    text = _CAMEL_ACRONYM.sub(" ", _CAMEL_LOWER_UPPER.sub(" ", text))
    text = text.lower().replace("'", "").replace("\u2019", "")
    text = _NON_WORD.sub(" ", text).strip()
    text = _MOTION_FRAME.sub("", text)
    for prefix in _LEADING_PHRASES:
        if text.startswith(prefix) and len(text) > len(prefix):
            text = text[len(prefix):]
            break
    for article in _LEADING_ARTICLES:
        if text.startswith(article) and len(text) > len(article):
            text = text[len(article):]
            break
    return text


def split_sources(source: str) -> tuple[str, ...]:
    """"bandai-1+100style" → ("bandai-1", "100style")."""
    return tuple(part.strip() for part in source.split("+"))


@dataclass(frozen=True)
class StyleEntry:
    """One style: how it is called, what it does, and its six body-part texts.

    `parts` maps each of `smoogpt.skeleton.PART_NAMES` to a lower-case text of one or two
    short sentences; treat it as read-only.
    """

    name: str
    aliases: tuple[str, ...]
    definition: str
    source: str
    parts: dict[str, str] = field(hash=False)

    @property
    def sources(self) -> tuple[str, ...]:
        return split_sources(self.source)

    @property
    def phrases(self) -> tuple[str, ...]:
        """Every way of naming the entry: the name, then its aliases."""
        return (self.name, *self.aliases)

    def part_text(self, part: str) -> str:
        return self.parts[part]

    def unsupported_bent_elbows(self) -> list[str]:
        """The arm parts whose text says "elbow bent" where the definition does not bend
        the arms (BENT_ELBOW_SUPPORT)."""
        if BENT_ELBOW_SUPPORT.search(self.definition.lower()):
            return []
        return [p for p in PART_NAMES if p.endswith("_arm") and BENT_ELBOW_CLAUSE.search(self.parts[p])]

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "aliases": list(self.aliases), "definition": self.definition,
                "source": self.source, "parts": {p: self.parts[p] for p in PART_NAMES}}


@dataclass(frozen=True)
class ContentEntry:
    """One content (what the body does): its names, definition and whether it travels."""

    name: str
    aliases: tuple[str, ...]
    definition: str
    source: str
    locomotion: bool

    @property
    def sources(self) -> tuple[str, ...]:
        return split_sources(self.source)

    @property
    def phrases(self) -> tuple[str, ...]:
        return (self.name, *self.aliases)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "aliases": list(self.aliases), "definition": self.definition,
                "source": self.source, "locomotion": self.locomotion}


Entry = TypeVar("Entry", StyleEntry, ContentEntry)


class _Lexicon(Generic[Entry]):
    """Validated, ordered entries with an exact lookup on normalised names and aliases."""

    kind = ""

    def __init__(self, entries: Iterable[Entry], path: Path | None = None):
        self._entries: tuple[Entry, ...] = tuple(entries)
        validate_lexicon([e.to_dict() for e in self._entries], kind=self.kind)
        self.path = path
        self._by_name = {e.name: e for e in self._entries}
        self._by_key: dict[str, Entry] = {}
        for entry in self._entries:
            for phrase in entry.phrases:
                self._by_key[normalise_phrase(phrase)] = entry
        canonical = json.dumps([e.to_dict() for e in self._entries], sort_keys=True,
                               ensure_ascii=True, separators=(",", ":"))
        self.digest = hashlib.sha256(canonical.encode("utf-8")).hexdigest()

    def lookup(self, text: str) -> Entry | None:
        """The entry whose name or alias equals `text` after `normalise_phrase`, else None."""
        if not isinstance(text, str):
            raise InputError(f"expected a text, got {type(text).__name__}")
        return self._by_key.get(normalise_phrase(text))

    def get(self, name: str) -> Entry:
        """The entry with exactly this name (KeyError otherwise)."""
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no {self.kind} named {name!r}") from None

    def names(self) -> list[str]:
        return [e.name for e in self._entries]

    def by_source(self, source: str) -> list[Entry]:
        """Entries that come (at least partly) from one of `SOURCES`."""
        if source not in SOURCES:
            raise KeyError(f"unknown source {source!r}; expected one of {list(SOURCES)}")
        return [e for e in self._entries if source in e.sources]

    def __iter__(self) -> Iterator[Entry]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __repr__(self) -> str:
        return f"{type(self).__name__}({len(self)} {self.kind}s, path={self.path})"


class StyleLexicon(_Lexicon[StyleEntry]):
    kind = "style"


class ContentLexicon(_Lexicon[ContentEntry]):
    kind = "content"

    def locomotion_names(self) -> list[str]:
        return [e.name for e in self if e.locomotion]


# --- validation -------------------------------------------------------------------------

def _fail(where: str, message: str) -> None:
    raise LexiconError(f"{where}: {message}")


def _check_line(where: str, what: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        _fail(where, f"{what} must be a non-empty string, got {value!r}")
    if value != value.strip() or "\n" in value:
        _fail(where, f"{what} must be one line without surrounding spaces, got {value!r}")
    return value


def _check_part_texts(where: str, parts: Any) -> None:
    if not isinstance(parts, Mapping):
        _fail(where, f"parts must be an object with keys {list(PART_NAMES)}")
    missing = [p for p in PART_NAMES if p not in parts]
    extra = sorted(set(parts) - set(PART_NAMES))
    if missing:
        _fail(where, f"missing parts {missing}")
    if extra:
        _fail(where, f"unknown parts {extra}; expected {list(PART_NAMES)}")
    for part in PART_NAMES:
        text = _check_line(where, f"part {part!r}", parts[part])
        if text != text.lower():
            _fail(where, f"part {part!r} must be lower case: {text!r}")
        if len(text) > MAX_PART_TEXT_CHARS:
            _fail(where, f"part {part!r} is {len(text)} characters, more than {MAX_PART_TEXT_CHARS}")
        sentences = [s for s in re.split(r"\.(?:\s+|$)", text) if s.strip()]
        if len(sentences) > MAX_PART_SENTENCES:
            _fail(where, f"part {part!r} has {len(sentences)} sentences, at most {MAX_PART_SENTENCES}")
    # A text may repeat only as the neutral phrase or across a left/right pair (a symmetric
    # style says the same of both arms); anything else is a copy-paste slip.
    seen: dict[str, str] = {}
    for part in PART_NAMES:
        text = parts[part]
        if text == NEUTRAL_PART_TEXT:
            continue
        if text in seen and MIRROR_PARTS[part] != seen[text]:
            _fail(where, f"parts {seen[text]!r} and {part!r} repeat the text {text!r}")
        seen.setdefault(text, part)
    if all(parts[p] == NEUTRAL_PART_TEXT for p in PART_NAMES):
        _fail(where, f"every part is {NEUTRAL_PART_TEXT!r}; a style must change at least one part")


def validate_lexicon(data: Any, kind: str = "style") -> None:
    """Raise `LexiconError` (a ValueError) naming the first broken rule, else return None.

    `data` is a parsed lexicon file ({"styles": [...]} or {"contents": [...]}) or the list
    of entry dicts. Rules: every entry has exactly the keys of its kind; names, aliases and
    definitions are non-empty single lines; `source` is one or more of `SOURCES` joined by
    "+"; a style has all six part texts, each non-empty, lower case, at most two short
    sentences, no text repeated within the entry except `NEUTRAL_PART_TEXT` and a left/right
    pair, and not every part neutral; the six texts together under `SET_WORD_LIMIT` words; no two styles have the same six texts; names are
    unique after `normalise_phrase`; an alias is unique within its entry and matches no
    other entry's name or alias (an alias may spell its own name, e.g. "arms above head").
    """
    if kind not in ("style", "content"):
        raise ValueError(f"kind must be 'style' or 'content', got {kind!r}")
    list_key = "styles" if kind == "style" else "contents"
    if isinstance(data, Mapping):
        if list_key not in data:
            raise LexiconError(f"a {kind} lexicon must have a {list_key!r} list")
        data = data[list_key]
    if not isinstance(data, Sequence) or isinstance(data, (str, bytes)) or not data:
        raise LexiconError(f"a {kind} lexicon must be a non-empty list of entries")
    keys = _STYLE_KEYS if kind == "style" else _CONTENT_KEYS

    owner_of_key: dict[str, str] = {}   # normalised phrase → name of the entry that owns it
    parts_owner: dict[tuple[str, ...], str] = {}
    for index, raw in enumerate(data):
        where = f"{kind} entry {index}"
        if not isinstance(raw, Mapping):
            _fail(where, f"must be an object, got {type(raw).__name__}")
        name = raw.get("name")
        _check_line(where, "name", name)
        where = f"{kind} {name!r}"
        missing = [k for k in keys if k not in raw]
        extra = sorted(set(raw) - set(keys))
        if missing:
            _fail(where, f"missing keys {missing}")
        if extra:
            _fail(where, f"unknown keys {extra}")
        _check_line(where, "definition", raw["definition"])
        source = _check_line(where, "source", raw["source"])
        tags = split_sources(source)
        unknown = [t for t in tags if t not in SOURCES]
        if unknown or len(set(tags)) != len(tags):
            _fail(where, f"source {source!r} must be one or more of {list(SOURCES)} joined by '+'")

        aliases = raw["aliases"]
        if not isinstance(aliases, Sequence) or isinstance(aliases, str) or not aliases:
            _fail(where, "aliases must be a non-empty list of strings")
        name_key = normalise_phrase(name)
        if name_key in owner_of_key:
            _fail(where, f"name collides with {owner_of_key[name_key]!r} (both read {name_key!r})")
        owner_of_key[name_key] = name
        own_alias_keys: set[str] = set()
        for alias in aliases:
            _check_line(where, "alias", alias)
            key = normalise_phrase(alias)
            if not key:
                _fail(where, f"alias {alias!r} is empty once normalised")
            if key in own_alias_keys:
                _fail(where, f"alias {alias!r} repeats another alias (both read {key!r})")
            own_alias_keys.add(key)
            if key == name_key:
                continue
            if key in owner_of_key:
                _fail(where, f"alias {alias!r} is already a name or alias of {owner_of_key[key]!r}")
            owner_of_key[key] = name

        if kind == "style":
            _check_part_texts(where, raw["parts"])
            words = sum(len(raw["parts"][p].split()) for p in PART_NAMES)
            if words >= SET_WORD_LIMIT:
                _fail(where, f"the six part texts have {words} words together; a set a person reads "
                             f"stays under {SET_WORD_LIMIT}")
            signature = tuple(raw["parts"][p] for p in PART_NAMES)
            if signature in parts_owner:
                _fail(where, f"has exactly the same six part texts as {parts_owner[signature]!r}")
            parts_owner[signature] = name
        elif not isinstance(raw["locomotion"], bool):
            _fail(where, f"locomotion must be true or false, got {raw['locomotion']!r}")


# --- loading ----------------------------------------------------------------------------

def _read_json(path: Path, kind: str) -> Any:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{kind} lexicon not found: {path}") from None
    except OSError as exc:
        raise InputError(f"cannot read {kind} lexicon {path}: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{kind} lexicon {path} is not valid JSON: {exc}") from None
    if isinstance(data, Mapping) and data.get("version", LEXICON_FORMAT_VERSION) != LEXICON_FORMAT_VERSION:
        raise InputError(f"{kind} lexicon {path} has format version {data.get('version')!r}, "
                         f"this code reads version {LEXICON_FORMAT_VERSION}")
    try:
        validate_lexicon(data, kind=kind)
    except LexiconError as exc:
        raise LexiconError(f"{path}: {exc}") from None
    return data


def load_style_lexicon(path: str | Path | None = None) -> StyleLexicon:
    """Read and validate a style lexicon (default: assets/lexicon/styles.json)."""
    path = Path(path) if path is not None else DEFAULT_STYLE_LEXICON
    data = _read_json(path, "style")
    entries = [
        StyleEntry(name=raw["name"], aliases=tuple(raw["aliases"]), definition=raw["definition"],
                   source=raw["source"], parts={p: raw["parts"][p] for p in PART_NAMES})
        for raw in data["styles"]
    ]
    logger.debug("loaded %d styles from %s", len(entries), path)
    return StyleLexicon(entries, path=path)


def load_content_lexicon(path: str | Path | None = None) -> ContentLexicon:
    """Read and validate a content lexicon (default: assets/lexicon/contents.json)."""
    path = Path(path) if path is not None else DEFAULT_CONTENT_LEXICON
    data = _read_json(path, "content")
    entries = [
        ContentEntry(name=raw["name"], aliases=tuple(raw["aliases"]), definition=raw["definition"],
                     source=raw["source"], locomotion=raw["locomotion"])
        for raw in data["contents"]
    ]
    logger.debug("loaded %d contents from %s", len(entries), path)
    return ContentLexicon(entries, path=path)
