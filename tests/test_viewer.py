"""The HTML viewer in a real headless Chromium, driven over the DevTools protocol.

Skips (with the reason) only when no Chromium binary is installed. Needs the
``websocket-client`` package (test extra) to speak the protocol.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import tempfile
import time
import urllib.request
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import vgt
from vgt.motion import plan_motion
from vgt.viz.viewer import viewer_data, viewer_html, write_viewer_html

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = next(
    (
        p
        for p in (
            os.environ.get("VGT_CHROMIUM"),
            shutil.which("chromium"),
            shutil.which("chromium-browser"),
            shutil.which("google-chrome"),
        )
        if p
    ),
    None,
)
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no Chromium binary (apt-get install -y chromium; or set VGT_CHROMIUM)",
)


def obstacle_scene():
    """The paper's arm with a sphere, a box and a capsule, and a motion around the sphere."""
    sc0 = vgt.paper_example()
    start = sc0.start_actuators
    goal = np.array([[520.0, 640, 640], [520, 640, 640], [579.1, 579.1, 579.1]])
    mid_tip = vgt.fk(sc0, 0.5 * (start + goal)).tip
    obstacles = (
        vgt.Sphere(mid_tip + np.array([150.0, 0, 0]), 150.0),
        vgt.Box([1200.0, -700, 0], [150.0, 150, 300]),
        vgt.Capsule([1500.0, 600, -500], [1500.0, 600, 500], 80.0),
    )
    return replace(sc0, obstacles=obstacles), start, goal


@pytest.fixture(scope="module")
def scene_motion():
    scene, start, goal = obstacle_scene()
    motion = plan_motion(scene, start, goal, rate_hz=50)
    return scene, motion, vgt.fk(scene, goal).tip


# ------------------------------------------------------------------ static checks


def test_html_is_self_contained(scene_motion):
    scene, motion, target = scene_motion
    text = viewer_html(scene, motion, target)
    low = text.lower()
    assert "http://" not in low and "https://" not in low
    assert "<script src" not in low and '<link rel="stylesheet"' not in low
    assert "__vgt_" not in low  # every placeholder filled
    assert "default-src 'none'" in text  # CSP forbids any fetch


def test_viewer_data_has_every_member_and_obstacle(scene_motion):
    scene, motion, target = scene_motion
    data = viewer_data(scene, motion, target, max_frames=100)
    m = len(data["kinds"])
    assert m == 3 + scene.n_modules * 21  # base battens + 21 members per module (s > 0)
    assert len(data["frames"]) <= 100
    assert all(len(fr) == m for fr in data["frames"])
    assert {o["type"] for o in data["obstacles"]} == {"sphere", "box", "capsule"}
    assert len(data["tip_path"]) == motion.t.size
    assert data["times"][0] == 0 and data["times"][-1] == pytest.approx(motion.duration)


def test_single_configuration(tmp_path):
    scene = vgt.paper_example()
    path = write_viewer_html(tmp_path / "one.html", scene, scene.start_actuators)
    data = viewer_data(scene, scene.start_actuators)
    assert len(data["frames"]) == 1 and not data["autoplay"]
    assert path.read_text().startswith("<!DOCTYPE html>")


# ------------------------------------------------------------------ DevTools driver


class DevTools:
    """Minimal Chrome DevTools Protocol client over one page's websocket."""

    def __init__(self, ws_url: str):
        import websocket  # websocket-client

        self.ws = websocket.create_connection(ws_url, timeout=30, suppress_origin=True)
        self.next_id = 0
        self.events: list[dict] = []

    def call(self, method: str, **params):
        self.next_id += 1
        my_id = self.next_id
        self.ws.send(json.dumps({"id": my_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == my_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def wait_event(self, method: str, timeout: float = 20.0) -> dict:
        for ev in self.events:
            if ev.get("method") == method:
                return ev
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = json.loads(self.ws.recv())
            self.events.append(msg)
            if msg.get("method") == method:
                return msg
        raise TimeoutError(method)

    def pump(self, seconds: float) -> None:
        """Keep collecting events for ``seconds``."""
        import websocket  # websocket-client

        end = time.monotonic() + seconds
        self.ws.settimeout(0.1)
        try:
            while time.monotonic() < end:
                try:
                    self.events.append(json.loads(self.ws.recv()))
                except websocket.WebSocketTimeoutException:
                    pass  # nothing arrived within 0.1 s; keep pumping
        finally:
            self.ws.settimeout(30)

    def evaluate(self, expr: str):
        res = self.call("Runtime.evaluate", expression=expr, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in res:
            raise RuntimeError(f"{expr}: {res['exceptionDetails']}")
        return res["result"].get("value")

    def close(self):
        self.ws.close()


@pytest.fixture
def browser():
    profile = tempfile.mkdtemp(prefix="vgt-chromium-")
    proc = subprocess.Popen(
        [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            "--no-first-run",
            "--no-default-browser-check",
            "--hide-scrollbars",
            "--window-size=1200,800",
            f"--user-data-dir={profile}",
            "--remote-debugging-port=0",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        port_file = Path(profile) / "DevToolsActivePort"
        end = time.monotonic() + 30
        while not (port_file.exists() and port_file.read_text().strip()):
            if time.monotonic() > end or proc.poll() is not None:
                raise RuntimeError("Chromium did not start its DevTools server")
            time.sleep(0.05)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            pages = [t for t in json.load(r) if t["type"] == "page"]
        dt = DevTools(pages[0]["webSocketDebuggerUrl"])
        yield dt
        dt.close()
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        shutil.rmtree(profile, ignore_errors=True)


_CANVAS_STATS = """(() => {
  const c = document.getElementById('view');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let fg = 0, colours = new Set();
  for (let i = 0; i < d.length; i += 4) {
    if (Math.abs(d[i] - 247) + Math.abs(d[i+1] - 247) + Math.abs(d[i+2] - 245) > 30) fg++;
    if (i % 64 === 0) colours.add((d[i] << 16) | (d[i+1] << 8) | d[i+2]);
  }
  return {w: c.width, h: c.height, fg: fg, total: d.length / 4, colours: colours.size};
})()"""

_CANVAS_PIXELS = "document.getElementById('view').toDataURL('image/png')"


def _pixels(dt: DevTools) -> np.ndarray:
    import io

    import matplotlib.image

    url = dt.evaluate(_CANVAS_PIXELS)
    png = base64.b64decode(url.split(",", 1)[1])
    return matplotlib.image.imread(io.BytesIO(png), format="png")


@needs_chromium
def test_viewer_in_headless_chromium(browser, scene_motion, tmp_path):
    scene, motion, target = scene_motion
    page = write_viewer_html(tmp_path / "viewer.html", scene, motion, target)
    url = page.resolve().as_uri()
    dt = browser
    for domain in ("Runtime", "Log", "Network", "Page"):
        dt.call(f"{domain}.enable")
    dt.call("Page.navigate", url=url)
    dt.wait_event("Page.loadEventFired")
    dt.pump(0.5)

    # no console error, no exception
    errors = [
        ev
        for ev in dt.events
        if ev.get("method") == "Runtime.exceptionThrown"
        or (
            ev.get("method") == "Runtime.consoleAPICalled"
            and ev["params"]["type"] in ("error", "assert")
        )
        or (ev.get("method") == "Log.entryAdded" and ev["params"]["entry"]["level"] == "error")
    ]
    assert not errors, errors

    # no request but the page itself (data: URLs never touch the network)
    requests = [
        ev["params"]["request"]["url"]
        for ev in dt.events
        if ev.get("method") == "Network.requestWillBeSent"
    ]
    assert url in requests
    others = [u for u in requests if u != url and not u.startswith("data:")]
    assert not others, others

    assert dt.evaluate("typeof window.vgtViewer") == "object"
    assert dt.evaluate("window.vgtViewer.frames") > 10

    # first frame: not blank
    dt.evaluate("window.vgtViewer.pause(); window.vgtViewer.setTime(0); 0")
    stats = dt.evaluate(_CANVAS_STATS)
    assert stats["w"] > 100 and stats["h"] > 100
    assert stats["fg"] > 0.01 * stats["total"], stats  # drawn pixels, not background only
    assert stats["colours"] > 5, stats
    first = _pixels(dt)

    # play: time advances by itself and a later frame differs from the first
    dt.evaluate("window.vgtViewer.play(); 0")
    dt.pump(1.5)
    t_played = dt.evaluate("window.vgtViewer.time")
    assert t_played > 0.5, t_played
    later = _pixels(dt)
    changed = np.abs(later[..., :3] - first[..., :3]).sum(axis=-1) > 0.1
    assert changed.mean() > 0.001, changed.mean()

    # the slider drives the time
    dt.evaluate(
        "(() => { const s = document.getElementById('slider'); window.vgtViewer.pause();"
        " s.value = '500'; s.dispatchEvent(new Event('input')); return 0; })()"
    )
    assert dt.evaluate("window.vgtViewer.time") == pytest.approx(0.5 * motion.duration, rel=1e-3)

    # screenshot of the middle of the motion for the README
    shot = dt.call("Page.captureScreenshot", format="png")
    png = base64.b64decode(shot["data"])
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    docs = ROOT / "docs"
    docs.mkdir(exist_ok=True)
    (docs / "viewer.png").write_bytes(png)
    dt.pump(0.2)
    late_errors = [ev for ev in dt.events if ev.get("method") == "Runtime.exceptionThrown"]
    assert not late_errors, late_errors


# ------------------------------------------------------------------ matplotlib


def test_plots_return_their_axes(scene_motion, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vgt.viz import plots

    scene, motion, target = scene_motion
    ax = plots.plot_configuration(scene, motion.goal, target=target, tip_path=motion.tip)
    assert len(ax.lines) >= 3 + 21 * scene.n_modules
    axes = plots.plot_motion_summary(motion)
    assert len(axes[0].lines) >= 9 and len(axes[2].lines) == 2
    _fig, ax2 = plt.subplots()
    assert plots.plot_clearance(motion, ax=ax2) is ax2
    out = plots.save_snapshot(tmp_path / "snap.png", scene, motion.goal, target=target)
    assert Path(out).read_bytes()[:4] == b"\x89PNG"
    plt.close("all")
