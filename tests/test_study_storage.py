"""Study storage against SQLite and a real PostgreSQL: migrations, plans stored, resume,
input validation, replays and idempotent retries, one transaction per answer.

PostgreSQL: `SMOOGPT_TEST_POSTGRES_URL` (set by .ci/run, which starts a server) names a
server whose user may create databases; without it the tests start a private throwaway
server with the installed initdb/pg_ctl (as the `postgres` user when run as root). When
neither works the PostgreSQL cases are skipped with the reason, except under CI (env CI
set), where they fail instead.
"""

from __future__ import annotations

import json
import threading
import uuid
from pathlib import Path

import pytest
import sqlalchemy as sa

from smoogpt.study.definition import load_study
from smoogpt.study.planning import plan_participant
from smoogpt.study.storage import (VERSION_TABLE, AnswerConflictError, InvalidAnswerError, StudyChangedError,
                                   StudyStore, UnknownPairError, UnknownParticipantError, metadata, schema_revision)
from tests.study_helpers import CRITERIA

ALL_A = dict.fromkeys(CRITERIA, "A")


@pytest.fixture
def store(db_url, prepared):
    store = StudyStore.open(db_url)
    store.register_study(prepared[0])
    yield store
    store.close()


def _key() -> str:
    return uuid.uuid4().hex


def test_migrations_reach_head_and_match_the_models(db_url):
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    store = StudyStore.open(db_url)
    assert schema_revision(store.engine) == "0001"
    StudyStore.open(db_url).close()        # a second start finds the schema current
    with store.engine.connect() as connection:
        context = MigrationContext.configure(connection, opts={"version_table": VERSION_TABLE})
        assert compare_metadata(context, metadata) == []
        tables = set(sa.inspect(connection).get_table_names())
        assert {"study_definitions", "study_participants", "study_assignments", "study_answers",
                VERSION_TABLE} <= tables
        if connection.dialect.name == "sqlite":
            assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
            assert connection.exec_driver_sql("PRAGMA synchronous").scalar() == 2      # FULL
    store.close()


def test_plans_are_stored_as_planned(store, prepared):
    study, manifest, _ = prepared
    tokens = [store.create_participant(study, manifest) for _ in range(3)]
    with store.engine.connect() as db:
        rows = db.execute(sa.text("SELECT p.sequence, a.position, a.kind, a.prompt_id, a.left_method, a.right_method,"
                                  " a.broken_side, a.left_clip, a.right_clip FROM study_assignments a JOIN "
                                  "study_participants p ON p.id = a.participant_id ORDER BY p.sequence, a.position"
                                  )).all()
    assert [r.sequence for r in rows if r.position == 0] == [0, 1, 2]
    for sequence in range(3):
        stored = [r for r in rows if r.sequence == sequence]
        plan = plan_participant(study, sequence)
        assert [(r.kind, r.prompt_id, r.left_method, r.right_method, r.broken_side) for r in stored] == \
            [(p.kind, p.prompt_id, p.left_method, p.right_method, p.broken_side) for p in plan]
        for r in stored:
            if r.kind == "pair":
                assert (r.left_clip, r.right_clip) == (manifest.clip(r.left_method, r.prompt_id),
                                                       manifest.clip(r.right_method, r.prompt_id))
            else:
                broken, intact = manifest.broken_clip("x", r.prompt_id), manifest.clip("x", r.prompt_id)
                assert (r.left_clip, r.right_clip) == ((broken, intact) if r.broken_side == "A" else (intact, broken))
    assert len(set(tokens)) == 3


def test_resume_after_reload(store, prepared, db_url):
    study, manifest, _ = prepared
    token = store.create_participant(study, manifest)
    total = study.pairs_per_participant + study.attention_checks
    for expected_position in range(2):
        pair = store.next_pair(token)
        assert (pair.position, pair.total) == (expected_position, total)
        store.record_answer(token, pair.public_id, _key(), ALL_A, study.criterion_ids)
    store.close()
    reopened = StudyStore.open(db_url)          # a server restart / page reload
    pair = reopened.next_pair(token)
    assert pair.position == 2 and reopened.progress_of(token) == (2, total)
    while pair is not None:
        receipt = reopened.record_answer(token, pair.public_id, _key(), ALL_A, study.criterion_ids)
        pair = reopened.next_pair(token)
    assert receipt.completed and reopened.next_pair(token) is None
    assert reopened.participant_rows(study.id)[0]["completed_at"] is not None
    reopened.close()


def test_retries_replays_and_unknown_ids(store, prepared):
    study, manifest, _ = prepared
    alice, bob = store.create_participant(study, manifest), store.create_participant(study, manifest)
    first, bobs = store.next_pair(alice), store.next_pair(bob)
    key = _key()
    receipt = store.record_answer(alice, first.public_id, key, ALL_A, study.criterion_ids, comment="fine")
    assert not receipt.duplicate and receipt.answered == 1
    retry = store.record_answer(alice, first.public_id, key, ALL_A, study.criterion_ids, comment="fine")
    assert retry.duplicate and retry.answered == 1                       # the lost-acknowledgement retry
    with pytest.raises(AnswerConflictError, match="already answered"):
        store.record_answer(alice, first.public_id, _key(), ALL_A, study.criterion_ids)
    with pytest.raises(AnswerConflictError, match="already used for another submission"):
        store.record_answer(bob, bobs.public_id, key, ALL_A, study.criterion_ids)
    with pytest.raises(UnknownPairError, match="not one of this participant's pairs"):
        store.record_answer(alice, bobs.public_id, _key(), ALL_A, study.criterion_ids)
    with pytest.raises(UnknownPairError, match="unknown pair id"):
        store.record_answer(alice, "no-such-pair", _key(), ALL_A, study.criterion_ids)
    with pytest.raises(UnknownParticipantError):
        store.record_answer("nobody", first.public_id, _key(), ALL_A, study.criterion_ids)
    assert store.count_answers() == 1


def test_out_of_order_and_invalid_answers_change_nothing(store, prepared):
    study, manifest, _ = prepared
    token = store.create_participant(study, manifest)
    with store.engine.connect() as db:
        later = db.execute(sa.text("SELECT a.public_id FROM study_assignments a JOIN study_participants p ON "
                                   "p.id = a.participant_id WHERE p.token = :t AND a.position = 2"),
                           {"t": token}).scalar_one()
    current = store.next_pair(token)
    with pytest.raises(AnswerConflictError, match="pair 3 is not the current one"):
        store.record_answer(token, later, _key(), ALL_A, study.criterion_ids)
    bad = [
        ({**ALL_A, "content": "C"}, None, _key(), "must be 'A' or 'B'"),
        ({"content": "A"}, None, _key(), "missing"),
        ({**ALL_A, "speed": "A"}, None, _key(), "unknown criterion"),
        (ALL_A, "x" * 2001, _key(), "the comment has 2001 characters; at most 2000"),
        (ALL_A, 5, _key(), "comment must be a text"),
        (ALL_A, None, "short", "idempotency_key must be"),
    ]
    for choices, comment, key, message in bad:
        with pytest.raises(InvalidAnswerError) as caught:
            store.record_answer(token, current.public_id, key, choices, study.criterion_ids, comment=comment)
        assert message in str(caught.value)
    assert store.count_answers() == 0 and store.next_pair(token).position == 0


def test_one_write_transaction_per_answer(store, prepared):
    study, manifest, _ = prepared
    token = store.create_participant(study, manifest)
    pair = store.next_pair(token)
    events = []
    sa.event.listen(store.engine, "begin", lambda conn: events.append("begin"))
    sa.event.listen(store.engine, "commit", lambda conn: events.append("commit"))
    store.record_answer(token, pair.public_id, _key(), ALL_A, study.criterion_ids)
    assert events == ["begin", "commit"]


def test_concurrent_duplicates_count_once(store, prepared):
    """Eight threads send the same answer with the same key at once (a client retrying
    against several replicas): all are acknowledged, one row is stored."""
    study, manifest, _ = prepared
    token = store.create_participant(study, manifest)
    pair, key = store.next_pair(token), _key()
    barrier, results, errors = threading.Barrier(8), [], []

    def submit():
        barrier.wait()
        try:
            results.append(store.record_answer(token, pair.public_id, key, ALL_A, study.criterion_ids))
        except Exception as error:  # noqa: BLE001 - collected and asserted below
            errors.append(error)

    threads = [threading.Thread(target=submit) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert errors == [] and len(results) == 8
    assert sorted(r.duplicate for r in results) == [False] + [True] * 7
    assert store.answers_by_key() == {key: 1}


def test_changed_study_is_refused_once_started(store, prepared, tmp_path):
    study, manifest, _ = prepared
    path = Path(study.source)
    changed_path = tmp_path / "changed.json"
    raw = json.loads(path.read_text())
    raw["title"] = "Another title"
    changed_path.write_text(json.dumps(raw).replace('"x_', f'"{path.parent}/x_').replace('"y_', f'"{path.parent}/y_'))
    changed = load_study(changed_path)
    assert changed.id == study.id and changed.digest != study.digest
    store.create_participant(study, manifest)
    with pytest.raises(StudyChangedError, match="changed since 1 participant"):
        store.register_study(changed)
    assert store.stored_digest(study.id) == study.digest


def test_in_memory_and_unknown_databases_are_refused():
    from smoogpt.errors import InputError

    with pytest.raises(InputError, match="in-memory database loses every vote"):
        StudyStore.open("sqlite://")
    with pytest.raises(InputError, match="unsupported database"):
        StudyStore.open("mysql://u@localhost/x")
    with pytest.raises(InputError, match="not a database URL"):
        StudyStore.open("not a url")
