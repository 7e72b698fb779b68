"""Study-test helpers, in one place: a synthetic `files` study, a throwaway PostgreSQL
server, fresh databases and `python -m smoogpt study serve` in a child process. The
fixtures built on them (postgres_server, db_url, prepared) are in conftest.py.

PostgreSQL: `SMOOGPT_TEST_POSTGRES_URL` (set by .ci/run, which starts a server) names a
server whose user may create databases; without it the tests start a private throwaway
server with the installed initdb/pg_ctl (as the `postgres` user when run as root). When
neither works the PostgreSQL cases are skipped with the reason, except under CI (env CI
set), where they fail instead."""

from __future__ import annotations

import json
import os
import pwd
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from glob import glob
from pathlib import Path

import httpx
import numpy as np
import sqlalchemy as sa

from smoogpt.render import synthetic_walk
from tests.tiny import free_port

REPO = Path(__file__).resolve().parents[1]
POSTGRES_ENV = "SMOOGPT_TEST_POSTGRES_URL"
ADMIN_TOKEN = "admin-token-for-tests-0123456789"
CRITERIA = ("content", "style", "realism")


def make_files_study(folder: Path, prompts=("walk", "wave", "kick"), pairs=3, checks=2, extra: dict | None = None) -> Path:
    """A study of two `files` methods on synthetic 1-second walks (no real data, no model):
    method x's clips walk forward, method y's play the walk backwards."""
    folder.mkdir(parents=True, exist_ok=True)
    walk = synthetic_walk(20)
    for n, prompt in enumerate(prompts):
        np.save(folder / f"x_{prompt}.npy", walk + 0.01 * n)
        np.save(folder / f"y_{prompt}.npy", walk[::-1] + 0.01 * n)
    definition = {
        "id": "files-study", "title": "Synthetic study", "seconds": 1.0, "video_size": [160, 128],
        "pairs_per_participant": pairs, "attention_checks": checks,
        "methods": {"x": {"files": {p: f"x_{p}.npy" for p in prompts}, "label": "forward"},
                    "y": {"files": {p: f"y_{p}.npy" for p in prompts}, "label": "backward"}},
        "prompts": [{"id": p, "content": f"a person does {p}", "style": "old"} for p in prompts],
        **(extra or {}),
    }
    path = folder / "study.json"
    path.write_text(json.dumps(definition))
    return path


def _postgres_binaries() -> Path | None:
    found = shutil.which("initdb")
    if found:
        return Path(found).resolve().parent
    candidates = sorted(glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(p.split("/")[4]))
    return Path(candidates[-1]).parent if candidates else None


class PrivatePostgres:
    """A throwaway PostgreSQL cluster in a temp folder, listening on 127.0.0.1 only."""

    def __init__(self):
        self.bin = _postgres_binaries()
        if self.bin is None:
            raise RuntimeError("no initdb found (apt-get install postgresql)")
        self.root = Path(tempfile.mkdtemp(prefix="smoogpt-test-pg-"))
        self.as_user: list[str] = []
        if os.geteuid() == 0:   # PostgreSQL refuses to run as root
            try:
                user = pwd.getpwnam("postgres")
            except KeyError:
                raise RuntimeError("running as root and there is no 'postgres' user to run the server") from None
            os.chown(self.root, user.pw_uid, user.pw_gid)
            self.as_user = ["runuser", "-u", "postgres", "--"]
        self.port = free_port()
        data = self.root / "data"
        self._run("initdb", "-D", str(data), "-A", "trust", "-U", "postgres", "--no-sync", "-E", "UTF8")
        self._run("pg_ctl", "-D", str(data), "-l", str(self.root / "log"), "-w", "-t", "60",
                  "-o", f"-h 127.0.0.1 -p {self.port} -k {self.root} -c fsync=off", "start")
        self.url = f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/postgres"

    def _run(self, tool: str, *args: str) -> None:
        result = subprocess.run([*self.as_user, str(self.bin / tool), *args], capture_output=True, text=True,
                                timeout=120)
        if result.returncode:
            raise RuntimeError(f"{tool} failed: {result.stderr.strip() or result.stdout.strip()}")

    def stop(self) -> None:
        try:
            self._run("pg_ctl", "-D", str(self.root / "data"), "-m", "immediate", "-w", "stop")
        finally:
            shutil.rmtree(self.root, ignore_errors=True)


def fresh_database(kind: str, tmp_path: Path, request) -> str:
    """A URL of an empty database of `kind` ("sqlite" or "postgresql")."""
    if kind == "sqlite":
        return f"sqlite:///{tmp_path / 'study.sqlite'}"
    admin_url = request.getfixturevalue("postgres_server")
    name = f"smoogpt_study_{uuid.uuid4().hex[:12]}"
    admin = sa.create_engine(admin_url, isolation_level="AUTOCOMMIT")
    with admin.connect() as db:
        db.execute(sa.text(f'CREATE DATABASE "{name}"'))

    def drop():
        with admin.connect() as db:
            db.execute(sa.text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()

    request.addfinalizer(drop)
    return sa.engine.make_url(admin_url).set(database=name).render_as_string(hide_password=False)


class Server:
    """`python -m smoogpt study serve` in a child process on a free 127.0.0.1 port."""

    def __init__(self, study, cache: Path, url: str, log: Path):
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        env = {**os.environ, "SMOOGPT_STUDY_ADMIN_TOKEN": ADMIN_TOKEN, "OMP_NUM_THREADS": "1",
               "NO_PROXY": "127.0.0.1,localhost", "no_proxy": "127.0.0.1,localhost"}
        self.log = log.open("ab")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "smoogpt", "study", "serve", str(study.source), "--db", url, "--cache",
             str(cache), "--port", str(self.port)], cwd=REPO, env=env, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise AssertionError(f"the server exited with {self.process.returncode}: {log.read_text()[-2000:]}")
            try:
                if httpx.get(self.base + "/study/", timeout=2).status_code == 200:
                    return
            except httpx.TransportError:
                time.sleep(0.2)
        self.process.kill()
        raise AssertionError(f"the server did not answer within 90 s: {log.read_text()[-2000:]}")

    def kill(self) -> None:
        os.kill(self.process.pid, signal.SIGKILL)
        self.process.wait(timeout=30)
        self.log.close()
