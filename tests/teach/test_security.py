"""The teaching server lets in only the user's own page: every refusal of the guard, over real HTTP.

Besides Starlette's test client, a real teaching server and a second server on another loopback port
(the "foreign page") show that a page of another origin cannot save over the `-o` file or press a
button, whether Chromium runs the page or its requests are replayed with the headers a browser sends.
"""

from __future__ import annotations

import re
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest
from conftest import ACCESS, BASE_URL, HAVE_CHROMIUM, TOKEN, chromium, client_of, make_teacher, running
from starlette.testclient import TestClient
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from idipsc.teach.server import MAX_BODY, Access, Teacher, cookie_name, create_app, host_name
from idipsc.teach.session import SOURCE_LABEL

JSON = {"content-type": "application/json"}


@pytest.fixture
def client(teacher: Teacher) -> TestClient:
    return client_of(teacher)


def refused(r: Any, words: str) -> None:
    assert r.status_code == 403, r.text
    assert r.headers["content-type"].startswith("text/plain") and r.text.startswith("403 Forbidden: ")
    assert words in r.text, r.text


# -- Host -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("host", ["evil.example", "evil.example:8765", "127.0.0.1.evil.example:8765",
                                  "localhost.evil.example", "10.0.0.7:8765", "localhost:8765 x", ""])
def test_a_foreign_host_is_refused(client: TestClient, host: str) -> None:
    for r in (client.get("/", headers={"host": host}), client.get("/api/state", headers={"host": host}),
              client.post("/api/step", json={"n": 1}, headers={"host": host})):
        refused(r, "answers only to")
    assert client.get("/api/state").json()["step"] == 0  # the POST never reached the session


@pytest.mark.parametrize("host", ["localhost:8765", "127.0.0.1:8765", "[::1]:8765"])
def test_the_local_names_are_accepted_on_their_own_port(teacher: Teacher, host: str) -> None:
    client = TestClient(create_app(teacher, ACCESS), base_url=f"http://{host}")
    try:
        r = client.get(f"/api/state?token={TOKEN}")
    except ValueError as exc:  # the oldest supported starlette's TestClient splits an IPv6 host at ':'
        if host.startswith("["):
            pytest.skip(f"this starlette's TestClient cannot send an IPv6 Host: {exc}")
        raise
    assert r.status_code == 200
    # the cookie is named after the port: two servers on one machine keep theirs apart
    assert r.headers["set-cookie"].startswith(f"{cookie_name(8765)}={TOKEN};")


def test_the_names_a_server_answers_to() -> None:
    assert host_name("[::1]:8765") == ("[::1]", 8765) and host_name("LocalHost") == ("localhost", None)
    assert host_name("a b") is None and host_name("x:y") is None
    named = Access.for_host("teach.lan", "t" * 20)
    assert named.allows_host("teach.lan") and named.allows_host("localhost") and not named.allows_host("evil.lan")
    assert not named.allows_host("192.168.1.5")
    anywhere = Access.for_host("0.0.0.0")
    assert anywhere.allows_host("192.168.1.5") and anywhere.allows_host("[fe80::1]")
    assert not anywhere.allows_host("evil.example")  # a name could be rebound; an address cannot
    assert len(anywhere.token) >= 32 and anywhere.token != Access.for_host("0.0.0.0").token


# -- the token ------------------------------------------------------------------------------------------
def test_no_token_no_entry(teacher: Teacher) -> None:
    client = client_of(teacher, token=False)
    for r in (client.get("/"), client.get("/app.js"), client.get("/api/state"),
              client.post("/api/save", json={}), client.get("/nothing-here")):
        refused(r, "no token")
    assert not teacher.config.policy_out.exists()


def test_a_wrong_token_is_refused(teacher: Teacher) -> None:
    client = client_of(teacher, token=False)
    refused(client.get("/?token=guess"), "wrong token")
    client.cookies.set(cookie_name(8765), "guess")
    refused(client.get("/api/state"), "not this server's")
    client.cookies.clear()
    client.cookies.set(cookie_name(9999), TOKEN)
    refused(client.get("/api/state"), "no token")  # another port's cookie
    client.cookies.set(cookie_name(8765), TOKEN)
    refused(client.get("/api/state?token=guess"), "wrong token")  # a wrong one is never overridden


def test_the_token_becomes_a_strict_httponly_cookie(teacher: Teacher) -> None:
    client = client_of(teacher, token=False)
    r = client.get(f"/?token={TOKEN}")
    assert r.status_code == 200 and "<canvas" in r.text
    cookie = r.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie and "Path=/" in cookie
    assert client.get("/api/state").status_code == 200  # the cookie alone is enough from now on
    again = client.get(f"/?token={TOKEN}")
    assert "set-cookie" not in again.headers
    assert again.headers["referrer-policy"] == "no-referrer" and again.headers["x-frame-options"] == "DENY"
    assert again.headers["cross-origin-resource-policy"] == "same-origin"


# -- who may change the session -------------------------------------------------------------------------
@pytest.mark.parametrize("origin", ["http://127.0.0.1:9999", "http://evil.example", "null",
                                    "https://127.0.0.1:8765", "http://localhost:8765"])
def test_a_cross_origin_post_is_refused(client: TestClient, origin: str) -> None:
    refused(client.post("/api/label", json={"action": "Pass"}, headers={"origin": origin}), "may not change")
    refused(client.post("/api/save", json={}, headers={"origin": origin}), "may not change")
    assert not client.get("/api/state").json()["labels"]


def test_the_own_origin_may_post(client: TestClient) -> None:
    r = client.post("/api/step", json={"n": 2}, headers={"origin": BASE_URL, "sec-fetch-site": "same-origin"})
    assert r.status_code == 200 and r.json()["step"] == 2


@pytest.mark.parametrize("site", ["cross-site", "same-site", "none"])
def test_a_post_marked_as_from_another_page_is_refused(client: TestClient, site: str) -> None:
    # No Origin: only a request that says it is not from another page (or says nothing) is let through.
    refused(client.post("/api/step", json={"n": 1}, headers={"sec-fetch-site": site}), "Sec-Fetch-Site")
    if site != "none":
        refused(client.get("/api/state", headers={"sec-fetch-site": site}), "only this server's own page")


@pytest.mark.parametrize("kind", ["text/plain", "application/x-www-form-urlencoded", "multipart/form-data",
                                  "application/json-patch+json", ""])
def test_form_content_types_are_refused(client: TestClient, teacher: Teacher, kind: str) -> None:
    headers = {"content-type": kind} if kind else {}
    for name, body in (("save", b'{"a":"="}'), ("label", b"action=Pass")):
        refused(client.post(f"/api/{name}", content=body, headers=headers), "Content-Type: application/json")
    assert not teacher.config.policy_out.exists() and not client.get("/api/state").json()["labels"]


def test_json_with_a_charset_is_json(client: TestClient) -> None:
    r = client.post("/api/step", content=b'{"n": 1}', headers={"content-type": "application/json; charset=utf-8"})
    assert r.status_code == 200


def test_nothing_but_get_and_post(client: TestClient) -> None:
    assert client.request("PUT", "/api/step", json={"n": 1}).status_code == 405
    refused(client.request("OPTIONS", "/api/save"), "Content-Type")  # a CORS preflight gets no CORS headers


# -- bad bodies -----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("body", "words"),
    [
        (b'{"n": {"a": 1}}', "not a nested object"),
        (b'{"n": [1]}', "not a nested list"),
        (b'{"n": ' + b"[" * 1500 + b"]" * 1500 + b"}", "nested too deeply"),
        (b"[" * 2000 + b"]" * 2000, "nested too deeply"),
        (b'{"n": "3"}', "must be an integer"),
        (b'{"n": 1e999}', "finite number"),
        (b'{"n": NaN}', "not JSON"),
        (b'{"n": 1, "a": 1, "b": 2, "c": 3, "d": 4, "e": 5, "f": 6, "g": 7, "h": 8}', "no request takes more"),
        (b'"just a string"', "must be a JSON object"),
        (b"\xff\xfe", "not JSON"),
    ],
)
def test_bad_json_is_a_400_with_a_reason(client: TestClient, body: bytes, words: str) -> None:
    r = client.post("/api/step", content=body, headers=JSON)
    assert r.status_code == 400 and words in r.json()["error"], r.text
    assert client.get("/api/state").json()["step"] == 0


def test_an_oversized_body_is_a_413(client: TestClient) -> None:
    r = client.post("/api/label", content=b'{"action": "' + b"x" * MAX_BODY + b'"}', headers=JSON)
    assert r.status_code == 413 and "larger than" in r.json()["error"]

    def chunks() -> Iterator[bytes]:  # no Content-Length: the limit holds while reading
        for _ in range(10):
            yield b" " * 1000

    r = client.post("/api/label", content=chunks(), headers=JSON)
    assert r.status_code == 413


# -- a page of another origin, for real -----------------------------------------------------------------
class Recorder:
    """The requests that reached the teaching server, and its answers (to show they were sent and refused)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app
        self.seen: list[tuple[str, str, int, str]] = []  # method, path, status, Origin

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def record(message: Message) -> None:
            if message["type"] == "http.response.start":
                origin = dict(scope["headers"]).get(b"origin", b"").decode()
                self.seen.append((scope["method"], scope["path"], message["status"], origin))
            await send(message)

        await self.app(scope, receive, record)


def foreign_page(teach: str) -> str:
    """What a page on another port of 127.0.0.1 can try: forms of every encoding (one even with the token,
    as if it had leaked), fetch() with and without CORS, and a beacon."""
    forms = [("save", "text/plain", '<input name=\'{"a":"\' value=\'"}\'>'),
             ("label", "application/x-www-form-urlencoded", '<input name="action" value="Pass">'),
             (f"save?token={TOKEN}", "multipart/form-data", '<input name="x" value="1">')]
    html = "".join(f'<iframe name="sink{i}"></iframe><form id="f{i}" method="POST" action="{teach}/api/{path}" '
                   f'enctype="{enc}" target="sink{i}">{inputs}</form>' for i, (path, enc, inputs) in enumerate(forms))
    script = f"""
      for (let i = 0; i < {len(forms)}; i++) document.getElementById("f" + i).submit();
      const u = "{teach}";
      Promise.allSettled([
        fetch(u + "/api/label", {{method: "POST", mode: "no-cors", credentials: "include",
                                  headers: {{"Content-Type": "text/plain"}}, body: '{{"action": "Pass"}}'}}),
        fetch(u + "/api/save", {{method: "POST", credentials: "include",
                                 headers: {{"Content-Type": "application/json"}}, body: "{{}}"}}),
        fetch(u + "/api/save?token={TOKEN}", {{method: "POST", mode: "no-cors", body: "{{}}"}}),
      ]).then(() => {{ navigator.sendBeacon(u + "/api/save", "{{}}");
                       setTimeout(() => {{ document.title = "tried"; }}, 1500); }});
    """
    return f"<!doctype html><html><body><h1>a page of another origin</h1>{html}<script>{script}</script></body></html>"


class _Foreign(BaseHTTPRequestHandler):
    page = ""

    def do_GET(self) -> None:  # the name http.server calls
        body = self.page.encode()
        self.send_response(200)
        self.send_header("Content-Type", "text/html; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args: Any) -> None:  # quiet
        pass


def _foreign_server(page: str) -> tuple[ThreadingHTTPServer, str]:
    handler = type("Handler", (_Foreign,), {"page": page})
    server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}"


def _assert_untouched(teacher: Teacher, rec: Recorder, foreign: str) -> None:
    assert not teacher.config.policy_out.exists()
    assert not teacher.store.labelled(SOURCE_LABEL) and not teacher.session.history
    theirs = [(m, p, status) for m, p, status, origin in rec.seen if origin == foreign]
    assert ("POST", "/api/save", 403) in theirs and ("POST", "/api/label", 403) in theirs  # sent, and refused
    assert all(status == 403 for _, _, status in theirs), theirs


def _replay(page: str, teach: str, foreign: str) -> None:
    """The foreign page's requests as a browser sends them: its Origin, the cookie (a page on another
    port is same-site, so SameSite=Strict does not keep it back) and the form's encoding."""
    port = int(teach.rsplit(":", 1)[1])
    browser = {"Origin": foreign, "Sec-Fetch-Site": "same-site", "Cookie": f"{cookie_name(port)}={TOKEN}"}
    forms = re.findall(r'action="([^"]+)" enctype="([^"]+)"', page)
    assert len(forms) == 3
    requests = [(url, {"Content-Type": enc, "Sec-Fetch-Mode": "navigate"}) for url, enc in forms]
    requests += [(f"{teach}/api/label", {"Content-Type": "text/plain", "Sec-Fetch-Mode": "no-cors"}),
                 (f"{teach}/api/save", {"Content-Type": "application/json", "Sec-Fetch-Mode": "cors"})]
    for url, headers in requests:
        req = urllib.request.Request(url, data=b'{"action": "Pass"}', headers={**browser, **headers}, method="POST")
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(req, timeout=10)
        assert err.value.code == 403


@pytest.mark.parametrize("driven", ["replayed", pytest.param("chromium", marks=[
    pytest.mark.browser, pytest.mark.slow,
    pytest.mark.skipif(not HAVE_CHROMIUM, reason="needs Debian's chromium and chromium-driver, and selenium")])])
def test_a_page_of_another_origin_cannot_save_over_the_output(tmp_path: Path, driven: str) -> None:
    teacher = make_teacher(tmp_path)
    rec = Recorder(create_app(teacher, ACCESS))
    with running(rec) as port:
        teach = f"http://127.0.0.1:{port}"
        page = foreign_page(teach)
        server, foreign = _foreign_server(page)
        try:
            if driven == "chromium":
                with chromium() as d:
                    d.get(f"{teach}/?token={TOKEN}")  # the user's own page: the cookie is set
                    end = time.monotonic() + 30
                    while "Teach the robot" not in d.page_source and time.monotonic() < end:
                        time.sleep(0.1)
                    d.get(foreign)
                    while d.title != "tried" and time.monotonic() < end:
                        time.sleep(0.2)
                    assert d.title == "tried"
                    assert ("POST", "/api/claim", 200, teach) in rec.seen  # the user's page got in
            else:
                _replay(page, teach, foreign)
        finally:
            server.shutdown()
            server.server_close()
    _assert_untouched(teacher, rec, foreign)


def test_listening_everywhere_warns_and_still_needs_the_token(capsys: pytest.CaptureFixture[str],
                                                              teacher: Teacher) -> None:
    from idipsc.cli.teach import _announce

    access = Access.for_host("0.0.0.0")
    _announce(access, "0.0.0.0", 8765)
    out, err = capsys.readouterr()
    assert "warning: --host 0.0.0.0 lets every machine" in err and "token is still required" in err
    assert f"http://127.0.0.1:8765/?token={access.token}" in out
    client = TestClient(create_app(teacher, access), base_url="http://192.168.1.5:8765")
    refused(client.get("/api/state"), "no token")
    assert client.get(f"/api/state?token={access.token}").status_code == 200
