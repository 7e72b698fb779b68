"""`python -m smoogpt study prepare|serve|report STUDY_FILE`: run a pairwise user study.

    study prepare assets/studies/example.yaml                 # render every clip once (cached)
    study serve assets/studies/example.yaml [--db URL] [--host 127.0.0.1] [--port 7861]
    study report assets/studies/example.yaml --out out/study-report [--include-incomplete]

The database defaults to SQLite at `<data dir>/<study id>.sqlite`, the data dir being
`$SMOOGPT_STUDY_DIR` or runs/studies; `--db` (or `$SMOOGPT_STUDY_DB`) takes any SQLAlchemy
URL, e.g. postgresql+psycopg://user:password@127.0.0.1/studies for several replicas. The
admin token comes from `$SMOOGPT_STUDY_ADMIN_TOKEN`, else a fresh one is printed at start.
The guide is docs/user_study.md.
"""

from __future__ import annotations

import errno
import os
import secrets
import socket
from pathlib import Path

from smoogpt.study.clips import DEFAULT_CACHE

DEFAULT_DATA_DIR = Path("runs/studies")
DEFAULT_PORT = 7861
ADMIN_TOKEN_ENV = "SMOOGPT_STUDY_ADMIN_TOKEN"


def register(commands, train, bench) -> None:
    study = commands.add_parser("study", help="pairwise A/B user studies: prepare clips, serve, report")
    actions = study.add_subparsers(dest="action", metavar="ACTION", required=True)

    prepare = actions.add_parser("prepare", help="render every clip of a study once (content-addressed cache)")
    prepare.add_argument("study_file", type=Path, help="study definition (.yaml, .yml or .json)")
    _cache_option(prepare)
    prepare.add_argument("--assets", type=Path, default=None,
                         help="folder with lm/ and tokenizer/ checkpoints (default: the shipped assets/)")
    prepare.set_defaults(func=_prepare)

    serve = actions.add_parser("serve", help="run the participant and admin pages")
    serve.add_argument("study_file", type=Path)
    _storage_options(serve)
    _cache_option(serve)
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine)")
    serve.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT})")
    serve.set_defaults(func=_serve)

    report = actions.add_parser("report", help="answers CSV, win rates with 95%% CIs, binomial tests, bar chart")
    report.add_argument("study_file", type=Path)
    report.add_argument("--out", type=Path, required=True, help="output folder")
    _storage_options(report)
    report.add_argument("--include-incomplete", action="store_true",
                        help="also count participants who did not finish (default: completed only)")
    report.set_defaults(func=_report)


def _cache_option(parser) -> None:
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE,
                        help=f"clip cache folder (default {DEFAULT_CACHE})")


def _storage_options(parser) -> None:
    parser.add_argument("--db", default=os.environ.get("SMOOGPT_STUDY_DB"),
                        help="SQLAlchemy database URL (default: SQLite in the data dir; env SMOOGPT_STUDY_DB)")
    parser.add_argument("--data-dir", type=Path, default=Path(os.environ.get("SMOOGPT_STUDY_DIR", DEFAULT_DATA_DIR)),
                        help=f"folder of the default SQLite databases (default {DEFAULT_DATA_DIR}; "
                             f"env SMOOGPT_STUDY_DIR)")


def database_url(db: str | None, data_dir: Path, study_id: str) -> str:
    return db or f"sqlite:///{(data_dir / f'{study_id}.sqlite').resolve()}"


def _prepare(args) -> int:
    from smoogpt.study.clips import checkpoint_digest, needs_pipeline, prepare_clips
    from smoogpt.study.definition import load_study
    from smoogpt.cli import CommandError

    study = load_study(args.study_file)
    pipeline = digest = None
    if needs_pipeline(study):
        from smoogpt.pipeline import SMooGPT

        try:
            pipeline = SMooGPT.from_pretrained(args.assets)
        except FileNotFoundError as error:
            raise CommandError(f"{error}; a study with only 'files' methods needs no model") from None
        digest = checkpoint_digest(args.assets)
    manifest, counts = prepare_clips(study, args.cache, pipeline=pipeline, model_digest=digest)
    print(f"study {study.id}: {counts['rendered']} clips rendered, {counts['reused']} reused from {args.cache}; "
          f"{len(manifest.keys())} clips in all. Next: python -m smoogpt study serve {args.study_file}")
    return 0


def _open(args, register: bool):
    from smoogpt.cli import CommandError
    from smoogpt.study.definition import load_study
    from smoogpt.study.storage import StudyStore

    study = load_study(args.study_file)
    url = database_url(args.db, args.data_dir, study.id)
    store = StudyStore.open(url)
    if register:
        store.register_study(study)
        return study, store, url
    stored = store.stored_digest(study.id)
    if stored is None:
        raise CommandError(f"study {study.id!r} has never been served from {store.engine.url.render_as_string(True)}"
                           f" (wrong --db or --data-dir?)")
    if stored != study.digest:
        raise CommandError(f"{args.study_file} changed since study {study.id!r} was served from this database; "
                           f"report with the file as it was when participants took part")
    return study, store, url


def check_port(host: str, port: int) -> None:
    """CommandError unless `port` on `host` can be listened on. Done before anything is printed:
    otherwise the participant and admin links appear and uvicorn fails only afterwards, so
    whoever copies a link gets whatever else is on that port. SO_REUSEADDR as uvicorn sets it,
    so a port left in TIME_WAIT by a stopped server counts as free, as it is for uvicorn."""
    from smoogpt.cli import CommandError

    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM,
                                                             flags=socket.AI_PASSIVE)[0]
    except socket.gaierror as error:
        raise CommandError(f"--host {host}: {error.strerror}") from None
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                raise CommandError(f"port {port} on {host} is in use; pick another with --port") from None
            raise CommandError(f"cannot listen on port {port} on {host}: {error.strerror}") from None


def _serve(args) -> int:
    from smoogpt.cli import CommandError
    from smoogpt.study.clips import load_manifest
    from smoogpt.study.definition import load_study
    from ui.study import build_study_app, serve

    if not 1 <= args.port <= 65535:
        raise CommandError(f"--port must be 1-65535; got {args.port}")
    check_port(args.host, args.port)                                  # before any link is printed
    manifest = load_manifest(args.cache, load_study(args.study_file))  # before touching the database
    study, store, url = _open(args, register=True)
    token = os.environ.get(ADMIN_TOKEN_ENV) or secrets.token_urlsafe(18)
    app = build_study_app(study, store, args.cache, manifest, token)
    shown = "(from $" + ADMIN_TOKEN_ENV + ")" if os.environ.get(ADMIN_TOKEN_ENV) else token
    base = f"http://{args.host}:{args.port}"
    print(f"study {study.id!r}: {len(manifest.keys())} clips, database {store.engine.url.render_as_string(True)}\n"
          f"  participants: {base}/study/\n  admin:        {base}/study/admin?token={shown}", flush=True)
    serve(app, host=args.host, port=args.port)
    return 0


def _report(args) -> int:
    from smoogpt.study.report import build_report, write_report

    study, store, url = _open(args, register=False)
    report = build_report(study, store.answer_rows(study.id), store.participant_rows(study.id),
                          include_incomplete=args.include_incomplete)
    paths = write_report(report, study, args.out)
    c = report.participants
    print(f"{c['started']} started ({c['started_without_answers']} without answering), {c['completed']} completed, "
          f"{c['excluded']} excluded, {c['included']} counted")
    for r in report.rates:
        if r["n"]:
            print(f"  {r['comparison']:<40} {r['criterion']:<10} {100 * r['win_rate']:5.1f}% "
                  f"[{100 * r['ci_low']:.1f}, {100 * r['ci_high']:.1f}]  n={r['n']:<4} p={r['p_value']:.3g}")
        else:
            print(f"  {r['comparison']:<40} {r['criterion']:<10} no answers (n = 0)")
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0
