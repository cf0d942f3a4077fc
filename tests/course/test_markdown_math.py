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
