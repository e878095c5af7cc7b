"""The teaching web app (Starlette): the page's own assets and a JSON API over the server's one session,
behind a guard that lets in only the user's own page (docs/TEACH.md, "Who can use the server").

The guard, in the order it checks (every refusal is a 403 with the reason in plain text):
1. Host must name this machine (localhost, 127.0.0.1, [::1], or the --host given): a page that reaches
   the server through DNS rebinding sends its own name and is refused.
2. The token printed at start, as `?token=` (which also sets it as an HttpOnly SameSite=Strict cookie,
   one per port) or as that cookie.
3. A POST must say `Content-Type: application/json` (no HTML form can send that), come from this
   origin when it names one (`Origin`), and not be marked as coming from another page (`Sec-Fetch-Site`).
   Cookies are not port-isolated (a page on another port of 127.0.0.1 is "same-site" and gets the cookie),
   which is why 3 is needed beside 2.
"""

from __future__ import annotations

import ipaddress
import json
import math
import re
import secrets
import socket
import threading
import time
from collections.abc import Awaitable, Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from typing import Any

from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import JSONResponse, PlainTextResponse, Response
from starlette.routing import Route
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from idipsc.teach.check import MAX_SHOWN_TRIAL
from idipsc.teach.journal import DemoStore
from idipsc.teach.session import Config, PolicyVersion, Session, TeachError

MAX_BODY = 4096  # bytes: every request of the page is a few dozen; anything larger is refused unread
MAX_FIELDS = 8
MAX_STRING = 64
COOKIE_PREFIX = "idipsc_teach_"
LOCAL_HOSTS = frozenset({"localhost", "127.0.0.1", "[::1]"})
WILDCARD_HOSTS = frozenset({"0.0.0.0", "::", "[::]"})
# A tab that has sent nothing for this long (the page polls every second) has been closed or put to sleep:
# another tab may then take the session without asking.
STALE_TAB = 5.0
_TAB = re.compile(r"[A-Za-z0-9_-]{1,64}")
_ASSETS = {"/": ("index.html", "text/html; charset=utf-8"),
           "/app.js": ("app.js", "text/javascript; charset=utf-8"),
           "/style.css": ("style.css", "text/css; charset=utf-8")}
# The page needs nothing from elsewhere: the browser is told so, which also keeps it offline-proof.
_CSP = "default-src 'self'; img-src 'self' data:; object-src 'none'; base-uri 'none'; frame-ancestors 'none'"
# On every response: no sniffing, no Referer (the page's URL may hold the token), no embedding or reading
# by other origins, no window of another origin holding on to ours.
_ALWAYS = ((b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer"),
           (b"cross-origin-resource-policy", b"same-origin"), (b"cross-origin-opener-policy", b"same-origin"),
           (b"x-frame-options", b"DENY"))

Handler = Callable[[Session, dict[str, Any]], object]


# -- who may connect ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Access:
    """What the guard lets in: the token and the names this server answers to."""

    token: str
    hosts: frozenset[str]
    any_ip: bool = False  # --host 0.0.0.0: also any IP address (rebinding needs a name, never an address)

    @classmethod
    def for_host(cls, host: str, token: str | None = None) -> Access:
        """The access of a server listening on `host` (the --host option), with a new token unless given."""
        name = _bracketed(host.strip().lower())
        hosts = set(LOCAL_HOSTS)
        wildcard = name in WILDCARD_HOSTS
        if wildcard:
            hosts |= {socket.gethostname().lower(), socket.getfqdn().lower()}
        else:
            hosts.add(name)
        return cls(token or secrets.token_urlsafe(24), frozenset(hosts), wildcard)

    def allows_host(self, name: str) -> bool:
        return name in self.hosts or (self.any_ip and _is_ip(name))


def _bracketed(name: str) -> str:
    """IPv6 addresses as Host headers spell them: in brackets."""
    return f"[{name}]" if ":" in name and not name.startswith("[") else name


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name.strip("[]"))
    except ValueError:
        return False
    return True


def host_name(header: str) -> tuple[str, int | None] | None:
    """A Host header's name (lower case, IPv6 in brackets) and port; None if it is not one."""
    header = header.strip().lower()
    m = re.fullmatch(r"(\[[0-9a-f:.]+\]|[a-z0-9.-]+)(?::(\d{1,5}))?", header)
    if m is None:
        return None
    return m.group(1), int(m.group(2)) if m.group(2) else None


def cookie_name(port: int | None) -> str:
    """One cookie per port: browsers share cookies across the ports of a host, and two teaching servers
    on one machine must not overwrite each other's."""
    return f"{COOKIE_PREFIX}{port or 80}"


def _refusal(request: Request, access: Access) -> tuple[str | None, bool]:
    """Why the guard refuses this request (None: it does not), and whether to set the token's cookie."""
    raw = request.headers.get("host", "")
    host = host_name(raw)
    if host is None or not access.allows_host(host[0]):
        names = ", ".join(sorted(access.hosts))
        return (f"this teaching server answers only to {names} (any port), not to the Host {raw!r}; "
                "a page that reaches it under another name is refused (DNS rebinding)"), False
    given = request.query_params.get("token")
    cookie = request.cookies.get(cookie_name(host[1]))
    if given is not None and not secrets.compare_digest(given.encode(), access.token.encode()):
        return "wrong token: open the address `idipsc teach` printed when it started", False
    if given is None and (cookie is None or not secrets.compare_digest(cookie.encode(), access.token.encode())):
        has = "a token that is not this server's" if cookie is not None else "no token"
        return (f"the request has {has}: open the address `idipsc teach` printed when it started "
                "(it ends in ?token=…); a restarted server has a new token"), False
    if request.method not in ("GET", "HEAD"):
        post = _post_refusal(request, raw)
        if post is not None:
            return post, False
    elif request.url.path.startswith("/api/"):
        site = request.headers.get("sec-fetch-site")
        if site is not None and site not in ("same-origin", "none"):
            return f"the API answers only this server's own page, not a request from a {site} page", False
    return None, given is not None and cookie != access.token


def _post_refusal(request: Request, host: str) -> str | None:
    """Why a state-changing request is refused: only the page's own fetch() calls get through."""
    media = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if media != "application/json":
        shown = media or "none"
        return (f"a request that changes anything must have Content-Type: application/json, not {shown} "
                "(HTML forms of other pages cannot send that)")
    origin = request.headers.get("origin")
    if origin is not None and origin.lower() != f"http://{host.strip().lower()}":
        return f"a request from the page {origin!r} may not change this session: only http://{host} may"
    site = request.headers.get("sec-fetch-site")
    if site is not None and site != "same-origin":
        return f"a request from a {site} page may not change this session (Sec-Fetch-Site: {site})"
    return None


class Guard:
    """The ASGI middleware that applies `_refusal` to every request before the app sees it."""

    def __init__(self, app: ASGIApp, access: Access) -> None:
        self.app = app
        self.access = access

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "websocket":  # the page uses none: nothing to let in
            await send({"type": "websocket.close", "code": 1008})
            return
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        request = Request(scope)
        why, set_cookie = _refusal(request, self.access)
        extra = list(_ALWAYS)
        if set_cookie:
            host = host_name(request.headers.get("host", ""))
            name = cookie_name(host[1] if host else None)
            extra.append((b"set-cookie", f"{name}={self.access.token}; HttpOnly; SameSite=Strict; Path=/".encode()))

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                message["headers"] = [*message.get("headers", []), *extra]
            await send(message)

        if why is not None:
            refused = PlainTextResponse(f"403 Forbidden: {why}\n", 403, headers={"Cache-Control": "no-store"})
            await refused(scope, receive, send_with_headers)
            return
        await self.app(scope, receive, send_with_headers)


# -- which tab may change the session -------------------------------------------------------------------
class Control:
    """One tab controls the session; others watch it read-only until they take over (or it goes quiet).

    Requests that name no tab (scripts, tests) act directly: this keeps two tabs of one person from
    stepping on each other, it is not a security boundary (the token is).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.tab: str | None = None
        self._seen = 0.0

    def _live(self) -> bool:
        return self.tab is not None and time.monotonic() - self._seen < STALE_TAB

    def seen(self, tab: str | None) -> None:
        with self._lock:
            if tab is not None and tab == self.tab:
                self._seen = time.monotonic()

    def claim(self, tab: str, force: bool) -> bool:
        """Make `tab` the controlling tab if it is free (or `force`: a take-over); whether it is now."""
        with self._lock:
            if tab != self.tab and self._live() and not force:
                return False
            self.tab, self._seen = tab, time.monotonic()
            return True

    def leave(self, tab: str) -> None:
        """The controlling tab was closed: the session is free for another at once."""
        with self._lock:
            if tab == self.tab:
                self.tab = None

    def check(self, tab: str | None) -> None:
        if tab is not None and not self.claim(tab, force=False):
            raise TeachError(409, "another tab controls this session; this one only watches. "
                                  "Press \"Take over\" to control it here")

    def view(self, tab: str | None) -> dict[str, object]:
        with self._lock:
            return {"yours": tab is None or tab == self.tab, "free": not self._live()}


class Teacher:
    """The server's state: its configuration, the demonstrations, the starting policy and its one session
    (never evicted: every tab of every browser shows this one)."""

    def __init__(self, config: Config, store: DemoStore, base: PolicyVersion) -> None:
        self.config = config
        self.store = store
        self.base = base
        self.session = Session(config, store, base)
        self.control = Control()
        self.instance = secrets.token_hex(6)  # tells the page that the server it reconnected to is a new one


# -- the requests ---------------------------------------------------------------------------------------
def _no_constant(name: str) -> object:
    raise ValueError(f"{name} is not a number")


async def _read(request: Request) -> bytes:
    length = request.headers.get("content-length")
    if length is not None and (not length.isdigit() or int(length) > MAX_BODY):
        raise TeachError(413, f"the request body is larger than {MAX_BODY} bytes")
    data = b""
    async for chunk in request.stream():
        data += chunk
        if len(data) > MAX_BODY:
            raise TeachError(413, f"the request body is larger than {MAX_BODY} bytes")
    return data


def parse_body(data: bytes, allowed: frozenset[str]) -> dict[str, Any]:
    """A request's JSON object (empty body: {}): flat, small, with only the fields the request takes."""
    if not data.strip():
        return {}
    try:
        value = json.loads(data, parse_constant=_no_constant)
    except RecursionError:
        raise TeachError(400, "the request body is nested too deeply: it must be a flat JSON object") from None
    except (ValueError, UnicodeDecodeError):
        raise TeachError(400, "the request body is not JSON") from None
    if not isinstance(value, dict):
        raise TeachError(400, f"the request body must be a JSON object, not {type(value).__name__}")
    if len(value) > MAX_FIELDS:
        raise TeachError(400, f"the request body has {len(value)} fields; no request takes more than {MAX_FIELDS}")
    for key, v in value.items():
        if key not in allowed:
            takes = ", ".join(sorted(allowed)) or "no fields"
            raise TeachError(400, f"unknown field {key[:MAX_STRING]!r}; this request takes {takes}")
        if isinstance(v, dict | list):
            kind = "object" if isinstance(v, dict) else "list"
            raise TeachError(400, f"field {key!r} must be a plain value (a number, a string, true or false), "
                                  f"not a nested {kind}")
        if isinstance(v, str) and len(v) > MAX_STRING:
            raise TeachError(400, f"field {key!r} is longer than {MAX_STRING} characters")
        if isinstance(v, float) and not math.isfinite(v):
            raise TeachError(400, f"field {key!r} must be a finite number")
    return value


def _int(data: Mapping[str, Any], key: str, default: int | None = None) -> int:
    v = data.get(key, default)
    if v is None:
        raise TeachError(400, f"missing field {key!r}")
    if isinstance(v, bool) or not isinstance(v, int):
        raise TeachError(400, f"field {key!r} must be an integer, not {json.dumps(v)}")
    return v


def _field(data: Mapping[str, Any], key: str, kind: type, what: str) -> Any:
    if key not in data:
        raise TeachError(400, f"missing field {key!r}")
    v = data[key]
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        v = float(v)
    if not isinstance(v, kind) or (kind is not bool and isinstance(v, bool)):
        raise TeachError(400, f"field {key!r} must be {what}, not {json.dumps(v)}")
    return v


def _tab(value: object) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str) or not _TAB.fullmatch(value):
        raise TeachError(400, "field 'tab' must be 1 to 64 letters, digits, - or _")
    return value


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
    if not 0 <= trial <= MAX_SHOWN_TRIAL:
        raise TeachError(400, f"trial must be between 0 and {MAX_SHOWN_TRIAL}, not {trial}")
    s.restart(trial)


# Each request with the fields it takes ("tab" besides: which tab sends it).
_ACTIONS: dict[str, tuple[Handler | None, tuple[str, ...] | None]] = {
    "tick": (lambda s, d: s.tick() and None, ()),
    "play": (_play, ("playing",)),
    "speed": (_speed, ("speed",)),
    "step": (_step, ("n",)),
    "rewind": (_rewind, ("step",)),
    "label": (_label, ("action",)),
    "release": (lambda s, d: s.release(), ()),
    "restart": (_restart, ("trial",)),
    "repair": (lambda s, d: s.start_repair(), ()),
    "undo": (lambda s, d: s.undo(), ()),
}
_OTHERS: dict[str, tuple[str, ...]] = {"save": (), "claim": ("force",), "leave": ()}


def _json(payload: Mapping[str, Any], status: int = 200) -> JSONResponse:
    return JSONResponse(dict(payload), status_code=status, headers={"Cache-Control": "no-store"})


def _view(teacher: Teacher, tab: str | None) -> dict[str, Any]:
    return {**teacher.session.view(), "control": teacher.control.view(tab), "server": teacher.instance}


def create_app(teacher: Teacher, access: Access) -> ASGIApp:
    """The ASGI app of a teaching server: the guard in front of the page and its API."""
    static = resources.files("idipsc.teach") / "static"

    def asset(path: str) -> Callable[[Request], Awaitable[Response]]:
        name, media = _ASSETS[path]

        async def serve(request: Request) -> Response:
            return Response((static / name).read_bytes(), media_type=media,
                            headers={"Content-Security-Policy": _CSP, "Cache-Control": "no-cache"})

        return serve

    async def state(request: Request) -> Response:
        tab = _tab(request.query_params.get("tab"))
        teacher.control.seen(tab)  # a heartbeat: the controlling tab is still open
        return _json(_view(teacher, tab))

    async def frame(request: Request) -> Response:
        raw = request.query_params.get("step", "")
        if not re.fullmatch(r"\d{1,7}", raw):
            raise TeachError(400, f"step must be a step number, not {raw[:MAX_STRING]!r}")
        return _json(teacher.session.frame(int(raw)))

    async def act(request: Request) -> Response:
        name = request.path_params["name"]
        handler, fields = _ACTIONS.get(name, (None, _OTHERS.get(name)))
        if fields is None:
            raise TeachError(404, f"no such request /api/{name}; the page knows "
                                  f"{', '.join(sorted([*_ACTIONS, *_OTHERS]))}")
        data = parse_body(await _read(request), frozenset({"tab", *fields}))
        tab = _tab(data.get("tab"))
        s = teacher.session
        if name in ("claim", "leave"):
            if tab is None:
                raise TeachError(400, f"missing field 'tab': which tab {'takes' if name == 'claim' else 'leaves'} "
                                      "the session")
            if name == "leave":
                teacher.control.leave(tab)
            else:
                force = _field(data, "force", bool, "true or false") if "force" in data else False
                teacher.control.claim(tab, force)
            return _json(_view(teacher, tab))
        teacher.control.check(tab)
        if name == "save":
            try:
                saved = s.save()
            except OSError as exc:
                raise TeachError(500, f"could not save: {exc}") from None
            return _json({**_view(teacher, tab), "saved": saved})
        assert handler is not None
        handler(s, data)
        return _json(_view(teacher, tab), 202 if name == "repair" else 200)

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
        Route("/api/frame", frame, methods=["GET"]),
        Route("/api/{name:str}", act, methods=["POST"]),
    ]
    app = Starlette(routes=routes, exception_handlers={TeachError: teach_error, HTTPException: http_error,
                                                       Exception: internal})
    return Guard(app, access)
