"""The HTML replay that ``dxgrip simulate --html`` writes, loaded in a real browser: Debian's
``chromium`` headless takes screenshots of it at two virtual times.  They must show the object
(pixels of its colour, :data:`drake_dxgrip.object_models.OBJECT_RGBA`, a violet nothing else
in the scene has) large enough that the camera frames it, and differ: Meshcat replays play on
opening, so the later one shows the jaws and the object where the run took them.

Skipped where no ``chromium`` is installed (``apt-get install chromium``; ``.ci/run`` installs
it when it can).  Chromium renders WebGL in software (SwiftShader): some 5 s a screenshot.
"""

from __future__ import annotations

import colorsys
import shutil
import subprocess

import numpy as np
import pytest

from drake_dxgrip.object_models import OBJECT_RGBA

CHROMIUM = shutil.which("chromium")
WINDOW = (800, 600)  # pixels, width x height
#: Virtual milliseconds after loading: the replay has loaded and barely started; the replay
#: (1 s of simulated time, played in real time) has ended and holds its last frame.
EARLY_MS, LATE_MS, LATER_MS = 200, 2500, 3500

needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="chromium is not installed: apt-get install chromium")


def screenshot(html, png, budget_ms: int, tmp_path) -> np.ndarray:
    """``html`` rendered by headless chromium after ``budget_ms`` virtual milliseconds, as an
    (height, width, 3) float array in [0, 1]."""
    import matplotlib.image

    profile = tmp_path / f"profile-{png.stem}"  # one per run: no profile lock to wait for
    command = [
        CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu",
        "--enable-unsafe-swiftshader",  # WebGL in software, without the deprecation fallback
        "--disable-dev-shm-usage", "--no-first-run", "--hide-scrollbars",
        # Without it, virtual time and continuous WebGL animation hang about one run in two.
        "--run-all-compositor-stages-before-draw",
        f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
        f"--virtual-time-budget={budget_ms}", f"--screenshot={png}", html.as_uri()]
    for _attempt in range(3):
        png.unlink(missing_ok=True)
        try:
            subprocess.run(command, capture_output=True, timeout=180, check=False)
        except subprocess.TimeoutExpired:
            continue
        if png.exists():
            return matplotlib.image.imread(png)[..., :3]
    pytest.fail(f"chromium wrote no screenshot of {html} in 3 attempts: {' '.join(command)}")


def object_mask(image: np.ndarray) -> np.ndarray:
    """Pixels of the object's hue (shaded brighter or darker, but saturated)."""
    from matplotlib.colors import rgb_to_hsv

    hue, saturation, _ = colorsys.rgb_to_hsv(*OBJECT_RGBA[:3])
    hsv = rgb_to_hsv(np.clip(image, 0.0, 1.0))
    distance = np.abs((hsv[..., 0] - hue + 0.5) % 1.0 - 0.5)  # around the colour circle
    return (distance < 20 / 360) & (hsv[..., 1] > 0.5 * saturation) & (hsv[..., 2] > 0.15)


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    """The replay of the README's rolling scenario, and screenshots of it."""
    from drake_dxgrip.cli import main

    tmp_path = tmp_path_factory.mktemp("replay")
    html = tmp_path / "roll.html"
    assert main(["simulate", "--scenario", "roll_sphere", "--duration", "1", "--quiet",
                 "--html", str(html)]) == 0
    shots = {ms: screenshot(html, tmp_path / f"t{ms}.png", ms, tmp_path)
             for ms in (EARLY_MS, LATE_MS, LATER_MS)}
    return html, shots


def test_the_object_is_drawn_in_a_colour_of_its_own():
    # Not one of the gripper's (models/dxgrip2.sdf) nor of Drake's contact-force arrows.
    import re
    from pathlib import Path

    sdf = (Path(__file__).resolve().parents[1] / "models" / "dxgrip2.sdf").read_text()
    hue, saturation, _ = colorsys.rgb_to_hsv(*OBJECT_RGBA[:3])
    colours = [tuple(map(float, m.split()[:3])) for m in re.findall(r"<diffuse>(.*?)</diffuse>",
                                                                    sdf)]
    colours += [(0, 1, 0), (1, 0, 0), (0, 0, 1)]
    for rgb in colours:
        h, s, _ = colorsys.rgb_to_hsv(*rgb)
        if s > 0.5 * saturation:  # saturated enough for object_mask
            assert abs((h - hue + 0.5) % 1.0 - 0.5) > 40 / 360, rgb


@needs_chromium
@pytest.mark.slow
def test_the_replay_shows_the_object_framed(replay):
    html, shots = replay
    height, width = WINDOW[1], WINDOW[0]
    for ms, image in shots.items():
        assert image.shape[:2] == (height, width)
        mask = object_mask(image)
        rows, cols = np.nonzero(mask)
        assert len(rows) > 0, f"no pixel of the object's colour at {ms} ms"
        # Framed: the object (5 cm across, in a view of the 15 cm gripper) is over a tenth of
        # the window's height, and its middle in the window's middle half.  (The default
        # camera drew it a few pixels across, at the grid's origin.)
        extent = rows.max() - rows.min() + 1
        assert extent > 0.1 * height, f"the object is {extent} px tall at {ms} ms"
        assert height / 4 < rows.mean() < 3 * height / 4
        assert width / 4 < cols.mean() < 3 * width / 4


@needs_chromium
@pytest.mark.slow
def test_the_replay_plays(replay):
    html, shots = replay
    changed = np.abs(shots[LATE_MS] - shots[EARLY_MS]).max(axis=2) > 0.1
    held = np.abs(shots[LATER_MS] - shots[LATE_MS]).max(axis=2) > 0.1
    # The jaws moved 8 mm apart along the reach and the object rolled between them...
    assert changed.sum() > 0.005 * changed.size, f"{changed.sum()} pixels changed"
    # ... and then the replay ended, holding its last frame (so the change was the animation,
    # not the page still loading).
    assert held.sum() < 0.1 * changed.sum(), f"{held.sum()} vs {changed.sum()} pixels"
