"""`python -m smoogpt memory build | info`: the part-motion memory (smoogpt/memory/).

    memory build [--out assets/memory] [--cache DIR] [--tokenizer assets/tokenizer]
    memory info [--memory assets/memory]
    memory pairs [--memory assets/memory] [--out runs/corpus/edit.jsonl]   (the rag model's training pairs)
"""

from __future__ import annotations

import json
from pathlib import Path

from smoogpt.paths import ASSETS_DIR

DEFAULT_MEMORY = ASSETS_DIR / "memory"


def register(commands, train, bench) -> None:
    parser = commands.add_parser("memory", help="the part-motion memory: build it from the train takes, or inspect it")
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    build = sub.add_parser("build", help="tokenise and describe every train take's windows (codes and texts only)")
    build.add_argument("--out", type=Path, default=DEFAULT_MEMORY)
    build.add_argument("--cache", type=Path, default=None, help="dataset cache (default .cache/smoogpt-data)")
    build.add_argument("--tokenizer", type=Path, default=ASSETS_DIR / "tokenizer")
    build.set_defaults(func=_build)
    shard = sub.add_parser("build-open", help="a memory shard of the open sources' train segments: 'open' (CMU + "
                                              "DeepMimic) or 'hdm05' (CC BY-SA 3.0, a shard of its own)")
    shard.add_argument("--shard", choices=("open", "hdm05"), default="open")
    shard.add_argument("--out", type=Path, default=None, help="default assets/memory-<shard>")
    shard.add_argument("--cache", type=Path, default=None, help="open-source cache (default .cache/smoogpt-open)")
    shard.add_argument("--tokenizer", type=Path, default=None,
                       help="default assets/tokenizer-open (the tokenizer fine-tuned on the open sources), else "
                            "assets/tokenizer")
    shard.add_argument("--templates", type=Path, default=None,
                       help="content templates of the shard's contents (default assets/lexicon/content_templates_<shard>.json)")
    shard.set_defaults(func=_build_open)
    info = sub.add_parser("info", help="sizes, styles and contents of a memory")
    info.add_argument("--memory", type=Path, default=DEFAULT_MEMORY)
    info.set_defaults(func=_info)
    pairs = sub.add_parser("pairs", help="the retrieval-conditioned language model's training pairs: each window's "
                                         "texts, references retrieved from other takes, its own stream (JSONL corpus)")
    pairs.add_argument("--memory", type=Path, default=DEFAULT_MEMORY)
    pairs.add_argument("--tokenizer", type=Path, default=ASSETS_DIR / "tokenizer")
    pairs.add_argument("--out", type=Path, default=Path("runs/corpus/edit.jsonl"))
    pairs.add_argument("--seed", type=int, default=0)
    pairs.set_defaults(func=_pairs)


def _build(args) -> int:
    from smoogpt import data
    from smoogpt.cli import CommandError
    from smoogpt.memory import PartMemory
    from smoogpt.text.grounding import SentenceEncoder
    from smoogpt.tokenizer.model import PartTokenizer

    try:
        takes = data.load_takes("train", cache_dir=args.cache)
    except data.DatasetMissingError as error:
        raise CommandError(str(error)) from None
    tokenizer = PartTokenizer.from_pretrained(args.tokenizer).eval()
    memory = PartMemory.build(takes, tokenizer, SentenceEncoder())
    memory.save(args.out)
    (args.out / "README.md").write_text(README.format(takes=len(memory.take_ids), windows=memory.num_windows))
    size = sum(p.stat().st_size for p in args.out.iterdir()) / 2**20
    print(f"memory: {len(memory.take_ids)} takes, {memory.num_windows} windows, {size:.1f} MB in {args.out}")
    return 0


SHARD_SOURCES = {
    "open": ("CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu; created with funding from NSF "
             "EIA-0196217; free to use, not to be resold as data) in the conversions of IClone-CMU-Mocap, "
             "Auto_Conditioned_RNN_motion (MIT), Semi-Motion-Style-Transfer (MIT) and Li et al. CVPR 2018 (MIT); "
             "DeepMimic reference motions (MIT, Copyright (c) 2018 Xue Bin Peng); train segments only; codes and "
             "texts only"),
    "hdm05": ("HDM05 motion capture database (Mueller et al., Tech. report CG-2007-2, Universitaet Bonn, 2007), "
              "CC BY-SA 3.0 Unported: this shard is CC BY-SA 3.0 as well; train clips only; codes and texts only"),
}


# What a content is, in the joints (smoogpt.eval.bench.content's measures): the signature its
# real segments show and its decoded segments must keep (content → [(what, measure, holds)]).
def _signatures():
    from smoogpt.eval.bench import content as c
    flight = ("both feet leave the ground", c.flights, lambda v: v >= 1)
    drop = ("the pelvis drops 0.25 m", c.pelvis_drop, lambda v: v >= 0.25)
    flat = ("the trunk horizontal for a second", c.horizontal_frames, lambda v: v >= c.HORIZONTAL_FRAMES)
    upside = ("the head below the pelvis", c.inverted_frames, lambda v: v >= 2)
    floor = ("a hand at the floor", c.floor_reach, lambda v: v <= c.FLOOR_REACH)
    return {"jump": [flight], "jumping jacks": [flight], "squat": [drop], "lie down": [flat], "get up": [drop],
            "crawl": [flat], "cartwheel": [upside], "flip": [upside], "roll": [upside], "pick up": [floor],
            "wipe": [("a raised hand rubs side to side", c.scrub_strokes, lambda v: v >= c.SCRUB_REVERSALS)],
            "throw": [("a hand faster than 3 m/s", c.throw_speed, lambda v: v >= c.THROW_SPEED)],
            "arm circles": [("a wrist sweeps 300° round its shoulder", c.arm_sweep_deg,
                             lambda v: v >= c.CIRCLE_SWEEP_DEG)],
            "spin": [("turns 270° or more", lambda j: abs(c.net_turn(j)), lambda v: v >= 270)]}


def undecodable_contents(segments, tokenizer) -> dict[str, str]:
    """Contents whose real segments mostly show their signature (`_signatures`) and whose
    decoding by the tokenizer mostly loses it → {content: what is lost}: the data holds them, the
    shipped tokenizer cannot reproduce them (docs/content.md), so they are not offered as known."""
    import numpy as np
    import torch

    from smoogpt.motion.representation import joints_from_features

    by_content = {}
    for segment in segments:
        by_content.setdefault(segment.content, []).append(segment)
    lost = {}
    for content, group in sorted(by_content.items()):
        checks = _signatures().get(content, [])
        real = {what: 0 for what, _, _ in checks}
        decoded = dict(real)
        for segment in group:
            n = len(segment.features) // tokenizer.downsample * tokenizer.downsample
            with torch.no_grad():
                joints = joints_from_features(tokenizer.decode(tokenizer.encode(segment.features[:n])).cpu().numpy())
            for what, measure, holds in checks:
                real[what] += bool(holds(measure(segment.joints.astype(np.float64))))
                decoded[what] += bool(holds(measure(joints.astype(np.float64))))
        # lost: most real segments show it, at most a third of the same segments decoded do
        gone = [what for what in real if real[what] * 2 > len(group) and decoded[what] * 3 <= real[what]]
        if gone:
            lost[content] = "; ".join(gone)
    return lost


def _build_open(args) -> int:
    from smoogpt.cli import CommandError
    from smoogpt.data.clips import SourceMissingError
    from smoogpt.data.open_contents import open_content_segments
    from smoogpt.memory import PartMemory
    from smoogpt.text.grounding import SentenceEncoder
    from smoogpt.text.reasoning import build_content_templates
    from smoogpt.tokenizer.model import PartTokenizer

    try:
        segments = open_content_segments("train", args.shard, cache_dir=args.cache)
    except SourceMissingError as error:
        raise CommandError(str(error)) from None
    out = args.out or ASSETS_DIR / f"memory-{args.shard}"
    choice = args.tokenizer or (ASSETS_DIR / "tokenizer-open" if (ASSETS_DIR / "tokenizer-open").is_dir()
                                else ASSETS_DIR / "tokenizer")
    tokenizer = PartTokenizer.from_pretrained(choice).eval()
    memory = PartMemory.build(segments, tokenizer, SentenceEncoder())
    memory.save(out, source=SHARD_SOURCES[args.shard])
    templates = build_content_templates(segments)
    templates["about"] = f"Content templates of the {args.shard} shard's contents: {SHARD_SOURCES[args.shard]}"
    templates["undecodable"] = undecodable_contents(segments, tokenizer)
    path = args.templates or ASSETS_DIR / "lexicon" / f"content_templates_{args.shard}.json"
    path.write_text(json.dumps(templates, indent=1, ensure_ascii=False) + "\n")
    size = sum(p.stat().st_size for p in out.iterdir()) / 2**20
    print(f"memory shard {args.shard}: {len(memory.take_ids)} segments, {memory.num_windows} windows, {size:.1f} MB "
          f"in {out}; templates of {len(templates['contents'])} contents in {path}")
    return 0


def _pairs(args) -> int:
    from collections import Counter

    from smoogpt.memory import PartMemory, Retriever
    from smoogpt.memory.pairs import edit_records
    from smoogpt.text.grounding import SentenceEncoder
    from smoogpt.tokenizer.model import PartTokenizer

    tokenizer = PartTokenizer.from_pretrained(args.tokenizer).eval()
    memory = PartMemory.load(args.memory, tokenizer)
    records = edit_records(memory, Retriever(memory, SentenceEncoder(), tokenizer), seed=args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w") as handle:
        for record in records:
            handle.write(json.dumps(record) + "\n")
    print(f"edit pairs: {dict(Counter(r['split'] for r in records))} records ({len(records) * len(memory.codes)} "
          f"part examples) in {args.out}")
    return 0


def _info(args) -> int:
    from collections import Counter

    from smoogpt.memory import PartMemory

    memory = PartMemory.load(args.memory)
    print(json.dumps({"takes": len(memory.take_ids), "windows": memory.num_windows,
                      "styles": dict(Counter(memory.take_styles.tolist())),
                      "contents": dict(Counter(memory.take_contents.tolist())),
                      "clauses": {g: len(c) for g, c in memory.clauses.items()},
                      "tokenizer_fingerprint": memory.tokenizer_fingerprint}, indent=1))
    return 0


README = """# Part-motion memory

`memory.npz` + `memory.json`: the part token streams of the {takes} `train` takes of the
Bandai Namco Research Motion Dataset 1 and 2 and the kinematic describer's texts of their
{windows} windows (4 s every 1 s), as codes (uint16) and texts (the calibrated describer's
graded words, each window described as the tokenizer decodes it) with fp16 sentence
embeddings — no features, joints or BVH. Built by `python -m smoogpt memory build` with the
shipped part tokenizer, whose code fingerprint it records: loading it with another tokenizer is
refused. Read by the retrieval generator (`smoogpt.memory.Retriever`).

Derived from the Bandai Namco Research Motion Dataset 1 and 2 by Bandai Namco Research Inc.,
licensed CC BY-NC 4.0: for non-commercial use only, with that credit.
"""
