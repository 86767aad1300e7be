"""Rerun's web viewer in a real browser: Debian's `chromium`, headless, driven through Playwright
(the DevTools protocol), WebGL2 rendered on the CPU by SwiftShader. Used by the review test and
by `benchmarks/measure_review_load.py`.

What the page says about itself: the viewer logs "Data source URL has finished" to the console
once a source is wholly loaded, and `window._handle.viewer_state()` is its state as protobuf
bytes, whose printable runs name the selected recording ("Recording:APP:ID") and the blueprint's
views."""

from __future__ import annotations

import re
import shutil
import time
import urllib.parse
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Headless with WebGL2 on SwiftShader (no GPU, no display); --no-sandbox: CI runs as root.
CHROMIUM_FLAGS = ("--headless=new", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--ignore-gpu-blocklist", "--no-sandbox")
FINISHED = re.compile(r"Data source (\S+) has finished")
LOOPBACK = ("127.0.0.1", "localhost", "::1")


def chromium() -> str | None:
    """The installed Chromium's path (Debian's package names it `chromium`), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def missing() -> str | None:
    """Why a browser test cannot run here, or None when it can."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install -e '.[dev]')"
    if chromium() is None:
        return "no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)"
    return None


@dataclass
class ViewerPage:
    """One open page of the web viewer, and what its console said."""

    page: Any  # playwright.sync_api.Page
    opened_at: float
    finished: list[str] = field(default_factory=list)  # the sources wholly loaded, in order
    finished_at: list[float] = field(default_factory=list)  # when each was, s since opening
    errors: list[str] = field(default_factory=list)  # console errors and uncaught exceptions
    #: Requests the page made off this machine, refused: Rerun's web viewer asks tel.rerun.io
    #: (analytics) and api.github.com (its version check) by itself, with no switch to stop it.
    refused: set[str] = field(default_factory=set)

    def _route(self, route: Any) -> None:
        host = urllib.parse.urlsplit(route.request.url).hostname or ""
        if host in LOOPBACK:
            route.continue_()
        else:
            self.refused.add(host)
            route.abort()

    def _console(self, message: Any) -> None:
        found = FINISHED.search(message.text)
        if found:
            self.finished.append(found.group(1))
            self.finished_at.append(time.monotonic() - self.opened_at)
        elif message.type == "error":
            self.errors.append(message.text[:500])

    def wait_loaded(self, sources: int, timeout: float) -> float | None:
        """Seconds from opening the page until `sources` sources had said they finished, or None
        if they had not `timeout` s after opening.

        The viewer notices a source's end only when it next draws, and an idle page does not
        draw: a loaded file's message came 7-25 s late, or not at all. So the mouse moves over
        the top bar once a second, as a user's would (the page redraws on it). Never a script in
        the page while it loads: one polled that way held the loading up for minutes here."""
        deadline = self.opened_at + timeout
        nudge = 0
        while len(self.finished) < sources and time.monotonic() < deadline:
            nudge += 1
            self.page.mouse.move(200 + 20 * (nudge % 2), 8)
            self.page.wait_for_timeout(1000)  # lets Playwright deliver the console events
        return self.finished_at[sources - 1] if len(self.finished) >= sources else None

    def state_strings(self) -> set[str]:
        """The printable runs (6 characters or more) of the viewer's state."""
        state = self.page.evaluate("() => Array.from(window._handle.viewer_state() || [])")
        return {run.decode() for run in re.findall(rb"[ -~]{6,}", bytes(state))}

    def selected_recording(self) -> str | None:
        """The "APP:ID" of the recording the viewer shows."""
        for text in self.state_strings():
            found = re.search(r"Recording:([\w.-]+:[\w-]+)", text)
            if found:
                return found.group(1)
        return None

    def screenshot(self, path: Path) -> None:
        self.page.screenshot(path=str(path))


@contextmanager
def viewer_page(address: str, width: int = 1600, height: int = 1000) -> Iterator[ViewerPage]:
    """Open `address` in headless Chromium; the browser is closed on leaving."""
    from playwright.sync_api import sync_playwright

    executable = chromium()
    if executable is None:
        raise RuntimeError(missing())
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable, args=list(CHROMIUM_FLAGS))
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            viewer = ViewerPage(page, time.monotonic())
            page.route("**/*", viewer._route)  # nothing leaves loopback
            page.on("console", viewer._console)
            page.on("pageerror", lambda error: viewer.errors.append(str(error)[:500]))
            page.goto(address)
            yield viewer
        finally:
            browser.close()
