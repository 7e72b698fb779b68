"""Study definition files (YAML or JSON): what is compared, on which prompts, how it is asked.

    study = load_study("assets/studies/example.yaml")
    study.methods["smoogpt"].run          # "smoogpt" (a smoogpt.eval.methods name)
    study.comparisons                     # (("smoogpt", "global"), ...)
    study.digest                          # sha256 of the normalised definition

A file looks like this (every key but title, methods and prompts has a default):

    id: smoogpt-vs-baselines          # storage key; default: the file name without extension
    title: Stylized motion study
    instructions: You will see pairs of short animations ...
    consent: By continuing you agree ...
    seed: 0
    seconds: 4.0                      # clip length for generated methods
    video_size: [480, 352]            # width, height of each clip; multiples of 16
    pairs_per_participant: 21
    assignment: between               # between: each participant judges one comparison (the paper);
                                      # within: pairs are drawn from all comparisons
    attention_checks: 2               # per participant: an intact clip against a broken copy of it
    max_attention_failures: 0         # more failed checks than this excludes the participant
    criteria:                         # default: the paper's three
      - {id: content, question: Which animation better shows the action described?}
    methods:
      smoogpt: {run: smoogpt}                           # a run_method name
      global: {run: global-text, label: ChatGPT + T2M}  # label: shown in reports only
      mine: {files: {walk-old: motions/walk_old.npy}}   # one motion file per prompt id
    comparisons: [[smoogpt, global]]  # default: the first method against each other one
    prompts:
      - {id: walk-old, content: a person walks forward, style: old}
      - {id: wave-zombie, content: a person waves, style_motion: motions/zombie.bvh, seed: 3}

Relative paths are resolved against the study file's folder. Unknown keys, unknown method
names, missing files and impossible numbers are refused with a `StudyDefinitionError` that
names the key; nothing is rendered or stored before the whole file is valid.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from smoogpt.errors import InputError

ID_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
MAX_DEFINITION_BYTES = 1024 * 1024
MAX_PROMPTS = 500
MAX_PAIRS_PER_PARTICIPANT = 200
MAX_ATTENTION_CHECKS = 20
MAX_SECONDS = 20.0
MAX_TEXT_CHARS = 20_000

DEFAULT_CRITERIA = (
    ("content", "Content preservation: which animation better performs the described action?"),
    ("style", "Style reflection: which animation better shows the described style?"),
    ("realism", "Motion realism: which animation looks more natural and physically plausible?"),
)
DEFAULT_INSTRUCTIONS = (
    "You will see pairs of short skeleton animations. For each pair, read the description, watch "
    "both animations (you can replay them), and choose A or B for each question. There are no right "
    "or wrong answers except that some pairs check attention: one of their animations is visibly broken.")
DEFAULT_CONSENT = (
    "This study records your choices and optional comments under a random participant id. It records "
    "no name, e-mail or IP address. You can stop at any time; answers given so far are kept.")

_TOP_KEYS = {"id", "title", "instructions", "consent", "seed", "seconds", "video_size", "pairs_per_participant",
             "assignment", "attention_checks", "max_attention_failures", "criteria", "methods", "comparisons",
             "prompts"}
_METHOD_KEYS = {"run", "files", "label"}
_PROMPT_KEYS = {"id", "content", "style", "style_motion", "seed"}
_CRITERION_KEYS = {"id", "question"}


class StudyDefinitionError(InputError):
    """A study file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class Criterion:
    id: str
    question: str


@dataclass(frozen=True)
class MethodSpec:
    """One method: generated with `run` (a smoogpt.eval.methods name) or read from `files`."""

    id: str
    run: str | None = None
    files: dict[str, Path] = field(default_factory=dict)  # prompt id → motion file
    label: str = ""

    @property
    def kind(self) -> str:
        return "run" if self.run is not None else "files"


@dataclass(frozen=True)
class Prompt:
    id: str
    content: str
    style: str | None
    style_motion: Path | None
    seed: int


@dataclass(frozen=True)
class Study:
    """A validated study definition. `digest` changes whenever anything a participant sees
    or the pair plan depends on changes."""

    id: str
    title: str
    instructions: str
    consent: str
    seed: int
    seconds: float
    video_size: tuple[int, int]
    pairs_per_participant: int
    assignment: str
    attention_checks: int
    max_attention_failures: int
    criteria: tuple[Criterion, ...]
    methods: dict[str, MethodSpec]
    comparisons: tuple[tuple[str, str], ...]
    prompts: tuple[Prompt, ...]
    source: Path | None
    digest: str

    @property
    def prompt_ids(self) -> tuple[str, ...]:
        return tuple(p.id for p in self.prompts)

    def prompt(self, prompt_id: str) -> Prompt:
        for p in self.prompts:
            if p.id == prompt_id:
                return p
        raise KeyError(prompt_id)

    def label(self, method_id: str) -> str:
        return self.methods[method_id].label or method_id

    @property
    def groups(self) -> tuple[tuple[tuple[str, str], ...], ...]:
        """The comparisons each participant group judges: one group per comparison
        ("between", as in the paper) or a single group judging all of them ("within")."""
        if self.assignment == "between":
            return tuple((c,) for c in self.comparisons)
        return (self.comparisons,)

    @property
    def criterion_ids(self) -> tuple[str, ...]:
        return tuple(c.id for c in self.criteria)


def load_study(path: str | Path) -> Study:
    """Read and validate a study file (.yaml, .yml or .json)."""
    path = Path(path)
    if not path.is_file():
        raise StudyDefinitionError(f"no such study file: {path}")
    if path.stat().st_size > MAX_DEFINITION_BYTES:
        raise StudyDefinitionError(f"{path.name} is larger than {MAX_DEFINITION_BYTES // 1024} KB; "
                                   f"a study file lists prompts and methods, not data")
    text = path.read_text(encoding="utf-8")
    if path.suffix.lower() == ".json":
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as error:
            raise StudyDefinitionError(f"{path.name}: not valid JSON ({error})") from None
    elif path.suffix.lower() in (".yaml", ".yml"):
        import yaml

        try:
            raw = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise StudyDefinitionError(f"{path.name}: not valid YAML ({error})") from None
    else:
        raise StudyDefinitionError(f"{path.name}: a study file must end in .yaml, .yml or .json")
    return parse_study(raw, base_dir=path.parent, default_id=_slug(path.stem), source=path)


def parse_study(raw: Any, base_dir: str | Path = ".", default_id: str = "study", source: Path | None = None) -> Study:
    """Validate an already-parsed definition (a dict); relative paths resolve against base_dir."""
    where = source.name if source is not None else "study definition"
    base_dir = Path(base_dir)

    def fail(message: str) -> StudyDefinitionError:
        return StudyDefinitionError(f"{where}: {message}")

    if not isinstance(raw, dict):
        raise fail("the top level must be a mapping of keys (title, methods, prompts, ...)")
    _no_unknown(raw, _TOP_KEYS, "the top level", fail)
    study_id = raw.get("id", default_id)
    if not isinstance(study_id, str) or not ID_PATTERN.match(study_id):
        raise fail(f"id {study_id!r} must be 1-64 lower-case letters, digits, '-' or '_'")
    title = _text(raw, "title", None, fail, max_chars=200)
    instructions = _text(raw, "instructions", DEFAULT_INSTRUCTIONS, fail)
    consent = _text(raw, "consent", DEFAULT_CONSENT, fail)
    seed = _integer(raw, "seed", 0, fail, low=0, high=2**31 - 1)
    seconds = raw.get("seconds", 4.0)
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not 0.5 <= seconds <= MAX_SECONDS:
        raise fail(f"seconds must be a number from 0.5 to {MAX_SECONDS:g}; got {seconds!r}")
    size = raw.get("video_size", [480, 352])
    if (not isinstance(size, list) or len(size) != 2 or not all(isinstance(v, int) and not isinstance(v, bool)
                                                                 for v in size)
            or not all(64 <= v <= 1920 and v % 16 == 0 for v in size)):
        raise fail(f"video_size must be [width, height], each a multiple of 16 from 64 to 1920; got {size!r}")
    assignment = raw.get("assignment", "between")
    if assignment not in ("between", "within"):
        raise fail(f"assignment must be 'between' or 'within'; got {assignment!r}")
    checks = _integer(raw, "attention_checks", 2, fail, low=0, high=MAX_ATTENTION_CHECKS)
    max_failures = _integer(raw, "max_attention_failures", 0, fail, low=0, high=MAX_ATTENTION_CHECKS)

    criteria = _criteria(raw.get("criteria"), fail)
    prompts = _prompts(raw.get("prompts"), base_dir, seed, fail)
    prompt_ids = [p.id for p in prompts]
    methods = _methods(raw.get("methods"), base_dir, prompt_ids, fail)
    comparisons = _comparisons(raw.get("comparisons"), methods, fail)
    for prompt in prompts:
        if prompt.style_motion is not None:
            for a, b in comparisons:
                for method_id in (a, b):
                    if methods[method_id].run == "global-text":
                        raise fail(f"method {method_id!r} (global-text) needs a style text, but prompt "
                                   f"{prompt.id!r} gives a style motion")

    groups = [(c,) for c in comparisons] if assignment == "between" else [tuple(comparisons)]
    smallest_pool = min(len(g) * len(prompts) for g in groups)
    default_pairs = min(21, smallest_pool)
    pairs = _integer(raw, "pairs_per_participant", default_pairs, fail, low=1, high=MAX_PAIRS_PER_PARTICIPANT)
    if pairs > smallest_pool:
        raise fail(f"pairs_per_participant is {pairs}, but a participant group has only {smallest_pool} distinct "
                   f"pairs (comparisons × prompts); lower it or add prompts")

    normalised = {
        "id": study_id, "title": title, "instructions": instructions, "consent": consent, "seed": seed,
        "seconds": float(seconds), "video_size": list(size), "pairs_per_participant": pairs,
        "assignment": assignment, "attention_checks": checks, "max_attention_failures": max_failures,
        "criteria": [[c.id, c.question] for c in criteria],
        "methods": {m.id: {"run": m.run, "files": {k: _file_digest(v) for k, v in sorted(m.files.items())},
                           "label": m.label} for m in methods.values()},
        "comparisons": [list(c) for c in comparisons],
        "prompts": [[p.id, p.content, p.style, _file_digest(p.style_motion) if p.style_motion else None, p.seed]
                    for p in prompts],
    }
    digest = hashlib.sha256(json.dumps(normalised, sort_keys=True).encode()).hexdigest()
    return Study(study_id, title, instructions, consent, seed, float(seconds), (size[0], size[1]), pairs, assignment,
                 checks, max_failures, tuple(criteria), methods, tuple(comparisons), tuple(prompts), source, digest)


def _slug(name: str) -> str:
    slug = re.sub(r"[^a-z0-9_-]+", "-", name.lower()).strip("-_")[:64]
    return slug or "study"


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _no_unknown(mapping: dict, allowed: set[str], where: str, fail) -> None:
    unknown = sorted(set(map(str, mapping)) - allowed)
    if unknown:
        raise fail(f"unknown key(s) {unknown} in {where}; allowed: {sorted(allowed)}")


def _text(raw: dict, key: str, default: str | None, fail, max_chars: int = MAX_TEXT_CHARS) -> str:
    if key not in raw:
        if default is None:
            raise fail(f"'{key}' is required")
        return default
    value = raw[key]
    if not isinstance(value, str) or not value.strip():
        raise fail(f"'{key}' must be a non-empty text")
    if len(value) > max_chars:
        raise fail(f"'{key}' has {len(value)} characters; at most {max_chars}")
    return value.strip()


def _integer(raw: dict, key: str, default: int, fail, low: int, high: int) -> int:
    value = raw.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise fail(f"'{key}' must be a whole number from {low} to {high}; got {value!r}")
    return value


def _check_id(value: Any, what: str, fail) -> str:
    if not isinstance(value, str) or not ID_PATTERN.match(value):
        raise fail(f"{what} {value!r} must be 1-64 lower-case letters, digits, '-' or '_'")
    return value


def _existing_file(value: Any, base_dir: Path, what: str, fail) -> Path:
    if not isinstance(value, str) or not value:
        raise fail(f"{what} must be a file path")
    path = Path(value)
    path = path if path.is_absolute() else base_dir / path
    if not path.is_file():
        raise fail(f"{what}: no such file {path}")
    return path


def _criteria(raw: Any, fail) -> list[Criterion]:
    if raw is None:
        return [Criterion(i, q) for i, q in DEFAULT_CRITERIA]
    if not isinstance(raw, list) or not raw:
        raise fail("'criteria' must be a non-empty list of {id, question}")
    criteria, seen = [], set()
    for n, item in enumerate(raw):
        if not isinstance(item, dict):
            raise fail(f"criteria[{n}] must be a mapping with id and question")
        _no_unknown(item, _CRITERION_KEYS, f"criteria[{n}]", fail)
        cid = _check_id(item.get("id"), f"criteria[{n}].id", fail)
        if cid in seen:
            raise fail(f"criterion id {cid!r} appears twice")
        seen.add(cid)
        criteria.append(Criterion(cid, _text(item, "question", None, lambda m: fail(f"criteria[{n}]: {m}"),
                                             max_chars=500)))
    if len(criteria) > 10:
        raise fail(f"at most 10 criteria; got {len(criteria)}")
    return criteria


def _prompts(raw: Any, base_dir: Path, default_seed: int, fail) -> list[Prompt]:
    if not isinstance(raw, list) or not raw:
        raise fail("'prompts' must be a non-empty list of {id, content, style | style_motion}")
    if len(raw) > MAX_PROMPTS:
        raise fail(f"at most {MAX_PROMPTS} prompts; got {len(raw)}")
    prompts, seen = [], set()
    for n, item in enumerate(raw):
        if not isinstance(item, dict):
            raise fail(f"prompts[{n}] must be a mapping")
        _no_unknown(item, _PROMPT_KEYS, f"prompts[{n}]", fail)
        pid = _check_id(item.get("id"), f"prompts[{n}].id", fail)
        if pid in seen:
            raise fail(f"prompt id {pid!r} appears twice")
        seen.add(pid)
        sub_fail = lambda m, pid=pid: fail(f"prompt {pid!r}: {m}")  # noqa: E731
        content = _text(item, "content", None, sub_fail, max_chars=500)
        if ("style" in item) == ("style_motion" in item):
            raise sub_fail("give exactly one of 'style' (a text) and 'style_motion' (a motion file)")
        style = _text(item, "style", None, sub_fail, max_chars=200) if "style" in item else None
        motion = (_existing_file(item["style_motion"], base_dir, f"prompt {pid!r} style_motion", fail)
                  if "style_motion" in item else None)
        seed = _integer(item, "seed", default_seed, sub_fail, low=0, high=2**31 - 1)
        prompts.append(Prompt(pid, content, style, motion, seed))
    return prompts


def _methods(raw: Any, base_dir: Path, prompt_ids: list[str], fail) -> dict[str, MethodSpec]:
    from smoogpt.eval.methods import method_names

    if not isinstance(raw, dict) or len(raw) < 2:
        raise fail("'methods' must map at least two method ids to {run: NAME} or {files: {prompt: path}}")
    methods = {}
    for mid, spec in raw.items():
        _check_id(mid, "method id", fail)
        if not isinstance(spec, dict):
            raise fail(f"method {mid!r} must be a mapping with 'run' or 'files'")
        _no_unknown(spec, _METHOD_KEYS, f"method {mid!r}", fail)
        label = spec.get("label", "")
        if not isinstance(label, str) or len(label) > 80:
            raise fail(f"method {mid!r}: label must be a text of at most 80 characters")
        if ("run" in spec) == ("files" in spec):
            raise fail(f"method {mid!r}: give exactly one of 'run' (a method name) and 'files'")
        if "run" in spec:
            if spec["run"] not in method_names():
                raise fail(f"method {mid!r}: unknown run {spec['run']!r}; known methods are {method_names()}")
            methods[mid] = MethodSpec(mid, run=spec["run"], label=label)
            continue
        files = spec["files"]
        if not isinstance(files, dict) or not files:
            raise fail(f"method {mid!r}: 'files' must map prompt ids to motion files")
        unknown = sorted(set(files) - set(prompt_ids))
        if unknown:
            raise fail(f"method {mid!r}: files for unknown prompt id(s) {unknown}")
        missing = [p for p in prompt_ids if p not in files]
        if missing:
            raise fail(f"method {mid!r}: no file for prompt(s) {missing}; every prompt needs one")
        methods[mid] = MethodSpec(mid, files={p: _existing_file(files[p], base_dir, f"method {mid!r} file for {p!r}",
                                                                fail) for p in prompt_ids}, label=label)
    return methods


def _comparisons(raw: Any, methods: dict[str, MethodSpec], fail) -> list[tuple[str, str]]:
    ids = list(methods)
    if raw is None:
        return [(ids[0], other) for other in ids[1:]]
    if not isinstance(raw, list) or not raw:
        raise fail("'comparisons' must be a non-empty list of [method, method] pairs")
    comparisons = []
    for n, pair in enumerate(raw):
        if not isinstance(pair, list) or len(pair) != 2:
            raise fail(f"comparisons[{n}] must be a pair [method, method]; got {pair!r}")
        for mid in pair:
            if mid not in methods:
                raise fail(f"comparisons[{n}]: unknown method {mid!r}; methods are {ids}")
        if pair[0] == pair[1]:
            raise fail(f"comparisons[{n}] compares {pair[0]!r} with itself")
        if tuple(pair) in comparisons or tuple(reversed(pair)) in comparisons:
            raise fail(f"comparisons[{n}] {pair} appears twice")
        comparisons.append((pair[0], pair[1]))
    return comparisons
