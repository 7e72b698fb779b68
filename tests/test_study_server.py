"""The study server over HTTP: participant flow and resume, input validation with clear
messages, admin token protection, and durability — the server process is SIGKILLed during
a stream of votes, and after a restart every acknowledged vote is stored exactly once
(SQLite and PostgreSQL)."""

from __future__ import annotations

import csv
import io
import os
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from smoogpt.study.storage import StudyStore
from tests.study_helpers import ADMIN_TOKEN, CRITERIA, Server
from ui.study import MAX_BODY_BYTES, build_study_app

REPO = Path(__file__).resolve().parents[1]
ALL_A = dict.fromkeys(CRITERIA, "A")


@pytest.fixture
def client(prepared, tmp_path):
    study, manifest, cache = prepared
    store = StudyStore.open(f"sqlite:///{tmp_path / 'study.sqlite'}")
    store.register_study(study)
    with TestClient(build_study_app(study, store, cache, manifest, ADMIN_TOKEN)) as test_client:
        test_client.store = store
        yield test_client
    store.close()


def _start(client) -> str:
    response = client.post("/study/api/participants", json={"consent": True})
    assert response.status_code == 200
    return response.json()["participant"]


def _answer(client, token, pair_id, key=None, choices=ALL_A, **extra):
    return client.post("/study/api/answers", json={"participant": token, "pair_id": pair_id,
                                                   "idempotency_key": key or uuid.uuid4().hex, "choices": choices,
                                                   **extra})


def test_participant_flow_hides_methods_and_resumes(client, prepared):
    study, manifest, _ = prepared
    consent = client.get("/study/")
    assert consent.status_code == 200 and study.consent in consent.text and "I agree" in consent.text
    refused = client.post("/study/api/participants", json={})
    assert refused.status_code == 400 and "agree" in refused.json()["error"]
    token = _start(client)
    assert client.cookies.get("smoogpt_study_pid") == token
    redirect = client.get("/study/", follow_redirects=False)          # the cookie resumes
    assert redirect.status_code == 303 and redirect.headers["location"] == f"/study/?pid={token}"
    page = client.get(f"/study/?pid={token}")
    total = study.pairs_per_participant + study.attention_checks
    assert f"Pair 1 of {total}" in page.text
    for hidden in ("forward", "backward", "x_walk", "left_method", "files-study.sqlite"):
        assert hidden not in page.text
    pair = client.get("/study/api/pair", params={"participant": token}).json()
    assert pair["number"] == 1 and set(pair["clips"]) == {"A", "B"}
    assert set(pair) == {"done", "pair_id", "number", "total", "clips", "prompt", "criteria", "max_comment_chars"}
    for position in range(2):
        pair = client.get("/study/api/pair", params={"participant": token}).json()
        response = _answer(client, token, pair["pair_id"], comment="looks fine")
        assert response.status_code == 200 and response.json()["answered"] == position + 1
    assert f"Pair 3 of {total}" in client.get(f"/study/?pid={token}").text   # reload resumes
    while not (pair := client.get("/study/api/pair", params={"participant": token}).json())["done"]:
        _answer(client, token, pair["pair_id"])
    assert "Thank you" in client.get(f"/study/?pid={token}").text
    unknown = client.get("/study/?pid=not-a-participant")
    assert unknown.status_code == 404 and "not known" in unknown.text


def test_answers_are_validated_with_clear_messages(client):
    token, other = _start(client), _start(client)
    pair = client.get("/study/api/pair", params={"participant": token}).json()
    others = client.get("/study/api/pair", params={"participant": other}).json()
    cases = [
        (_answer(client, token, "no-such-pair"), 404, "unknown pair id"),
        (_answer(client, token, others["pair_id"]), 404, "not one of this participant's pairs"),
        (_answer(client, "nobody", pair["pair_id"]), 404, "unknown participant id"),
        (_answer(client, token, pair["pair_id"], comment="é" * 2001), 400, "2001 characters; at most 2000"),
        (_answer(client, token, pair["pair_id"], choices={"content": "A"}), 400, "missing"),
        (_answer(client, token, pair["pair_id"], admin=True), 400, "unknown field(s) ['admin']"),
        (client.post("/study/api/answers", content=b"{not json", headers={"content-type": "application/json"}),
         400, "must be JSON"),
        (client.post("/study/api/answers", content=b"[1, 2]"), 400, "JSON object"),
        (client.post("/study/api/answers", content=b"x" * (MAX_BODY_BYTES + 1)), 413, "larger than 32 KB"),
    ]
    for response, status, message in cases:
        assert response.status_code == status, response.text
        assert message in response.json()["error"]
    assert client.store.count_answers() == 0
    key = uuid.uuid4().hex
    assert _answer(client, token, pair["pair_id"], key).json()["duplicate"] is False
    retried = _answer(client, token, pair["pair_id"], key)                 # lost acknowledgement: same key
    assert retried.status_code == 200 and retried.json()["duplicate"] is True
    replayed = _answer(client, token, pair["pair_id"])                      # a replay with a new key
    assert replayed.status_code == 409 and "already answered" in replayed.json()["error"]
    assert client.store.count_answers() == 1


def test_clips_are_served_only_from_the_manifest(client, prepared):
    _, manifest, _ = prepared
    key = manifest.clip("x", "walk")
    video = client.get(f"/study/clips/{key}.mp4")
    assert video.status_code == 200 and video.headers["content-type"] == "video/mp4"
    assert video.content[4:8] == b"ftyp"
    for name in ("0" * 64 + ".mp4", f"{key}.npy", "..%2F..%2Fstudy.json", f"{key.upper()}.mp4"):
        assert client.get(f"/study/clips/{name}").status_code == 404


def test_admin_pages_need_the_token(client):
    token = _start(client)
    pair = client.get("/study/api/pair", params={"participant": token}).json()
    _answer(client, token, pair["pair_id"], comment="a comment")
    for path in ("/study/admin", "/study/admin/answers.csv", "/study/admin/progress.json"):
        assert client.get(path).status_code == 401
        assert client.get(path, headers={"Authorization": "Bearer wrong-token-wrong-token"}).status_code == 401
    assert client.get("/study/admin", params={"token": "wrong"}).status_code == 401
    bearer = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
    page = client.get("/study/admin", headers=bearer)
    assert page.status_code == 200 and "1 participant started" in page.text
    table = list(csv.DictReader(io.StringIO(client.get("/study/admin/answers.csv", headers=bearer).text)))
    assert len(table) == len(CRITERIA) and table[0]["comment"] == "a comment"
    progress = client.get("/study/admin/progress.json", headers=bearer).json()
    assert progress["participants"]["answers"] == 1
    login = client.get("/study/admin", params={"token": ADMIN_TOKEN}, follow_redirects=False)
    assert login.status_code == 303 and login.cookies.get("smoogpt_study_admin") == ADMIN_TOKEN
    assert client.get("/study/admin").status_code == 200                    # the cookie now suffices


def test_progress_json_before_any_answer(client):
    """No answers yet: every win rate is null with n = 0 (NaN made this a 500 before)."""
    _start(client)
    response = client.get("/study/admin/progress.json", headers={"Authorization": f"Bearer {ADMIN_TOKEN}"})
    assert response.status_code == 200, response.text
    body = response.json()
    assert {(r["n"], r["win_rate"], r["p_value"]) for r in body["win_rates_so_far"]} == {(0, None, None)}
    assert body["participants"]["started_without_answers"] == 1 and body["participants"]["included"] == 0


def test_serve_on_a_busy_port_fails_before_printing_links(prepared, tmp_path):
    """Another program listens on the port: one line naming port and host, exit status 2, and
    no participant or admin link (they used to be printed before uvicorn failed)."""
    study, _, cache = prepared
    with socket.socket() as occupant:
        occupant.bind(("127.0.0.1", 0))
        occupant.listen()
        port = occupant.getsockname()[1]
        result = subprocess.run(
            [sys.executable, "-m", "smoogpt", "study", "serve", str(study.source), "--db",
             f"sqlite:///{tmp_path / 'busy.sqlite'}", "--cache", str(cache), "--port", str(port)],
            cwd=REPO, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.strip().splitlines() == [f"error: port {port} on 127.0.0.1 is in use; pick another with --port"]
    assert "/study/" not in result.stdout + result.stderr and "token" not in result.stdout
    assert not (tmp_path / "busy.sqlite").exists()                 # checked before the database was opened


def test_short_admin_tokens_are_refused(prepared, tmp_path):
    from smoogpt.errors import InputError

    study, manifest, cache = prepared
    with pytest.raises(InputError, match="at least 16"):
        build_study_app(study, StudyStore.open(f"sqlite:///{tmp_path / 's.sqlite'}"), cache, manifest, "short")


# --- durability ----------------------------------------------------------------------------
@pytest.mark.timeout(300)
def test_votes_survive_sigkill(prepared, db_url, tmp_path):
    """Three clients stream votes; the server is SIGKILLed once ten are acknowledged. After
    a restart every acknowledged vote is stored, each exactly once; retrying the votes whose
    reply never came with the same key records the missing ones and duplicates none; the
    study then completes with exactly one answer per planned pair."""
    study, _, cache = prepared
    screens = study.pairs_per_participant + study.attention_checks
    server = Server(study, cache, db_url, tmp_path / "server.log")
    with httpx.Client(base_url=server.base, timeout=10) as http:
        tokens = [http.post("/study/api/participants", json={"consent": True}).json()["participant"]
                  for _ in range(6)]
    sent: dict[str, tuple[str, str]] = {}     # key → (participant, pair id), recorded before sending
    acknowledged: set[str] = set()
    lock, stop = threading.Lock(), threading.Event()

    def vote_stream(own_tokens):
        with httpx.Client(base_url=server.base, timeout=10) as http:
            for _ in range(screens):
                for token in own_tokens:
                    if stop.is_set():
                        return
                    try:
                        pair = http.get("/study/api/pair", params={"participant": token}).json()
                        if pair["done"]:
                            continue
                        key = uuid.uuid4().hex
                        with lock:
                            sent[key] = (token, pair["pair_id"])
                        response = http.post("/study/api/answers", json={
                            "participant": token, "pair_id": pair["pair_id"], "idempotency_key": key,
                            "choices": ALL_A})
                        assert response.status_code == 200, response.text
                        with lock:
                            acknowledged.add(key)
                    except httpx.TransportError:
                        return        # the server is gone

    clients = [threading.Thread(target=vote_stream, args=(tokens[i::3],)) for i in range(3)]
    for thread in clients:
        thread.start()
    deadline = time.monotonic() + 120
    while len(acknowledged) < 10 and time.monotonic() < deadline:
        time.sleep(0.01)
    server.kill()
    stop.set()
    for thread in clients:
        thread.join(timeout=30)
    assert 10 <= len(acknowledged) < len(tokens) * screens, "the kill did not land mid-stream"

    store = StudyStore.open(db_url)
    stored = store.answers_by_key()
    assert acknowledged <= set(stored)                       # no acknowledged vote lost
    assert set(stored) <= set(sent)                          # nothing invented
    assert set(stored.values()) == {1}                       # none twice

    restarted = Server(study, cache, db_url, tmp_path / "server.log")
    with httpx.Client(base_url=restarted.base, timeout=10) as http:
        for key in sorted(set(sent) - acknowledged):         # the client retries what was never acknowledged
            token, pair_id = sent[key]
            response = http.post("/study/api/answers", json={"participant": token, "pair_id": pair_id,
                                                             "idempotency_key": key, "choices": ALL_A})
            assert response.status_code == 200, response.text
            assert response.json()["duplicate"] is (key in stored)
        for token in tokens:                                  # and the study completes
            while not (pair := http.get("/study/api/pair", params={"participant": token}).json())["done"]:
                assert http.post("/study/api/answers", json={"participant": token, "pair_id": pair["pair_id"],
                                                             "idempotency_key": uuid.uuid4().hex,
                                                             "choices": ALL_A}).status_code == 200
    restarted.kill()
    final = store.answers_by_key()
    assert set(final.values()) == {1} and len(final) == len(tokens) * screens
    rows = store.answer_rows(study.id)
    assert len({(r["participant"], r["position"]) for r in rows}) == len(rows) == len(tokens) * screens
    store.close()
