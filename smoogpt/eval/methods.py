"""The methods a benchmark or a user study compares, behind one call.

    result = run_method("smoogpt", pipeline, content="a person walks forward", style="old",
                        seconds=4.0, seed=0)
    result.features  # (T, 263);  result.joints  # (T, 22, 3);  result.parts  # texts used

Names (kept stable: the results tables and study files use them):
- `smoogpt`: the full chain (reason → compose → generate with the default generator —
  retrieval from the part-motion memory when it is shipped — → diffusion head, pace
  control, text constraints).
- `smoogpt-lm`: the same chain with the language model as the generator.
- `smoogpt-no-style-prior`: the default chain without retrieval's label priors (ties
  between equally matching windows are broken by the seed alone, not by the named style nor
  by the content the sentence was grounded to): what the body-part text space does by itself.
- `smoogpt-content-prior`: the default chain with retrieval's content prior on (the grounded
  content's windows preferred after the style; off by default, as it measured no gain).
- `smoogpt-no-upload-windows`: the default chain with a style motion, its own windows kept
  out of retrieval's candidates (only the memory's train takes answer): what copying the
  upload's parts adds.
- `smoogpt-no-diffusion`: the same without the diffusion head ("w/o DF").
- `smoogpt-no-constraints`: the default chain without the text constraints and pace control
  (`GenerationConfig(constraints=False, pace_control=False)`): the motion as retrieved. The
  constraints must not lose a style this row keeps (issue 35: smoogpt ≥ it on SRA-L).
- `smoogpt-no-compose`: content and style part texts concatenated per part instead of
  composed by the model ("w/o composition").
- `global-text`: content and style merged into one sentence by a fixed template and the
  generator asked for all six streams from that sentence alone, every part text masked
  ("ChatGPT + text-to-motion" / "w/o BP" of the paper). It shares the network with smoogpt:
  instruction tuning masks all part texts in a share of the generate examples, so the same
  weights learned the whole-body task; a separately trained baseline was not affordable.
- `retrieval`: the nearest-neighbour baseline of smoogpt.eval.baselines.
`METHODS` is the whole list: a new method is added there, not registered from elsewhere.
"""

from __future__ import annotations

from typing import Callable

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.eval.baselines import retrieval_method
from smoogpt.eval.method_result import MethodResult, global_sentence
from smoogpt.pipeline import GenerationConfig



MethodFn = Callable[..., MethodResult]   # fn(pipeline, content, style, style_motion, seconds, seed)


def method_names() -> list[str]:
    return sorted(METHODS)


def run_method(name: str, pipeline, content: str, style: str | None = None, style_motion=None,
               seconds: float = 6.0, seed: int = 0) -> MethodResult:
    """Run method `name` on a content text and a style text or style motion (exactly one)."""
    if name not in METHODS:
        raise InputError(f"unknown method {name!r}; methods are {method_names()}")
    if (style is None) == (style_motion is None):
        raise InputError("give the style as text or as a motion (exactly one)")
    return METHODS[name](pipeline, content, style, style_motion, seconds, seed)


def _stylize(config: GenerationConfig):
    def run(pipeline, content, style, style_motion, seconds, seed) -> MethodResult:
        result = pipeline.stylize(content=content, style=style, style_motion=style_motion,
                                  seconds=seconds, seed=seed, config=config)
        g = result.generation
        return MethodResult("", g.features, g.joints, dict(result.composed), None, dict(result.timings))
    return run


def _no_compose(pipeline, content, style, style_motion, seconds, seed) -> MethodResult:
    content_texts = pipeline.reason_content(content, seed=seed)
    style_texts = (pipeline.reason_style(style, seed=seed) if style is not None
                   else pipeline.reason(motion=style_motion, seed=seed))
    parts = {p: f"{content_texts.parts[p]}; {style_texts.parts[p]}" for p in sk.PART_NAMES}
    g = pipeline.generate(parts, seconds=seconds, seed=seed, style_motion=style_motion)
    return MethodResult("", g.features, g.joints, parts, None, dict(g.timings))


def _global_text(pipeline, content, style, style_motion, seconds, seed) -> MethodResult:
    if style is None:
        raise InputError("the global-text method needs a style text (it cannot read a style motion)")
    sentence = global_sentence(content, style)
    g = pipeline.generate(None, seconds=seconds, seed=seed, global_text=sentence,
                          config=GenerationConfig(use_diffusion=False))
    return MethodResult("", g.features, g.joints, None, sentence, dict(g.timings))


def _named(name: str, fn: MethodFn) -> MethodFn:
    def run(*args) -> MethodResult:
        result = fn(*args)
        result.method = name
        return result
    return run


METHODS: dict[str, MethodFn] = {name: _named(name, fn) for name, fn in {
    "smoogpt": _stylize(GenerationConfig()), "smoogpt-no-diffusion": _stylize(GenerationConfig(use_diffusion=False)),
    "smoogpt-lm": _stylize(GenerationConfig(generator="lm")),
    "smoogpt-no-style-prior": _stylize(GenerationConfig(style_prior=False, content_prior=False)),
    "smoogpt-content-prior": _stylize(GenerationConfig(content_prior=True)),
    "smoogpt-no-upload-windows": _stylize(GenerationConfig(upload_candidates=False)),
    "smoogpt-no-constraints": _stylize(GenerationConfig(constraints=False, pace_control=False)),
    "smoogpt-no-compose": _no_compose, "global-text": _global_text,
    "retrieval": retrieval_method}.items()}

__all__ = ["METHODS", "MethodResult", "method_names", "run_method", "global_sentence"]
