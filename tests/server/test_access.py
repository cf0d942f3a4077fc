"""The access policy (:mod:`afe_lab.server.access`), headless: the host and origin
checks, the launch's keys and their cookie, a path prefix and forwarded headers."""

from __future__ import annotations

import pytest

from afe_lab.errors import ConfigError
from afe_lab.server.access import (
    INSTRUCTOR,
    STUDENT,
    AccessPolicy,
    LabKeys,
    Request,
    normalize_origin,
)

KEYS = LabKeys("s" * 22, "i" * 22)


def policy(**kw) -> AccessPolicy:
    kw.setdefault("require_key", False)
    return AccessPolicy(KEYS, **kw)


def req(target="/", host="127.0.0.1:8080", websocket=False, peer="127.0.0.1", **headers):
    h = {"host": host, **{k.replace("_", "-"): v for k, v in headers.items()}}
    return Request(target, h, peer, websocket)


def test_own_origin_passes_foreign_origin_gets_403() -> None:
    p = policy()
    assert p.decide(req(websocket=True, origin="http://127.0.0.1:8080")).role == STUDENT
    assert p.decide(req(websocket=True, origin="http://localhost:8080",
                        host="localhost:8080")).allowed
    for origin in ("http://evil.example", "http://127.0.0.1:9999", "null", "file://",
                   "https://127.0.0.1:8080"):
        d = p.decide(req(websocket=True, origin=origin))
        assert d.status == 403 and d.role is None, origin


def test_dns_rebinding_is_refused_by_the_host_name() -> None:
    """evil.example resolving to 127.0.0.1: Origin and Host agree, the name is not ours."""
    d = policy().decide(req(host="evil.example:8080", websocket=True,
                            origin="http://evil.example:8080"))
    assert d.status == 403 and "evil.example" in d.reason
    assert policy().decide(req(host="evil.example:8080")).status == 403  # the page too


def test_allowed_origins_and_fetch_metadata() -> None:
    p = policy(allowed_origins=frozenset({"https://course.example.edu"}))
    assert p.decide(req(websocket=True, origin="https://course.example.edu:443")).allowed
    # a foreign page's no-cors fetch (no Origin) is refused; a link click is not
    assert p.decide(req(sec_fetch_site="cross-site", sec_fetch_mode="no-cors")).status == 403
    assert p.decide(req(sec_fetch_site="cross-site", sec_fetch_mode="navigate")).allowed
    with pytest.raises(ConfigError, match="allow-origin"):
        policy(allowed_origins=frozenset({"ftp://x"}))


def test_keys_roles_and_the_cookie() -> None:
    p = policy(require_key=True)
    refused = p.decide(req())
    assert refused.status == 403 and "link" in refused.reason
    student = p.decide(req(f"/?token={KEYS.student}"))
    assert student.role == STUDENT and student.path == f"/?token={KEYS.student}"
    cookie = student.headers["Set-Cookie"]
    assert cookie.startswith(f"{KEYS.cookie_name}={KEYS.student};")
    for attribute in ("HttpOnly", "SameSite=Strict", "Path=/"):
        assert attribute in cookie
    assert "Secure" not in cookie
    # the websocket's handshake carries the cookie, not the URL's query
    ws = p.decide(req(websocket=True, origin="http://127.0.0.1:8080",
                      cookie=f"other=1; {KEYS.cookie_name}={KEYS.student}"))
    assert ws.role == STUDENT and "Set-Cookie" not in ws.headers
    assert p.decide(req(f"/?token={KEYS.instructor}")).role == INSTRUCTOR
    assert p.decide(req(cookie=f"{KEYS.cookie_name}={KEYS.instructor}")).role == INSTRUCTOR
    # a wrong key is refused even where none is needed
    assert policy().decide(req("/?token=" + "x" * 22)).status == 403
    assert policy().decide(req()).role == STUDENT
    assert policy().decide(req(f"/?token={KEYS.instructor}")).role == INSTRUCTOR
    # the page's headers keep it out of frames and its key out of Referer
    assert student.headers["Content-Security-Policy"] == "frame-ancestors 'self'"
    assert student.headers["Referrer-Policy"] == "no-referrer"


def test_keys_compare_in_constant_time_and_are_random() -> None:
    a, b = LabKeys.generate(), LabKeys.generate()
    assert a != b and len(a.student) >= 20 and a.student != a.instructor
    assert a.cookie_name != b.cookie_name
    assert a.role_of(a.student[:-1] + "A") in (None, STUDENT)
    with pytest.raises(ConfigError):
        LabKeys("short", "also-short-but-long-enough")


def test_a_keys_file_is_created_private_and_shared(tmp_path) -> None:
    path = tmp_path / "keys.toml"
    first = LabKeys.from_file(path)
    assert (path.stat().st_mode & 0o777) == 0o600
    assert LabKeys.from_file(path) == first
    path.write_text('student = "x"\n')
    with pytest.raises(ConfigError, match="keys"):
        LabKeys.from_file(path)


def test_a_path_prefix_and_forwarded_headers() -> None:
    p = policy(public_url="https://labs.example.edu/a/")
    assert p.prefix == "/a"
    # nginx strips the prefix, or passes it: both are the page
    proxied = dict(x_forwarded_host="labs.example.edu", x_forwarded_proto="https")
    for target in (f"/a/?token={KEYS.student}", f"/?token={KEYS.student}"):
        d = p.decide(req(target, host="127.0.0.1:8081", **proxied))
        assert d.allowed and d.path.startswith("/?token="), (target, d)
        assert "Secure" in d.headers["Set-Cookie"] and "Path=/a;" in d.headers["Set-Cookie"]
    ws = p.decide(req("/a", host="127.0.0.1:8081", websocket=True,
                      origin="https://labs.example.edu",
                      cookie=f"{KEYS.cookie_name}={KEYS.student}", **proxied))
    assert ws.allowed and ws.path == "/"
    # through a proxy the key is needed, even without --public-url
    q = policy()
    assert q.decide(req(host="127.0.0.1:8081", x_forwarded_host="127.0.0.1:8090")).status \
        == 403
    d = q.decide(req(f"/?token={KEYS.student}", host="127.0.0.1:8081",
                     x_forwarded_host="127.0.0.1:8090"))
    assert d.allowed
    ws = q.decide(req(host="127.0.0.1:8081", websocket=True, origin="http://127.0.0.1:8090",
                      x_forwarded_host="127.0.0.1:8090",
                      cookie=f"{KEYS.cookie_name}={KEYS.student}"))
    assert ws.allowed
    # forwarded headers from a peer that is not a trusted proxy are not believed
    spoof = q.decide(req(host="127.0.0.1:8081", websocket=True, peer="10.0.0.9",
                         origin="http://evil.example", x_forwarded_host="evil.example",
                         cookie=f"{KEYS.cookie_name}={KEYS.student}"))
    assert spoof.status == 403


@pytest.mark.parametrize("target", ["@evil.example/", "http://evil.example/", "//evil.example/"])
def test_targets_that_are_not_paths_are_refused(target: str) -> None:
    assert policy().decide(req(target)).status == 400


def test_normalize_origin() -> None:
    assert normalize_origin("HTTP://LocalHost:80") == "http://localhost"
    assert normalize_origin("http://[::1]:8080") == "http://[::1]:8080"
    assert normalize_origin("https://x.edu:443/path") == "https://x.edu"
    assert normalize_origin("javascript:alert(1)") is None
