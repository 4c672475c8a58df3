#!/usr/bin/env python3
"""A headless-Chromium screenshot of one Yamcs web page, after a real-time wait.

    screenshot.py URL OUT.png [--wait S] [--size WxH] [--click TEXT] [--chromium PATH]

Starts Chromium headless with a DevTools port, navigates to URL, waits S seconds of
wall time (the page is live: --virtual-time-budget would not let its websocket data
arrive), clicks the button labelled TEXT if asked (e.g. a chart's "1 m" range) and
waits a third of S more, captures the page as PNG over the DevTools protocol (websocket-client, which
yamcs-client brings) and stops the Chromium it started. Exit 1 with one line on failure.
"""
import base64
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request


def die(msg):
    print(f"screenshot: {msg}", file=sys.stderr)
    sys.exit(1)


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def main():
    if len(sys.argv) < 3:
        die("usage: screenshot.py URL OUT.png [--wait S] [--size WxH] [--click TEXT] [--chromium PATH]")
    url, out = sys.argv[1], sys.argv[2]
    opts = dict(zip(sys.argv[3::2], sys.argv[4::2]))
    wait_s = float(opts.get("--wait", "8"))
    w, h = (int(x) for x in opts.get("--size", "1400x900").split("x"))
    exe = opts.get("--chromium") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not exe:
        die("chromium not found (Debian: apt-get install -y chromium)")
    import websocket

    port = free_port()
    profile = tempfile.mkdtemp(prefix="fluxpin-chromium-")
    proc = subprocess.Popen(
        [exe, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         f"--remote-debugging-port={port}", f"--user-data-dir={profile}",
         f"--window-size={w},{h}", "about:blank"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 30
        targets = None
        while time.time() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json") as r:
                    targets = [t for t in json.load(r) if t.get("type") == "page"]
                if targets:
                    break
            except OSError:
                pass
            time.sleep(0.2)
        if not targets:
            die("chromium's DevTools did not answer within 30 s")
        ws = websocket.create_connection(targets[0]["webSocketDebuggerUrl"], timeout=30)
        n = [0]

        def call(method, **params):
            n[0] += 1
            ws.send(json.dumps({"id": n[0], "method": method, "params": params}))
            while True:
                m = json.loads(ws.recv())
                if m.get("id") == n[0]:
                    if "error" in m:
                        die(f"{method}: {m['error']}")
                    return m.get("result", {})

        call("Emulation.setDeviceMetricsOverride", width=w, height=h, deviceScaleFactor=1, mobile=False)
        call("Page.enable")
        call("Page.navigate", url=url)
        time.sleep(wait_s)
        click = opts.get("--click")
        if click:
            js = (
                "(() => { const b = [...document.querySelectorAll('button')]"
                f".find(e => e.textContent.trim() === {json.dumps(click)});"
                " if (!b) return false; b.click(); return true; })()"
            )
            r = call("Runtime.evaluate", expression=js, returnByValue=True)
            if not r.get("result", {}).get("value"):
                die(f"no button labelled {click!r} on {url}")
            time.sleep(wait_s / 3)
        png = base64.b64decode(call("Page.captureScreenshot", format="png")["data"])
        with open(out, "wb") as f:
            f.write(png)
        print(f"screenshot: {out} ({len(png)} bytes) of {url}")
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    main()
