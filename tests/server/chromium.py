"""Debian's Chromium for the end-to-end tests (playwright drives it; it never downloads a
browser of its own): importing this module skips the importing test module (or, from a
fixture, the test) when playwright or chromium is missing.  The ``browser`` fixture of
conftest.py imports it."""

from __future__ import annotations

import shutil

import pytest

playwright_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = shutil.which("chromium")
if CHROMIUM is None:  # pragma: no cover - the CI installs it
    pytest.skip("Debian's chromium is not installed", allow_module_level=True)

#: headless, no GPU: WebGL through SwiftShader (the lab's 3D view needs it)
FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader"]
