"""Who may open the lab: pages of its own origin only, and, where the network can reach it,
only browsers that hold the launch's key.  Pure: no viser, no sockets (the seam,
:mod:`._viser_compat`, calls :meth:`AccessPolicy.decide` on every HTTP request and every
websocket handshake, and only there: the messages of an open websocket cost nothing).

The rules, in order:

1. **Host**: the host name a request names (``Host``, or ``X-Forwarded-Host`` from a
   trusted proxy) must be one of the lab's own names or addresses, of ``--public-url``'s
   or ``--allow-origin``'s: a page of another site whose name resolves to this machine
   (DNS rebinding) is refused.
2. **Origin**: a request that carries an ``Origin`` (every websocket a browser opens,
   every cross-origin fetch) must come from the lab's own origin (``scheme://host[:port]``
   as the browser reached it) or an allowed one; a fetch from a foreign page that carries
   no Origin but says ``Sec-Fetch-Site: cross-site`` is refused too.  A foreign page gets
   HTTP 403 and nothing else.
3. **Key**: bound beyond loopback, behind a proxy (forwarded headers, ``--public-url``),
   or with ``--require-key``, a request must carry a key of this launch: ``?token=…`` in the
   URL (the banner prints the link) or the cookie the first page load set (HttpOnly,
   SameSite=Strict: the websocket's handshake carries it, viser's client drops the URL's
   query when it builds the websocket URL).  The students' key gives the role
   ``student``, the instructor's key the role ``instructor``; without a key on loopback
   the role is ``student``.  A wrong key is refused everywhere.

Secrets are 128-bit random (:func:`secrets.token_urlsafe`), new at every launch, or read
from a ``--keys`` file that several lab hosts share.
"""

from __future__ import annotations

import hashlib
import hmac
import html
import ipaddress
import os
import re
import secrets
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol
from urllib.parse import parse_qs, urlsplit

from ..errors import ConfigError

STUDENT = "student"
INSTRUCTOR = "instructor"
#: the query parameter that carries a key (as Jupyter's)
TOKEN_PARAM = "token"
LOOPBACK_HOSTS = frozenset({"localhost", "127.0.0.1", "::1"})
_KEY_RE = re.compile(r"^[A-Za-z0-9_-]{16,128}$")


def _is_key(text: object) -> bool:
    return isinstance(text, str) and bool(_KEY_RE.match(text))


@dataclass(frozen=True)
class LabKeys:
    """The keys of one launch: one for the students, one for the instructor."""

    student: str
    instructor: str

    def __post_init__(self) -> None:
        if not (_is_key(self.student) and _is_key(self.instructor)) or \
                self.student == self.instructor:
            raise ConfigError("keys", "the student and instructor keys must differ and be "
                              "16-128 characters of A-Z a-z 0-9 _ -")

    @classmethod
    def generate(cls) -> LabKeys:
        """Two fresh random keys (128 bits each)."""
        return cls(secrets.token_urlsafe(16), secrets.token_urlsafe(16))

    @classmethod
    def from_file(cls, path: str | Path) -> LabKeys:
        """The keys of a TOML file (``student = "…"``, ``instructor = "…"``), written with
        fresh keys (mode 600) if it does not exist: lab hosts that share it share the keys."""
        path = Path(path)
        if not path.exists():
            keys = cls.generate()
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "w") as fh:
                fh.write(f'student = "{keys.student}"\ninstructor = "{keys.instructor}"\n')
            return keys
        try:
            raw = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError("keys", f"cannot read the keys file ({exc})", str(path)) from None
        if set(raw) != {"student", "instructor"}:
            raise ConfigError("keys", "the keys file must hold exactly student = \"…\" and "
                              "instructor = \"…\"", str(path))
        return cls(raw["student"], raw["instructor"])

    @property
    def cookie_name(self) -> str:
        """The cookie that carries a key: named after this launch, so that two labs on
        one host (cookies ignore ports) do not overwrite each other's."""
        return "afe-lab-" + hashlib.sha256(self.student.encode()).hexdigest()[:12]

    def role_of(self, key: str | None) -> str | None:
        """STUDENT, INSTRUCTOR, or None for a missing or wrong key (constant time)."""
        if not key:
            return None
        given = key.encode()
        if hmac.compare_digest(given, self.instructor.encode()):
            return INSTRUCTOR
        if hmac.compare_digest(given, self.student.encode()):
            return STUDENT
        return None


@dataclass(frozen=True)
class Request:
    """What the policy reads of one HTTP request or websocket handshake.

    ``headers``: lowercase names (repeated headers joined with ", ", cookies with "; ");
    ``peer``: the address the connection came from.
    """

    target: str
    headers: Mapping[str, str]
    peer: str = ""
    websocket: bool = False


@dataclass(frozen=True)
class Decision:
    """The policy's answer: ``status`` 200 passes the request on to viser, with ``path``
    (the prefix stripped) and ``headers`` added to the page; any other status is the
    whole answer (``body``, an HTML page).  ``role`` and ``page`` say who is connecting
    and from which page path (a websocket's path is its page's)."""

    status: int
    role: str | None = None
    path: str = "/"
    page: str = "/"
    headers: Mapping[str, str] = field(default_factory=dict)
    reason: str = ""
    peer: str = ""

    @property
    def allowed(self) -> bool:
        return self.status == 200


def html_page(title: str, text: str) -> bytes:
    """A small standalone page (a refusal, "the lab is full")."""
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
            "</title></head><body style='font-family:sans-serif;max-width:40em;margin:4em "
            f"auto'><h2>{html.escape(title)}</h2><p>{html.escape(text)}</p></body></html>"
            ).encode()


def normalize_origin(url: str) -> str | None:
    """``scheme://host[:port]`` in lowercase, the default port dropped; None if ``url`` is
    not an http(s) origin."""
    try:
        parts = urlsplit(url.strip())
        port = parts.port
    except ValueError:
        return None
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return None
    host = parts.hostname.lower()
    if ":" in host:
        host = f"[{host}]"
    if port is None or port == {"http": 80, "https": 443}[parts.scheme]:
        return f"{parts.scheme}://{host}"
    return f"{parts.scheme}://{host}:{port}"


def host_name(netloc: str) -> str:
    """The host name of a ``Host`` value (``[::1]:8080`` → ``::1``), lowercase."""
    netloc = netloc.strip().lower()
    if netloc.startswith("["):
        return netloc[1:].partition("]")[0]
    if netloc.count(":") > 1:  # a bare IPv6 address
        return netloc
    return netloc.partition(":")[0]


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) is this machine's loopback."""
    host = host.strip("[]").lower()
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class MessageGuard(Protocol):
    """What :func:`~._viser_compat.install_message_guards` asks the lab (attribute
    ``afe_guard`` of the ViserServer subclass)."""

    def may_update(self, client_id: int, server_scope: bool) -> bool: ...

    def upload_refusal(self, client_id: int, size: int, parts: int,
                       in_flight: int) -> str | None: ...

    def upload_refused(self, client_id: int, filename: str, reason: str) -> None: ...


@dataclass
class AccessPolicy:
    """The rules of the module docstring for one lab process.

    Args:
        keys: this launch's keys.
        require_key: whether every request needs a key (the lab decides: bound beyond
            loopback, or a public URL).  Forwarded headers require it too.
        hosts: host names and addresses the lab answers to (lowercase, IPv6 unbracketed).
        port: the port the lab serves (set once bound).
        allowed_origins: extra origins (``--allow-origin``), any form :func:`normalize_origin`
            reads.
        public_url: the URL students use when it is not the lab's own (a reverse proxy,
            maybe under a path prefix).
        trusted_proxies: peers whose ``X-Forwarded-Host/Proto`` are believed.
        pages: page paths served with viser's client (the instructor's view adds its own).
    """

    keys: LabKeys
    require_key: bool
    hosts: frozenset[str] = LOOPBACK_HOSTS
    port: int = 0
    allowed_origins: frozenset[str] = frozenset()
    public_url: str | None = None
    trusted_proxies: frozenset[str] = frozenset({"127.0.0.1", "::1"})
    pages: set[str] = field(default_factory=lambda: {"/"})

    def __post_init__(self) -> None:
        origins = set()
        for url in self.allowed_origins:
            origin = normalize_origin(url)
            if origin is None:
                raise ConfigError("allow-origin", f"not an http(s) origin: {url!r}")
            origins.add(origin)
        if self.public_url is not None:
            origin = normalize_origin(self.public_url)
            if origin is None:
                raise ConfigError("public-url", f"not an http(s) URL: {self.public_url!r}")
            origins.add(origin)
        self.allowed_origins = frozenset(origins)
        self.hosts = frozenset(h.lower().strip("[]") for h in self.hosts) | {
            host_name(urlsplit(o).netloc) for o in origins}

    @property
    def prefix(self) -> str:
        """The public URL's path without its trailing slash ("" at the root)."""
        if not self.public_url:
            return ""
        return urlsplit(self.public_url).path.rstrip("/")

    @property
    def secure(self) -> bool:
        return bool(self.public_url and self.public_url.startswith("https:"))

    def link(self, base: str, role: str = STUDENT) -> str:
        """The URL to hand out: ``base`` with the role's key when one is needed (the
        instructor's key always)."""
        base = base.rstrip("/") + "/"
        if role == INSTRUCTOR:
            return f"{base}?{TOKEN_PARAM}={self.keys.instructor}"
        return f"{base}?{TOKEN_PARAM}={self.keys.student}" if self.require_key else base

    # ------------------------------------------------------------------ decide
    def decide(self, request: Request) -> Decision:
        """The answer to one request (see the module docstring)."""
        headers = request.headers
        target = request.target
        if not target.startswith("/") or target.startswith("//"):
            return self._refuse(400, "Bad request", "This is not a page of the lab.")
        path, _, query = target.partition("?")
        prefix = self.prefix
        if prefix and (path == prefix or path.startswith(prefix + "/")):
            path = path[len(prefix):] or "/"
        forwarded = any(h in headers for h in ("x-forwarded-host", "x-forwarded-proto",
                                                "x-forwarded-for", "forwarded"))
        via_proxy = forwarded and request.peer in self.trusted_proxies
        host = headers.get("host", "")
        proto = "http"
        if via_proxy:
            host = headers.get("x-forwarded-host", host).split(",")[0].strip()
            proto = headers.get("x-forwarded-proto", "http").split(",")[0].strip().lower()
        if host_name(host) not in self.hosts:
            return self._refuse(403, "Not this lab", "This lab does not answer to the name "
                                f"{host_name(host)!r}; ask the instructor for its link "
                                "(afe-lab serve --allow-origin adds a name).")
        origin = headers.get("origin")
        if origin is not None:
            given = normalize_origin(origin)
            own = normalize_origin(f"{proto}://{host}")
            if given is None or (given != own and given not in self.allowed_origins):
                return self._refuse(403, "Forbidden", "The lab is not served to pages of "
                                    "other sites.")
        elif headers.get("sec-fetch-site") in ("cross-site", "same-site") and \
                headers.get("sec-fetch-mode") != "navigate":
            return self._refuse(403, "Forbidden", "The lab is not served to pages of other "
                                "sites.")
        token = (parse_qs(query).get(TOKEN_PARAM) or [None])[0]
        cookie = _cookie(headers.get("cookie", ""), self.keys.cookie_name)
        if token is not None:
            role = self.keys.role_of(token)
        elif cookie is not None:
            role = self.keys.role_of(cookie)
        else:
            role = None if (self.require_key or forwarded) else STUDENT
        if role is None:
            given = token is not None or cookie is not None
            return self._refuse(403, "This lab needs its link", (
                "The key in this link is not this lab's: it changes every time the lab "
                "starts; use the link afe-lab serve printed.") if given else (
                "Open the lab with the link the instructor gave (it carries the lab's key)."))
        extra: dict[str, str] = {}
        if not request.websocket:
            extra = {"Cache-Control": "no-store", "Referrer-Policy": "no-referrer",
                     "X-Frame-Options": "SAMEORIGIN",
                     "Content-Security-Policy": "frame-ancestors 'self'",
                     "X-Content-Type-Options": "nosniff"}
            if token is not None:
                secure = "; Secure" if (self.secure or proto == "https") else ""
                extra["Set-Cookie"] = (f"{self.keys.cookie_name}={token}; Path={prefix or '/'}"
                                       f"; HttpOnly; SameSite=Strict{secure}")
        page = path if path in self.pages else "/"
        served = "/" if path in self.pages else path
        return Decision(200, role, f"{served}?{query}" if query else served, page, extra,
                        peer=request.peer)

    @staticmethod
    def _refuse(status: int, title: str, text: str) -> Decision:
        return Decision(status, reason=f"{title}: {text}",
                        headers={"Content-Type": "text/html; charset=utf-8",
                                 "Cache-Control": "no-store",
                                 "X-Content-Type-Options": "nosniff"})


def _cookie(header: str, name: str) -> str | None:
    for part in header.split(";"):
        key, sep, value = part.strip().partition("=")
        if sep and key == name:
            return value.strip()
    return None


def lab_hosts(bind_host: str, extra: Iterable[str] = ()) -> frozenset[str]:
    """The names a lab bound to ``bind_host`` answers to: loopback, the bound address,
    and, bound to every interface, this machine's addresses and names."""
    import socket

    from .console import network_addresses

    hosts = set(LOOPBACK_HOSTS) | {h.lower().strip("[]") for h in extra}
    if bind_host in ("0.0.0.0", "", "::"):
        hosts |= set(network_addresses())
        name = socket.gethostname().lower()
        hosts |= {name, f"{name}.local", socket.getfqdn().lower()}
    else:
        hosts.add(bind_host.lower().strip("[]"))
    return frozenset(h for h in hosts if h)


def needs_key(host: str, public_url: str | None = None) -> bool:
    """Whether a lab bound to ``host`` needs its key: when the network can reach it —
    bound beyond loopback, or served through a proxy (``public_url``)."""
    return not is_loopback(host) or bool(public_url)
