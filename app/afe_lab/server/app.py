"""The server's entry points under their first import path, ``afe_lab.server.app``.

They live in :mod:`.launch` (``serve``) and :mod:`.lab` (``LabServer``,
``start_server``); ``afe_lab.server`` exports all three.  This module only keeps the
old path importable while callers move over.
"""

from __future__ import annotations

from .lab import LabServer, start_server
from .launch import serve

__all__ = ["LabServer", "serve", "start_server"]
