"""A websocket server's HTTP request as the lab's :class:`~.access.Request`, and the
lab's refusal (a :class:`~.access.Decision`) as its HTTP response: the gate's plain
``websockets`` half (:func:`~._viser_compat.gated_viser` is the viser half)."""

from __future__ import annotations

from typing import Any

from websockets.datastructures import Headers
from websockets.http11 import Response as WsResponse

from .access import Decision, Request, html_page

_REASONS = {400: "Bad Request", 403: "Forbidden", 404: "Not Found", 503: "Service Unavailable"}


def request_of(connection: Any, request: Any) -> Request:
    """The lab's view of a request (headers joined as HTTP does, the peer's address)."""
    headers: dict[str, str] = {}
    for name, value in request.headers.raw_items():
        key = name.lower()
        sep = "; " if key == "cookie" else ", "
        headers[key] = f"{headers[key]}{sep}{value}" if key in headers else value
    peer = connection.remote_address
    upgrade = headers.get("upgrade", "").lower() == "websocket"
    return Request(request.path, headers, str(peer[0]) if peer else "", upgrade)


def answer(decision: Decision) -> WsResponse:
    """A refusal as a small HTML page with the decision's status and headers."""
    title, _, text = decision.reason.partition(": ")
    body = html_page(title or "afe-lab", text or decision.reason)
    headers = Headers(**dict(decision.headers))
    headers["Content-Length"] = str(len(body))
    return WsResponse(decision.status, _REASONS.get(decision.status, "Error"), headers, body)
