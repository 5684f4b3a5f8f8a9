"""The web viewer in a real browser: Debian's headless chromium, driven over the DevTools protocol.

The mirror serves a 120 s run (gRPC + web viewer, loopback): the planar boom
at sunrise, the same with an eclipse (60-90 s), and the 3-axis two_wing with
that eclipse.  Chromium (1400 × 900) opens the web viewer URL; the test waits
until the wasm viewer has drawn the data, then asserts on the screenshot's
pixels: the appendage colour and the attitude needle's (the 3-axis: the ghost
triad's) appear in the spacecraft view, series colours in the plots, and not
the drawing's colour where the plots are.  The egui canvas has no DOM text or
accessibility tree to read, so pixels are what the page shows.  The
screenshots are kept as ``test-artifacts/rerun_web_<case>.png`` (docs/rerun.md
shows them).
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

ARTIFACTS = procs.REPO_ROOT / "test-artifacts"
WINDOW = (1400, 900)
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
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=RENDER_TIMEOUT,
                                             suppress_origin=True)  # a software-GL frame of the 3-D view is slow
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


def _counts(png: bytes, regions: dict) -> dict[str, int]:
    """Pixel counts of each (colour, region) of ``regions`` {name: (colour, (y0, y1, x0, x1) as fractions[, tol])}."""
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    h, w = img.shape[:2]
    return {name: int(_near(img[int(y0 * h): int(y1 * h), int(x0 * w): int(x1 * w)], color, *tol).sum())
            for name, (color, (y0, y1, x0, x1), *tol) in regions.items()}


DRAWING, PLOTS = (0.05, 0.38, 0.0, 0.7), (0.45, 0.95, 0.0, 1.0)
"""Planar layout: the drawing (top band, left of the event log) and the plot tabs (below)."""
VIEW3D, PLOTS3D = (0.05, 0.7, 0.0, 0.38), (0.08, 0.95, 0.42, 1.0)
"""3-axis layout: the 3-D view (left) and the plot tabs (right)."""


def _planar_case():
    p = P.validate(dict(BOOM, **{"sun.mode": "eclipses", "sun.events": [0.0, 60.0, 90.0], "sun.ramp": 2.0}))
    regions = {"appendage_top": (B.APPENDAGE_COLOR, DRAWING), "appendage_bottom": (B.APPENDAGE_COLOR, PLOTS),
               "needle_top": (B.NEEDLE_COLOR, DRAWING), "theta_top": (B.BY_KEY["theta"].color, DRAWING),
               "theta_bottom": (B.BY_KEY["theta"].color, PLOTS), "dT_bottom": (B.BY_KEY["dT"].color, PLOTS)}
    return (simulate(p, duration=120.0), coupled_model(p), {}), regions, [("appendage_top", "appendage_bottom"),
                                                                         ("theta_bottom", "theta_top")]


def _planar_sunrise_case():
    (out, model, kw), regions, apart = _planar_case()
    p = P.validate(dict(BOOM))
    return (simulate(p, duration=120.0), coupled_model(p), kw), regions, apart


def _two_wing_case():
    from thermal_attitude.model import spacecraft as SC
    from thermal_attitude.viz import blueprint3d as B3

    _, base = SC.load_yaml(procs.REPO_ROOT / "config" / "two_wing.yaml")
    p = SC.validate({"sun.mode": "eclipses", "sun.events": [0.0, 60.0, 90.0], "sun.ramp": 2.0}, base=base)
    out = SC.simulate(p, duration=120.0)
    kw = {"sun": V.sun_in_N(p, out), "nu": V.illumination(p, out["t"]), "S0": p["sun.S0"]}
    regions = {"appendage_top": (B3.appendage_color(0), VIEW3D), "appendage_bottom": (B3.appendage_color(0), PLOTS3D),
               "needle_top": (B3.GHOST_COLOR, VIEW3D), "theta_top": (B3.appendage_color(1), VIEW3D),
               "theta_bottom": (B3.appendage_color(1), PLOTS3D), "dT_bottom": (B3.AXIS_COLORS["z"], PLOTS3D),
               "needle_bottom": (B3.GHOST_COLOR, PLOTS3D, 20)}  # (red and blue traces blend to purples)
    return (out, SC.build_model(p), kw), regions, [("needle_top", "needle_bottom")]


CASES = {"eclipse": _planar_case, "planar": _planar_sunrise_case, "two_wing": _two_wing_case}
"""Screenshot name → (run, model, log_simulation arguments), the colour regions checked, and the pairs (present,
absent) of regions: a colour seen where it belongs and (ten times less) not where it does not.

``theta_*`` is the planar θ colour (the 3-axis: wing_neg's, drawn in the 3-D view and plotted); ``needle_top`` the
planar attitude needle (the 3-axis: the ghost triad); ``dT_bottom`` the planar ΔT trace (the 3-axis: a z series),
which shows that the fitted ranges keep the traces inside the plots."""


def _rendered(counts: dict[str, int]) -> bool:
    return (counts["appendage_top"] >= 150 and counts["theta_bottom"] >= 300 and counts["needle_top"] >= 50
            and counts["dT_bottom"] >= 200)


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_web_viewer_shows_the_spacecraft_and_the_plots(tmp_path, case):
    exe = _chromium()
    (out, model, kw), regions, apart = CASES[case]()
    mirror = V.log_simulation(out, model, mode="serve", grpc_port=0, web_port=0, **kw)
    artifact = ARTIFACTS / f"rerun_web_{case}.png"
    devtools = None
    try:
        assert mirror.wait_ready(60), mirror.error
        profile = tmp_path / "chromium-profile"
        profile.mkdir()
        browser = procs.spawn([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", mirror.web_url], procs.ros_env())
        devtools = DevTools(_devtools_port(profile, browser))
        devtools.call("Emulation.setDeviceMetricsOverride", width=WINDOW[0], height=WINDOW[1], deviceScaleFactor=1,
                      mobile=False)  # the page is WINDOW exactly (a headless window's page is shorter)
        deadline = time.monotonic() + RENDER_TIMEOUT
        png, counts, settled = b"", {}, 0
        while time.monotonic() < deadline:
            assert browser.poll() is None, procs.output(browser)
            try:
                png = devtools.screenshot()
            except RuntimeError:  # the page is still being attached (first load)
                time.sleep(1.0)
                continue
            counts = _counts(png, regions)
            settled = settled + 1 if _rendered(counts) else 0
            if settled >= 2:  # two frames in a row: the data has arrived, not a partial first draw
                break
            time.sleep(2.0)
        ARTIFACTS.mkdir(exist_ok=True)
        artifact.write_bytes(png)
        title = devtools.call("Runtime.evaluate", expression="document.title", returnByValue=True)["result"]["value"]
    finally:
        if devtools is not None:
            devtools.close()
        mirror.close()
    assert title == "Rerun Viewer"
    assert _rendered(counts), f"viewer did not draw the data within {RENDER_TIMEOUT:g} s: {counts}; see {artifact}"
    for present, absent in apart:
        assert counts[absent] < counts[present] / 10, (present, absent, counts)
