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
