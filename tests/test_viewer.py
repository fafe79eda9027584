"""The three.js HTML viewer: its data against independent facts, and the page in headless Chromium.

The browser tests skip (with the reason) only when Debian's chromium and
chromium-driver or selenium are missing; ``.ci/run`` installs them.
"""

from __future__ import annotations

import base64
import io
import json
import re
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import vgt
from vgt.errors import InputError
from vgt.motion import plan_motion
from vgt.viz.viewer import viewer_data, viewer_html, write_viewer_html

from tests.support import headless_chromium as hc

needs_browser = pytest.mark.skipif(hc.missing() is not None, reason=str(hc.missing()))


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


def frame_points(data) -> np.ndarray:
    raw = base64.b64decode(data["points_b64"])
    return np.frombuffer(raw, dtype="<f4").reshape(len(data["times"]), data["n_points"], 3)


def sample_index(motion, data) -> np.ndarray:
    """The motion sample shown in each frame (times are rounded to 1e-6 s)."""
    return np.abs(motion.t[None, :] - np.asarray(data["times"])[:, None]).argmin(axis=1)


def workspace_grid(scene):
    """A coarse grid of targets around the arm, statuses from an independent reach bound."""
    xs = np.linspace(1500.0, 2700.0, 7)
    yz = np.linspace(-600.0, 600.0, 5)
    pts = np.array([[x, y, z] for x in xs for y in yz for z in yz])
    # farther than the fully stretched arm can reach: surely unreachable
    reach = scene.n_modules * (2 * scene.module.longeron + scene.module.joint_offset)
    far = np.linalg.norm(pts, axis=1) > 0.8 * reach
    return pts, np.where(far, "unreachable", "converged")


# ------------------------------------------------------------------ static checks


def test_html_is_self_contained(scene_motion):
    scene, motion, target = scene_motion
    text = viewer_html(scene, motion, target)
    low = text.lower()
    # the only URL is the XHTML namespace three.js passes to createElementNS (never fetched;
    # the browser test below checks that no request is made)
    assert set(re.findall(r"https?://[^\s\"'`)]+", low)) <= {"http://www.w3.org/1999/xhtml"}
    assert "<script src" not in low and '<link rel="stylesheet"' not in low
    assert "import(" not in low.replace("import()", "")  # no dynamic module load
    assert "__vgt_" not in low  # every placeholder filled
    assert "default-src 'none'" in text  # CSP forbids any fetch
    assert "VGT_THREE" in text and "three.js authors" in low  # the vendored library, licence kept


def test_viewer_data_members_match_the_geometry(scene_motion):
    scene, motion, target = scene_motion
    data = viewer_data(scene, motion, target, max_frames=100)
    m = len(data["kinds"])
    assert m == len(data["edges"]) == 3 + scene.n_modules * 21  # base + 21 per module (s > 0)
    assert len(data["times"]) <= 100 and data["mode"] == "move"
    pts = frame_points(data)
    e = np.asarray(data["edges"])
    lengths = np.linalg.norm(pts[:, e[:, 1]] - pts[:, e[:, 0]], axis=-1)  # (F, m)
    kinds = np.asarray(data["kind_names"])[data["kinds"]]
    geo = scene.module
    tol = 2e-3 * geo.longeron  # float32 coordinates
    assert np.allclose(lengths[:, kinds == "batten"], geo.batten, atol=tol)
    assert np.allclose(lengths[:, kinds == "longeron"], geo.longeron, atol=tol)
    assert np.allclose(lengths[:, kinds == "offset"], geo.joint_offset, atol=tol)
    # actuator members have the commanded lengths of the frame's sample
    idx = sample_index(motion, data)
    act = lengths[:, kinds == "actuator"].reshape(len(idx), scene.n_modules, 3)
    assert np.allclose(np.sort(act, axis=-1), np.sort(motion.actuators[idx], axis=-1), atol=tol)
    assert {o["type"] for o in data["obstacles"]} == {"sphere", "box", "capsule"}
    assert len(data["tip_path"]) == motion.t.size
    assert data["times"][0] == 0 and data["times"][-1] == pytest.approx(motion.duration)
    assert np.allclose(data["tip"][-1], target, atol=1e-3)


def test_markup_in_data_cannot_break_the_page(scene_motion):
    scene = scene_motion[0]
    nasty = "</script><!--<script>"
    text = viewer_html(scene, points=[[0.0, 0, 0], [1, 1, 1]], statuses=[nasty] * 2)
    assert nasty not in text
    block = text.split('<script id="vgt-data" type="application/json">', 1)[1].split("</script>")[0]
    assert json.loads(block)["workspace"]["status_names"] == [nasty]


def test_single_configuration(tmp_path):
    scene = vgt.paper_example()
    path = write_viewer_html(tmp_path / "one.html", scene, scene.start_actuators)
    data = viewer_data(scene, scene.start_actuators)
    assert len(data["times"]) == 1 and not data["autoplay"] and data["mode"] == "plan"
    assert path.read_text().startswith("<!DOCTYPE html>")


def test_track_like_object_draws_its_path(scene_motion):
    scene, motion, _ = scene_motion
    line = motion.nodes[::20, -1, :]
    track = SimpleNamespace(t=motion.t, actuators=motion.actuators, path=line)  # no clearance
    data = viewer_data(scene, track)
    assert data["mode"] == "track"
    assert np.allclose(data["reference_path"], line, atol=1e-3)
    # clearance computed when the object has none: agrees with the motion's own
    idx = sample_index(motion, data)
    assert np.allclose(data["clearance"], motion.clearance[idx], atol=1e-6)


def test_workspace_map_counts_statuses(scene_motion):
    scene = scene_motion[0]
    pts, status = workspace_grid(scene)
    data = viewer_data(scene, points=pts, statuses=status)
    w = data["workspace"]
    assert data["mode"] == "workspace" and w["n"] == len(pts)
    counts = dict(zip(w["status_names"], w["counts"], strict=True))
    assert counts == {s: int((status == s).sum()) for s in set(status)}
    decoded = np.frombuffer(base64.b64decode(w["points_b64"]), "<f4").reshape(-1, 3)
    assert np.allclose(decoded, pts)
    assert viewer_data(scene, points=pts, statuses=status == "converged")["workspace"][
        "status_names"
    ] == ["failure", "success"]


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"motion": np.ones((2, 3))}, "actuator lengths"),
        ({"motion": SimpleNamespace(t=[0, 1], actuators=np.ones((3, 3, 3)))}, "shape"),
        ({"motion": SimpleNamespace(t=[1, 0], actuators=np.ones((2, 3, 3)))}, "non-decreasing"),
        ({"points": np.zeros((4, 2)), "statuses": ["a"] * 4}, "(N, 3)"),
        ({"points": np.zeros((4, 3)), "statuses": ["a"] * 3}, "statuses"),
        ({"points": np.zeros((4, 3))}, "both"),
        ({"max_frames": 1}, "max_frames"),
        ({"path": np.zeros((4, 2))}, "(p, 3) or (p, 6)"),
        ({"path": [[0, 0, np.nan], [1, 1, 1]]}, "finite"),
    ],
)
def test_bad_input_is_named(kwargs, word):
    with pytest.raises(InputError, match=re.escape(word)):
        viewer_data(vgt.paper_example(), **kwargs)


# ------------------------------------------------------------------ headless Chromium

_CANVAS_PNG = "return document.getElementById('view').toDataURL('image/png');"


def canvas_pixels(driver) -> np.ndarray:
    import matplotlib.image

    url = driver.execute_script(_CANVAS_PNG)
    png = base64.b64decode(url.split(",", 1)[1])
    return matplotlib.image.imread(io.BytesIO(png), format="png")[..., :3]


def open_page(driver, page: Path) -> None:
    url = page.resolve().as_uri()
    driver.get(url)
    assert driver.execute_script("return typeof window.vgtViewer") == "object"
    assert not hc.console_errors(driver)
    sent = hc.requests(driver)
    assert (url, url) in sent
    # the page asked for nothing but itself; nothing at all went to the network
    mine = [u for u, doc in sent if doc == url and u != url and not u.startswith("data:")]
    assert not mine, mine
    network = [u for u, _ in sent if u.split(":", 1)[0] in ("http", "https", "ws", "wss")]
    assert not network, network


def assert_not_blank(img: np.ndarray) -> None:
    h, w = img.shape[:2]
    assert h > 100 and w > 100
    background = np.abs(img - img[2, 2]).sum(axis=-1) > 0.1
    assert background.mean() > 0.02, background.mean()  # drawn pixels, not background only
    colours = np.unique((img[::4, ::4] * 31).round().reshape(-1, 3), axis=0)
    assert len(colours) > 20, len(colours)  # shading: many tones, not flat fills


@pytest.fixture(scope="module")
def browser():
    with hc.chromium(1000, 700) as driver:
        yield driver


@needs_browser
def test_viewer_in_headless_chromium(browser, scene_motion, tmp_path):
    scene, motion, target = scene_motion
    driver = browser
    open_page(driver, write_viewer_html(tmp_path / "move.html", scene, motion, target))
    view = "window.vgtViewer"
    assert driver.execute_script(f"return {view}.frames") > 10
    assert driver.execute_script(f"return {view}.obstacles") == 3
    assert driver.execute_script(f"return {view}.mode") == "move"

    # first frame: not blank, shaded
    driver.execute_script(f"{view}.pause(); {view}.setTime(0);")
    first = canvas_pixels(driver)
    assert_not_blank(first)

    # play: time advances by itself and a later frame differs from the first
    driver.execute_script(f"{view}.play();")
    driver.execute_script("return new Promise(r => setTimeout(r, 1200));")
    assert driver.execute_script(f"return {view}.time") > 0.5
    later = canvas_pixels(driver)
    changed = np.abs(later - first).sum(axis=-1) > 0.1
    assert changed.mean() > 0.002, changed.mean()

    # the slider drives the time, and the label shows time and clearance
    driver.execute_script(
        f"const s = document.getElementById('slider'); {view}.pause();"
        " s.value = '500'; s.dispatchEvent(new Event('input'));"
    )
    t_half = driver.execute_script(f"return {view}.time")
    assert t_half == pytest.approx(0.5 * motion.duration, rel=1e-3)
    assert f"{t_half:.2f} s" in driver.find_element("id", "time").text
    assert "clearance" in driver.find_element("id", "info").text
    assert not hc.console_errors(driver)


@needs_browser
def test_orbit_pan_and_zoom_move_the_camera(browser, scene_motion, tmp_path):
    from selenium.webdriver import ActionChains, Keys
    from selenium.webdriver.common.actions.wheel_input import ScrollOrigin

    scene, motion, target = scene_motion
    driver = browser
    open_page(driver, write_viewer_html(tmp_path / "move.html", scene, motion, target))
    driver.execute_script("window.vgtViewer.pause(); window.vgtViewer.setTime(0);")
    canvas = driver.find_element("id", "view")

    def camera():
        cam = driver.execute_script("return window.vgtViewer.camera")
        pos, aim = np.array(cam["position"]), np.array(cam["target"])
        return pos, aim, np.linalg.norm(pos - aim)

    pos0, aim0, dist0 = camera()
    before = canvas_pixels(driver)
    ActionChains(driver).click_and_hold(canvas).move_by_offset(150, 40).release().perform()
    pos1, aim1, dist1 = camera()
    assert np.linalg.norm(pos1 - pos0) > 0.05 * dist0  # orbit: the eye moved ...
    assert np.allclose(aim1, aim0) and dist1 == pytest.approx(dist0, rel=1e-6)  # ... about the aim
    driver.execute_script("window.vgtViewer.draw();")
    assert (np.abs(canvas_pixels(driver) - before).sum(axis=-1) > 0.1).mean() > 0.01

    ActionChains(driver).scroll_from_origin(ScrollOrigin.from_element(canvas), 0, -400).perform()
    _, aim2, dist2 = camera()
    assert dist2 < 0.95 * dist1 and np.allclose(aim2, aim1)  # zoom in: closer, same aim

    pan = ActionChains(driver).key_down(Keys.SHIFT).click_and_hold(canvas)
    pan.move_by_offset(-120, 60).release().key_up(Keys.SHIFT).perform()  # shift + drag: pan
    _, aim3, dist3 = camera()
    assert np.linalg.norm(aim3 - aim2) > 0.02 * dist2 and dist3 == pytest.approx(dist2, rel=1e-6)
    assert not hc.console_errors(driver)


@needs_browser
def test_track_and_workspace_pages_render(browser, scene_motion, tmp_path):
    scene, motion, _ = scene_motion
    driver = browser
    track = SimpleNamespace(t=motion.t, actuators=motion.actuators, path=motion.nodes[::20, -1])
    open_page(driver, write_viewer_html(tmp_path / "track.html", scene, track))
    assert driver.execute_script("return window.vgtViewer.mode") == "track"
    assert "path to follow" in driver.find_element("id", "legend").text

    pts, status = workspace_grid(scene)
    open_page(driver, write_viewer_html(tmp_path / "map.html", scene, points=pts, statuses=status))
    driver.execute_script("window.vgtViewer.draw();")
    assert_not_blank(canvas_pixels(driver))
    legend = driver.find_element("id", "legend").text
    assert f"unreachable {(status == 'unreachable').sum()}" in legend
    assert not hc.console_errors(driver)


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
