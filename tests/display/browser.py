"""The one place the tests launch a browser: Debian's Chromium, driven by Playwright's sync API.

Playwright's own browser download does not work here, so it drives the system's Chromium
(``$BIKESIM_CHROMIUM``, else /usr/bin/chromium, which scripts/install-chromium installs). WebGL
runs on SwiftShader, Chromium's software renderer, which must be asked for explicitly since
Chromium stopped falling back to it by itself. The network flags keep Chromium from reaching
out to Google's services, which a closed network refuses.

Without the browser the tests skip, except under CI, where they fail: browser tests never skip
there.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image
from playwright.sync_api import Browser, ConsoleMessage, Page, ViewportSize, sync_playwright

CHROMIUM_ARGS = [
    "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-quic",
    # The view's sound starts without a click on the page (a participant's window needs one).
    "--autoplay-policy=no-user-gesture-required",
]
VIEWPORT: ViewportSize = {"width": 800, "height": 450}


def chromium_path() -> Path:
    return Path(os.environ.get("BIKESIM_CHROMIUM", "/usr/bin/chromium"))


@dataclass
class BrowserPage:
    """A page, with the console errors, warnings and uncaught exceptions it produced."""

    page: Page
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def screenshot(self, path: Path | None = None) -> NDArray[np.uint8]:
        """The viewport's pixels, rows × columns × RGB."""
        png = self.page.screenshot(path=path)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def evaluate(self, script: str) -> Any:
        return self.page.evaluate(script)


@pytest.fixture(scope="module")
def chromium() -> Iterator[Browser]:
    path = chromium_path()
    if not os.access(path, os.X_OK):
        message = (f"no Chromium at {path}: scripts/install-chromium installs Debian's, or "
                   "BIKESIM_CHROMIUM names another")
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(path), headless=True,
                                             args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@pytest.fixture
def open_page(chromium: Browser) -> Iterator[Callable[..., BrowserPage]]:
    """Open URLs in fresh pages of ``viewport``'s size (default :data:`VIEWPORT`) at one
    device pixel per CSS pixel; every page is closed at the end of the test."""
    contexts = []

    def open_(url: str, viewport: ViewportSize = VIEWPORT) -> BrowserPage:
        context = chromium.new_context(viewport=viewport, device_scale_factor=1)
        contexts.append(context)
        page = context.new_page()
        opened = BrowserPage(page)

        def on_console(message: ConsoleMessage) -> None:
            if message.type == "error":
                opened.errors.append(message.text)
            elif message.type == "warning":
                opened.warnings.append(message.text)

        page.on("console", on_console)
        page.on("pageerror", lambda error: opened.errors.append(str(error)))
        page.goto(url)
        return opened

    yield open_
    for context in contexts:
        context.close()
