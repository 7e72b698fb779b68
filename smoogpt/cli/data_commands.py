"""`python -m smoogpt data build|build-open|stats|doc|templates|calibrate|lexicon`: build the Bandai
dataset cache (and the open sources' caches), summarise it, and write the assets made from it (content templates, the describer's
calibration, the seen styles' lexicon entries; texts and numbers only)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from smoogpt import data


PREVIEWS_SECTION = """## Previews (checked by eye)

![four takes after conversion](previews/bandai_takes.png)

Converted takes (joints recovered from the 263-d features), side view and a perspective
view from the front: left limbs orange, right limbs blue, spine and head grey. Checked:
the performer faces +Z and walks forward (to the right in the side view); left is the
performer's left (in the raise-right-hand take the blue, right arm goes up; in the
perspective view the figure faces the camera, so its right arm is on the image's left);
the feet stay on the floor line; the dataset-1 *old* walk leans forward with the head
pushed ahead and takes short steps, the dataset-2 *elderly* walk is slower and more
upright than it. Regenerate with `stick_figure_strip` from `smoogpt.render`.
"""


def register(commands, train, bench) -> None:
    data_parser = commands.add_parser("data", help="build and inspect the motion dataset")
    sub = data_parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    build = sub.add_parser("build", help="unpack the Bandai archives and convert every take to 263-d features")
    build.add_argument("--source", type=Path, default=None,
                       help="folder with dataset-1.tar.xz, dataset-2.tar.xz and cfg/ (default ../shared/data/bandai-namco)")
    build.add_argument("--cache", type=Path, default=None, help="cache folder (default .cache/smoogpt-data)")
    build.add_argument("--workers", type=int, default=2, help="conversion processes")
    build.set_defaults(func=_build)

    build_open = sub.add_parser("build-open", help="unpack and convert the open motion sources (CMU conversions, "
                                                   "DeepMimic, HDM05) into .cache/smoogpt-open/<source>/")
    build_open.add_argument("--sources", nargs="+", default=None, choices=list(data.OPEN_SOURCES),
                            help="sources to build (default all)")
    build_open.add_argument("--no-hdm05", action="store_true", help="leave out HDM05 (CC BY-SA 3.0, ShareAlike)")
    build_open.add_argument("--cache", type=Path, default=None, help="cache folder (default .cache/smoogpt-open)")
    build_open.set_defaults(func=_build_open)

    stats = sub.add_parser("stats", help="print dataset statistics")
    stats.add_argument("--cache", type=Path, default=None)
    stats.add_argument("--json", action="store_true", help="print one JSON object")
    stats.set_defaults(func=_stats)

    doc = sub.add_parser("doc", help="write the dataset tables as markdown (docs/data.md)")
    doc.add_argument("--cache", type=Path, default=None)
    doc.add_argument("--out", type=Path, default=Path("docs/data.md"))
    doc.set_defaults(func=_doc)

    templates = sub.add_parser("templates", help="content templates for grounded reasoning: the describer's texts of "
                                                 "one representative normal train take per content (texts only)")
    templates.add_argument("--cache", type=Path, default=None)
    templates.add_argument("--out", type=Path, default=None,
                           help="output JSON (default assets/lexicon/content_templates.json)")
    templates.set_defaults(func=_templates)

    calibrate = sub.add_parser("calibrate", help="grade boundaries of the describer's quality words: quantiles of "
                                                 "each statistic over the train split, per motion family")
    calibrate.add_argument("--cache", type=Path, default=None)
    calibrate.add_argument("--out", type=Path, default=None,
                           help="output JSON (default assets/lexicon/describer_calibration.json)")
    calibrate.set_defaults(func=_calibrate)

    lexicon = sub.add_parser("lexicon", help="rewrite the seen styles' lexicon entries from the describer's texts "
                                             "of their train walks (held-out styles keep their hand-written texts)")
    lexicon.add_argument("--cache", type=Path, default=None)
    lexicon.add_argument("--lexicon", type=Path, default=None, help="styles.json to update (default the shipped one)")
    lexicon.set_defaults(func=_lexicon)


def _build(args) -> int:
    manifest = data.build_dataset(args.source, args.cache, workers=args.workers)
    print(f"{len(manifest['takes'])} takes built, {len(manifest['failed'])} skipped, "
          f"{manifest['build_seconds']} s, cache {args.cache or data.default_cache_dir()}")
    return 0


def _build_open(args) -> int:
    manifests = data.build_open_sources(args.sources, include_hdm05=not args.no_hdm05, cache_dir=args.cache)
    for source, manifest in manifests.items():
        clips = manifest["clips"]
        splits = {s: sum(1 for c in clips if c["split"] == s) for s in data.OPEN_SPLITS}
        print(f"{source}: {len(clips)} clips, {sum(c['seconds'] for c in clips):.0f} s, "
              f"{' / '.join(f'{k} {v}' for k, v in splits.items())}, {len(manifest['failed'])} failed, "
              f"licence {manifest['licence']}")
    return 0


def _templates(args) -> int:
    import json

    from smoogpt.text.reasoning import DEFAULT_TEMPLATES, build_content_templates

    document = build_content_templates(data.load_takes("train", cache_dir=args.cache))
    out = args.out or DEFAULT_TEMPLATES
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(document, indent=1, ensure_ascii=False) + "\n")
    print(f"{len(document['contents'])} content templates written to {out}")
    return 0


def _calibrate(args) -> int:
    from smoogpt.text.calibration import CALIBRATION_FILE, calibrate

    calibration = calibrate(data.load_takes("train", cache_dir=args.cache), progress=True)
    out = calibration.save(args.out or CALIBRATION_FILE)
    print(f"describer calibration from {sum(calibration.takes.values())} train takes "
          f"({', '.join(f'{k} {v}' for k, v in calibration.takes.items())}) written to {out}")
    return 0


def _lexicon(args) -> int:
    from smoogpt.text.lexicon import DEFAULT_STYLE_LEXICON
    from smoogpt.text.lexicon_calibration import calibrate_lexicon_file

    path = args.lexicon or DEFAULT_STYLE_LEXICON
    changed = calibrate_lexicon_file(path, data.load_takes("train", cache_dir=args.cache))
    for name, support in changed.items():
        print(f"{name}: {support['takes']} train walks, clauses held by {support['support']:.0%} of them or more, "
              f"clause agreement {support['agreement']:.2f}")
    print(f"{len(changed)} seen styles rewritten in {path}")
    return 0


def _stats(args) -> int:
    stats = data.dataset_stats(args.cache)
    if args.json:
        print(json.dumps(stats))
    else:
        for key, value in stats.items():
            print(f"{key}: {value}")
    return 0


def _cache_size_mb(cache: Path) -> float:
    out = subprocess.run(["du", "-sk", str(cache)], capture_output=True, text=True, check=False).stdout
    return round(int(out.split()[0]) / 1024, 1) if out else float("nan")


def _doc(args) -> int:
    cache = Path(args.cache or data.default_cache_dir())
    stats = data.dataset_stats(cache)
    infos = data.take_infos(cache_dir=cache)
    lines = ["# The motion dataset", "",
             "Built by `python -m smoogpt data build` from the Bandai Namco Research Motion Dataset 1 and 2 "
             "(Bandai Namco Research Inc., CC BY-NC 4.0). Nothing of it is in this repository; the build "
             "writes a git-ignored cache.", "",
             f"- clips: {stats['clips']}, frames at {stats['fps']} fps: {stats['frames']} ({stats['hours']} h)",
             f"- skipped takes: {stats['failed']}",
             f"- build time on this machine (2 cores, from scratch): {stats['build_seconds']} s; "
             f"cache size {_cache_size_mb(cache)} MB (unpacked BVH + converted arrays)",
             f"- held-out styles (only in `heldout_test`): {', '.join(stats['heldout_styles'])}",
             "", "## Clips per split", "", "| split | clips | dataset 1 | dataset 2 |", "|---|---|---|---|"]
    for split in data.SPLITS:
        ones = sum(1 for i in infos if i.split == split and i.dataset == 1)
        twos = sum(1 for i in infos if i.split == split and i.dataset == 2)
        lines.append(f"| {split} | {ones + twos} | {ones} | {twos} |")
    for dataset in (1, 2):
        subset = [i for i in infos if i.dataset == dataset]
        styles = sorted({i.style for i in subset})
        contents = sorted({i.content for i in subset})
        lines += ["", f"## Dataset {dataset}: clips per content × style (train/val/test/heldout)", "",
                  "| content | " + " | ".join(styles) + " |", "|---" * (len(styles) + 1) + "|"]
        for content in contents:
            cells = []
            for style in styles:
                group = [i for i in subset if i.content == content and i.style == style]
                if not group:
                    cells.append("")
                    continue
                counts = [sum(1 for i in group if i.split == s) for s in data.SPLITS]
                cells.append(f"{len(group)} ({'/'.join(map(str, counts))})")
            lines.append(f"| {content} | " + " | ".join(cells) + " |")
    lines += ["", "## Groups with a single take (all in train)", "",
              ", ".join(stats["single_take_groups"]) or "none", "", PREVIEWS_SECTION]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines))
    print(f"wrote {args.out}")
    return 0
