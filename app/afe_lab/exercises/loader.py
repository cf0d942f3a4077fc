"""Loading a student's class from a file (``FILE.py[:Class]``), and saying where it
failed: every error names the student's file and line, not the runner's.

:func:`load_class` imports the file as a fresh module each time (so a saved edit is
seen) and picks the class; :class:`StudentCodeError` carries the file, the line and a
one-line message; :func:`student_frame` finds the student's line in a traceback.
:class:`WatchedClass` is what a live lab needs: it reloads when the file changes and
keeps the last good class when the new version does not load.
"""

from __future__ import annotations

import hashlib
import importlib.util
import itertools
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from ..errors import AfeLabError
from .base import Controller, Observer

_PACKAGE = str(Path(__file__).resolve().parents[1])  # the afe_lab package
_COUNTER = itertools.count()


class StudentCodeError(AfeLabError):
    """Student code failed: ``file``, ``line`` (0 if unknown) and a one-line ``problem``."""

    def __init__(self, problem: str, file: str = "", line: int = 0) -> None:
        self.problem = problem
        self.file = file
        self.line = line
        where = f"{file}:{line}: " if file and line else (f"{file}: " if file else "")
        super().__init__(f"{where}{problem}")


def student_frame(tb: TracebackType | None) -> tuple[str, int]:
    """(file, line) of the innermost frame of a traceback outside afe-lab and the
    libraries: the student's line (("", 0) if there is none)."""
    found = ("", 0)
    for frame, line in traceback.walk_tb(tb):
        name = frame.f_code.co_filename
        if name.startswith(_PACKAGE) or "site-packages" in name or name.startswith("<frozen"):
            continue
        if name.startswith(sys.prefix) and "/lib/python" in name:
            continue
        found = (name, line)
    return found


def describe(exc: BaseException, doing: str) -> StudentCodeError:
    """A :class:`StudentCodeError` for an exception raised by student code while
    ``doing`` ("MyAFE.step at t = 0.013 s"): the student's file and line, the exception."""
    if isinstance(exc, SyntaxError) and exc.filename:
        return StudentCodeError(f"{type(exc).__name__}: {exc.msg}", exc.filename,
                                exc.lineno or 0)
    file, line = student_frame(exc.__traceback__)
    text = str(exc).strip().splitlines()
    message = f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
    return StudentCodeError(f"{message} (in {doing})", file, line)


def split_spec(spec: str) -> tuple[Path, str]:
    """``FILE.py[:Class]`` → (path, class name or "")."""
    text = str(spec)
    if ":" in text and not text.endswith(".py"):
        file, _, name = text.rpartition(":")
        return Path(file), name
    return Path(text), ""


def load_class(spec: str | Path, kind: type | None = None) -> type:
    """The class of ``FILE.py[:Class]``, imported afresh.  Without ``:Class`` the file
    must define exactly one subclass of :class:`Controller` or :class:`Observer` (of
    ``kind``, when given).  Raises :class:`StudentCodeError` (file and line) for a missing
    file, an import that fails, no class or several."""
    path, name = split_spec(str(spec))
    if not path.is_file():
        raise StudentCodeError("no such file", str(path))
    if path.suffix != ".py":
        raise StudentCodeError("a controller file must be a Python file (.py)", str(path))
    module_name = f"afe_lab_student_{next(_COUNTER)}_{path.stem.replace('-', '_')}"
    loader_spec = importlib.util.spec_from_file_location(module_name, path)
    if loader_spec is None or loader_spec.loader is None:
        raise StudentCodeError("cannot be imported", str(path))
    module = importlib.util.module_from_spec(loader_spec)
    sys.modules[module_name] = module  # inspect (file and line of a class) looks here
    try:
        loader_spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[module_name]
        raise describe(exc, f"importing {path.name}") from exc
    kinds = (kind,) if kind is not None else (Controller, Observer)
    if name:
        cls = getattr(module, name, None)
        if not isinstance(cls, type):
            raise StudentCodeError(f"defines no class {name!r}", str(path))
        if not issubclass(cls, kinds):
            raise StudentCodeError(f"{name} must subclass "
                                   + " or ".join(f"afe_lab.exercises.{k.__name__}"
                                                 for k in kinds), str(path))
        return cls
    found = [obj for obj in vars(module).values()
             if isinstance(obj, type) and issubclass(obj, kinds) and obj not in kinds
             and obj.__module__ == module_name]
    wanted = " or ".join(f"afe_lab.exercises.{k.__name__}" for k in kinds)
    if not found:
        raise StudentCodeError(f"defines no subclass of {wanted}", str(path))
    if len(found) > 1:
        names = sorted(c.__name__ for c in found)
        raise StudentCodeError(f"defines several classes {names}: name one, "
                               f"{path.name}:{names[0]}", str(path))
    return found[0]


def file_digest(path: Path) -> str:
    """A hash of the file's bytes ("" if it cannot be read)."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return ""


@dataclass
class Reload:
    """What :meth:`WatchedClass.poll` found."""

    changed: bool
    """The file's content changed since the last poll."""
    loaded: bool
    """…and the new version loaded (``WatchedClass.cls`` is it)."""
    error: StudentCodeError | None = None
    """…or it did not (the last good class stays)."""


class WatchedClass:
    """A student's class that follows its file: :meth:`poll` reloads it when the file's
    content changes; if the new version fails to load, ``cls`` stays the last good one
    and ``error`` says why (file and line)."""

    def __init__(self, spec: str | Path, kind: type | None = None) -> None:
        self.spec = str(spec)
        self.path, _ = split_spec(self.spec)
        self.kind = kind
        self.digest = file_digest(self.path)
        self.cls: type = load_class(self.spec, kind)  # the first version must load
        self.error: StudentCodeError | None = None
        self.version = 1

    def poll(self) -> Reload:
        """Reload if the file changed."""
        digest = file_digest(self.path)
        if digest == self.digest or not digest:
            return Reload(False, False, None)
        self.digest = digest
        try:
            cls = load_class(self.spec, self.kind)
        except StudentCodeError as exc:
            self.error = exc
            return Reload(True, False, exc)
        self.cls = cls
        self.error = None
        self.version += 1
        return Reload(True, True, None)
