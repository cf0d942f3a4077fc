"""Markdown with LaTeX for the lessons' texts: ``$…$`` inline and ``$$…$$`` display maths
become MathML (``latex2mathml``, offline; Chromium renders MathML natively), the rest
CommonMark with tables (markdown-it-py)."""

from __future__ import annotations

import re
import threading
from collections import OrderedDict

_FENCE = re.compile(r"^\s*(```|~~~)")


def split_math(text: str) -> tuple[str, list[tuple[str, bool]]]:
    """Replace $…$ / $$…$$ outside code by placeholders; return (text, [(latex, display)]).

    Rules: ``\\$`` is a dollar sign; ``$$…$$`` may span lines; an inline ``$…$`` stays
    on one line, holds no backtick, does not start before a space nor end after one, and
    its closing ``$`` is not followed by a digit (so "costs $5 and $6" is text).
    """
    maths: list[tuple[str, bool]] = []
    out: list[str] = []
    i, n = 0, len(text)
    in_fence = False
    line_start = True
    while i < n:
        if line_start:
            end = text.find("\n", i)
            line = text[i : end if end >= 0 else n]
            if _FENCE.match(line):
                in_fence = not in_fence
                out.append(line + ("\n" if end >= 0 else ""))
                i = end + 1 if end >= 0 else n
                continue
            if in_fence:
                out.append(line + ("\n" if end >= 0 else ""))
                i = end + 1 if end >= 0 else n
                continue
        ch = text[i]
        line_start = ch == "\n"
        if ch == "\\" and i + 1 < n and text[i + 1] == "$":
            out.append("&#36;")
            i += 2
            continue
        if ch == "`":
            j = i
            while j < n and text[j] == "`":
                j += 1
            ticks = text[i:j]
            close = text.find(ticks, j)
            if close < 0:
                out.append(ticks)
                i = j
                continue
            out.append(text[i : close + len(ticks)])
            i = close + len(ticks)
            continue
        if ch == "$":
            if text.startswith("$$", i):
                close = text.find("$$", i + 2)
                if close < 0:
                    raise ValueError("a $$ display equation is not closed")
                maths.append((text[i + 2 : close].strip(), True))
                out.append(f"MATHXPLACEHOLDER{len(maths) - 1}X")
                i = close + 2
                continue
            if i + 1 < n and not text[i + 1].isspace():
                j = i + 1
                while j < n and text[j] not in "\n`":
                    if text[j] == "\\":
                        j += 2
                        continue
                    if text[j] == "$":
                        break
                    j += 1
                if j < n and text[j] == "$" and not text[j - 1].isspace() and not (
                        j + 1 < n and text[j + 1].isdigit()):
                    maths.append((text[i + 1 : j], False))
                    out.append(f"MATHXPLACEHOLDER{len(maths) - 1}X")
                    i = j + 1
                    continue
        out.append(ch)
        i += 1
    return "".join(out), maths


def latex_to_mathml(latex: str, display: bool = False) -> str:
    """MathML for a LaTeX fragment; ValueError for what latex2mathml does not know."""
    from latex2mathml.converter import convert

    try:
        mathml = convert(latex, display="block" if display else "inline")
    except Exception as exc:  # latex2mathml raises its own exception types
        raise ValueError(f"cannot convert ${latex}$: {exc}") from None
    unknown = re.findall(r"<m[io][^>]*>(\\[A-Za-z]+)</m[io]>", mathml)
    if unknown:
        raise ValueError(f"unknown LaTeX command {unknown[0]} in ${latex}$")
    return mathml


def _markdown_html(text: str) -> str:
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": False, "linkify": False, "typographer": False})
    md.enable("table")
    md.enable("strikethrough")
    return md.render(text)


#: rendered texts kept (:func:`render_markdown`), at most this many characters of HTML
RENDER_CACHE_CHARS = 8_000_000
_rendered: OrderedDict[str, str] = OrderedDict()
_rendered_chars = 0
_rendered_lock = threading.Lock()


def render_markdown(text: str) -> str:
    """Markdown with LaTeX ($…$ inline, $$…$$ display) → HTML with MathML.

    ValueError (with the offending fragment) for math that does not convert.  The
    result is a pure function of ``text``, so it is kept (least recently used first out,
    :data:`RENDER_CACHE_CHARS` in all): the lab renders a lesson for every student who
    opens it, and 30 students opening the page together rendered its 30-odd texts and
    their MathML (0.2 s of the 0.3 s a lab took to build) 30 times over.
    """
    global _rendered_chars
    with _rendered_lock:
        html = _rendered.get(text)
        if html is not None:
            _rendered.move_to_end(text)
            return html
    html = _render(text)
    size = len(text) + len(html)
    if size <= RENDER_CACHE_CHARS // 8:
        with _rendered_lock:
            if text not in _rendered:
                _rendered[text] = html
                _rendered_chars += size
                while _rendered_chars > RENDER_CACHE_CHARS:
                    old, old_html = _rendered.popitem(last=False)
                    _rendered_chars -= len(old) + len(old_html)
    return html


def _render(text: str) -> str:
    source, maths = split_math(text)
    rendered = _markdown_html(source)
    for k, (latex, display) in enumerate(maths):
        mathml = latex_to_mathml(latex, display)
        if display:
            # a display equation alone on its line becomes its own block
            rendered = rendered.replace(f"<p>MATHXPLACEHOLDER{k}X</p>",
                                        f'<div class="math-display">{mathml}</div>')
        rendered = rendered.replace(f"MATHXPLACEHOLDER{k}X", mathml)
    return rendered

