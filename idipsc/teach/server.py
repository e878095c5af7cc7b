"""The teaching web app (Starlette): the page's own assets and a JSON API over one session per browser."""

from __future__ import annotations

import json
import secrets
import threading
import time
from collections.abc import Awaitable, Callable
from importlib import resources
from typing import Any

from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

from idipsc.teach.journal import DemoStore
from idipsc.teach.session import Config, PolicyVersion, Session, TeachError

MAX_BODY = 4096  # bytes: every request of the page is a few dozen; anything larger is refused unread
MAX_SESSIONS = 8  # worlds kept at once; the least recently used idle one makes room for a new browser
COOKIE = "idipsc_teach"
_ASSETS = {"/": ("index.html", "text/html; charset=utf-8"),
           "/app.js": ("app.js", "text/javascript; charset=utf-8"),
           "/style.css": ("style.css", "text/css; charset=utf-8")}
# The page needs nothing from elsewhere: the browser is told so, which also keeps it offline-proof.
_CSP = "default-src 'self'; img-src 'self' data:; object-src 'none'; base-uri 'none'; frame-ancestors 'none'"

Handler = Callable[[Session, dict[str, Any]], object]


class Teacher:
    """The server's state: its configuration, the demonstrations, the starting policy and the sessions."""

    def __init__(self, config: Config, store: DemoStore, base: PolicyVersion) -> None:
        self.config = config
        self.store = store
        self.base = base
        self.sessions: dict[str, Session] = {}
        self._lock = threading.Lock()

    def session(self, token: str | None) -> tuple[Session, str | None]:
        """The browser's session, or a new one (then also the token to set as its cookie)."""
        with self._lock:
            if token is not None and token in self.sessions:
                s = self.sessions[token]
                s.last_used = time.monotonic()
                return s, None
            if len(self.sessions) >= MAX_SESSIONS:
                idle = [(s.last_used, k) for k, s in self.sessions.items() if s.job.state != "running"]
                if not idle:
                    raise TeachError(503, "too many browser sessions are repairing at once; try again soon")
                del self.sessions[min(idle)[1]]
            new = secrets.token_urlsafe(16)
            s = Session(self.config, self.store, self.base)
            self.sessions[new] = s
            return s, new


async def _body(request: Request) -> dict[str, Any]:
    """The request's JSON object (empty body: {}), read with a size limit."""
    length = request.headers.get("content-length")
    if length is not None and (not length.isdigit() or int(length) > MAX_BODY):
        raise TeachError(413, f"the request body is larger than {MAX_BODY} bytes")
    data = b""
    async for chunk in request.stream():
        data += chunk
        if len(data) > MAX_BODY:
            raise TeachError(413, f"the request body is larger than {MAX_BODY} bytes")
    if not data.strip():
        return {}
    try:
        value = json.loads(data)
    except (ValueError, UnicodeDecodeError):
        raise TeachError(400, "the request body is not JSON") from None
    if not isinstance(value, dict):
        raise TeachError(400, "the request body must be a JSON object")
    return value


def _int(data: dict[str, Any], key: str, default: int | None = None) -> int:
    v = data.get(key, default)
    if v is None:
        raise TeachError(400, f"missing field {key!r}")
    if isinstance(v, bool) or not isinstance(v, int):
        raise TeachError(400, f"field {key!r} must be an integer, not {json.dumps(v)}")
    return v


def _field(data: dict[str, Any], key: str, kind: type, what: str) -> Any:
    if key not in data:
        raise TeachError(400, f"missing field {key!r}")
    v = data[key]
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        v = float(v)
    if not isinstance(v, kind) or (kind is not bool and isinstance(v, bool)):
        raise TeachError(400, f"field {key!r} must be {what}, not {json.dumps(v)}")
    return v


def _play(s: Session, d: dict[str, Any]) -> None:
    s.set_playing(_field(d, "playing", bool, "true or false"))


def _speed(s: Session, d: dict[str, Any]) -> None:
    s.set_speed(_field(d, "speed", float, "a number"))


def _step(s: Session, d: dict[str, Any]) -> None:
    with s.lock:
        if s.playing:
            raise TeachError(409, "pause first to step one at a time")
        s.advance(_int(d, "n", 1))


def _rewind(s: Session, d: dict[str, Any]) -> None:
    s.rewind(_int(d, "step"))


def _label(s: Session, d: dict[str, Any]) -> None:
    s.label(_field(d, "action", str, "an action name"))


def _restart(s: Session, d: dict[str, Any]) -> None:
    trial = _int(d, "trial", s.trial)
    if not 0 <= trial < 1_000_000:
        raise TeachError(400, f"trial must be between 0 and 999999, not {trial}")
    s.restart(trial)


_ACTIONS: dict[str, Handler] = {
    "tick": lambda s, d: s.tick() and None,
    "play": _play,
    "speed": _speed,
    "step": _step,
    "rewind": _rewind,
    "label": _label,
    "release": lambda s, d: s.release(),
    "restart": _restart,
    "repair": lambda s, d: s.start_repair(),
    "undo": lambda s, d: s.undo(),
}


def _json(payload: dict[str, Any], status: int = 200, cookie: str | None = None) -> JSONResponse:
    resp = JSONResponse(payload, status_code=status, headers={"Cache-Control": "no-store"})
    if cookie is not None:
        resp.set_cookie(COOKIE, cookie, httponly=True, samesite="strict")
    return resp


def create_app(teacher: Teacher) -> Starlette:
    """The ASGI app of a teaching server."""
    static = resources.files("idipsc.teach") / "static"

    def asset(path: str) -> Callable[[Request], Awaitable[Response]]:
        name, media = _ASSETS[path]

        async def serve(request: Request) -> Response:
            return Response((static / name).read_bytes(), media_type=media,
                            headers={"Content-Security-Policy": _CSP, "Cache-Control": "no-cache"})

        return serve

    async def state(request: Request) -> Response:
        s, cookie = teacher.session(request.cookies.get(COOKIE))
        return _json(s.view(), cookie=cookie)

    async def act(request: Request) -> Response:
        name = request.path_params["name"]
        handler = _ACTIONS.get(name)
        if handler is None:
            raise TeachError(404, f"no such request /api/{name}; the page knows {', '.join(sorted(_ACTIONS))}")
        data = await _body(request)
        s, cookie = teacher.session(request.cookies.get(COOKIE))
        handler(s, data)
        status = 202 if name == "repair" else 200
        return _json(s.view(), status, cookie)

    async def save(request: Request) -> Response:
        await _body(request)
        s, cookie = teacher.session(request.cookies.get(COOKIE))
        try:
            saved = s.save()
        except OSError as exc:
            raise TeachError(500, f"could not save: {exc}") from None
        return _json({**s.view(), "saved": saved}, cookie=cookie)

    async def teach_error(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, TeachError)
        return _json({"error": exc.message}, exc.status)

    async def http_error(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, HTTPException)
        return _json({"error": str(exc.detail)}, exc.status_code)

    async def internal(request: Request, exc: Exception) -> Response:
        # A bug must cost one request, never the server (and the user's world with it).
        return _json({"error": f"internal error: {type(exc).__name__}: {exc}"}, 500)

    routes = [Route(p, asset(p), methods=["GET"]) for p in _ASSETS]
    routes += [
        Route("/api/state", state, methods=["GET"]),
        Route("/api/save", save, methods=["POST"]),
        Route("/api/{name:str}", act, methods=["POST"]),
    ]
    return Starlette(routes=routes, exception_handlers={TeachError: teach_error, HTTPException: http_error,
                                                        Exception: internal})
