"""`python -m smoogpt reason | compose | generate`: the three steps of the pipeline.

    reason --text "a person waves with the right hand"          → JSON {"global", "parts"}
    reason --text "old" --style                                 (style: lexicon first)
    reason --motion take.bvh [--reasoner describer|model]       (a BVH or .npy motion)
    compose --content-json content.json --style-json style.json → JSON of six part texts
    generate --content "a person walks forward" --style old --out out/ [--seconds 6] [--seed 0]
    generate --content-motion walk.bvh --style-motion zombie.bvh --out out/ --no-video
    generate --parts-json composed.json --out out/              (skip reasoning and composition)
    generate --content "a person walks forward" --then "a person waves" --out out/   (a timeline)
    generate --timeline walk_then_wave.json --style old --out out/                   (smoogpt/timeline.py)

`generate` writes out/motion.npy (T, 263), joints.npy (T, 22, 3), motion.bvh, parts.json
(content, style and composed parts), timings.json and video.mp4 (unless --no-video), all
or nothing (smoogpt.outputs). Inputs are checked before the models load; a bad input exits
with status 2 and one line on stderr.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.pipeline import (COMPOSERS, DEFAULT_COMPOSER, DEFAULT_MOTION_REASONER, DEFAULT_STYLE_GUIDANCE,
                              GENERATE_TEMPERATURE, GENERATE_TOP_K, GENERATORS, MOTION_REASONERS, GenerationConfig)


def register(commands, train, bench) -> None:
    reason = commands.add_parser("reason", help="content or style (text or motion) → six body-part texts (JSON)")
    source = reason.add_mutually_exclusive_group(required=True)
    source.add_argument("--text", help="a sentence describing the motion, or a style")
    source.add_argument("--motion", type=Path, help="a BVH or .npy motion file")
    reason.add_argument("--style", action="store_true",
                        help="the text is a style: answered from the style lexicon when it grounds to an entry")
    reason.add_argument("--reasoner", choices=MOTION_REASONERS, default=DEFAULT_MOTION_REASONER,
                        help=f"who reads --motion (default {DEFAULT_MOTION_REASONER}): the kinematic describer, "
                             "which measures the motion, or the model's motion reasoner")
    reason.add_argument("--model-reasoner", action="store_true",
                        help="content text: skip the grounded reasoning and ask the model's reasoner")
    _common(reason)
    reason.set_defaults(func=_reason)

    compose = commands.add_parser("compose", help="content + style part texts → one composed set (JSON)")
    compose.add_argument("--content-json", type=Path, required=True,
                         help='JSON with the six content part texts ({"parts": {...}} or {part: text})')
    compose.add_argument("--style-json", type=Path, required=True, help="JSON with the six style part texts")
    _composer(compose)
    _common(compose)
    compose.set_defaults(func=_compose)

    generate = commands.add_parser("generate", help="content + style → stylized motion files (+ video)")
    content = generate.add_mutually_exclusive_group()
    content.add_argument("--content", help="content text, e.g. 'a person walks forward'")
    content.add_argument("--content-motion", type=Path, help="content as a BVH or .npy motion file")
    style = generate.add_mutually_exclusive_group()
    style.add_argument("--style", help="style text, e.g. 'old' or 'like a zombie'")
    style.add_argument("--style-motion", type=Path, help="style as a BVH or .npy motion file")
    generate.add_argument("--parts-json", type=Path,
                          help="six part texts to generate from directly (reasoning and composition are skipped)")
    generate.add_argument("--timeline", type=Path,
                          help="a timeline file (JSON segments, smoogpt/timeline.py): one motion of up to 60 s")
    generate.add_argument("--then", action="append", metavar="CONTENT",
                          help="a content that follows --content (repeat for more), each --seconds long")
    generate.add_argument("--seconds", type=float, default=6.0, help="clip length, 1-12 s (default 6)")
    generate.add_argument("--out", type=Path, required=True, help="output folder")
    generate.add_argument("--no-video", dest="video", action="store_false", help="do not render video.mp4")
    generate.add_argument("--no-diffusion", dest="diffusion", action="store_false",
                          help="decode the language model's tokens without the diffusion head")
    generate.add_argument("--no-constraints", dest="constraints", action="store_false",
                          help="do not enforce the texts' posture and arm claims (smoogpt/refine/constraints.py)")
    generate.add_argument("--no-pace-control", dest="pace_control", action="store_false",
                          help="keep the decoded walk's stride as generated, even where the texts ask for "
                               "another pace or step length (see docs/lm.md)")
    generate.add_argument("--temperature", type=float, default=GENERATE_TEMPERATURE,
                          help=f"motion-token sampling temperature (default {GENERATE_TEMPERATURE}; 0 = greedy)")
    generate.add_argument("--top-k", type=int, default=GENERATE_TOP_K,
                          help=f"with sampling: keep the k most likely codes (default {GENERATE_TOP_K})")
    generate.add_argument("--style-strength", type=float, default=1.0,
                          help="how much of the style: 0 the content alone, 1 as described (default), up to 1.5 "
                               "exaggerated (scales the style's retrieval weight and its constraint targets)")
    generate.add_argument("--style-guidance", type=float, default=DEFAULT_STYLE_GUIDANCE,
                          help="style adapter guidance weight for --style-motion (default 0: the shipped "
                               "adapter does not help yet, see docs/diffusion.md)")
    generate.add_argument("--generator", choices=GENERATORS, default=None,
                          help="who makes the motion tokens: retrieval from the part-motion memory of real takes "
                               "(default when assets/memory exists) or the language model (lm)")
    _composer(generate)
    _common(generate)
    generate.set_defaults(func=_generate)


def _composer(parser) -> None:
    parser.add_argument("--composer", choices=COMPOSERS, default=DEFAULT_COMPOSER,
                        help=f"who composes (default {DEFAULT_COMPOSER}): the clause rules "
                             "(smoogpt/text/composition.py, deterministic) or the language model (the paper's "
                             "method; weaker on held-out styles, see docs/lm.md)")


def _common(parser) -> None:
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--assets", type=Path, help="checkpoint folder (default: the shipped assets/)")


def _load_pipeline(args):
    from smoogpt.pipeline import SMooGPT

    try:
        return SMooGPT.from_pretrained(args.assets)
    except FileNotFoundError as error:
        raise InputError(str(error)) from None


def _check_motion_file(path: Path | None) -> None:
    """Read a motion file once before the models load, so a bad file fails fast."""
    if path is not None:
        from smoogpt.pipeline import SMooGPT

        SMooGPT.load_motion(path)


def _part_texts_file(path: Path, what: str) -> dict[str, str]:
    """{"parts": {...}} or {part: text} from a JSON file, checked."""
    from smoogpt.pipeline import check_parts

    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(f"{what} file {path} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"{what} file {path} is not readable JSON: {error}") from None
    if isinstance(data, dict) and isinstance(data.get("parts"), dict):
        data = data["parts"]
    elif isinstance(data, dict) and isinstance(data.get("composed"), dict):
        data = data["composed"]
    return check_parts(data, f"{what} ({path})")


def _print_json(payload) -> None:
    json.dump(payload, sys.stdout, indent=2, ensure_ascii=False)
    sys.stdout.write("\n")


def _reason(args) -> int:
    from smoogpt.pipeline import check_text

    if args.text is not None:
        check_text(args.text, "the text")
    else:
        _check_motion_file(args.motion)
    pipeline = _load_pipeline(args)
    if args.motion is not None:
        texts = pipeline.reason_motion(args.motion, seed=args.seed, reasoner=args.reasoner)
    elif args.style:
        texts = pipeline.reason_style(args.text, seed=args.seed)
    else:
        texts = pipeline.reason_content(args.text, seed=args.seed, grounded=not args.model_reasoner)
    _print_json(texts.to_json())
    return 0


def _compose(args) -> int:
    content = _part_texts_file(args.content_json, "the content part texts")
    style = _part_texts_file(args.style_json, "the style part texts")
    pipeline = _load_pipeline(args)
    _print_json({"global": None, "parts": pipeline.compose(content, style, seed=args.seed,
                                                            composer=args.composer)})
    return 0


def _generation_config(args) -> GenerationConfig:
    return GenerationConfig(generator=args.generator, use_diffusion=args.diffusion, temperature=args.temperature,
                            top_k=args.top_k, style_guidance=args.style_guidance, pace_control=args.pace_control,
                            constraints=args.constraints, composer=args.composer, style_strength=args.style_strength)


def _generate(args) -> int:
    from smoogpt.outputs import write_generation_files
    from smoogpt.pipeline import check_seconds, check_text

    if args.timeline is not None or args.then:
        from smoogpt.cli.timeline_commands import generate_timeline_files

        return generate_timeline_files(args, _load_pipeline, _generation_config(args))
    check_seconds(args.seconds)
    parts = None
    if args.parts_json is not None:
        parts = _part_texts_file(args.parts_json, "the part texts")
    else:
        if args.content is None and args.content_motion is None:
            raise InputError("give the content (--content TEXT or --content-motion FILE) or --parts-json")
        if args.style is None and args.style_motion is None:
            raise InputError("give the style (--style TEXT or --style-motion FILE) or --parts-json")
    if args.content is not None:
        check_text(args.content, "the content text")
    if args.style is not None:
        check_text(args.style, "the style text")
    _check_motion_file(args.content_motion)
    _check_motion_file(args.style_motion)
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out} exists and is not a folder")

    start = time.perf_counter()
    pipeline = _load_pipeline(args)
    load_seconds = time.perf_counter() - start
    config = _generation_config(args)
    if parts is not None:
        generation = pipeline.generate(parts, seconds=args.seconds, seed=args.seed, style_motion=args.style_motion,
                                       config=config)
        texts = {"content": None, "style": None, "composed": dict(parts),
                 "seconds": generation.seconds, "seed": generation.seed}
        timings = dict(generation.timings)
    else:
        result = pipeline.stylize(content=args.content, style=args.style, content_motion=args.content_motion,
                                  style_motion=args.style_motion, seconds=args.seconds, seed=args.seed,
                                  config=config)
        generation, texts, timings = result.generation, result.texts_json(), dict(result.timings)
    texts["used_diffusion"] = generation.used_diffusion
    texts["pace_control"] = generation.pace
    texts["tempo"] = generation.tempo
    texts["generator"] = generation.generator
    texts["retrieval"] = generation.retrieval
    texts["constraints"] = generation.constraints
    texts["path"] = generation.path
    texts["made_from_parts"] = generation.composed
    timings["load_models"] = round(load_seconds, 4)
    title = args.content or (args.content_motion.name if args.content_motion else "part texts")
    written = write_generation_files(args.out, generation.features, generation.joints, texts, timings,
                                     video=args.video, title=title)
    frames = len(generation.features)
    print(f"wrote {', '.join(p.name for p in written.values())} to {args.out} "
          f"({frames} frames, {frames / sk.FPS:.1f} s; generation {timings.get('total', sum(generation.timings.values())):.2f} s)")
    return 0
