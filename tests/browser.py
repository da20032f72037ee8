"""Headless Chromium for the replay tests: screenshots, page network requests, pixel checks.

Every render gets a fresh profile, a hard timeout, and no way out to the network (a dead
proxy and a resolver that finds nothing), so a page that needs the network shows it: it
renders wrong, and its requests appear in Chromium's net log (see :func:`page_requests`).

Run ``python tests/browser.py`` to regenerate ``docs/figures/replay_screenshot.png``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from PIL import Image

__all__ = [
    "CHROMIUM",
    "BlankPageError",
    "arm_mask",
    "assert_drawn",
    "foreground_mask",
    "load_png",
    "page_requests",
    "regenerate_docs_screenshot",
    "render",
    "render_until",
]

CHROMIUM = Path("/usr/bin/chromium")
WINDOW = (800, 600)
_CONTROLS_ROWS = 24  # meshcat's "Open Controls" bar across the top right
_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--proxy-server=http://127.0.0.1:9",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)


class BlankPageError(AssertionError):
    """A screenshot shows (almost) nothing but the background."""


def render(
    page: Path | str,
    png: Path,
    budget_ms: int,
    net_log: Path | None = None,
    timeout: float = 120.0,
    virtual_time: bool = True,
) -> np.ndarray:
    """Open ``page`` (a file, or a URL), let ``budget_ms`` pass, and take a screenshot.

    Args:
        page: an HTML file (opened as file://) or an http:// URL.
        png: where the screenshot goes.
        budget_ms: virtual time to let pass (animations advance, nothing waits for real).
        net_log: write Chromium's net log here (see :func:`page_requests`).
        timeout: hard limit on Chromium's run [s]; its whole process group is killed.
        virtual_time: False for pages that keep a connection open (a live meshcat page
            never lets virtual time run out): wait ``budget_ms`` of real time instead.

    Returns:
        the screenshot as an (H, W, 3) float array in [0, 1].
    """
    url = page if isinstance(page, str) else page.resolve().as_uri()
    wait = f"--virtual-time-budget={budget_ms}" if virtual_time else f"--timeout={budget_ms}"
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        args = [
            str(CHROMIUM),
            *_FLAGS,
            f"--user-data-dir={profile}",
            wait,
            f"--window-size={WINDOW[0]},{WINDOW[1]}",
            f"--screenshot={png}",
        ]
        if net_log is not None:
            args.append(f"--log-net-log={net_log}")
        png.unlink(missing_ok=True)
        proc = subprocess.Popen(
            [*args, url], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
        )
        try:
            _, err = proc.communicate(timeout=timeout)
        finally:
            if proc.poll() is None:  # its renderer and GPU processes share the group
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    if not png.is_file():
        tail = err.decode(errors="replace").strip().splitlines()[-3:]
        raise RuntimeError(f"chromium wrote no screenshot (exit {proc.returncode}): {tail}")
    return load_png(png)


def load_png(png: Path) -> np.ndarray:
    """A PNG as an (H, W, 3) float array in [0, 1]."""
    return np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0


def render_until(
    page: Path | str,
    png: Path,
    done: Callable[[np.ndarray], bool],
    budgets_ms: Sequence[int] = (3000, 6000, 12000, 24000, 48000),
    net_log: Path | None = None,
) -> np.ndarray:
    """Render a page in real time with longer and longer waits until ``done(shot)``.

    A live page must start Chromium, load the viewer, connect and receive the scene: how long
    that takes depends on the machine's load, so the test waits for the condition (up to
    the sum of ``budgets_ms``, about 90 s), not for a fixed real-time window. The same holds
    for a page of many megabytes (embedded meshes), under whose parsing Chromium's virtual
    time was seen to hang in about 2 of 5 renders (real time: 5 of 5 in 4-5 s).

    Args:
        net_log: each attempt writes Chromium's net log here (the last attempt's stays).

    Returns:
        the first screenshot for which ``done`` holds, else the last one taken.
    """
    shot = np.zeros((1, 1, 3))
    for budget in budgets_ms:
        shot = render(page, png, budget, net_log=net_log, virtual_time=False)
        if done(shot):
            break
    return shot


def page_requests(net_log: Path) -> list[str]:
    """URLs the page itself asked for (not Chromium's own background traffic), minus data:."""
    text = net_log.read_text()
    if not text.rstrip().endswith("}"):  # Chromium may stop before closing the event list
        text = text.rstrip().rstrip(",") + "]}"
    log = json.loads(text)
    start_job = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = []
    for event in log["events"]:
        params = event.get("params", {})
        url = params.get("url")
        if event["type"] != start_job or url is None or url.startswith("data:"):
            continue  # also skips the job's end event, which has no url
        if params.get("initiator") != "not an origin":  # that is Chromium's own traffic
            urls.append(url)
    return urls


def foreground_mask(
    image: np.ndarray, background: tuple[float, float, float] = (1.0, 1.0, 1.0), tol: float = 0.06
) -> np.ndarray:
    """Pixels that differ from the background colour (meshcat's controls bar excluded)."""
    mask = np.abs(image - np.asarray(background)).max(axis=2) > tol
    mask[:_CONTROLS_ROWS] = False
    return mask


def trail_mask(image: np.ndarray, tol: float = 0.12) -> np.ndarray:
    """Pixels of the tip's trail: within ``tol`` of its purple on every channel
    (:data:`fttpnn_pin.viz.replay.scene.TRAIL_COLOR`). The page shows a piece of it once the
    replay has passed that piece, so the count grows with the replay's time, where all the
    foreground need not: the trail covers the green desired path it tracks, and the arm
    covers more or less of both as it turns."""
    from fttpnn_pin.viz.replay.scene import TRAIL_COLOR

    purple = np.array([(TRAIL_COLOR >> shift) & 0xFF for shift in (16, 8, 0)]) / 255.0
    mask = np.abs(image - purple).max(axis=2) < tol
    mask[:_CONTROLS_ROWS] = False
    return mask


def arm_mask(image: np.ndarray) -> np.ndarray:
    """Pixels of the paper arm's links and tip: saturated blue, orange or red (shaded).

    The desired path (green) and trail (purple) are neither, nor is the grey funnel.
    """
    r, b = image[..., 0], image[..., 2]
    blue = (b - r > 0.3) & (b > 0.4)
    warm = (r - b > 0.4) & (r > 0.5)  # orange link 2 and the red tip
    mask = blue | warm
    mask[:_CONTROLS_ROWS] = False
    return mask


def assert_drawn(mask: np.ndarray, min_fraction: float = 0.004, what: str = "the arm") -> None:
    """Fail unless at least ``min_fraction`` of the pixels are set in ``mask``."""
    fraction = float(mask.mean())
    if fraction < min_fraction:
        raise BlankPageError(
            f"{what} covers {fraction:.4%} of the screenshot (< "
            f"{min_fraction:.2%}): the page renders blank"
        )


def regenerate_docs_screenshot(out: Path | None = None, budget_ms: int = 4500) -> Path:
    """Render a synthetic paper-arm run's HTML replay and save the PNG for docs/replay.md."""
    sys.path.insert(0, str(Path(__file__).parent))
    from replay_helpers import synthetic_run

    from fttpnn_pin.viz.replay.play import write_html_replay

    root = Path(__file__).resolve().parent.parent
    out = out or root / "docs" / "figures" / "replay_screenshot.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "replay.html"
        write_html_replay(synthetic_run(duration=6.0), page)
        shot = Path(tmp) / "shot.png"
        assert_drawn(arm_mask(render(page, shot, budget_ms)))
        shutil.copyfile(shot, out)
    return out


if __name__ == "__main__":
    print(regenerate_docs_screenshot())
