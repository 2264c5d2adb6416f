"""A headless Chromium driven over the DevTools protocol on a pipe (`--remote-debugging-pipe`:
the browser reads commands from fd 3 and writes replies to fd 4, JSON messages ended by NUL), with
Python's standard library only. Tests use it to load a report, collect every console message,
exception and network request, and measure the laid-out SVGs (the report itself has no scripts;
the measuring expression is evaluated by the harness)."""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

#: The flags the project runs Chromium with (no sandbox: CI runs as root in a container).
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--remote-debugging-pipe", "--window-size=900,1200"]
#: Upper bound on waiting for one reply (a hung browser fails the test instead of hanging it).
REPLY_SECONDS = 120.0


def chromium_path() -> Optional[str]:
    for candidate in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


class Browser:
    """One Chromium process; `load(path)` returns what the page did and how it laid out."""

    def __init__(self, executable: str) -> None:
        self._profile = tempfile.TemporaryDirectory(prefix="handeye-chromium-")
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()

        def wire() -> None:  # in the child: the pipe ends on the fds Chromium expects
            os.dup2(to_browser_r, 3)
            os.dup2(from_browser_w, 4)

        self.process = subprocess.Popen([executable, *FLAGS, f"--user-data-dir={self._profile.name}", "about:blank"],
                                        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, preexec_fn=wire, pass_fds=(3, 4))
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._buffer = b""
        self._next_id = 0
        self.events: List[Dict[str, Any]] = []

    def send(self, method: str, params: Optional[dict] = None, session: Optional[str] = None) -> dict:
        """Sends one command and returns its result (events that arrive meanwhile are kept)."""
        self._next_id += 1
        message: Dict[str, Any] = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, method: str) -> dict:
        """The first event `method` (already received or coming)."""
        for e in self.events:
            if e.get("method") == method:
                return e
        while True:
            reply = self._read()
            self.events.append(reply)
            if reply.get("method") == method:
                return reply

    def _read(self) -> dict:
        deadline = time.monotonic() + REPLY_SECONDS
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            ready, _, _ = select.select([self._from_browser], [], [], max(left, 0))
            if not ready:
                raise TimeoutError(f"no reply from Chromium in {REPLY_SECONDS:.0f} s")
            chunk = os.read(self._from_browser, 1 << 16)
            if not chunk:
                raise RuntimeError("Chromium closed the pipe: " + self._stderr())
            self._buffer += chunk
        message, _, self._buffer = self._buffer.partition(b"\0")
        return json.loads(message)

    def _stderr(self) -> str:
        try:
            self.process.kill()
            return (self.process.communicate(timeout=10)[1] or b"").decode(errors="replace")[-2000:]
        except (OSError, subprocess.SubprocessError):
            return ""

    def load(self, path: Path, measure: str) -> dict:
        """Opens `path` in a new tab, waits for its load event and returns
        {"value": the value of the `measure` expression, "errors": console errors and exceptions,
        "requests": every URL the page requested}."""
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.send(f"{domain}.enable", session=session)
        self.events.clear()
        self.send("Page.navigate", {"url": path.resolve().as_uri()}, session=session)
        self.wait_for("Page.loadEventFired")
        value = self.send("Runtime.evaluate", {"expression": measure, "returnByValue": True}, session=session)
        if "exceptionDetails" in value:
            raise RuntimeError(f"the measuring expression failed: {value['exceptionDetails']}")
        errors, requests = [], []
        for e in self.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.exceptionThrown":
                errors.append(p.get("exceptionDetails", {}).get("text", "exception"))
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                errors.append(p["entry"].get("text", "error"))
            elif m == "Network.requestWillBeSent":
                requests.append(p.get("request", {}).get("url", ""))
            elif m == "Network.loadingFailed":
                errors.append(f"failed to load: {p.get('errorText')}")
        return {"value": value["result"].get("value"), "errors": errors, "requests": requests}

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except (OSError, RuntimeError, TimeoutError):
            pass
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._to_browser)
        os.close(self._from_browser)
        self._profile.cleanup()


#: Measures every SVG of the page: its box on the page, the box of what it draws (in its own
#: units) against its viewBox, and whether the page is wider than the window.
MEASURE_SVGS = """(() => {
  const out = [];
  for (const s of document.querySelectorAll('svg')) {
    const r = s.getBoundingClientRect(), b = s.getBBox(), v = s.viewBox.baseVal;
    out.push({label: s.getAttribute('aria-label') || (s.querySelector('text') || {}).textContent || '',
              width: r.width, height: r.height, x: b.x, y: b.y, w: b.width, h: b.height,
              vw: v ? v.width : r.width, vh: v ? v.height : r.height, children: s.childElementCount});
  }
  return {svgs: out, scrollWidth: document.documentElement.scrollWidth, innerWidth: window.innerWidth,
          title: document.title};
})()"""
