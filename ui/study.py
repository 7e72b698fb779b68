"""The study server: the participant page (/study/) and the token-protected admin page.

    python -m smoogpt study serve STUDY_FILE [--db URL] [--host 127.0.0.1] [--port 7861]

    app = build_study_app(study, store, cache_dir, manifest, admin_token)   # a FastAPI app
    serve(app, host="127.0.0.1", port=7861)

A plain FastAPI app rather than a Gradio page: every vote is one JSON request that carries
an idempotency key and gets an exact status code back (200 recorded or already recorded,
400 bad input, 404 unknown id, 409 replayed, 413 too large), which retries, the durability
test and several replicas behind a load balancer need; Gradio's event queue is not built
for that. The page itself is server-rendered HTML with a few lines of JavaScript.

Participants are identified by a random token in the URL (`/study/?pid=...`) and a cookie,
so a reload resumes at their first unanswered pair. They see clips by content hash only:
no method names, no other participant's answers. The admin page and the CSV download need
the admin token (`Authorization: Bearer TOKEN`, or `/study/admin?token=TOKEN` once, which
sets an HttpOnly cookie).
"""

from __future__ import annotations

import hmac
import json
import logging
import re
import secrets
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, PlainTextResponse, RedirectResponse
from jinja2 import Environment, FileSystemLoader, select_autoescape
from starlette.concurrency import run_in_threadpool

from smoogpt.errors import InputError
from smoogpt.study.clips import ClipManifest, clip_path
from smoogpt.study.definition import Study
from smoogpt.study.report import answers_csv, attention_failures, build_report, json_rates
from smoogpt.study.storage import MAX_COMMENT_CHARS, StudyStorageError, StudyStore

logger = logging.getLogger(__name__)

TEMPLATES = Path(__file__).resolve().parent / "study_templates"
PARTICIPANT_COOKIE = "smoogpt_study_pid"
ADMIN_COOKIE = "smoogpt_study_admin"
MAX_BODY_BYTES = 32 * 1024     # a comment of MAX_COMMENT_CHARS in any script fits with room to spare
_CLIP_NAME = re.compile(r"^([0-9a-f]{64})\.mp4$")


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


async def _json_body(request: Request) -> dict:
    """The request's JSON object, read up to MAX_BODY_BYTES (InputError with status 413 beyond)."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > MAX_BODY_BYTES:
        raise _TooLarge()
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_BODY_BYTES:
            raise _TooLarge()
    try:
        value = json.loads(body or b"{}")
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise InputError("the request body must be JSON") from None
    if not isinstance(value, dict):
        raise InputError("the request body must be a JSON object")
    return value


class _TooLarge(InputError):
    def __init__(self):
        super().__init__(f"the request is larger than {MAX_BODY_BYTES // 1024} KB; comments are limited to "
                         f"{MAX_COMMENT_CHARS} characters")


def build_study_app(study: Study, store: StudyStore, cache_dir: str | Path, manifest: ClipManifest,
                    admin_token: str) -> FastAPI:
    """The participant and admin pages and their JSON API, under /study."""
    if len(admin_token) < 16:
        raise InputError("the admin token must be at least 16 characters long")
    cache_dir = Path(cache_dir)
    clip_keys = manifest.keys()
    templates = Environment(loader=FileSystemLoader(TEMPLATES), autoescape=select_autoescape(["html"]))
    criteria = [{"id": c.id, "question": c.question} for c in study.criteria]
    app = FastAPI(title=f"SMooGPT study: {study.title}", docs_url=None, redoc_url=None, openapi_url=None)

    def page(name: str, status: int = 200, **values) -> HTMLResponse:
        html = templates.get_template(name).render(study=study, **values)
        return HTMLResponse(html, status_code=status, headers={"Cache-Control": "no-store"})

    def describe(prompt_id: str) -> dict:
        prompt = study.prompt(prompt_id)
        reference = manifest.references.get(prompt_id)
        return {"content": prompt.content, "style": prompt.style,
                "style_clip": f"/study/clips/{reference}.mp4" if reference else None}

    def pair_json(token: str) -> dict:
        pair = store.next_pair(token)
        if pair is None:
            answered, total = store.progress_of(token)
            return {"done": True, "answered": answered, "total": total}
        return {"done": False, "pair_id": pair.public_id, "number": pair.position + 1, "total": pair.total,
                "clips": {"A": f"/study/clips/{pair.clip_a}.mp4", "B": f"/study/clips/{pair.clip_b}.mp4"},
                "prompt": describe(pair.prompt_id), "criteria": criteria,
                "max_comment_chars": MAX_COMMENT_CHARS}

    @app.exception_handler(InputError)
    async def _input_error(request: Request, error: InputError):
        status = 413 if isinstance(error, _TooLarge) else getattr(error, "status", 400)
        return _error(status, str(error))

    @app.get("/")
    def root():
        return RedirectResponse("/study/", status_code=303)

    @app.get("/study/", response_class=HTMLResponse)
    def participant_page(request: Request, pid: str | None = None):
        token = pid or request.cookies.get(PARTICIPANT_COOKIE)
        if token and store.participant_exists(token):
            if pid is None:
                return RedirectResponse(f"/study/?pid={token}", status_code=303)
            state = pair_json(token)
            if state["done"]:
                return page("study_done.html", total=state["total"])
            return page("study_pair.html", pid=token, pair=state, idempotency_key=secrets.token_urlsafe(18))
        notice = "That participant link is not known here; you can start the study below." if pid else None
        return page("study_consent.html", notice=notice, status=404 if pid else 200)

    @app.post("/study/api/participants")
    async def start(request: Request):
        body = await _json_body(request)
        if body.get("consent") is not True:
            raise InputError("please confirm that you agree to take part (consent: true)")
        token = await run_in_threadpool(store.create_participant, study, manifest)
        response = JSONResponse({"participant": token, "url": f"/study/?pid={token}"})
        response.set_cookie(PARTICIPANT_COOKIE, token, max_age=60 * 60 * 24 * 30, httponly=True, samesite="lax",
                            path="/study")
        return response

    @app.get("/study/api/pair")
    def current_pair(participant: str):
        return pair_json(participant)

    @app.post("/study/api/answers")
    async def answer(request: Request):
        body = await _json_body(request)
        unknown = sorted(set(body) - {"participant", "pair_id", "idempotency_key", "choices", "comment"})
        if unknown:
            raise InputError(f"unknown field(s) {unknown}")
        receipt = await run_in_threadpool(store.record_answer, body.get("participant"), body.get("pair_id"),
                                          body.get("idempotency_key"), body.get("choices"), study.criterion_ids,
                                          body.get("comment"))
        return {"recorded": True, "duplicate": receipt.duplicate, "answered": receipt.answered,
                "total": receipt.total, "done": receipt.completed}

    @app.get("/study/clips/{name}")
    def clip(name: str):
        match = _CLIP_NAME.match(name)
        if match is None or match.group(1) not in clip_keys:
            return _error(404, "no such clip")
        return FileResponse(clip_path(cache_dir, match.group(1)), media_type="video/mp4",
                            headers={"Cache-Control": "public, max-age=86400, immutable"})

    # --- admin -----------------------------------------------------------------------------
    def authorised(request: Request) -> bool:
        header = request.headers.get("authorization", "")
        offered = header[7:] if header.lower().startswith("bearer ") else request.cookies.get(ADMIN_COOKIE, "")
        return bool(offered) and hmac.compare_digest(offered.encode(), admin_token.encode())

    def refuse() -> HTMLResponse:
        return page("study_admin_login.html", status=401)

    @app.get("/study/admin", response_class=HTMLResponse)
    def admin(request: Request, token: str | None = None):
        if token is not None:
            if not hmac.compare_digest(token.encode(), admin_token.encode()):
                return refuse()
            response = RedirectResponse("/study/admin", status_code=303)
            response.set_cookie(ADMIN_COOKIE, token, httponly=True, samesite="strict", path="/study/admin")
            return response
        if not authorised(request):
            return refuse()
        rows = store.answer_rows(study.id)
        people = store.participant_rows(study.id)
        failures = attention_failures(rows)
        report = build_report(study, rows, people, include_incomplete=True)
        for person in people:
            person["failed_checks"] = failures.get(person["participant"], 0)
        return page("study_admin.html", people=people, report=report)

    @app.get("/study/admin/answers.csv")
    def admin_csv(request: Request):
        if not authorised(request):
            return PlainTextResponse("admin token required", status_code=401)
        report = build_report(study, store.answer_rows(study.id), store.participant_rows(study.id),
                              include_incomplete=True)
        return PlainTextResponse(answers_csv(report), media_type="text/csv",
                                 headers={"Content-Disposition": f'attachment; filename="{study.id}-answers.csv"'})

    @app.get("/study/admin/progress.json")
    def admin_progress(request: Request):
        if not authorised(request):
            return _error(401, "admin token required")
        rows, people = store.answer_rows(study.id), store.participant_rows(study.id)
        report = build_report(study, rows, people, include_incomplete=True)
        # json_rates: a comparison nobody has answered yet has no win rate (null, not NaN, which is no JSON).
        return {"participants": report.participants, "win_rates_so_far": json_rates(report)}

    return app


def serve(app: FastAPI, host: str = "127.0.0.1", port: int = 7861) -> None:
    """Run the app with uvicorn until interrupted."""
    import uvicorn

    uvicorn.run(app, host=host, port=port, log_level="warning", access_log=False)
