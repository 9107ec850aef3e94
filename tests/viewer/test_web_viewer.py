"""The web viewer in a real browser: Debian's headless Chromium driven by Playwright.

The test starts the viewer on a free local port, opens it, waits for the scene, takes a screenshot
and checks that the canvas shows the sheet (pixels in the height gradient's colours where the sheet
is), that the control panel is there, and that one control works (Step advances the run).
The browser is Debian's Chromium where installed, else Playwright's own (`playwright install chromium`). Without
either it is skipped, except under CI (the CI variable set), where it fails: .ci/run installs Debian's.
"""

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

playwright_api = pytest.importorskip("playwright.sync_api")
from ..conftest import free_port  # noqa: E402


def _browser() -> str | None:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found:
        return found
    try:
        with playwright_api.sync_playwright() as p:
            own = p.chromium.executable_path
    except Exception:  # noqa: BLE001 - no Playwright driver: no browser
        return None
    return own if own and Path(own).exists() else None


CHROMIUM = _browser()
if CHROMIUM is None and os.environ.get("CI"):
    raise RuntimeError("CI needs a Chromium for the viewer test: Debian's chromium package (.ci/run installs it)")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium: apt-get install chromium, or playwright "
                                                          "install chromium")


@pytest.fixture
def viewer():
    import springmesh as sm
    from springmesh.viewer.web import Viewer

    scene = sm.load_scene("paper-cube-sj").with_updates(
        {"mesh.cells": [8, 8], "mesh.spacing": 2.5, "mesh.nodes.radius": 2.5, "bodies.cube.position": [10, 0, 10]})
    v = Viewer.for_scene(scene, port=free_port()).start()
    v.step(30)  # a dented sheet: several height bands on screen
    yield v
    v.stop()


def _gradient_pixels(png: bytes) -> float:
    """Share of the 3D view's pixels (left of the control panel, below the notices) that are strongly
    coloured: the sheet's height gradient, not the white background, the grey ground or the grey cube."""
    import io

    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)[200:, :840]
    chroma = img.max(axis=2) - img.min(axis=2)
    return float(np.mean(chroma > 80))


def test_viewer_renders_the_sheet_and_its_controls_work(viewer, tmp_path):
    with playwright_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True,
                                    args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"])
        page = browser.new_page(viewport={"width": 1200, "height": 800})
        page.goto(f"http://127.0.0.1:{viewer.port}")
        page.wait_for_selector("canvas", timeout=30_000)
        page.get_by_text("Regenerate").wait_for(timeout=30_000)
        # the meshes arrive over the websocket and software WebGL draws them: look until they are there
        coloured = 0.0
        for _ in range(30):
            page.wait_for_timeout(1000)
            shot = page.screenshot(path=str(tmp_path / "viewer.png"))
            coloured = _gradient_pixels(shot)
            if coloured > 0.05:
                break
        assert coloured > 0.05, f"no height-coloured sheet on the canvas ({coloured:.1%} of the view)"
        assert page.get_by_text("Play").count() >= 1 and page.get_by_text("Link law").count() >= 1
        step_before = viewer.sim._state.step
        page.get_by_role("button", name="Step").click()
        page.wait_for_timeout(1500)
        assert viewer.sim._state.step == step_before + 1
        assert page.get_by_text(f"step {step_before + 1}").count() >= 1
        page.get_by_text("Show nodes").click()  # its checkbox: the node spheres appear in the scene
        page.wait_for_timeout(1500)
        assert viewer.show_nodes.value and "nodes" in viewer.__dict__.get("_handles", {})
        browser.close()
