"""The exported replay page in a real browser (Debian chromium, headless, software WebGL).

The page is opened from disk (no server) with the flags of /work/shared/NOTES.md, through the
PyPI ``playwright`` package (the test extra) driving the system chromium (``executable_path``; no
browser download). Playwright waits until the page's animation is loaded before the screenshot;
chromium's own ``--screenshot`` does not wait for meshcat's asynchronous drawing commands (a race),
so it is not used.

"The robot is drawn" is decided against the same scene with the robots deleted (same camera,
floor, paths, payload): at 1024 x 768, more than ROBOT_MIN_PIXELS pixels must differ by more than
PIXEL_DELTA (max over RGB, 0-255). The two robots of the planar case cover about 2 % of the frame
(16 607 pixels measured with chromium 156 / SwiftShader), so the threshold (3 000 pixels, 0.4 %)
leaves a factor 5 margin while an undrawn robot gives ~0 (the scenes are otherwise identical,
shown still at t = 0). Set DLCC_KEEP_SCREENSHOTS=DIR to keep the PNGs. The page
is also compared with an empty meshcat scene, and the animation is checked to be loaded with the
run's duration and to advance in real time.

Without chromium (or playwright) the tests skip when the environment variable CI is unset and
FAIL under CI (CI=true promises this check runs; .ci/run installs chromium). Every browser step
is bounded (launch and page load 60 s, waits 30 s).
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.browser

replay = pytest.importorskip("dlcc_pin.replay")
Image = pytest.importorskip("PIL.Image")

try:
    from tests import replay_inputs as inputs
except ImportError:  # pragma: no cover - run from inside tests/
    import replay_inputs as inputs

WIDTH, HEIGHT = 1024, 768
PIXEL_DELTA = 24
ROBOT_MIN_PIXELS = 3000
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
LOADED = "() => window.viewer && viewer.animator && viewer.animator.actions.length > 0"


def _in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def _missing(what: str):
    if _in_ci():
        pytest.fail(f"{what}: CI promises the browser test runs (install chromium: .ci/run)")
    pytest.skip(f"{what} (set CI=true to make this a failure); apt-get install chromium")


@pytest.fixture(scope="module")
def chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    if Path("/usr/bin/chromium").exists():
        return "/usr/bin/chromium"
    _missing("no chromium executable on PATH")
    raise AssertionError  # unreachable


@pytest.fixture(scope="module")
def pages(planar_study, planar_result, tmp_path_factory) -> dict[str, Path]:
    """The replay (still at t = 0), the same scene without the robots, an empty scene, and the
    replay playing."""
    folder = tmp_path_factory.mktemp("browser")
    robot, task = planar_study.robot, planar_study.task
    out = {
        "replay": replay.write_replay_html(
            robot, planar_result, folder / "replay.html", task=task, autoplay=False
        ),
        "playing": replay.write_replay_html(robot, planar_result, folder / "playing.html"),
    }
    vis = replay.static_visualizer()
    scene = replay.build_replay_scene(vis, robot, planar_result, task=task, autoplay=False)
    for node in scene.robot_nodes:
        vis[node].delete()
    out["no_robot"] = folder / "no_robot.html"
    out["no_robot"].write_text(vis.static_html(), encoding="utf-8")
    out["empty"] = folder / "empty.html"
    out["empty"].write_text(replay.static_visualizer().static_html(), encoding="utf-8")
    out["hostile"] = replay.write_replay_html(
        inputs.hostile_robot(folder), inputs.turning_result(), folder / "hostile.html", fps=5
    )
    return out


@pytest.fixture(scope="module")
def browser(chromium):
    """A playwright browser on the system chromium."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("the playwright package is not installed (pip install -e '.[test]')")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=FLAGS, headless=True, timeout=60_000)
        try:
            yield b
        finally:
            b.close()


def screenshot(browser, html: Path, png: Path, *, animated: bool = True) -> Path:
    page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
    try:
        page.goto(html.as_uri(), timeout=60_000)
        page.wait_for_function("() => window.viewer !== undefined", timeout=30_000)
        if animated:
            page.wait_for_function(LOADED, timeout=30_000)
        time.sleep(1.5)  # the drawing commands resolve asynchronously; let them land and render
        page.screenshot(path=str(png))
    finally:
        page.close()
    return png


def differing_pixels(a: Path, b: Path) -> int:
    ia = np.asarray(Image.open(a).convert("RGB"), dtype=int)
    ib = np.asarray(Image.open(b).convert("RGB"), dtype=int)
    assert ia.shape == ib.shape
    return int((np.abs(ia - ib).max(axis=2) > PIXEL_DELTA).sum())


def test_robot_is_drawn(browser, pages, tmp_path):
    shots = {
        name: screenshot(browser, pages[name], tmp_path / f"{name}.png", animated=name != "empty")
        for name in ("replay", "no_robot", "empty")
    }
    again = screenshot(browser, pages["no_robot"], tmp_path / "no_robot_again.png")
    robot_pixels = differing_pixels(shots["replay"], shots["no_robot"])
    scene_pixels = differing_pixels(shots["replay"], shots["empty"])
    noise = differing_pixels(shots["no_robot"], again)
    print(
        f"pixels differing: robot {robot_pixels}, whole scene {scene_pixels}, same page twice "
        f"{noise}, of {WIDTH * HEIGHT}"
    )
    keep = os.environ.get("DLCC_KEEP_SCREENSHOTS")
    if keep:
        for name, path in shots.items():
            shutil.copy(path, Path(keep) / f"{name}.png")
    assert robot_pixels > ROBOT_MIN_PIXELS, f"robot drawn on only {robot_pixels} pixels"
    assert noise < ROBOT_MIN_PIXELS // 10  # the still page renders the same twice
    assert scene_pixels > robot_pixels


def test_animation_plays_in_real_time(browser, pages, planar_result):
    page = browser.new_page(viewport={"width": 640, "height": 480})
    try:
        page.goto(pages["playing"].as_uri(), timeout=60_000)
        page.wait_for_function(LOADED, timeout=30_000)
        duration = page.evaluate("viewer.animator.duration")
        run = planar_result.full_load
        assert duration == pytest.approx(run.t[-1] - run.t[0], abs=1 / replay.DEFAULT_FPS)
        t1, w1 = page.evaluate("viewer.animator.time"), time.monotonic()
        time.sleep(2.0)
        t2, w2 = page.evaluate("viewer.animator.time"), time.monotonic()
        assert 0.5 < (t2 - t1) / (w2 - w1) < 1.5, f"animation advanced {t2 - t1:.2f} s"
    finally:
        page.close()


def test_names_with_markup_stay_text(browser, pages):
    """A robot whose names hold </script>, <b> and <img onerror=...> (tests/replay_inputs.py):
    the page keeps its three scripts, no element comes from a name, no handler runs, and the
    names show in the scene controls as text."""
    page = browser.new_page(viewport={"width": 640, "height": 480})
    try:
        page.goto(pages["hostile"].as_uri(), timeout=60_000)
        page.wait_for_function(LOADED, timeout=30_000)
        time.sleep(1.0)  # let the drawing commands land
        assert page.evaluate("document.scripts.length") == 3
        assert page.evaluate("document.querySelectorAll('b, img').length") == 0
        assert page.evaluate("window.pwned") is None
        titles = page.evaluate(
            "Array.from(document.querySelectorAll('.dg .title')).map(e => e.textContent)"
        )
        assert "script%3E%3Cb%3E%22%27%26_0" in titles
    finally:
        page.close()
