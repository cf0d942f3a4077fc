"""``afe-lab schema``: the scenario reference (every key, its type, default, range and
meaning) as Markdown, the text of ``docs/scenario.md``."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``schema`` sub-command and its options."""
    p = commands.add_parser("schema", help="print the scenario reference (Markdown)")
    p.add_argument("--out", default=None)
    p.set_defaults(func=cmd_schema)


def cmd_schema(args: argparse.Namespace) -> int:
    """Print the reference, or write it to ``--out``."""
    from ..config.schema import schema_markdown

    text = schema_markdown()
    if args.out:
        Path(args.out).write_text(text)
    else:
        print(text, end="")
    return 0
