"""The web viewer in a real browser: Debian's headless chromium, driven over the DevTools protocol.

The mirror serves a 120 s eclipse run (gRPC + web viewer, loopback).  Chromium
opens the web viewer URL; the test waits until the wasm viewer has drawn the
data, then asserts on the screenshot's pixels: the appendage colour appears
and the attitude needle's
in the spacecraft view (the top band of the blueprint), the θ series colour in
the plot grid (below), and neither where the other belongs.  The egui canvas
has no DOM text or accessibility tree to read, so pixels are what the page
shows.  The screenshot is kept as ``test-artifacts/rerun_web.png``.
"""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
import time
import urllib.request

import numpy as np
import pytest

import procs
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import BOOM, coupled_model
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.viz import blueprint as B
from thermal_attitude.viz import view as V

ARTIFACT = procs.REPO_ROOT / "test-artifacts" / "rerun_web.png"
WINDOW = (1600, 900)
RENDER_TIMEOUT = 180.0
"""Seconds allowed for chromium to fetch, compile and run the wasm viewer and draw the data (software GL)."""
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0", f"--window-size={WINDOW[0]},{WINDOW[1]}",
]
"""Root in a container needs --no-sandbox; --disable-gpu leaves WebGL to chromium's software rasterizer."""


def _chromium() -> str:
    exe = shutil.which("chromium")
    if exe is None:
        message = "Debian's chromium is not installed (apt-get install -y chromium)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return exe


class DevTools:
    """A minimal Chrome DevTools Protocol client on one page target (websocket-client)."""

    def __init__(self, port: int):
        import websocket

        targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json", timeout=30))
        page = next(t for t in targets if t["type"] == "page")
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=60, suppress_origin=True)
        self._id = 0

    def call(self, method: str, **params) -> dict:
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv())
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        self.ws.close()


def _devtools_port(profile, proc, timeout: float = 60.0) -> int:
    """The port chromium chose, from its DevToolsActivePort file."""
    deadline = time.monotonic() + timeout
    marker = profile / "DevToolsActivePort"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"chromium exited ({proc.returncode}):\n{procs.output(proc)}")
        if marker.exists() and marker.read_text().split():
            return int(marker.read_text().split()[0])
        time.sleep(0.2)
    raise AssertionError(f"chromium opened no DevTools port in {timeout:g} s:\n{procs.output(proc)}")


def _near(img: np.ndarray, color, tol: int = 40) -> np.ndarray:
    """Mask of pixels within ``tol`` of ``color`` in every channel."""
    return np.all(np.abs(img[..., :3].astype(int) - np.array(color)) <= tol, axis=-1)


def _regions(png: bytes) -> dict[str, int]:
    """Pixel counts of the appendage, needle and θ colours in the top band (drawing) and the bottom (plots)."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    h, w = img.shape[:2]
    top, bottom = img[int(0.05 * h): int(0.38 * h), : int(0.72 * w)], img[int(0.45 * h): int(0.95 * h)]
    theta = B.BY_KEY["theta"].color
    return {"appendage_top": int(_near(top, B.APPENDAGE_COLOR).sum()),
            "appendage_bottom": int(_near(bottom, B.APPENDAGE_COLOR).sum()),
            "needle_top": int(_near(top, B.NEEDLE_COLOR).sum()),
            "theta_top": int(_near(top, theta).sum()), "theta_bottom": int(_near(bottom, theta).sum())}


def _rendered(counts: dict[str, int]) -> bool:
    return counts["appendage_top"] >= 300 and counts["theta_bottom"] >= 300 and counts["needle_top"] >= 50


@pytest.mark.browser
@pytest.mark.slow
def test_web_viewer_shows_the_spacecraft_and_the_plots(tmp_path):
    exe = _chromium()
    p = P.validate(dict(BOOM, **{"sun.mode": "eclipses", "sun.events": [0.0, 60.0, 90.0], "sun.ramp": 2.0}))
    mirror = V.log_simulation(simulate(p, duration=120.0), coupled_model(p), mode="serve", grpc_port=0, web_port=0)
    devtools = None
    try:
        assert mirror.wait_ready(60), mirror.error
        profile = tmp_path / "chromium-profile"
        profile.mkdir()
        browser = procs.spawn([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", mirror.web_url], procs.ros_env())
        devtools = DevTools(_devtools_port(profile, browser))
        deadline = time.monotonic() + RENDER_TIMEOUT
        png, counts = b"", {}
        while time.monotonic() < deadline:
            assert browser.poll() is None, procs.output(browser)
            try:
                png = devtools.screenshot()
            except RuntimeError:  # the page is still being attached (first load)
                time.sleep(1.0)
                continue
            counts = _regions(png)
            if _rendered(counts):
                break
            time.sleep(2.0)
        ARTIFACT.parent.mkdir(exist_ok=True)
        ARTIFACT.write_bytes(png)
        title = devtools.call("Runtime.evaluate", expression="document.title", returnByValue=True)["result"]["value"]
    finally:
        if devtools is not None:
            devtools.close()
        mirror.close()
    assert title == "Rerun Viewer"
    assert _rendered(counts), f"viewer did not draw the data within {RENDER_TIMEOUT:g} s: {counts}; see {ARTIFACT}"
    assert counts["appendage_bottom"] < counts["appendage_top"] / 10, counts
    assert counts["theta_top"] < counts["theta_bottom"] / 10, counts
