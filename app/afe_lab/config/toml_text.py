"""TOML text to a tree, within limits: a file or an upload of at most
:data:`MAX_TOML_CHARS` characters and :data:`MAX_DEPTH` levels of tables and arrays.

``tomllib`` parses nested arrays and inline tables by recursion: a value nested a few
thousand levels deep ends in a RecursionError, and a few hundred levels pass the parser
only to overflow the recursive code after it (validation, merging, copying).  Every
scenario text of the package goes through :func:`parse_toml`, which turns all of it into
one :class:`~afe_lab.errors.ConfigError` line.
"""

from __future__ import annotations

import tomllib
from typing import Any

from ..errors import ConfigError

#: the largest scenario text accepted [characters] (a full scenario is about 10 kB)
MAX_TOML_CHARS = 1_000_000
#: the deepest nesting of tables and arrays accepted (a scenario needs 5)
MAX_DEPTH = 32


def nesting_depth(tree: Any, limit: int = MAX_DEPTH) -> int:
    """Levels of dicts and lists in ``tree`` (iterative; stops counting past ``limit``)."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict):
            children: Any = node.values()
        elif isinstance(node, list):
            children = node
        else:
            continue
        depth += 1
        deepest = max(deepest, depth)
        if depth > limit:
            return deepest
        stack.extend((child, depth) for child in children)
    return deepest


def parse_toml(text: str, where: str | None = None, key: str = "toml") -> dict[str, Any]:
    """The tree of a TOML text; ConfigError (naming ``where``, the file) when it is not
    TOML, too large or nested deeper than :data:`MAX_DEPTH` levels."""
    if len(text) > MAX_TOML_CHARS:
        raise ConfigError(key, f"too large ({len(text)} characters; at most "
                          f"{MAX_TOML_CHARS})", where)
    try:
        tree = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(key, f"malformed TOML: {exc}", where) from None
    except (RecursionError, MemoryError):
        raise ConfigError(key, f"nested too deeply (at most {MAX_DEPTH} levels of "
                          "tables and arrays)", where) from None
    if nesting_depth(tree) > MAX_DEPTH:
        raise ConfigError(key, f"nested too deeply (at most {MAX_DEPTH} levels of tables "
                          "and arrays)", where)
    return tree
