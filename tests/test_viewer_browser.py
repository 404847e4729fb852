"""The default layout, looked at in a real browser.

A 2 s driveline run is recorded and served the way a user without a display opens it,
``pwsys replay FILE --web`` (rerun's ``rerun --serve-web``); the address it prints is
opened in headless Chromium (the Debian package, driven by Playwright from PyPI) and
screenshotted until the page stops changing. The screenshot must show

* the mode track: a band across the page in the mode colours, stick and slip both;
* the overview's curves in their colours (``Tf`` and ``Gamma``, the slip speed
  ``delta1_dot``, ``delta2``), each across most of the width, stacked in the layout's
  order above the track.

A blank page, an error page, rerun's welcome screen (the address without the
recording) or a recording that never loads fails. Where the viewer reports its state
(``viewer_state()`` of its web handle, rerun >= 0.46) the views must be there by name.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from helpers import load_model

sync_api = pytest.importorskip("playwright.sync_api",
                               reason="playwright is not installed (pip install playwright)")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
if not os.path.isfile(CHROMIUM):
    pytest.skip("Chromium is not installed (apt-get install chromium)", allow_module_level=True)
Image = pytest.importorskip("PIL.Image")  # with matplotlib

import pwsys  # noqa: E402
from pwsys.outputs.rerun_sink import (  # noqa: E402
    MODE_COLORS,
    OVERVIEW_COLORS,
    RerunRecorder,
    overview_panels,
)

pytestmark = [pytest.mark.slow, pytest.mark.subprocess]

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 1280, "height": 800}
# First-visit notices (analytics, the examples it cannot fetch offline) would cover the
# legends; they are the viewer's, not the layout's.
QUERY = "&analytics=off&hide_welcome_screen&persist=0"
DEADLINE = 150.0  # s: a loaded machine renders in software slowly; 10-30 s is usual


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _rgb(color: int) -> np.ndarray:
    return np.array([(color >> 24) & 255, (color >> 16) & 255, (color >> 8) & 255]) / 255


def _hue(rgb: np.ndarray) -> np.ndarray:
    """Hue in degrees of RGB values in [0, 1] (last axis)."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    mx, mn = rgb.max(-1), rgb.min(-1)
    d = np.maximum(mx - mn, 1e-9)
    h = np.where(mx == r, ((g - b) / d) % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4))
    return h * 60.0


class Picture:
    """Where the colours of the mode track and of the overview's curves are on a screenshot."""

    def __init__(self, png: bytes) -> None:
        self.rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) / 255
        mx, mn = self.rgb.max(-1), self.rgb.min(-1)
        # Saturated and not dark: plotted colour, not text, grid or background (either theme).
        self.colored = (mx > 0.3) & ((mx - mn) / np.maximum(mx, 1e-9) > 0.3)
        self.hue = _hue(self.rgb)

    def near(self, color: int, tol: float = 8.0) -> np.ndarray:
        d = np.abs((self.hue - float(_hue(_rgb(color))) + 180.0) % 360.0 - 180.0)
        return self.colored & (d < tol)

    def track_rows(self, modes: int) -> tuple[np.ndarray, list[int]]:
        """Rows where at least 30 % of the width is in mode colours, and the pixel count of
        each mode there."""
        masks = [self.near(c) for c in MODE_COLORS[:modes]]
        rows = np.flatnonzero(np.mean(np.any(masks, axis=0), axis=1) > 0.3)
        return rows, [int(m[rows].sum()) for m in masks]

    def curve(self, color: int, above: int) -> tuple[int, float, float]:
        """Pixels of a curve's colour above row ``above``: count, median row, and the
        width between the 2nd and 98th percentile of their columns (fraction of the page)."""
        ys, xs = np.nonzero(self.near(color, 6.0)[:above])
        if len(xs) == 0:
            return 0, float("nan"), 0.0
        lo, hi = np.percentile(xs, [2, 98])
        return len(xs), float(np.median(ys)), float((hi - lo) / self.rgb.shape[1])


def check(pic: Picture, panels: list[dict[str, int]], modes: int) -> list[str]:
    """What is missing from the screenshot (empty: the overview is drawn).

    ``panels``: the overview's panels from the top, each the colour of its curves.
    """
    rows, per_mode = pic.track_rows(modes)
    if len(rows) < 6:
        return [f"no mode track: {len(rows)} rows mostly in mode colours"]
    problems = []
    if min(per_mode[:2]) < 0.05 * sum(per_mode):  # stick and slip_pos both on the track
        problems.append(f"the mode track lacks a mode: pixels per mode {per_mode}")
    top, last = int(rows.min()), -1.0
    for curves in panels:
        centre = []
        for name, color in curves.items():
            n, median, width = pic.curve(color, top)
            if n < 300 or width < 0.5:
                problems.append(f"curve {name}: {n} pixels over {width:.0%} of the width")
            centre.append(median)
        here = float(np.mean(centre))
        if here < last:  # top to bottom in the layout's order, all above the track
            problems.append(f"panel {list(curves)} (row {here:.0f}) above the one before "
                            f"({last:.0f})")
        last = max(last, here)
    return problems


def _strings(data: bytes) -> set[str]:
    """Every string in a protobuf message and its sub-messages (wire format only)."""
    found: set[str] = set()

    def walk(b: bytes) -> bool:
        i = 0
        while i < len(b):
            key, i = _varint(b, i)
            wire = key & 7
            if wire == 0:
                _, i = _varint(b, i)
            elif wire in (1, 5):
                i += 8 if wire == 1 else 4
            elif wire == 2:
                n, i = _varint(b, i)
                if i + n > len(b):
                    return False
                part = b[i:i + n]
                i += n
                try:
                    text = part.decode()
                    if text.isprintable():
                        found.add(text)
                        continue
                except UnicodeDecodeError:
                    pass
                walk(part)
            else:
                return False
        return i == len(b)

    try:
        walk(data)
    except IndexError:
        pass
    return found


def _varint(b: bytes, i: int) -> tuple[int, int]:
    out = shift = 0
    while True:
        c = b[i]
        i += 1
        out |= (c & 0x7F) << shift
        shift += 7
        if c < 0x80:
            return out, i


@pytest.fixture()
def served(tmp_path: Path):
    """A 2 s driveline recording served by ``pwsys replay --web``: the address it prints."""
    path = tmp_path / "driveline.rrd"
    with RerunRecorder(path) as rec:
        pwsys.simulate(load_model("driveline"), 2.0, dt_out=2e-3, observer=rec)
    log = tmp_path / "replay.log"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-P", "-m", "pwsys", "replay", str(path),
                                 "--web", "--port", str(_free_port())], env=env,
                                stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    try:
        url, end = None, time.monotonic() + 60
        while time.monotonic() < end and proc.poll() is None:
            m = re.search(r"viewer of .* at (http://\S+)", log.read_text())
            if m:
                try:  # the page is served
                    with urllib.request.urlopen(m.group(1).split("?")[0], timeout=2):
                        url = m.group(1)
                        break
                except OSError:
                    pass
            time.sleep(0.2)
        assert url, f"pwsys replay --web did not serve (exit {proc.poll()}): {log.read_text()}"
        yield url
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # pwsys and the viewer it started
        proc.wait()


def test_the_default_layout_in_chromium(served: str, tmp_path: Path) -> None:
    model = load_model("driveline").numeric()
    layout = [[x for _, x in p.signals] for p in overview_panels(model)]
    assert layout == [["Tf", "Gamma"], ["delta1_dot"], ["delta2"]]
    colors = dict(zip([x for names in layout for x in names], OVERVIEW_COLORS, strict=False))
    panels = [{x: colors[x] for x in names} for names in layout]
    shot = tmp_path / "viewer.png"
    t0 = time.monotonic()
    with sync_api.sync_playwright() as pw, tempfile.TemporaryDirectory() as profile:
        ctx = pw.chromium.launch_persistent_context(profile, executable_path=CHROMIUM,
                                                    args=ARGS, headless=True, viewport=VIEWPORT)
        try:
            page = ctx.pages[0] if ctx.pages else ctx.new_page()
            page.goto(served + QUERY, timeout=60_000)
            png, prev, problems = b"", None, ["no screenshot"]
            while time.monotonic() - t0 < DEADLINE:
                png = page.screenshot(timeout=90_000)
                pic = Picture(png)
                problems = check(pic, panels, len(model.mode_names))
                # Drawn, and settled: the last data arrived and nothing moves any more.
                if not problems and prev is not None and np.array_equal(pic.rgb, prev):
                    break
                prev = pic.rgb
            shot.write_bytes(png)
            assert not problems, f"{problems}; screenshot {shot}"
            assert not page.evaluate("() => !!(window._handle && window._handle.has_panicked())")
            state = page.evaluate("() => window._handle && window._handle.viewer_state "
                                  "? Array.from(window._handle.viewer_state()) : null")
        finally:
            ctx.close()
    if state is not None:
        names = _strings(bytes(state))
        if "TimeSeries" in names:  # a state this test can read (rerun 0.46, 0.47)
            want = {"Tf and Gamma against ±Tsf [N m]", "delta1_dot [rad/s]", "delta2 [rad]",
                    "mode", "transitions", "events (exact)", "Te (input) [N m]",
                    "Te (output) [N m]", "TD (constant) [N m]"}
            assert want <= names, f"views missing in the viewer: {sorted(want - names)}"
