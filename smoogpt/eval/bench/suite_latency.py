"""Per-stage latency of `bench all`: uncached calls of the full chain, global-text and
retrieval on a few prompts, and its markdown table."""

from __future__ import annotations

import functools
import logging
import time

import numpy as np

from smoogpt.errors import InputError
from smoogpt.eval.methods import global_sentence
from smoogpt.eval.protocols import Prompt, reference_motion

log = logging.getLogger(__name__)


LATENCY_STAGES = ("reason", "compose", "generate_tokens", "latents", "diffusion", "decode", "joints",
                  "retrieve", "total")


def latency_markdown(latency: dict) -> str:
    """Median seconds per stage and call kind, as a markdown table."""
    found_stages = {s for v in latency["stages"].values() for s in v}
    stages = [s for s in LATENCY_STAGES if s in found_stages] + sorted(found_stages - set(LATENCY_STAGES))
    header = ["call", "clips timed", "failed", *stages]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for kind, count in latency["clips"].items():
        found = latency["stages"].get(kind, {})
        cells = [kind, str(count), str(latency.get("failed", {}).get(kind, 0)),
                 *(f"{found[s]['median']:.3f}" if s in found else "–" for s in stages)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def measure_latency(pipeline, baseline, prompts: dict[str, list[Prompt]], takes_by_id: dict,
                    count: int, reference_seconds: float = 6.0) -> dict:
    """Per-stage seconds of uncached calls: `count` text-seen prompts through the full chain
    with a style text, `count` motion-seen prompts with a reference motion, and the same
    text prompts through global-text and retrieval. A call that fails (InputError) is
    counted under "failed", not timed. → {"stages": {call: {stage: {"mean", "median"}}},
    "clips": {call: n timed}, "failed": {call: n}, "clip_seconds": mean motion length}."""
    out: dict = {"clips": {}, "failed": {}, "stages": {}}
    kinds = {"text style": prompts["text-seen"][:count], "motion style": prompts["motion-seen"][:count]}
    calls = {}
    for kind, chosen in kinds.items():
        calls[kind] = [(p, functools.partial(
            pipeline.stylize, content=p.content_text, seconds=p.seconds, seed=p.seed,
            **({"style": p.style_text} if p.guidance == "text"
               else {"style_motion": reference_motion(p, takes_by_id, reference_seconds)})))
            for p in chosen]
    calls["global-text"] = [(p, functools.partial(
        pipeline.generate, None, seconds=p.seconds, seed=p.seed, use_diffusion=False,
        global_text=global_sentence(p.content_text, p.style_text))) for p in kinds["text style"]]
    calls["retrieval"] = [(p, functools.partial(
        baseline, pipeline, p.content_text, p.style_text, None, p.seconds, p.seed)) for p in kinds["text style"]]
    lengths = []
    for kind, chosen in calls.items():
        stages: dict[str, list[float]] = {}
        failed = 0
        for prompt, call in chosen:
            start = time.perf_counter()
            try:
                result = call()
            except InputError as error:
                log.warning("latency: %s on %s/%s failed: %s", kind, prompt.content, prompt.style, error)
                failed += 1
                continue
            total = time.perf_counter() - start
            timings = dict(getattr(result, "timings", {}) or {})
            if kind in ("global-text", "retrieval"):
                timings = {**timings, "total": round(total, 4)}
            lengths.append(prompt.seconds)
            for stage, seconds in timings.items():
                stages.setdefault(stage, []).append(float(seconds))
        out["clips"][kind] = len(chosen) - failed
        out["failed"][kind] = failed
        if stages:
            out["stages"][kind] = {s: {"mean": round(float(np.mean(v)), 4), "median": round(float(np.median(v)), 4)}
                                   for s, v in stages.items()}
    out["clip_seconds"] = round(float(np.mean(lengths)), 2) if lengths else None
    return out
