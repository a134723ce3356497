#!/usr/bin/env python3
"""Loads a page of `afm web` in headless Chromium and records what a person sees: a screenshot,
the DOM, and the live image's canvas as raw RGB. Used by tests/system/web_view_test.cpp (and to
make docs/images/web.png).

  web_browser.py URL OUT_DIR [--wait-lines N] [--timeout S] [--size WxH] [--eval-file JS]

Chromium is driven over the DevTools protocol on a pipe (--remote-debugging-pipe: JSON messages
ending in NUL on fds 3 and 4; standard library only). `chromium --screenshot` cannot be used on a
live page: with --virtual-time-budget the open event stream (/api/events) holds virtual time and
the screenshot never comes; without it the screenshot is taken at the load event, before the page
has fetched and drawn the lines. Here the script waits until the page's progress text says at
least N lines were received, then captures.

Writes OUT_DIR/screenshot.png, OUT_DIR/dom.html, OUT_DIR/canvas.rgb (the pixels inside the 1 px
#00ff00 frame of the image canvas, row-major RGB) and OUT_DIR/browser.json:
{"progress": <#progress text at capture>, "canvas": {"x", "y", "w", "h"}, "elapsed_s"}.
Exit 0 when all were written; 1 with a message otherwise (no chromium: 1, never a silent skip).
"""
import base64
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import zlib


class Cdp:
    def __init__(self, argv):
        r_in, w_in = os.pipe()    # we write, chromium reads on fd 3
        r_out, w_out = os.pipe()  # chromium writes on fd 4, we read

        def child():
            os.dup2(r_in, 3)
            os.dup2(w_out, 4)

        self.proc = subprocess.Popen(argv, preexec_fn=child, close_fds=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(r_in)
        os.close(w_out)
        self.w, self.r = w_in, r_out
        self.buf = b""
        self.next_id = 0
        self.events = []

    def send(self, method, params=None, session=None, timeout=30):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.w, json.dumps(msg).encode() + b"\0")
        t0 = time.time()
        while time.time() - t0 < timeout:
            m = self.read()
            if m.get("id") == self.next_id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)
        raise RuntimeError(f"{method}: no answer within {timeout} s")

    def read(self):
        while b"\0" not in self.buf:
            chunk = os.read(self.r, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed the DevTools pipe")
            self.buf += chunk
        msg, self.buf = self.buf.split(b"\0", 1)
        return json.loads(msg)

    def close(self):
        try:
            os.write(self.w, json.dumps({"id": 0, "method": "Browser.close"}).encode() + b"\0")
        except OSError:
            pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def decode_png(data):
    """8-bit RGB or RGBA, non-interlaced PNG -> (w, h, rows of RGB bytes)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and ctype in (2, 6) and interlace == 0, f"PNG type {ctype}/{depth} not handled"
            bpp = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        prev = line
        rows.append(bytes(line) if bpp == 3 else bytes(v for k, v in enumerate(line) if k % 4 != 3))
    return w, h, rows


def main():
    args = sys.argv[1:]
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    url, out = args[0], args[1]
    opts = dict(zip(args[2::2], args[3::2]))
    wait_lines = int(opts.get("--wait-lines", "1"))
    timeout = float(opts.get("--timeout", "60"))
    width, height = (int(v) for v in opts.get("--size", "1100x800").split("x"))
    script = open(opts["--eval-file"]).read() if "--eval-file" in opts else None
    evaluated = None
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if not exe:
        print("web_browser.py: chromium is not installed (deploy/setup.sh installs the Debian package chromium)", file=sys.stderr)
        return 1
    os.makedirs(out, exist_ok=True)
    profile = tempfile.mkdtemp(prefix="afm-chromium-")
    t0 = time.time()
    cdp = Cdp([exe, "--headless", "--no-sandbox", "--disable-gpu", "--remote-debugging-pipe", f"--user-data-dir={profile}",
               "--no-first-run", "--no-default-browser-check", "--force-color-profile=srgb", f"--window-size={width},{height}",
               "about:blank"])
    try:
        target = cdp.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        s = cdp.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        cdp.send("Emulation.setDeviceMetricsOverride", {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}, s)
        cdp.send("Page.enable", {}, s)
        cdp.send("Page.navigate", {"url": url}, s)
        while cdp.send("Runtime.evaluate", {"expression": "document.readyState", "returnByValue": True}, s)["result"].get("value") != "complete":
            if time.time() - t0 > timeout:
                print("web_browser.py: the page did not load", file=sys.stderr)
                return 1
            time.sleep(0.05)
        if script is not None:
            r = cdp.send("Runtime.evaluate", {"expression": "(async () => {" + script + "})()", "awaitPromise": True, "returnByValue": True},
                         s, timeout=timeout)
            evaluated = r.get("result", {}).get("value")
            print(f"eval: {evaluated}", flush=True)
        progress = ""
        while True:
            r = cdp.send("Runtime.evaluate", {"expression": "(document.getElementById('progress')||{}).textContent||''",
                                              "returnByValue": True}, s)
            progress = r.get("result", {}).get("value", "")
            m = re.search(r"(\d+) lines shown", progress)
            if m and int(m.group(1)) >= wait_lines:
                break
            if time.time() - t0 > timeout:
                print(f"web_browser.py: the page showed no {wait_lines} lines within {timeout} s (progress: '{progress}')", file=sys.stderr)
                return 1
            time.sleep(0.1)
        # Two animation frames: what was drawn is on screen.
        cdp.send("Runtime.evaluate", {"expression": "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))",
                                      "awaitPromise": True}, s)
        shot = base64.b64decode(cdp.send("Page.captureScreenshot", {"format": "png"}, s)["data"])
        progress = cdp.send("Runtime.evaluate", {"expression": "document.getElementById('progress').textContent", "returnByValue": True},
                            s)["result"]["value"]
        dom = cdp.send("Runtime.evaluate", {"expression": "document.documentElement.outerHTML", "returnByValue": True}, s)["result"]["value"]
        rect = cdp.send("Runtime.evaluate", {"expression": "JSON.stringify(document.getElementById('image').getBoundingClientRect())",
                                             "returnByValue": True}, s)["result"]["value"]
    except (RuntimeError, OSError, KeyError) as e:
        print(f"web_browser.py: {e}", file=sys.stderr)
        return 1
    finally:
        cdp.close()
        shutil.rmtree(profile, ignore_errors=True)
    with open(os.path.join(out, "screenshot.png"), "wb") as f:
        f.write(shot)
    with open(os.path.join(out, "dom.html"), "w") as f:
        f.write(dom)
    # The canvas: inside its green frame (the bounding rectangle includes the 1 px border).
    w, h, rows = decode_png(shot)
    b = json.loads(rect)
    x0, y0 = round(b["x"]) + 1, round(b["y"]) + 1
    cw, ch = round(b["width"]) - 2, round(b["height"]) - 2
    frame_ok = all(rows[y0 - 1][3 * x:3 * x + 3] == b"\x00\xff\x00" for x in range(x0, x0 + cw))
    if not frame_ok:
        print(f"web_browser.py: no #00ff00 frame around the canvas at ({x0}, {y0}) in the screenshot", file=sys.stderr)
        return 1
    with open(os.path.join(out, "canvas.rgb"), "wb") as f:
        for y in range(y0, y0 + ch):
            f.write(rows[y][3 * x0:3 * (x0 + cw)])
    info = {"progress": progress, "canvas": {"x": x0, "y": y0, "w": cw, "h": ch}, "elapsed_s": round(time.time() - t0, 2), "eval": evaluated}
    with open(os.path.join(out, "browser.json"), "w") as f:
        json.dump(info, f)
    print(json.dumps(info))
    return 0


if __name__ == "__main__":
    sys.exit(main())
