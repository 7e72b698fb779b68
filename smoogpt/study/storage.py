"""Study storage through SQLAlchemy: SQLite by default, PostgreSQL for several server replicas.

    store = StudyStore.open("sqlite:///runs/studies/my-study/study.sqlite")   # migrates to head
    store.register_study(study)
    token = store.create_participant(study, manifest)       # plans and stores their pairs
    pair = store.next_pair(token)                           # the first unanswered one (resume)
    store.record_answer(token, pair.public_id, idempotency_key, {"content": "A", ...}, comment="")

The schema is versioned with Alembic; the migrations ship inside this package
(`smoogpt/study/migrations`) and `StudyStore.open` runs `upgrade head` each time, under a
PostgreSQL advisory lock so replicas starting together do not race.

Durability: every answer is one write transaction, committed before the server answers
the request. SQLite runs in WAL mode with `synchronous=FULL` and `BEGIN IMMEDIATE` (a
writer takes the lock when it starts, so two writers never deadlock on an upgrade). An
answer carries a client-made idempotency key, unique in the table: a retry of a request
whose acknowledgement was lost finds its answer and is told "already recorded" instead of
counting twice; another submission for an answered pair is refused.
"""

from __future__ import annotations

import logging
import secrets
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import sqlalchemy as sa
from sqlalchemy import event
from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError, OperationalError

from smoogpt.errors import InputError
from smoogpt.study.clips import ClipManifest
from smoogpt.study.definition import Study
from smoogpt.study.planning import SIDES, group_of, plan_participant

logger = logging.getLogger(__name__)

MIGRATIONS = Path(__file__).resolve().parent / "migrations"
VERSION_TABLE = "study_alembic_version"
MAX_COMMENT_CHARS = 2000
MAX_KEY_CHARS = 64
_ADVISORY_LOCK_ID = 0x5317D7  # any constant; serialises migrations across PostgreSQL replicas
_CREATE_RETRIES = 20

metadata = sa.MetaData()
definitions = sa.Table(
    "study_definitions", metadata,
    sa.Column("id", sa.String(64), primary_key=True),
    sa.Column("digest", sa.String(64), nullable=False),
    sa.Column("title", sa.String(200), nullable=False),
    sa.Column("definition", sa.JSON(), nullable=False),
    sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
)
participants = sa.Table(
    "study_participants", metadata,
    sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
    sa.Column("study_id", sa.String(64), sa.ForeignKey("study_definitions.id"), nullable=False),
    sa.Column("sequence", sa.Integer(), nullable=False),
    sa.Column("token", sa.String(43), nullable=False, unique=True),
    sa.Column("group_index", sa.Integer(), nullable=False),
    sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    sa.Column("completed_at", sa.DateTime(timezone=True), nullable=True),
    sa.UniqueConstraint("study_id", "sequence", name="uq_study_participants_sequence"),
)
assignments = sa.Table(
    "study_assignments", metadata,
    sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
    sa.Column("participant_id", sa.Integer(), sa.ForeignKey("study_participants.id"), nullable=False),
    sa.Column("position", sa.Integer(), nullable=False),
    sa.Column("public_id", sa.String(43), nullable=False, unique=True),
    sa.Column("kind", sa.String(8), nullable=False),
    sa.Column("prompt_id", sa.String(64), nullable=False),
    sa.Column("left_method", sa.String(64), nullable=False),
    sa.Column("right_method", sa.String(64), nullable=False),
    sa.Column("left_clip", sa.String(64), nullable=False),
    sa.Column("right_clip", sa.String(64), nullable=False),
    sa.Column("broken_side", sa.String(1), nullable=True),
    sa.UniqueConstraint("participant_id", "position", name="uq_study_assignments_position"),
)
answers = sa.Table(
    "study_answers", metadata,
    sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
    sa.Column("assignment_id", sa.Integer(), sa.ForeignKey("study_assignments.id"), nullable=False, unique=True),
    sa.Column("participant_id", sa.Integer(), sa.ForeignKey("study_participants.id"), nullable=False),
    sa.Column("idempotency_key", sa.String(64), nullable=False, unique=True),
    sa.Column("choices", sa.JSON(), nullable=False),
    sa.Column("comment", sa.Text(), nullable=True),
    sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    sa.Index("ix_study_answers_participant", "participant_id"),
)


class StudyStorageError(InputError):
    """A request the study database cannot serve; `status` is the HTTP status to answer with."""

    status = 400


class UnknownParticipantError(StudyStorageError):
    status = 404


class UnknownPairError(StudyStorageError):
    status = 404


class AnswerConflictError(StudyStorageError):
    """A replayed submission: the pair is answered, or the key was used for another pair."""

    status = 409


class InvalidAnswerError(StudyStorageError):
    status = 400


class StudyChangedError(StudyStorageError):
    """The study file changed after participants started."""

    status = 409


@dataclass(frozen=True)
class PairView:
    """What a participant's page needs for one screen (no method names)."""

    public_id: str
    position: int       # 0-based
    total: int
    clip_a: str         # cache key of the left clip
    clip_b: str
    prompt_id: str


@dataclass(frozen=True)
class AnswerReceipt:
    duplicate: bool     # True: this idempotency key was already recorded (a retry)
    position: int
    answered: int
    total: int

    @property
    def completed(self) -> bool:
        return self.answered >= self.total


def _now() -> datetime:
    return datetime.now(timezone.utc)


def _sqlite_pragmas(engine: Engine) -> None:
    @event.listens_for(engine, "connect")
    def _connect(dbapi_connection, _record):
        dbapi_connection.isolation_level = None   # transactions are begun below, explicitly
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=FULL")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA busy_timeout=30000")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _begin(connection):
        connection.exec_driver_sql("BEGIN IMMEDIATE")


def make_engine(url: str) -> Engine:
    """An engine for a SQLite or PostgreSQL URL (parent folders of a SQLite file are made)."""
    try:
        parsed = sa.engine.make_url(url)
    except sa.exc.ArgumentError:
        raise InputError(f"not a database URL: {url!r} (e.g. sqlite:///runs/studies/s.sqlite or "
                         f"postgresql+psycopg://user:password@127.0.0.1/dbname)") from None
    backend = parsed.get_backend_name()
    if backend == "sqlite":
        if not parsed.database or parsed.database == ":memory:":
            raise InputError("a study database must be a file (sqlite:///path/to/study.sqlite); "
                             "an in-memory database loses every vote when the server stops")
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
        engine = sa.create_engine(parsed, connect_args={"timeout": 30})
        _sqlite_pragmas(engine)
        return engine
    if backend == "postgresql":
        if parsed.drivername == "postgresql":
            parsed = parsed.set(drivername="postgresql+psycopg")
        return sa.create_engine(parsed, pool_pre_ping=True)
    raise InputError(f"unsupported database {backend!r}: use sqlite:///FILE or postgresql+psycopg://...")


def migrate(engine: Engine) -> None:
    """Bring the schema to the newest migration (`alembic upgrade head`), in one transaction."""
    for name in ("alembic.runtime.plugins", "alembic.runtime.migration"):  # chatty at INFO on every start
        logging.getLogger(name).setLevel(logging.WARNING)
    from alembic import command
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    before = schema_revision(engine)
    with engine.begin() as connection:
        if connection.dialect.name == "postgresql":
            connection.execute(sa.text("SELECT pg_advisory_xact_lock(:key)"), {"key": _ADVISORY_LOCK_ID})
        config.attributes["connection"] = connection
        command.upgrade(config, "head")
    after = schema_revision(engine)
    if after != before:
        logger.info("study database %s migrated from revision %s to %s",
                    engine.url.render_as_string(hide_password=True), before, after)


def schema_revision(engine: Engine) -> str | None:
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as connection:
        return MigrationContext.configure(connection, opts={"version_table": VERSION_TABLE}).get_current_revision()


class StudyStore:
    """All reads and writes of study data; each public method is one transaction."""

    def __init__(self, engine: Engine):
        self.engine = engine

    @classmethod
    def open(cls, url: str) -> "StudyStore":
        engine = make_engine(url)
        try:
            migrate(engine)
        except OperationalError as error:
            raise InputError(f"cannot open the study database {engine.url.render_as_string(hide_password=True)}: "
                             f"{error.orig}") from None
        return cls(engine)

    def close(self) -> None:
        self.engine.dispose()

    # --- studies and participants ---------------------------------------------------------
    def register_study(self, study: Study) -> None:
        """Record the study; refuse a changed study file once anyone has started it."""
        with self.engine.begin() as db:
            row = db.execute(sa.select(definitions).where(definitions.c.id == study.id)).first()
            record = {"digest": study.digest, "title": study.title, "definition": _definition_json(study)}
            if row is None:
                db.execute(definitions.insert().values(id=study.id, created_at=_now(), **record))
                return
            if row.digest == study.digest:
                return
            started = db.execute(sa.select(sa.func.count()).select_from(participants)
                                 .where(participants.c.study_id == study.id)).scalar_one()
            if started:
                raise StudyChangedError(
                    f"study {study.id!r} changed since {started} participant(s) started it (pairs already shown "
                    f"would no longer match); give the changed study a new id, or use a new database")
            db.execute(definitions.update().where(definitions.c.id == study.id).values(**record))

    def stored_digest(self, study_id: str) -> str | None:
        with self.engine.begin() as db:
            return db.execute(sa.select(definitions.c.digest).where(definitions.c.id == study_id)).scalar()

    def create_participant(self, study: Study, manifest: ClipManifest) -> str:
        """A new participant with the next sequence number and their stored plan; returns
        their random token (the id in their URL)."""
        for _ in range(_CREATE_RETRIES):
            try:
                with self.engine.begin() as db:
                    sequence = db.execute(sa.select(sa.func.coalesce(sa.func.max(participants.c.sequence) + 1, 0))
                                          .where(participants.c.study_id == study.id)).scalar_one()
                    token = secrets.token_urlsafe(16)
                    participant_id = db.execute(participants.insert().values(
                        study_id=study.id, sequence=sequence, token=token, group_index=group_of(study, sequence),
                        created_at=_now()).returning(participants.c.id)).scalar_one()
                    rows = []
                    for pair in plan_participant(study, sequence):
                        if pair.kind == "check":
                            intact = manifest.clip(pair.left_method, pair.prompt_id)
                            broken = manifest.broken_clip(pair.left_method, pair.prompt_id)
                            left, right = (broken, intact) if pair.broken_side == "A" else (intact, broken)
                        else:
                            left = manifest.clip(pair.left_method, pair.prompt_id)
                            right = manifest.clip(pair.right_method, pair.prompt_id)
                        rows.append({"participant_id": participant_id, "position": pair.position,
                                     "public_id": secrets.token_urlsafe(16), "kind": pair.kind,
                                     "prompt_id": pair.prompt_id, "left_method": pair.left_method,
                                     "right_method": pair.right_method, "left_clip": left, "right_clip": right,
                                     "broken_side": pair.broken_side})
                    db.execute(assignments.insert(), rows)
                return token
            except IntegrityError:
                continue  # another replica took this sequence number at the same moment
        raise StudyStorageError("could not allocate a participant number; the database is very busy, try again")

    def _participant(self, db, token: object):
        if not isinstance(token, str) or not 1 <= len(token) <= 43:
            raise UnknownParticipantError("unknown participant id")
        row = db.execute(sa.select(participants).where(participants.c.token == token)).first()
        if row is None:
            raise UnknownParticipantError("unknown participant id (start the study again from its first page)")
        return row

    def participant_exists(self, token: object) -> bool:
        with self.engine.begin() as db:
            try:
                self._participant(db, token)
                return True
            except UnknownParticipantError:
                return False

    def _progress(self, db, participant_id: int) -> tuple[int, int]:
        total = db.execute(sa.select(sa.func.count()).select_from(assignments)
                           .where(assignments.c.participant_id == participant_id)).scalar_one()
        answered = db.execute(sa.select(sa.func.count()).select_from(answers)
                              .where(answers.c.participant_id == participant_id)).scalar_one()
        return answered, total

    def _next(self, db, participant_id: int):
        answered_ids = sa.select(answers.c.assignment_id).where(answers.c.participant_id == participant_id)
        return db.execute(sa.select(assignments).where(assignments.c.participant_id == participant_id,
                                                       assignments.c.id.not_in(answered_ids))
                          .order_by(assignments.c.position).limit(1)).first()

    def next_pair(self, token: str) -> PairView | None:
        """The participant's first unanswered pair (None when they are done)."""
        with self.engine.begin() as db:
            participant = self._participant(db, token)
            row = self._next(db, participant.id)
            if row is None:
                return None
            _, total = self._progress(db, participant.id)
            return PairView(row.public_id, row.position, total, row.left_clip, row.right_clip, row.prompt_id)

    def progress_of(self, token: str) -> tuple[int, int]:
        """(answered, total) for one participant."""
        with self.engine.begin() as db:
            return self._progress(db, self._participant(db, token).id)

    # --- answers -------------------------------------------------------------------------
    def record_answer(self, token: str, public_id: object, idempotency_key: object, choices: object,
                      criteria: tuple[str, ...], comment: object = None) -> AnswerReceipt:
        """Store one answer in one transaction; see the module docstring for retries."""
        key = _check_key(idempotency_key)
        clean_choices = _check_choices(choices, criteria)
        clean_comment = _check_comment(comment)
        if not isinstance(public_id, str) or not 1 <= len(public_id) <= 43:
            raise UnknownPairError("unknown pair id")
        try:
            with self.engine.begin() as db:
                return self._record(db, token, public_id, key, clean_choices, clean_comment)
        except (IntegrityError, AnswerConflictError) as error:
            # A concurrent request with the same key may have committed between this
            # transaction's reads (PostgreSQL reads committed data per statement): if its
            # answer carries our key, this request is a retry of it.
            with self.engine.begin() as db:
                receipt = self._replay(db, token, public_id, key)
            if receipt is not None:
                return receipt
            if isinstance(error, AnswerConflictError):
                raise
            raise AnswerConflictError("this pair was answered by another submission at the same time") from None

    def _record(self, db, token, public_id, key, choices, comment) -> AnswerReceipt:
        participant = self._participant(db, token)
        replay = self._replay(db, token, public_id, key, participant)
        if replay is not None:
            return replay
        pair = db.execute(sa.select(assignments).where(assignments.c.public_id == public_id,
                                                       assignments.c.participant_id == participant.id)).first()
        if pair is None:
            raise UnknownPairError("unknown pair id: it is not one of this participant's pairs")
        done = db.execute(sa.select(answers.c.id).where(answers.c.assignment_id == pair.id)).first()
        if done is not None:
            raise AnswerConflictError(f"pair {pair.position + 1} was already answered; a replayed or repeated "
                                      f"submission is not counted again")
        current = self._next(db, participant.id)
        if current is not None and current.id != pair.id:
            raise AnswerConflictError(f"pair {pair.position + 1} is not the current one (pair {current.position + 1} "
                                      f"is); reload the page")
        db.execute(answers.insert().values(assignment_id=pair.id, participant_id=participant.id,
                                           idempotency_key=key, choices=choices, comment=comment or None,
                                           created_at=_now()))
        answered, total = self._progress(db, participant.id)
        if answered >= total:
            db.execute(participants.update().where(participants.c.id == participant.id).values(completed_at=_now()))
        return AnswerReceipt(False, pair.position, answered, total)

    def _replay(self, db, token, public_id, key, participant=None) -> AnswerReceipt | None:
        """The receipt of an already-stored answer with this key, if any."""
        participant = participant or self._participant(db, token)
        row = db.execute(sa.select(answers.c.participant_id, assignments.c.public_id, assignments.c.position)
                         .join(assignments, answers.c.assignment_id == assignments.c.id)
                         .where(answers.c.idempotency_key == key)).first()
        if row is None:
            return None
        if row.participant_id != participant.id or row.public_id != public_id:
            raise AnswerConflictError("this idempotency key was already used for another submission; "
                                      "each answer needs a fresh key")
        answered, total = self._progress(db, participant.id)
        return AnswerReceipt(True, row.position, answered, total)

    # --- reading everything (admin and report) ---------------------------------------------
    def answer_rows(self, study_id: str) -> list[dict]:
        """One dict per answered pair with its plan, participant and choices."""
        query = (sa.select(participants.c.token.label("participant"), participants.c.sequence,
                           participants.c.group_index, participants.c.completed_at, assignments.c.position,
                           assignments.c.kind, assignments.c.prompt_id, assignments.c.left_method,
                           assignments.c.right_method, assignments.c.broken_side, answers.c.choices,
                           answers.c.comment, answers.c.created_at, answers.c.idempotency_key)
                 .join(assignments, answers.c.assignment_id == assignments.c.id)
                 .join(participants, answers.c.participant_id == participants.c.id)
                 .where(participants.c.study_id == study_id)
                 .order_by(participants.c.sequence, assignments.c.position))
        with self.engine.begin() as db:
            return [dict(row._mapping) for row in db.execute(query)]

    def participant_rows(self, study_id: str) -> list[dict]:
        """Per participant: token, sequence, group, answered / total, completion time."""
        answered = (sa.select(answers.c.participant_id, sa.func.count().label("answered"))
                    .group_by(answers.c.participant_id).subquery())
        planned = (sa.select(assignments.c.participant_id, sa.func.count().label("total"))
                   .group_by(assignments.c.participant_id).subquery())
        query = (sa.select(participants.c.token.label("participant"), participants.c.sequence,
                           participants.c.group_index, participants.c.created_at, participants.c.completed_at,
                           sa.func.coalesce(answered.c.answered, 0).label("answered"),
                           sa.func.coalesce(planned.c.total, 0).label("total"))
                 .outerjoin(answered, answered.c.participant_id == participants.c.id)
                 .outerjoin(planned, planned.c.participant_id == participants.c.id)
                 .where(participants.c.study_id == study_id).order_by(participants.c.sequence))
        with self.engine.begin() as db:
            return [dict(row._mapping) for row in db.execute(query)]

    def count_answers(self) -> int:
        with self.engine.begin() as db:
            return db.execute(sa.select(sa.func.count()).select_from(answers)).scalar_one()

    def answers_by_key(self) -> dict[str, int]:
        """idempotency key → number of stored answers with it (always 1; a test checks)."""
        with self.engine.begin() as db:
            rows = db.execute(sa.select(answers.c.idempotency_key, sa.func.count())
                              .group_by(answers.c.idempotency_key)).all()
        return {key: count for key, count in rows}


def _definition_json(study: Study) -> dict:
    return {"title": study.title, "digest": study.digest, "criteria": list(study.criterion_ids),
            "comparisons": [list(c) for c in study.comparisons], "prompts": list(study.prompt_ids),
            "labels": {m: study.label(m) for m in study.methods}}


def _check_key(key: object) -> str:
    if not isinstance(key, str) or not 8 <= len(key) <= MAX_KEY_CHARS or not key.isascii() or not key.isprintable():
        raise InvalidAnswerError(f"idempotency_key must be a text of 8 to {MAX_KEY_CHARS} printable ASCII characters "
                                 f"(a fresh random one per answer)")
    return key


def _check_choices(choices: object, criteria: tuple[str, ...]) -> dict[str, str]:
    if not isinstance(choices, dict):
        raise InvalidAnswerError(f"choices must map each criterion {list(criteria)} to 'A' or 'B'")
    unknown = sorted(map(str, set(choices) - set(criteria)))
    if unknown:
        raise InvalidAnswerError(f"unknown criterion(s) {unknown}; the criteria are {list(criteria)}")
    missing = [c for c in criteria if c not in choices]
    if missing:
        raise InvalidAnswerError(f"please choose A or B for every question (missing: {missing})")
    bad = {c: v for c, v in choices.items() if v not in SIDES}
    if bad:
        raise InvalidAnswerError(f"each choice must be 'A' or 'B'; got {bad}")
    return {c: choices[c] for c in criteria}


def _check_comment(comment: object) -> str:
    if comment is None:
        return ""
    if not isinstance(comment, str):
        raise InvalidAnswerError("comment must be a text")
    if len(comment) > MAX_COMMENT_CHARS:
        raise InvalidAnswerError(f"the comment has {len(comment)} characters; at most {MAX_COMMENT_CHARS} are "
                                 f"accepted — please shorten it")
    if "\x00" in comment:
        raise InvalidAnswerError("the comment contains a NUL character")
    return comment.strip()
