"""Open an HTML file in headless Chromium over the DevTools protocol (websocket-client):
console messages, exceptions, failed loads, every image's natural size, the section
headings, and a full-page screenshot."""

import base64
import json
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium() -> str | None:
    """Path of the chromium executable, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


class _Page:
    def __init__(self, ws_url: str):
        import websocket

        self.ws = websocket.create_connection(ws_url, timeout=60, suppress_origin=True)
        self.n = 0
        self.events = []

    def call(self, method: str, **params):
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.n:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def wait_event(self, method: str, limit_s: float = 60.0):
        # a protocol wait, not a test time limit: the load event of a local file
        end = time.monotonic() + limit_s
        while time.monotonic() < end:
            for e in self.events:
                if e.get("method") == method:
                    return e
            self.events.append(json.loads(self.ws.recv()))
        raise RuntimeError(f"no {method} event")


def inspect(html: Path, screenshot: Path, width: int = 1280, height: int = 4000) -> dict:
    """Load ``html`` (file URL) and return ``{"console": [...], "exceptions": [...],
    "failed": [...], "images": [(alt, naturalWidth, naturalHeight)], "h2": [...], "page_width": px,
    "view_width": px, "wide": [(tag, caption, right edge px)] of every table, figure or pre
    block reaching past the window's width or scrolling inside}``;
    writes a screenshot of the top ``height`` pixels."""
    exe = chromium()
    udd = tempfile.mkdtemp(prefix="footfe-chromium-")
    proc = subprocess.Popen([exe, *FLAGS, f"--user-data-dir={udd}", "--remote-debugging-port=0",
                             f"--window-size={width},{height}", "about:blank"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        ws_url = None
        for line in proc.stderr:
            if "DevTools listening on" in line:
                ws_url = line.split("DevTools listening on", 1)[1].strip()
                break
        assert ws_url, "chromium did not open its DevTools port"
        import urllib.request

        port = ws_url.split(":")[2].split("/")[0]
        targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json").read())
        page = _Page(next(t for t in targets if t["type"] == "page")["webSocketDebuggerUrl"])
        for domain in ("Page", "Runtime", "Log", "Network"):
            page.call(f"{domain}.enable")
        page.call("Page.navigate", url=html.resolve().as_uri())
        page.wait_event("Page.loadEventFired")
        page.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)
        js = ("JSON.stringify({images: Array.from(document.images).map(i => [i.alt, i.naturalWidth, i.naturalHeight,"
              " i.complete]), h2: Array.from(document.querySelectorAll('h2')).map(h => h.textContent),"
              " page_width: document.documentElement.scrollWidth, view_width: window.innerWidth,"
              " wide: Array.from(document.querySelectorAll('table, figure, pre')).filter("
              "e => e.getBoundingClientRect().right > window.innerWidth || e.scrollWidth > e.clientWidth + 1)"
              ".map(e => [e.tagName, (e.querySelector('caption, figcaption') || e).textContent.slice(0, 80),"
              " Math.round(e.getBoundingClientRect().right)])})")
        got = json.loads(page.call("Runtime.evaluate", expression=js, returnByValue=True)["result"]["value"])
        shot = page.call("Page.captureScreenshot", format="png")
        screenshot.write_bytes(base64.b64decode(shot["data"]))
        ev = page.events
        got["console"] = [e["params"] for e in ev if e.get("method") == "Runtime.consoleAPICalled"]
        got["console"] += [e["params"]["entry"] for e in ev if e.get("method") == "Log.entryAdded"
                           and e["params"]["entry"].get("level") in ("error", "warning")]
        got["exceptions"] = [e["params"] for e in ev if e.get("method") == "Runtime.exceptionThrown"]
        got["failed"] = [e["params"] for e in ev if e.get("method") == "Network.loadingFailed"]
        page.ws.close()
        return got
    finally:
        proc.kill()
        proc.wait()
        shutil.rmtree(udd, ignore_errors=True)
