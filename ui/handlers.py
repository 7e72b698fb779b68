"""What the app's buttons do: Reason, Compose, Generate, Regenerate edited parts, Do it all.

`AppHandlers` holds the pipeline (loaded once per process; a request never changes it) and
a `Workspace` for result files. Everything one browser session needs between clicks (the
uploaded motions as arrays, what was reasoned and composed, the last generation's tokens)
lives in a plain dict kept in `gr.State`, so sessions never share data.

The core methods take structured values (part dicts) and are what the tests call; the
`*_event` wrappers take the components' flat values in layout order. Bad input raises
`gr.Error` with the `InputError`'s message; anything unexpected is logged with its traceback
on the server and shown in the page as one line.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import inspect
import json
import logging
import threading
import weakref
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import gradio as gr
import numpy as np

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.memory.store import UPLOAD_TAKE
from smoogpt.motion.io import LoadedMotion, load_motion_file
from smoogpt.timing import Timer
from smoogpt.pipeline import MAX_STYLE_STRENGTH as MAX_STYLE_STRENGTH_OF_STYLE
from smoogpt.pipeline import (DEFAULT_STYLE_GUIDANCE, GENERATE_TEMPERATURE, LEXICON_ANSWER_SCORE, GenerationConfig,
                              check_parts, check_seconds)
from smoogpt.refine.constraints import value_label
from ui.workspace import Workspace

log = logging.getLogger(__name__)

# Every AppHandlers whose gallery previews may still run: stopped before the interpreter exits.
_PREVIEWING: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def stop_example_previews(timeout: float = 60.0) -> None:
    """Stop every app's gallery previews and wait for them (see AppHandlers.stop_previews)."""
    for handlers in list(_PREVIEWING):
        handlers.stop_previews(timeout)

PARTS = sk.PART_NAMES
CONTENT_FROM = ("text", "motion file")
STYLE_FROM = ("text", "motion file")
MAX_VARIATIONS = 4                 # render_side_by_side draws at most four panels
MIN_TEMPERATURE, MAX_TEMPERATURE = 0.0, 1.5
MIN_STYLE_STRENGTH, MAX_STYLE_STRENGTH = 0.0, 3.0
MAX_STYLE_AMOUNT = MAX_STYLE_STRENGTH_OF_STYLE     # the style amount slider: GenerationConfig.style_strength
SINGLE_VIDEO_SIZE = (512, 384)     # the in-app video (multiples of 16); `smoogpt render` keeps 640×480
PANEL_SIZE = (384, 288)            # one panel of a side-by-side video (multiples of 16)
FILMSTRIP_FRAMES = 8
MAX_SEED = 2**31 - 1
# Motion generation is CPU-bound: at most this many requests generate at once (two cores).
# Rendering the video happens outside these slots (in the render processes, smoogpt.render.workers),
# so a request that only needs its motion never waits behind another request's video.
GENERATION_SLOTS = threading.BoundedSemaphore(2)


def new_session() -> dict:
    """The per-browser-session state (gr.State copies it for every visitor)."""
    return {"content": None, "style": None, "content_motion": None, "style_motion": None,
            "composed_by_model": None, "results": [], "seconds": None}


@dataclass
class Outputs:
    """One generation's files and the texts shown with it."""

    video: str
    filmstrip: str
    files: list[str]
    texts_markdown: str
    texts_json: dict
    timings: dict[str, float] = field(default_factory=dict)
    viewer: dict | None = None       # the first motion for the 3D viewer (ui/viewer.py)


class Draft:
    """Generated motions before their video and files exist: the viewer's joints and the
    texts can be shown at once, `publish()` renders and exports afterwards."""

    def __init__(self, handlers: AppHandlers, session: dict, results: list, timings: dict[str, float]):
        from ui.viewer import viewer_payload

        self._handlers, self._session, self.results = handlers, session, results
        self.timings = dict(timings)
        first = results[0]
        self.viewer = viewer_payload(first.joints, regenerated=first.regenerated)
        self.texts_markdown = handlers.texts_markdown(session, results)

    def publish(self, progress=None) -> Outputs:
        outputs = self._handlers._publish(self._session, self.results, progress or (lambda *a, **k: None))
        outputs.timings = {**self.timings, **outputs.timings}
        outputs.viewer = self.viewer
        return outputs


# --- small checks and formatting ------------------------------------------------------------
def check_seed(seed) -> int:
    try:
        value = float(seed)
    except (TypeError, ValueError):
        raise InputError(f"the seed must be a whole number, got {seed!r}") from None
    if not value.is_integer() or not 0 <= value <= MAX_SEED:
        raise InputError(f"the seed must be a whole number between 0 and {MAX_SEED}, got {seed!r}")
    return int(value)


def check_variations(variations) -> int:
    try:
        value = float(variations)
    except (TypeError, ValueError):
        raise InputError(f"variations must be a whole number, got {variations!r}") from None
    if not value.is_integer() or not 1 <= value <= MAX_VARIATIONS:
        raise InputError(f"variations must be a whole number from 1 to {MAX_VARIATIONS}, got {variations!r}")
    return int(value)


def check_range(value, name: str, low: float, high: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not low <= value <= high:
        raise InputError(f"{name} must lie in [{low:g}, {high:g}], got {value:g}")
    return value


def check_choice(value, choices: tuple[str, ...], name: str) -> str:
    if value not in choices:
        raise InputError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def parts_from_values(values, what: str) -> dict[str, str]:
    """Six box values in PART_NAMES order → {part: text} (None becomes "")."""
    values = list(values)
    if len(values) != len(PARTS):
        raise InputError(f"{what}: expected {len(PARTS)} texts, got {len(values)}")
    return {p: "" if v is None else str(v) for p, v in zip(PARTS, values)}


def changed_parts(before: dict[str, str], now: dict[str, str]) -> list[str]:
    """Parts whose text differs (whitespace-normalised) between two part dicts."""
    def norm(text):
        return " ".join(str(text or "").split())
    return [p for p in PARTS if norm(before.get(p)) != norm(now.get(p))]


def format_timings(timings: dict[str, float]) -> str:
    if not timings:
        return ""
    total = sum(timings.values())
    cells = " · ".join(f"{name.replace('_', ' ')} {seconds:.2f} s" for name, seconds in timings.items())
    return f"**Timings:** {cells} · **total {total:.2f} s**"


def _matches_text(matches) -> str:
    return " · ".join(f"{name} {score:.2f}" for name, score in matches[:5])


def _read(texts: dict) -> str:
    seconds = texts.get("read_seconds")
    return f" (its first {seconds:.1f} s)" if seconds else ""


def _understood(texts: dict) -> str:
    """How an input was read, in the reasoner's own words (the pipeline's "understanding")."""
    understanding = texts.get("understanding") or {}
    return understanding.get("note", "")


def describe_reasoning(content: dict, style: dict) -> str:
    """Markdown: how each input was understood — known content or not, the sentence's
    modifiers, who wrote the texts; for uploads the rig, frame rate, units, length read and
    nearest known style."""
    lines = []
    if content.get("motion"):
        lines.append(f"**Content** — the uploaded motion *{content['motion']}*. {_understood(content)}")
    else:
        note = _understood(content)
        matches = content.get("grounding") or []
        if not note:
            nearest = f" Nearest known content: {_matches_text(matches)}." if matches else ""
            note = f"Part texts written by the model's reasoner.{nearest}"
        lines.append(f"**Content** “{content['global']}” — {note}")
    if style.get("motion"):
        lines.append(f"**Style** — the uploaded style motion *{style['motion']}*. {_understood(style)}")
    else:
        matches = style.get("grounding") or []
        grounded = f" Grounded to: {_matches_text(matches)}." if matches else " Not close to any lexicon style."
        if style.get("source") == "lexicon":
            how = f"part texts taken from the lexicon style **{style['grounded_to']}**."
        elif style.get("source") == "phrases":
            how = _understood(style)
        else:
            how = (f"no lexicon style scored {LEXICON_ANSWER_SCORE:.2f} or more, so the model's reasoner wrote "
                   f"the part texts.")
        lines.append(f"**Style** “{style['global']}” — {how}{grounded}")
    return "\n\n".join(lines)


def _loaded(motion: dict | None) -> LoadedMotion | None:
    if motion is None:
        return None
    return LoadedMotion(np.asarray(motion["features"], dtype=np.float32),
                        np.asarray(motion["joints"], dtype=np.float32), motion["kind"], dict(motion.get("info") or {}))


def _remembered(generation) -> dict:
    """What a session keeps of a result for "Regenerate edited parts only"."""
    return {"seed": generation.seed, "parts": dict(generation.parts),
            "tokens": {p: t.copy() for p, t in generation.tokens.items()}}


def load_upload(path, what: str) -> dict:
    """An uploaded motion file → {"name", "kind", "seconds", "info", "features", "joints"}
    (checked by content; info: how it was read, see LoadedMotion.info)."""
    if not path:
        raise InputError(f"no {what} motion file: upload a BVH or .npy file, or switch the {what} to text")
    loaded = load_motion_file(path)
    return {"name": Path(path).name, "kind": loaded.kind, "seconds": round(loaded.seconds, 2),
            "info": dict(loaded.info), "features": loaded.features, "joints": loaded.joints}


def user_facing_errors(step: str):
    """Turn exceptions into one-line gr.Error messages (the traceback goes to the server log).
    Works on plain functions and on generators (handlers that show the motion before the video)."""
    @contextlib.contextmanager
    def one_line_errors():
        try:
            yield
        except gr.Error:
            raise
        except InputError as error:
            raise gr.Error(f"{step}: {error}", print_exception=False) from None
        except Exception as error:  # a bug or a broken install: say so in one line, log the rest
            log.exception("%s failed", step)
            raise gr.Error(f"{step} failed unexpectedly ({type(error).__name__}: {error}). "
                           f"The server log has the details.", print_exception=False) from None

    def decorate(fn):
        if inspect.isgeneratorfunction(fn):
            @functools.wraps(fn)
            def run_steps(*args, **kwargs):
                with one_line_errors():
                    yield from fn(*args, **kwargs)
            return run_steps

        @functools.wraps(fn)
        def run(*args, **kwargs):
            with one_line_errors():
                return fn(*args, **kwargs)
        return run
    return decorate


# The source inputs one mode of an endpoint does not read: a text content needs no content
# motion file, an uploaded one no content text (the same for the style).
SOURCE_INPUTS_A_MODE_SKIPS = ("content_text", "content_motion", "style_text", "style_motion")


def named_inputs(fn, names: list[str], optional: tuple[str, ...] = ()):
    """A flat handler `fn(*values, progress)` whose signature names its inputs: Gradio names
    the API parameters after the handler's signature, and 26 positional parameters written
    out by hand would be unreadable.

    optional: names an API caller may leave out (default None): Gradio makes a parameter
    optional when its component has an initial value or the handler's parameter defaults to
    None. A Python signature puts defaults after the parameters without one, so every name
    after the first optional one defaults to None too; for those whose component has an
    initial value (the settings, the seed, a "from" radio) the API keeps that value."""
    if inspect.isgeneratorfunction(fn):   # Gradio streams a handler's yields only if it is a generator itself
        @functools.wraps(fn)
        def handler(*values):
            yield from fn(*values)
    else:
        @functools.wraps(fn)
        def handler(*values):
            return fn(*values)
    unknown = [n for n in optional if n not in names]
    if unknown:
        raise ValueError(f"optional inputs {unknown} are not among {names}")
    first = min((names.index(n) for n in optional), default=len(names))
    params = [inspect.Parameter(n, inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                **({"default": None} if i >= first else {})) for i, n in enumerate(names)]
    params.append(inspect.Parameter("progress", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=gr.Progress()))
    handler.__signature__ = inspect.Signature(params)
    del handler.__wrapped__   # inspect.signature must see the names above, not fn's *values
    return handler


# --- the handlers -----------------------------------------------------------------------------
class AppHandlers:
    def __init__(self, pipeline, workspace: Workspace | None = None):
        from smoogpt.render.workers import start_render_workers

        self.pipeline = pipeline
        self.workspace = workspace or Workspace()
        # Videos render in their own processes, over both cores and several users at once.
        start_render_workers(warm_size=SINGLE_VIDEO_SIZE)
        self._example_viewers: dict[tuple, dict] = {}
        self._example_lock = threading.Lock()
        self._previews_stop = threading.Event()
        self._preview_thread: threading.Thread | None = None

    @property
    def has_diffusion(self) -> bool:
        return getattr(self.pipeline, "diffusion", None) is not None

    @property
    def has_style_adapter(self) -> bool:
        """Whether a style motion can steer generation (the diffusion head's style adapter)."""
        return self.has_diffusion and bool(getattr(self.pipeline.diffusion, "has_style_adapter", False))

    def _style_reference(self, session: dict) -> LoadedMotion | None:
        # The head refuses a style motion without its adapter; then the motion only acts through its texts.
        return _loaded(session.get("style_motion")) if self.has_style_adapter else None

    def _style_hint(self, session: dict) -> str | None:
        """The memory style the session's style names (lexicon entry or an upload's nearest style)."""
        style = session.get("style") or {}
        if style.get("grounded_to"):
            return self.pipeline.memory_style(style["grounded_to"])
        nearest = ((style.get("understanding") or {}).get("details") or {}).get("nearest_style")
        return self.pipeline.memory_style(nearest[0][0]) if nearest else None

    # Step 1 ---------------------------------------------------------------------------------
    def reason(self, session: dict, content_from: str, content_text: str | None, content_motion,
               style_from: str, style_text: str | None, style_motion, seed, progress=None) -> tuple[dict, dict, dict]:
        """Content and style → their six part texts each. Returns (content, style, timings);
        content/style: {"global", "parts", "source", "grounding", "grounded_to", "motion"}."""
        progress = progress or (lambda *a, **k: None)
        check_choice(content_from, CONTENT_FROM, "content from")
        check_choice(style_from, STYLE_FROM, "style from")
        seed = check_seed(seed)
        timings: dict[str, float] = {}
        # Load (and so check) every upload before any model call: a bad file changes nothing.
        content_upload = load_upload(content_motion, "content") if content_from == "motion file" else None
        style_upload = load_upload(style_motion, "style") if style_from == "motion file" else None
        progress(0.1, desc="Reasoning the content into six part texts")
        with Timer(timings, "reason_content", 3):
            if content_upload is None:
                texts = self.pipeline.reason_content(content_text or "", seed=seed)
                content = {**texts.to_json(), "motion": None}
            else:
                texts = self.pipeline.reason_motion(_loaded(content_upload), seed=seed)
                content = {**texts.to_json(), "motion": content_upload["name"]}
        progress(0.55, desc="Reasoning the style into six part texts")
        with Timer(timings, "reason_style", 3):
            if style_upload is None:
                texts = self.pipeline.reason_style(style_text or "", seed=seed)
                style = {**texts.to_json(), "motion": None}
            else:
                texts = self.pipeline.reason_motion(_loaded(style_upload), seed=seed)
                style = {**texts.to_json(), "motion": style_upload["name"]}
        session.update(content=content, style=style, content_motion=content_upload, style_motion=style_upload)
        progress(1.0, desc="Reasoned")
        return content, style, timings

    # Step 2 ---------------------------------------------------------------------------------
    def compose(self, session: dict, content_parts: dict, style_parts: dict, current: dict | None = None,
                keep: dict | None = None, seed=0, progress=None) -> tuple[dict, dict]:
        """Content + style part texts → six composed texts; parts with keep[p] keep current[p]."""
        progress = progress or (lambda *a, **k: None)
        seed = check_seed(seed)
        current, keep = current or {}, keep or {}
        kept = [p for p in PARTS if keep.get(p)]
        empty_kept = [sk.PART_LABELS[p] for p in kept if not str(current.get(p) or "").strip()]
        if empty_kept:
            raise InputError(f"the kept part texts are empty: {', '.join(empty_kept)}; write a text or untick keep")
        timings: dict[str, float] = {}
        if len(kept) == len(PARTS):
            gr.Warning("Every part is marked keep, so Compose changed nothing.")
            return {p: current[p] for p in PARTS}, timings
        check_parts(content_parts, "the content part texts (Step 1)")
        check_parts(style_parts, "the style part texts (Step 1)")
        progress(0.1, desc="Composing content and style part texts")
        with Timer(timings, "compose", 3):
            composed = self.pipeline.compose(content_parts, style_parts, seed=seed)
        result = {p: (current[p] if p in kept else composed[p]) for p in PARTS}
        session["composed_by_model"] = dict(composed)
        session["composed_from"] = {"content": dict(content_parts), "style": dict(style_parts)}
        progress(1.0, desc="Composed")
        return result, timings

    # Step 3 ---------------------------------------------------------------------------------
    def _sampling(self, temperature, variations) -> tuple[float, int]:
        temperature = check_range(temperature, "the temperature", MIN_TEMPERATURE, MAX_TEMPERATURE)
        variations = check_variations(variations)
        if variations > 1 and temperature == 0:
            gr.Warning("Temperature 0 decodes greedily, so every variation comes out the same; raise the "
                       "temperature to see different results.")
        return temperature, variations

    @property
    def generators(self) -> tuple[str, ...]:
        """The generators this pipeline can run (retrieval needs the part-motion memory, rag also a
        language model trained on the edit task)."""
        from smoogpt.pipeline import GENERATORS, RETRIEVING

        available = getattr(self.pipeline, "available_generators", None)
        if available is not None:
            return tuple(available)
        return tuple(g for g in GENERATORS if g not in RETRIEVING or getattr(self.pipeline, "retriever", None) is not None)

    @property
    def default_generator(self) -> str:
        return getattr(self.pipeline, "default_generator", "lm")

    def _generator(self, generator) -> str:
        return self.default_generator if generator in (None, "") else check_choice(generator, self.generators,
                                                                                    "generator")

    def generate(self, session: dict, parts: dict, seconds, seed, temperature=GENERATE_TEMPERATURE, variations=1,
                 style_strength=DEFAULT_STYLE_GUIDANCE, generator=None, progress=None,
                 render: bool = True, style_amount: float = 1.0) -> Outputs | Draft:
        """Six part texts → N motions (seeds seed … seed+N−1), rendered and exported
        (with render=False: a `Draft`, whose `publish()` renders and exports later)."""
        progress = progress or (lambda *a, **k: None)
        parts = check_parts(parts, "the composed part texts (Step 2)")
        seconds = check_seconds(seconds)
        seed = check_seed(seed)
        temperature, variations = self._sampling(temperature, variations)
        style_strength = check_range(style_strength, "the style strength", MIN_STYLE_STRENGTH, MAX_STYLE_STRENGTH)
        # style_amount: GenerationConfig.style_strength (0 the content alone … 1.5 exaggerated)
        config = self._config(generator, temperature, style_strength, style_amount)
        timings: dict[str, float] = {}
        results = []
        with GENERATION_SLOTS:
            for i in range(variations):
                progress(0.05 + 0.5 * i / variations, desc=f"Generating motion {i + 1} of {variations}")
                results.append(self._generate_one(session, parts, config, timings, seconds=seconds, seed=seed + i))
        session["results"] = [_remembered(g) for g in results]
        session["seconds"] = results[0].seconds
        session["sampling"] = {"temperature": temperature, "style_strength": style_strength}
        return self._finish(session, results, timings, progress, render)

    def _generate_one(self, session: dict, parts: dict, config: GenerationConfig, timings: dict, **settings):
        """One motion from `parts` with the session's style motion, style and content hints; its
        stage timings are added to `timings`."""
        generation = self.pipeline.generate(parts, style_motion=self._style_reference(session),
                                            style_hint=self._style_hint(session),
                                            content_hint=(session.get("content") or {}).get("grounded_to"),
                                            config=config, **settings)
        for name, value in generation.timings.items():
            timings[name] = round(timings.get(name, 0.0) + value, 3)
        return generation

    def _config(self, generator, temperature: float, style_strength: float, style_amount) -> GenerationConfig:
        """The generation settings of one click (style_strength: the style adapter's guidance,
        style_amount: how much of the named style, GenerationConfig.style_strength)."""
        style_amount = check_range(style_amount, "the style amount", 0.0, MAX_STYLE_AMOUNT)
        return GenerationConfig(generator=self._generator(generator), temperature=temperature,
                                style_guidance=style_strength, style_strength=style_amount)

    def regenerate(self, session: dict, parts: dict, temperature=GENERATE_TEMPERATURE, style_strength=DEFAULT_STYLE_GUIDANCE,
                   generator=None, progress=None, render: bool = True, style_amount: float = 1.0) -> Outputs | Draft:
        """Generate again only the parts whose text changed since the last generation; the
        other parts keep exactly their motion tokens (for every variation shown). With
        render=False: a `Draft`, as for `generate`."""
        progress = progress or (lambda *a, **k: None)
        if not session.get("results") and session.get("timeline") is not None:
            raise InputError("the last result was a sentence of several actions played as a timeline: regenerate "
                             "one of its segments in the Timeline panel, or press Generate for one clip")
        if not session.get("results"):
            raise InputError("there is nothing to regenerate yet: press Generate (or Do it all) first")
        parts = check_parts(parts, "the composed part texts (Step 2)")
        temperature = check_range(temperature, "the temperature", MIN_TEMPERATURE, MAX_TEMPERATURE)
        style_strength = check_range(style_strength, "the style strength", MIN_STYLE_STRENGTH, MAX_STYLE_STRENGTH)
        config = self._config(generator, temperature, style_strength, style_amount)
        changed = changed_parts(session["results"][0]["parts"], parts)
        if not changed:
            raise InputError("no part text changed since the last generation: edit a part text in Step 2 first "
                             "(or press Generate for a fresh motion)")
        timings: dict[str, float] = {}
        results = []
        with GENERATION_SLOTS:
            for i, previous in enumerate(session["results"]):
                progress(0.05 + 0.5 * i / len(session["results"]),
                         desc=f"Regenerating {', '.join(sk.PART_LABELS[p] for p in changed)}")
                results.append(self._generate_one(session, parts, config, timings, seed=previous["seed"],
                                                  keep_tokens=previous["tokens"], regenerate=changed))
        session["results"] = [_remembered(g) for g in results]
        session["sampling"] = {"temperature": temperature, "style_strength": style_strength}
        return self._finish(session, results, timings, progress, render)

    # Gallery previews ----------------------------------------------------------------------
    def example_viewer(self, content_from, content_text, content_motion, style_from, style_text, style_motion,
                       seconds, seed) -> dict:
        """A gallery example's motion for the viewer: reason → compose → generate with the page's
        default settings in a throwaway session (no video, no files), kept per example so a
        click shows it at once (`preview_examples` fills the cache when the app starts)."""
        key = (content_from, content_text, content_motion, style_from, style_text, style_motion, float(seconds),
               int(seed))
        with self._example_lock:
            cached = self._example_viewers.get(key)
        if cached is not None:
            return cached
        session = new_session()
        content, style, _ = self.reason(session, content_from, content_text, content_motion, style_from, style_text,
                                        style_motion, seed)
        composed, _ = self.compose(session, content["parts"], style["parts"], seed=seed)
        viewer = self.generate(session, composed, seconds, seed, render=False).viewer
        with self._example_lock:
            self._example_viewers[key] = viewer
        return viewer

    def preview_examples(self, rows: list[list]) -> threading.Thread:
        """Compute every gallery row's viewer motion in a background thread (one after another,
        inside the generation slots, so requests still come first at most half the time).
        `stop_previews` (and the interpreter's exit) ends it after the row in progress."""
        def run():
            from smoogpt.render.skeleton_video import lower_thread_priority

            lower_thread_priority()   # behind every request: previews only fill the cache
            for row in rows:
                if self._previews_stop.is_set():
                    return
                try:
                    self.example_viewer(*row)
                except Exception as error:  # a broken example must not stop the app; its click says why
                    log.warning("gallery example %s could not be previewed: %s", row[:6], error)
        self._previews_stop.clear()
        thread = threading.Thread(target=run, name="smoogpt-example-previews", daemon=True)
        self._preview_thread = thread
        _PREVIEWING.add(self)
        thread.start()
        return thread

    def stop_previews(self, timeout: float = 60.0) -> None:
        """Stop the gallery previews after the row in progress and wait for them. A daemon
        thread still inside torch when the interpreter finalises aborts the process
        ("terminate called without an active exception", pytorch#38228), so exit waits too."""
        self._previews_stop.set()
        thread = self._preview_thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)

    # Rendering and files ---------------------------------------------------------------------
    def _finish(self, session: dict, results: list, timings: dict, progress, render: bool) -> Outputs | Draft:
        session["result_count"] = session.get("result_count", 0) + 1
        draft = Draft(self, session, results, timings)
        return draft.publish(progress) if render else draft

    def _publish(self, session: dict, results: list, progress) -> Outputs:
        from smoogpt.motion.bvh import write_bvh
        from smoogpt.render import render_side_by_side, render_video

        timings: dict[str, float] = {}
        folder = self.workspace.new_request_dir()
        frames = len(results[0].joints)
        progress(0.6, desc="Rendering the skeleton video")
        with Timer(timings, "render_video", 3):
            video = folder / "smoogpt_result.mp4"
            if len(results) > 1:
                render_side_by_side([g.joints for g in results], [f"seed {g.seed}" for g in results], video,
                                    size=PANEL_SIZE)
            else:
                references = [(f"content: {m['name']}", m) for m in [session.get("content_motion")] if m]
                references += [(f"style: {m['name']}", m) for m in [session.get("style_motion")] if m]
                if references:   # the uploaded motions beside the result, cut to its length
                    motions = [np.asarray(m["joints"])[:frames] for _, m in references] + [results[0].joints]
                    render_side_by_side(motions, [label for label, _ in references] + ["result"], video,
                                        size=PANEL_SIZE)
                else:
                    render_video(results[0].joints, video, size=SINGLE_VIDEO_SIZE)
        # The filmstrip is drawn by a render process (smoogpt.render.filmstrip) after the video's
        # segments, so it does not delay them, while this thread writes the downloads.
        progress(0.85, desc="Drawing the filmstrip, writing BVH, .npy and JSON downloads")
        filmstrip_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="smoogpt-filmstrip")
        filmstrip_job = filmstrip_pool.submit(self._filmstrip, results[0].joints, folder, timings)
        filmstrip_pool.shutdown(wait=False)
        with Timer(timings, "export", 3):
            files = [str(video)]
            for g in results:
                stem = "smoogpt_result" if len(results) == 1 else f"smoogpt_result_seed{g.seed}"
                write_bvh(folder / f"{stem}.bvh", g.joints)
                np.save(folder / f"{stem}_features{sk.FEATURE_DIM}.npy", g.features)
                np.save(folder / f"{stem}_joints.npy", g.joints)
                files += [str(folder / f"{stem}.bvh"), str(folder / f"{stem}_features{sk.FEATURE_DIM}.npy"),
                          str(folder / f"{stem}_joints.npy")]
            texts = self.texts_json(session, results)
            texts_path = folder / "smoogpt_texts.json"
            texts_path.write_text(json.dumps(texts, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
            files.append(str(texts_path))
        filmstrip = filmstrip_job.result()
        progress(1.0, desc="Done")
        return Outputs(str(video), str(filmstrip), files, self.texts_markdown(session, results), texts, timings)

    @staticmethod
    def _filmstrip(joints: np.ndarray, folder: Path, timings: dict) -> Path:
        from smoogpt.render import filmstrip_png

        with Timer(timings, "filmstrip", 3):
            return filmstrip_png(joints, folder / "smoogpt_filmstrip.png", n=FILMSTRIP_FRAMES)

    def texts_json(self, session: dict, results: list) -> dict:
        """Every text that produced the result, with seeds and tokens (for reproducing it)."""
        by_model = session.get("composed_by_model") or {}
        return {
            "content": session.get("content"),
            "style": session.get("style"),
            "composed_from": session.get("composed_from"),
            "composed_by_model": by_model or None,
            "used": dict(results[0].parts),
            "edited_by_user": changed_parts(by_model, results[0].parts) if by_model else [],
            "seconds": results[0].seconds,
            "sampling": session.get("sampling"),
            "diffusion_applied": bool(results[0].used_diffusion),
            "style_adapter_applied": bool(results[0].used_diffusion and self.has_style_adapter
                                          and session.get("style_motion")),
            "pace_control": results[0].pace,
            "tempo": results[0].tempo,
            "path": results[0].path,
            "made_from_parts": results[0].composed,
            "generator": results[0].generator,
            "retrieval": results[0].retrieval,
            "constraints": results[0].constraints,
            "results": [{"seed": g.seed, "regenerated": list(g.regenerated),
                         "tokens": {p: [int(x) for x in g.tokens[p]] for p in PARTS}} for g in results],
        }

    def texts_markdown(self, session: dict, results: list) -> str:
        """The six texts actually used, shown under the video, with what happened to each."""
        first = results[0]
        by_model = session.get("composed_by_model") or {}
        partial = len(first.regenerated) < len(PARTS)
        edited = changed_parts(by_model, first.parts) if by_model else []
        rows = []
        for p in PARTS:
            notes = []
            if p in edited:
                notes.append("edited by you")
            if partial:
                notes.append("regenerated" if p in first.regenerated else "motion kept")
            note = f" — *{', '.join(notes)}*" if notes else ""
            rows.append(f"- **{sk.PART_LABELS[p]}**: {first.parts[p]}{note}")
        seeds = ", ".join(str(g.seed) for g in results)
        strength = (session.get("sampling") or {}).get("style_strength")
        if not first.used_diffusion and first.generator == "retrieval":
            adapter = "real part motion, no diffusion head (it does not help retrieved motion: docs/generation.md)"
        elif not first.used_diffusion:
            adapter = ("no diffusion head (assets/diffusion is not shipped)" if not self.has_diffusion
                       else "no diffusion head (turned off)")
        elif self.has_style_adapter and session.get("style_motion"):
            adapter = f"diffusion head with the style adapter at strength {strength:g}"
        else:
            adapter = "diffusion head applied (no style motion steering it)"
        what = ("regenerated " + ", ".join(sk.PART_LABELS[p] for p in first.regenerated)) if partial else "generated"
        plural = "s" if len(results) > 1 else ""
        head = (f"**Result {session.get('result_count', 1)}** ({what}) — texts used, {first.seconds:.1f} s, "
                f"seed{plural} {seeds}, {adapter}.")
        if first.generator in ("retrieval", "rag") and first.retrieval:
            sources = first.retrieval["sources"]
            takes = sorted({src["take"] for src in sources.values()})
            replaced = [sk.PART_LABELS[q] for q, src in sources.items() if src["why"].startswith("replaced")]
            from_upload = [sk.PART_LABELS[q] for q, src in sources.items() if src["take"] == UPLOAD_TAKE]
            memory_takes = [t for t in takes if t != UPLOAD_TAKE]
            lead = (" Motion retrieved from the memory of real takes" if first.generator == "retrieval"
                    else " The language model edited the part motion retrieved from the memory of real takes")
            head += ((f"{lead}: {', '.join(memory_takes)}" if memory_takes else "")
                     + (f" (replaced to match their texts: {', '.join(replaced)})" if replaced else "")
                     + (f"{';' if memory_takes else ''} taken from your uploaded style motion: {', '.join(from_upload)}"
                        if from_upload else "") + ".")
        enforced = [c for c in (first.constraints or {}).get("claims", []) if c.get("enforced")]
        if enforced:
            cells = "; ".join(f"{sk.PART_LABELS[c['part']]} “{c['clause']}” " + (
                f"{value_label(c['quantity'])} {c['value_before']:g} → {c['value_after']:g}" if "value_before" in c
                else f"{100 * c['before']:.0f}% → {100 * c['after']:.0f}% of frames") for c in enforced)
            rows.append(f"\n*Text constraints enforced* (claims the motion did not meet): {cells}.")
        if first.tempo:
            asked = ", ".join(sk.PART_LABELS[p] for p in first.tempo["parts"])
            rows.append(f"\n*Action tempo* ({asked}: “moves {first.tempo['word']}”): the action is played "
                        f"{first.tempo['rate']:g}× as fast, from {first.tempo['source_seconds']:.1f} s "
                        f"of generated motion.")
        pace = first.pace or {}
        if pace.get("stride_factor", 1.0) != 1.0 or pace.get("tempo", 1.0) != 1.0:
            rows.append(f"\n*Pace control* (the texts' pace and step length; the language model ignores those "
                        f"words): {pace['reason']}, now {pace['speed_after']:.2f} m/s with "
                        f"{pace['step_after']:.2f} m steps.")
        return head + "\n\n" + "\n".join(rows)
