"""`ease review` in a real browser: a twin session (`ease sim`), its agent log and bus recording
served by `ease review --web`, the printed address opened in headless Chromium (SwiftShader's
WebGL2), and the viewer's own state read back: the agent's recording selected, the MCAP merged
into it (no second recording, not Rerun's own MCAP import), the default layout's views present.

Skipped where Chromium or Playwright is missing, except where `EASE_REQUIRE_BROWSER` is set
(`.ci/run` sets it once Chromium is installed): there a skip would hide a broken review."""

from __future__ import annotations

import os
import re
from pathlib import Path

import browser
import pytest
import rerun as rr

from firmware_bridge.bus.profiles import free_port

pytestmark = [pytest.mark.integration, pytest.mark.timeout(900)]

#: The default layout's views that answer what the agent saw, where it looked, why it decided and
#: what really happened (`ease_agent.review.layout.blueprint`).
VIEWS = ("camera, attention and focus", "error map (per encoder cell)", "camera depth", "top-down map (m)",
         "L_E (prediction error)", "H_t and boundaries", "chosen primitive",
         "velocity: sent, commanded, measured", "target (twin's truth)", "events", "keyframes")


@pytest.fixture
def browser_available() -> None:
    reason = browser.missing()
    if reason is not None:
        if os.environ.get("EASE_REQUIRE_BROWSER"):
            pytest.fail(f"EASE_REQUIRE_BROWSER is set but the browser test cannot run: {reason}")
        pytest.skip(reason)


def test_the_printed_address_shows_the_session_in_one_recording(browser_available, spawn, small_checkpoint,
                                                                  tmp_path: Path) -> None:
    out = tmp_path / "session"
    sim = spawn("sim", "--duration", "8", "--checkpoint", str(small_checkpoint), "--out", str(out), ease=True)
    assert sim.process.wait(timeout=300) == 0, sim.stderr_text()[-3000:]
    agent_log, mcap = out / "agent.rrd", out / "session.mcap"
    recording_id = rr.chunk.RrdReader(agent_log).recordings()[0].recording_id

    web_port, file_port = free_port(), free_port()
    review = spawn("review", str(agent_log), str(mcap), "--web", "--web-port", str(web_port),
                   "--file-port", str(file_port), ease=True)
    review.wait_ready(180)  # the MCAP is converted first
    found = re.search(r"open (http://127\.0\.0\.1:\d+/\S+) in a browser", review.lines[-1])
    assert found, review.lines
    address = found.group(1)
    assert f":{web_port}/" in address and f"127.0.0.1%3A{file_port}" in address

    with browser.viewer_page(address, width=1280, height=800) as page:
        loaded = page.wait_loaded(sources=2, timeout=600)
        page.screenshot(tmp_path / "review.png")  # kept beside the test's files for a failure
        assert loaded is not None, (page.finished, page.errors[-5:], review.stderr_text()[-2000:])
        assert sorted(url.rsplit("/", 1)[1] for url in page.finished) == ["agent.rrd", "session.rrd"]
        page.page.wait_for_timeout(2000)  # the blueprint of the last chunk applied
        strings = page.state_strings()
        assert page.selected_recording() == f"ease_agent:{recording_id}", sorted(strings)[:40]
        # One recording: both files carry the agent's id, none other is open.
        others = {s for s in strings if "Recording:" in s and recording_id not in s}
        assert not others, others
        assert not any("message_log_time" in s for s in strings)  # not Rerun's MCAP import
        for view in VIEWS:
            assert any(view in s for s in strings), (view, sorted(strings)[:60])

    assert review.terminate(20) is not None
    assert review.process.returncode in (0, -15), review.stderr_text()[-2000:]
