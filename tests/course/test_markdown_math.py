"""Lesson texts: Markdown with LaTeX rendered to HTML with MathML."""

from __future__ import annotations

import pytest

from afe_lab.course.markdown import render_markdown


def test_markdown_with_math() -> None:
    html = render_markdown("# T\n\nInline $\\dot{\\hat F} = \\Gamma_F S_p$ and\n\n"
                           "$$\\alpha = \\Gamma_F J M^{-1} J^\\top$$\n\n"
                           "costs $5 and $6, `$x$` stays, \\$ too.\n\n| a | $b_1$ |\n|---|---|\n"
                           "| 1 | 2 |\n")
    assert html.count("<math") == 3 and 'display="block"' in html
    assert "<table>" in html and "<code>$x$</code>" in html and "costs $5 and $6" in html
    with pytest.raises(ValueError, match=r"\\foo"):
        render_markdown("bad $\\foo x$")
    with pytest.raises(ValueError, match="not closed"):
        render_markdown("$$ a + b")


def test_a_rendered_text_is_kept_and_the_kept_texts_are_bounded(monkeypatch) -> None:
    """The lab renders a lesson's texts for every student: the second render of a text
    returns what the first made (the same HTML as rendering it anew), a text that does
    not render is refused every time, and what is kept stays within its budget, the
    least recently used text out first."""
    from afe_lab.course import markdown

    text = "Kept: $\\hat\\Xi_{%d}$ and $$K_F = %d$$"
    first = render_markdown(text % (1, 1))
    assert render_markdown(text % (1, 1)) is first  # kept, not made again
    assert first == markdown._render(text % (1, 1))
    for _ in range(2):
        with pytest.raises(ValueError, match=r"\\foo"):
            render_markdown("bad $\\foo y$")
    monkeypatch.setattr(markdown, "RENDER_CACHE_CHARS", 8 * (len(text) + len(first)) + 64)
    monkeypatch.setattr(markdown, "_rendered", type(markdown._rendered)())
    monkeypatch.setattr(markdown, "_rendered_chars", 0)
    texts = [text % (k, k) for k in range(40)]
    for t in texts:
        render_markdown(t)
        render_markdown(texts[0])  # used again and again: stays
    kept = markdown._rendered
    assert markdown._rendered_chars == sum(len(t) + len(h) for t, h in kept.items())
    assert markdown._rendered_chars <= markdown.RENDER_CACHE_CHARS
    assert texts[0] in kept and texts[-1] in kept and texts[1] not in kept
    assert 2 <= len(kept) < len(texts)
