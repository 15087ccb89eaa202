"""`slrs record`: one self-contained HTML file of a solved run that opens offline in headless Chromium, and
whose playback bar scrubs from the search timeline to the plan's replay."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from playwright.sync_api import Browser
from slrs_app.record import MAX_BYTES, record

from slrs import SlrsError, cli_main

CAPTION_JS = "() => window.__viserSceneTree?.getState()?.['/caption']?.message?.props?.text ?? null"


@pytest.mark.browser
def test_a_recording_opens_offline_and_scrubs_from_the_search_to_the_replay(tmp_path: Path, browser: Browser,
                                                                           capsys) -> None:
    out = tmp_path / "run.html"
    assert cli_main(["record", "--out", str(out)]) == 0
    assert "solved; opens in a browser without the server" in capsys.readouterr().out
    assert 0 < out.stat().st_size <= MAX_BYTES
    text = out.read_text()
    assert "__VISER_EMBED_DATA__" in text and "http://127.0.0.1" not in text
    context = browser.new_context(offline=True, viewport={"width": 1280, "height": 720})
    try:
        page = context.new_page()
        page.set_default_timeout(120_000)
        page.goto(out.as_uri())
        page.wait_for_function(f"() => ({CAPTION_JS})() != null", polling=200)
        slider = page.locator("[role=slider]").first  # the playback bar's (its empty aria-label hides it by role)
        slider.focus()
        page.keyboard.press("End")
        page.wait_for_function(f"() => ({CAPTION_JS})()?.startsWith('plan replay: action 3 of 3')", polling=200)
        page.keyboard.press("Home")
        page.wait_for_function(f"() => !({CAPTION_JS})()?.startsWith('plan replay')", polling=200)
        time.sleep(0.5)
        caption = page.evaluate(CAPTION_JS)
        assert caption.startswith(("SLRS on", "step ")), caption  # back in the search timeline
    finally:
        context.close()


LESSON_CAPTION_JS = "() => window.__viserSceneTree?.getState()?.['/lesson/caption']?.message?.props?.text ?? null"


@pytest.mark.browser
def test_a_lesson_recording_opens_offline_with_its_captions_stop_by_stop(tmp_path: Path, browser: Browser,
                                                                       capsys) -> None:
    from slrs_app.model.lessons import load_lesson, one_line

    out = tmp_path / "lesson.html"
    assert cli_main(["record", "--lesson", "spite", "--out", str(out)]) == 0
    assert "3 lesson stops" in capsys.readouterr().out
    assert 0 < out.stat().st_size <= MAX_BYTES
    text = out.read_text()
    assert "__VISER_EMBED_DATA__" in text and "http://127.0.0.1" not in text
    captions = [one_line(s.caption) for s in load_lesson("3-spite").spec.stops]
    context = browser.new_context(offline=True, viewport={"width": 1280, "height": 720})
    try:
        page = context.new_page()
        page.set_default_timeout(120_000)
        page.goto(out.as_uri())
        # The player loops, so each caption is compared while it is shown (line breaks folded to spaces).
        shows = f"(want) => ({LESSON_CAPTION_JS})()?.split(/\\s+/).join(' ') === want"
        page.wait_for_function(shows, arg=f"stop 1 of 3: {captions[0]}", polling=100)
        slider = page.locator("[role=slider]").first
        slider.focus()
        page.keyboard.press("End")
        page.wait_for_function(shows, arg=f"stop 3 of 3: {captions[2]}", polling=100)
    finally:
        context.close()


def test_record_refuses_a_lesson_it_does_not_have(tmp_path: Path) -> None:
    from slrs_app.record import record_lesson

    with pytest.raises(SlrsError, match="no lesson 'nonsense'"):
        record_lesson("nonsense", tmp_path / "lesson.html")
    assert cli_main(["record", "--lesson", "nonsense", "--out", str(tmp_path / "x.html")]) == 2


def test_record_refuses_an_out_path_it_cannot_write(tmp_path: Path) -> None:
    with pytest.raises(SlrsError, match="is a folder"):
        record(None, tmp_path)
    with pytest.raises(SlrsError, match="does not exist"):
        record(None, tmp_path / "missing" / "run.html")
