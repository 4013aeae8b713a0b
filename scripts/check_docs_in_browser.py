"""Loads three pages of the built documentation site in headless Chromium and checks that they
render: the landing page, an API page and a gallery page.

For each page it saves a screenshot (``docs/_build/screenshots/*.png``, to look at), reads the
rendered DOM for text the page must show, and fails on any JavaScript error in the browser's
console or any request the page made that the server could not answer (the favicon aside:
Sphinx sites have none unless one is configured).

Run after ``scripts/docs``:  python scripts/check_docs_in_browser.py [--browser chromium]
Chromium comes from the distribution's packages (``apt-get install chromium``).
"""

from __future__ import annotations

import argparse
import functools
import http.server
import pathlib
import re
import shutil
import subprocess
import sys
import threading
from typing import List, Tuple

ROOT = pathlib.Path(__file__).resolve().parents[1]
SITE = ROOT / "docs" / "_build" / "html"
SHOTS = ROOT / "docs" / "_build" / "screenshots"

#: page -> texts its rendered DOM must contain.
PAGES = {
    "index.html": ["Second level adaptation", "Getting started", "API reference"],
    "api/generated/mmac.sweep.html": ["mmac.sweep", "store", "Parameters", "KeyboardInterrupt"],
    "auto_examples/plot_01_example1.html": ["Example 1", "sphx-glr-single-img", "parameter convergence time"],
}

#: Console lines that are errors (the theme also logs informational lines, "[PST]: ...").
CONSOLE_ERROR = re.compile(r"Uncaught|Error|error|Failed|Refused|not defined|net::")


class _Server(http.server.ThreadingHTTPServer):
    failures: List[Tuple[str, int]]


class _Handler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass  # quiet: failures are collected by log_request

    def log_request(self, code: object = "-", size: object = "-") -> None:
        status = int(code) if str(code).isdigit() else 0
        if status >= 400 and not self.path.startswith("/favicon.ico"):
            self.server.failures.append((self.path, status))  # type: ignore[attr-defined]


def _chromium(browser: str, url: str, *options: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            browser,
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-logging=stderr",
            "--log-level=0",
            "--window-size=1280,1000",
            "--virtual-time-budget=5000",
            *options,
            url,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--browser", default=shutil.which("chromium") or "chromium")
    args = parser.parse_args()
    if not (SITE / "index.html").exists():
        print(f"no site at {SITE}: run scripts/docs first", file=sys.stderr)
        return 2
    server = _Server(("127.0.0.1", 0), functools.partial(_Handler, directory=str(SITE)))
    server.failures = []
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}"
    SHOTS.mkdir(parents=True, exist_ok=True)
    problems: List[str] = []
    for page, texts in PAGES.items():
        url = f"{base}/{page}"
        shot = SHOTS / (page.replace("/", "_").replace(".html", ".png"))
        shown = _chromium(args.browser, url, f"--screenshot={shot}")
        console = [line for line in shown.stderr.splitlines() if ":CONSOLE" in line]
        errors = [line for line in console if CONSOLE_ERROR.search(line.split('"', 1)[-1])]
        dom = _chromium(args.browser, url, "--dump-dom").stdout
        missing = [text for text in texts if text not in dom]
        if not shot.exists() or shot.stat().st_size < 10_000:
            problems.append(f"{page}: no screenshot (or a blank one)")
        problems += [f"{page}: console error: {line.split(']', 1)[-1].strip()}" for line in errors]
        problems += [f"{page}: the page does not show {text!r}" for text in missing]
        print(f"{page}: {len(console)} console messages, {len(errors)} errors, screenshot {shot.name}")
    server.shutdown()
    problems += [f"request failed: {path} ({status})" for path, status in server.failures]
    for problem in problems:
        print(problem, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
