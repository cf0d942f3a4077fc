"""The report of viser's fast paths (which are on, which are off) and the viser versions
they are tested with.  No private internals here: :mod:`._viser_compat` probes the paths
and re-exports these names."""

from __future__ import annotations

import importlib.metadata
import logging
import re
from dataclasses import dataclass

log = logging.getLogger("afe_lab.server")

#: the viser versions the fast paths are tested with (pyproject.toml pins the same)
TESTED_VISER = ">=1.1.1,<1.2"
#: the installed viser, from the package's metadata
VISER_VERSION = importlib.metadata.version("viser")
#: the message classes the lab sends every frame, which get the fast serializer
SERIALIZED_MESSAGES = ("GuiUpdateMessage", "SceneNodeUpdateMessage",
                       "SetOrientationMessage", "SetPositionMessage")


def version_tuple(version: str) -> tuple[int, ...]:
    """The leading numeric components of a version string (``"1.2.0rc1"`` → (1, 2, 0))."""
    parts = []
    for piece in version.split("."):
        digits = re.match(r"\d+", piece)
        if digits is None:
            break
        parts.append(int(digits.group()))
        if digits.end() != len(piece):
            break
    return tuple(parts)


def in_tested_range(version: str = VISER_VERSION) -> bool:
    """Whether ``version`` lies in :data:`TESTED_VISER` (``>=low,<high``)."""
    low, high = (version_tuple(p.lstrip("<>=")) for p in TESTED_VISER.split(","))
    return low <= version_tuple(version) < high


def websocket_subprotocol() -> str:
    """The websocket subprotocol a client of this viser announces (``viser-v<version>``)."""
    return f"viser-v{VISER_VERSION}"


@dataclass(frozen=True)
class FastPaths:
    """Which fast paths this process uses (each one off means viser's public path).

    Attributes:
        viser_version: The installed viser.
        serializer: Message classes with the fast serializer.
        direct_assignment: uPlot data, arrows and trails stored and queued directly.
        direct_orientation: Joint orientations queued directly.
        urdf_frames: The URDF poser turns the helper's joint frames itself.
        icon_preload: The panel's icons were read before the first client.
        scripts: A tab's live charts are the lab's own, fed one message a frame.
    """

    viser_version: str
    serializer: tuple[str, ...]
    direct_assignment: bool
    direct_orientation: bool
    urdf_frames: bool
    icon_preload: bool
    scripts: bool = False

    def active(self) -> list[str]:
        on = [f"serializer ({', '.join(self.serializer)})"] if self.serializer else []
        for flag, label in self._flags():
            if flag:
                on.append(label)
        return on

    def off(self) -> list[str]:
        """One line per fast path that is off (and one if viser is not the tested one)."""
        lines = []
        if not in_tested_range(self.viser_version):
            lines.append(f"viser {self.viser_version} is outside the tested range "
                         f"{TESTED_VISER}: fast paths whose internals differ are off")
        missing = [c for c in SERIALIZED_MESSAGES if c not in self.serializer]
        if missing:
            lines.append(f"fast path off: serializer for {', '.join(missing)} (viser "
                         f"{self.viser_version}): viser's own serializer is used")
        for flag, label in self._flags():
            if not flag:
                lines.append(f"fast path off: {label} (viser {self.viser_version}): "
                             "viser's public path is used")
        return lines

    def _flags(self) -> list[tuple[bool, str]]:
        return [(self.direct_assignment, "direct property assignment"),
                (self.direct_orientation, "direct orientation"),
                (self.urdf_frames, "URDF frame updates"),
                (self.icon_preload, "icon preload"),
                (self.scripts, "live charts (one message a frame)")]


def log_fast_paths(paths: FastPaths) -> None:
    """One info line with the active fast paths; one warning per path that is off."""
    active = paths.active()
    log.info("viser %s, fast paths: %s", paths.viser_version,
             ", ".join(active) if active else "none")
    for line in paths.off():
        log.warning("%s", line)
