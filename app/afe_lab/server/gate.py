"""The door of one lab process: who is let in (the :class:`~.access.AccessPolicy`), whether
there is room (:attr:`~.limits.LabLimits.max_students`), and what a connected client's
messages may do (the guard :mod:`._viser_compat` asks: GUI updates and uploads).

Checked once per HTTP request and websocket handshake (:meth:`LabGate.check`); the
per-message guard costs a dictionary look-up.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from .access import INSTRUCTOR, STUDENT, AccessPolicy, Decision, Request
from .limits import LabLimits

log = logging.getLogger("afe_lab.server")


class LabGate:
    """Admission and message guard of one lab.

    Args:
        policy: the access rules (origin, host, keys).
        limits: the lab's limits (students per process, uploads).
        students: how many student sessions the lab holds now.
        role_of: the role of a connected client (None: not one the gate admitted).
        notify: ``notify(client_id, title, text)`` tells one client something.
    """

    def __init__(self, policy: AccessPolicy, limits: LabLimits,
                 students: Callable[[], int], role_of: Callable[[int], str | None],
                 notify: Callable[[int, str, str], None]) -> None:
        self.policy = policy
        self.limits = limits
        self.students = students
        self.role_of = role_of
        self.notify = notify
        self.refused = 0  # requests refused (403/503), for the log and the tests
        self.full_pages = 0

    # ------------------------------------------------------------- handshake
    def check(self, request: Request) -> Decision:
        """The policy's decision, and "the lab is full" (503) for a student's page load
        when :attr:`~.limits.LabLimits.max_students` sessions are open."""
        decision = self.policy.decide(request)
        if not decision.allowed:
            self.refused += 1
            if self.refused <= 20 or self.refused % 1000 == 0:
                log.info("refused a %s from %s: %s", "websocket" if request.websocket
                         else "page request", request.peer or "?",
                         decision.reason.partition(":")[0])
            return decision
        if not request.websocket and decision.role == STUDENT and \
                decision.page in self.policy.pages and self.is_full():
            self.full_pages += 1
            return Decision(503, reason=self.full_text(), headers={
                "Content-Type": "text/html; charset=utf-8", "Cache-Control": "no-store",
                "Retry-After": "30"})
        return decision

    def is_full(self) -> bool:
        return self.students() >= self.limits.max_students

    def full_text(self) -> str:
        return (f"The lab is full: The lab holds {self.limits.max_students} students in "
                "this process and all of them are taken. Ask the instructor, or reload "
                "this page in a minute.")

    # ---------------------------------------------------------- message guard
    def may_update(self, client_id: int, server_scope: bool) -> bool:
        """A GUI update from ``client_id`` (every connection passed :meth:`check`): a
        widget of the server's scope, shared by everyone, is driven by the instructor's
        connections only where the lab marks it so (:attr:`presenter_only`); the role is
        looked up only then, so that an ordinary update costs nothing more."""
        if server_scope and self.presenter_only:
            return self.role_of(client_id) == INSTRUCTOR
        return True

    #: widgets of the server's scope respond to the instructor only (none in the lab's
    #: own views: a shared view's controls are the presenter's own, client-scoped)
    presenter_only = False

    def upload_refusal(self, client_id: int, size: int, parts: int,
                       in_flight: int) -> str | None:
        return self.limits.upload_refusal(size, parts, in_flight)

    def upload_refused(self, client_id: int, filename: str, reason: str) -> None:
        log.info("refused an upload from client %s: %s", client_id, reason)
        self.notify(client_id, "Upload refused", f"{filename[:60]}: {reason}")
