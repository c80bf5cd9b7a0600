"""Real-browser tests: JupyterLab + the Labeler, driven by Playwright in Debian's chromium.

The test starts ``jupyter lab`` on 127.0.0.1 with a random token in a temporary
folder, opens a small notebook that creates a :class:`labelling.Labeler`, runs
it, draws boxes and a polygon with the mouse, uses the keyboard shortcuts and
checks the session JSON on disk; then kills the kernel mid-session and checks
that the file holds every finished edit.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest

CHROMIUM = "/usr/bin/chromium"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(),
                       reason=f"{CHROMIUM} is missing (apt-get install chromium)"),
]

NOTEBOOK_CODE = r'''
import os, cv2, numpy as np
from labelling import Labeler
rng = np.random.default_rng(0)
base = np.full((240, 320, 3), 128, np.uint8)
for _ in range(120):
    c = tuple(int(v) for v in rng.integers(0, 255, 3))
    x, y, r = (int(v) for v in (rng.integers(0, 320), rng.integers(0, 240), rng.integers(3, 12)))
    cv2.circle(base, (x, y), r, c, -1)
frames = [np.roll(base, 3 * t, axis=1) for t in range(4)]
open("kernel.pid", "w").write(str(os.getpid()))
app = Labeler(frames, "labels.json", max_width=640)
app
'''


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _read(path: Path) -> dict:
    return json.loads(path.read_text())


def _wait_for(fn, timeout: float = 30.0, what: str = "condition"):
    t0 = time.monotonic()
    last = None
    while time.monotonic() - t0 < timeout:
        try:
            last = fn()
            if last:
                return last
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what} (last value {last!r})")


def _notebook(root: Path) -> None:
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(NOTEBOOK_CODE)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nbformat.write(nb, root / "label.ipynb")


def _serve(tmp_path: Path, cmd_of):
    """Start a server ``cmd_of(root, port, token)`` on 127.0.0.1; yield its facts."""
    import urllib.request

    root = tmp_path / "root"
    root.mkdir()
    _notebook(root)
    token = secrets.token_hex(16)
    port = _free_port()
    env = dict(os.environ)
    env["JUPYTER_RUNTIME_DIR"] = str(tmp_path / "runtime")
    env["JUPYTERLAB_WORKSPACES_DIR"] = str(tmp_path / "workspaces")
    env["JUPYTERLAB_SETTINGS_DIR"] = str(tmp_path / "settings")
    log = open(tmp_path / "server.log", "w")
    proc = subprocess.Popen(cmd_of(root, port, token), cwd=root, env=env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        import urllib.error

        def up():  # any HTTP answer means the server listens (Voila has no /api/status)
            try:
                with urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=2):
                    return True
            except urllib.error.HTTPError:
                return True
        _wait_for(up, timeout=60, what="the server to start")
        yield {"url": url, "token": token, "root": root, "log": tmp_path / "server.log"}
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()


@pytest.fixture
def lab(tmp_path):
    """A JupyterLab server on 127.0.0.1 with a random token, in a temporary root."""
    pytest.importorskip("playwright.sync_api")
    yield from _serve(tmp_path, lambda root, port, token: [
        sys.executable, "-m", "jupyter", "lab", "--no-browser",
        "--ServerApp.ip=127.0.0.1", f"--ServerApp.token={token}", f"--port={port}",
        "--ServerApp.port_retries=0", f"--ServerApp.root_dir={root}",
        "--LabApp.news_url=None",
        "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
        "--ServerApp.allow_root=True"])


@pytest.fixture
def voila(tmp_path):
    """A Voila server rendering the notebook, on 127.0.0.1 with a random token."""
    pytest.importorskip("playwright.sync_api")
    pytest.importorskip("voila", reason="voila is not installed (pip install voila)")
    yield from _serve(tmp_path, lambda root, port, token: [
        sys.executable, "-m", "voila", "label.ipynb", "--no-browser",
        "--Voila.ip=127.0.0.1", f"--token={token}", f"--port={port}",
        f"--Voila.root_dir={root}"])


def _browser(p):
    return p.chromium.launch(
        executable_path=CHROMIUM,
        args=["--no-sandbox", "--disable-gpu", "--disable-background-networking",
              "--disable-component-update", "--disable-sync", "--no-first-run"])


def test_label_boxes_and_polygon_in_jupyterlab_and_survive_a_killed_kernel(lab):
    from playwright.sync_api import sync_playwright

    root: Path = lab["root"]
    labels = root / "labels.json"
    with sync_playwright() as p:
        browser = _browser(p)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            console: list[str] = []
            page.on("console", lambda m: console.append(f"{m.type}: {m.text}"))
            page.on("pageerror", lambda e: console.append(f"pageerror: {e}"))
            page.goto(f"{lab['url']}/lab/tree/label.ipynb?token={lab['token']}")
            page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=60_000)
            # wait for the kernel, then run the cell (retry: a run sent while the kernel
            # connects is dropped)
            page.wait_for_selector("text=| Idle", timeout=60_000)
            canvas = None
            for _attempt in range(3):
                page.click(".jp-Cell .jp-InputArea-editor >> nth=0")
                page.keyboard.press("Control+Enter")
                try:
                    canvas = page.wait_for_selector(
                        ".wb-label[data-image-loaded] canvas.wb-canvas", timeout=20_000)
                    break
                except Exception:
                    continue
            assert canvas is not None, "the Labeler did not appear in the notebook"
            _wait_for(lambda: labels.exists(), what="the session file")
            assert _read(labels)["annotations"] == []
            assert "n/p next/previous frame" in page.inner_text(".wb-label .wb-help")
            def at(x, y):  # image pixel -> page position (the page may have scrolled)
                bb = canvas.bounding_box()
                sx = bb["width"] / 320.0  # CSS pixels per image pixel
                return bb["x"] + x * sx, bb["y"] + y * sx

            # 1. draw a door box by dragging
            page.mouse.move(*at(40, 50))
            page.mouse.down()
            page.mouse.move(*at(80, 90), steps=5)
            page.mouse.move(*at(100, 150), steps=5)
            page.mouse.up()
            doc = _wait_for(lambda: (d := _read(labels))["annotations"] and d,
                            what="the box to be saved")
            (ann,) = doc["annotations"]
            cats = {c["id"]: c["name"] for c in doc["categories"]}
            assert cats[ann["category_id"]] == "door"
            x, y, w, h = ann["bbox"]
            assert abs(x - 40) < 3 and abs(y - 50) < 3 and abs(w - 60) < 3 and abs(h - 100) < 3

            # 2. shortcut 2 selects 'text' and relabels the selected (new) box
            page.keyboard.press("2")
            _wait_for(lambda: cats[_read(labels)["annotations"][0]["category_id"]] == "text",
                      what="relabel to text")
            # 3. draw a second box, then Delete it, then ctrl+z brings it back
            page.mouse.move(*at(200, 40))
            page.mouse.down()
            page.mouse.move(*at(260, 80), steps=5)
            page.mouse.up()
            _wait_for(lambda: len(_read(labels)["annotations"]) == 2, what="second box")
            page.keyboard.press("Delete")
            _wait_for(lambda: len(_read(labels)["annotations"]) == 1, what="delete")
            page.keyboard.press("Control+z")
            _wait_for(lambda: len(_read(labels)["annotations"]) == 2, what="undo of delete")
            # 4. move the first box by dragging its inside
            page.mouse.move(*at(70, 100))
            page.mouse.down()
            page.mouse.move(*at(80, 110), steps=5)
            page.mouse.up()
            _wait_for(lambda: any(abs(a["bbox"][0] - 50) < 3 for a in
                                  _read(labels)["annotations"]), what="moved box")
            # 5. polygon mode (g), face 1 = floor, four clicks, Enter closes
            page.keyboard.press("g")
            page.keyboard.press("1")
            for px, py in [(10, 230), (310, 230), (250, 180), (70, 180)]:
                page.mouse.click(*at(px, py))
            page.keyboard.press("Enter")
            floor = _wait_for(lambda: _read(labels)["images"][0].get("layout", {})
                              .get("polygons", {}).get("floor"), what="floor polygon")
            assert len(floor) == 4
            assert abs(floor[0][0] - 10) < 3 and abs(floor[0][1] - 230) < 3
            # 6. n goes to the next frame; the session remembers it
            page.keyboard.press("b")
            page.keyboard.press("n")
            _wait_for(lambda: _read(labels)["workbench_session"]["last_frame"] == 1,
                      what="next frame stored")
            # 7. a default box layout on frame 1; drag its top-left corner in layout mode
            page.click("button:has-text('Default box layout')")
            canvas.scroll_into_view_if_needed()
            _wait_for(lambda: _read(labels)["images"][1].get("box_corners"),
                      what="default box layout")
            page.mouse.move(*at(320 / 3, 80))
            page.mouse.down()
            page.mouse.move(*at(100, 74), steps=3)
            page.mouse.move(*at(96, 70), steps=3)
            page.mouse.up()
            tl = _wait_for(lambda: (c := _read(labels)["images"][1]["box_corners"][0])[0] < 100
                           and c, what="dragged corner")
            assert abs(tl[0] - 96) < 2 and abs(tl[1] - 70) < 2
            canvas.focus()
            page.keyboard.press("b")
            # 8. an edit on frame 1, then kill the kernel without warning
            page.mouse.move(*at(120, 60))
            page.mouse.down()
            page.mouse.move(*at(150, 120), steps=4)
            page.mouse.up()
            _wait_for(lambda: len(_read(labels)["annotations"]) == 3, what="box on frame 1")
            # the shortcuts went to the canvas, not to JupyterLab's notebook commands
            assert page.locator(".jp-Notebook .jp-Cell").count() == 1
            assert page.locator(".jp-Notebook .jp-CodeCell").count() == 1
            pid = int((root / "kernel.pid").read_text())
            os.kill(pid, signal.SIGKILL)
        except Exception as e:
            shot = root.parent / "failure.png"
            page.screenshot(path=str(shot))
            tail = "\n".join(console[-30:])
            raise AssertionError(f"{e}\nscreenshot: {shot}\nbrowser console:\n{tail}\n"
                                 f"server log: {lab['log']}") from e
        finally:
            browser.close()
    doc = _read(labels)  # still valid JSON
    assert len(doc["annotations"]) == 3
    assert {a["image_id"] for a in doc["annotations"]} == {doc["images"][0]["id"],
                                                           doc["images"][1]["id"]}
    assert json.loads((root / "labels.json.bak").read_text())["images"]
    # the kernel died holding the lock: a new session takes it over and resumes
    import numpy as np

    from labelling import LabelSession

    frames = [np.zeros((240, 320, 3), np.uint8)] * 4
    with pytest.warns(UserWarning, match="taking over a lock"):
        s = LabelSession(labels, frames)
    try:
        assert s.frame == 1
        assert [b.label for b in s.boxes(0)] == ["text", "text"]  # "2" chose text
    finally:
        s.close()


def test_the_labeler_works_in_voila(voila):
    from playwright.sync_api import sync_playwright

    labels = voila["root"] / "labels.json"
    with sync_playwright() as p:
        browser = _browser(p)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            console: list[str] = []
            page.on("console", lambda m: console.append(f"{m.type}: {m.text}"))
            page.goto(f"{voila['url']}/?token={voila['token']}")
            try:
                canvas = page.wait_for_selector(
                    ".wb-label[data-image-loaded] canvas.wb-canvas", timeout=90_000)

                def at(x, y):
                    bb = canvas.bounding_box()
                    sx = bb["width"] / 320.0
                    return bb["x"] + x * sx, bb["y"] + y * sx
                page.mouse.move(*at(30, 40))
                page.mouse.down()
                page.mouse.move(*at(90, 120), steps=5)
                page.mouse.up()
                doc = _wait_for(lambda: (d := _read(labels))["annotations"] and d,
                                what="the box drawn in Voila to be saved")
                x, y, w, h = doc["annotations"][0]["bbox"]
                assert abs(x - 30) < 3 and abs(w - 60) < 3 and abs(h - 80) < 3
                # zoom in with "+" (about the canvas centre) and draw where the zoom maps
                page.keyboard.press("+")
                cw, ch = canvas.evaluate("c => [c.width, c.height]")
                z, base = 1.25, cw / 320.0

                def at_zoomed(x, y):
                    bb = canvas.bounding_box()
                    css = bb["width"] / cw
                    cx = x * base * z + cw / 2 * (1 - z)
                    cy = y * base * z + ch / 2 * (1 - z)
                    return bb["x"] + cx * css, bb["y"] + cy * css
                page.mouse.move(*at_zoomed(150, 100))
                page.mouse.down()
                page.mouse.move(*at_zoomed(200, 160), steps=5)
                page.mouse.up()
                doc = _wait_for(lambda: len((d := _read(labels))["annotations"]) == 2 and d,
                                what="the box drawn while zoomed")
                x, y, w, h = doc["annotations"][1]["bbox"]
                assert abs(x - 150) < 2 and abs(y - 100) < 2 and abs(w - 50) < 2
                assert abs(h - 60) < 2
                page.keyboard.press("0")
                page.keyboard.press("n")
                _wait_for(lambda: _read(labels)["workbench_session"]["last_frame"] == 1,
                          what="n to go to the next frame")
            except Exception as e:
                shot = voila["root"].parent / "voila-failure.png"
                page.screenshot(path=str(shot))
                tail = "\n".join(console[-30:])
                raise AssertionError(f"{e}\nscreenshot: {shot}\nconsole:\n{tail}\n"
                                     f"server log: {voila['log']}") from e
        finally:
            browser.close()
