"""Make the viewer pictures of the documentation (docs/*.png) in headless Chromium.

    PYTHONPATH=src python docs/scripts/screenshots.py            # every picture
    PYTHONPATH=src python docs/scripts/screenshots.py viewer     # only docs/viewer.png

Needs Debian's chromium and chromium-driver and selenium (the ``test`` extra);
the browser is driven by ``tests/support/headless_chromium.py``. The pages are written
to a temporary folder; only the PNG files land in ``docs/``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))  # the repository root: tests.support

import vgt  # noqa: E402
from vgt.motion import plan_motion  # noqa: E402
from vgt.viz import write_viewer_html  # noqa: E402

from tests.support import headless_chromium as hc  # noqa: E402

DOCS = ROOT / "docs"
SCENE = ROOT / "examples" / "obstacles.toml"
TARGET = (3096.0, -628.0, -624.0)  # the README's `vgt move` example


def shoot(page: Path, png: Path, at: float | None = None) -> None:
    """Open ``page``, stop the playback at fraction ``at`` of its duration, save ``png``."""
    with hc.chromium(1200, 760) as driver:
        driver.get(page.resolve().as_uri())
        errors = hc.console_errors(driver)
        if errors:
            raise RuntimeError(f"{page.name}: console errors {errors}")
        if at is not None:
            driver.execute_script(
                "vgtViewer.pause(); vgtViewer.setTime(arguments[0] * vgtViewer.duration);", at
            )
        time.sleep(0.3)
        driver.save_screenshot(str(png))
    print(f"wrote {png.relative_to(ROOT)}")


def viewer(tmp: Path) -> None:
    """A move among the three obstacle kinds, stopped near the goal."""
    scene = vgt.load_scene(SCENE)
    goal = vgt.plan(scene, TARGET)
    motion = plan_motion(scene, scene.start_actuators, goal.actuators, rate_hz=50)
    page = write_viewer_html(tmp / "move.html", scene, motion, target=TARGET, title="vgt move")
    shoot(page, DOCS / "viewer.png", at=0.8)


def plan(tmp: Path) -> None:
    """The default planner's configuration for the README's target, every member clear."""
    scene = vgt.load_scene(SCENE)
    res = vgt.plan(scene, TARGET)
    if not res.success:
        raise RuntimeError(f"the example plan failed: {res.message}")
    page = write_viewer_html(tmp / "plan.html", scene, res.actuators, target=TARGET, title="plan")
    shoot(page, DOCS / "viewer_plan.png")


def workspace(tmp: Path) -> None:
    """A slice of the reachable set: a grid of targets planned one by one."""
    scene = vgt.load_scene(SCENE)
    xs = np.arange(1800.0, 3401.0, 200.0)
    ys = np.arange(-1200.0, 1201.0, 200.0)
    pts = np.array([[x, y, 0.0] for x in xs for y in ys])
    status = [vgt.plan(scene, p).status for p in pts]
    page = write_viewer_html(tmp / "map.html", scene, points=pts, statuses=status, title="map")
    shoot(page, DOCS / "viewer_workspace.png")


PICTURES = {"viewer": viewer, "plan": plan, "workspace": workspace}

if __name__ == "__main__":
    reason = hc.missing()
    if reason:
        sys.exit(reason)
    wanted = sys.argv[1:] or list(PICTURES)
    with tempfile.TemporaryDirectory() as d:
        for name in wanted:
            PICTURES[name](Path(d))
