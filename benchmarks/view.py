"""The viewer's size and opening time per mesh: the page ``conformap view --flat`` writes, opened in
headless Chromium (through Playwright) until drawn.

Run: python benchmarks/view.py [MESH ...] [--browser PATH]

MESH is a name in ../shared/meshes (default: all of them). Per mesh: vertices, the page's size in
MB, the seconds to write it (map included), and the milliseconds from the page's start to its
first drawn frame (``performance.now()`` when it is ready), median of three loads: a markdown
table (the documentation's benchmarks page holds one). Nothing is asserted.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared" / "meshes"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("meshes", nargs="*")
    ap.add_argument("--browser", default=shutil.which("chromium") or shutil.which("chromium-browser"))
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    from conformap.cli import main as cli

    names = args.meshes or sorted(p.stem for p in SHARED.glob("*.obj"))
    print("| mesh | vertices | page MB | written in s | opened and drawn in ms |", flush=True)
    print("|---|---|---|---|---|", flush=True)
    with tempfile.TemporaryDirectory() as d, sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=args.browser, args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
        )
        for name in names:
            out = Path(d) / f"{name}.html"
            t0 = time.perf_counter()
            cli(["view", str(SHARED / f"{name}.obj"), "-o", str(out), "--flat", "-q"])
            written = time.perf_counter() - t0
            opened = []
            for _ in range(3):
                page = browser.new_page(viewport={"width": 900, "height": 700})
                page.goto(out.as_uri())
                page.wait_for_selector("body[data-ready]", timeout=60_000)
                opened.append(float(page.evaluate("document.body.dataset.ready")))
                page.close()
            vertices = sum(1 for line in (SHARED / f"{name}.obj").open() if line.startswith("v "))
            mb = out.stat().st_size / 1e6
            print(f"| {name} | {vertices} | {mb:.1f} | {written:.2f} | {statistics.median(opened):.0f} |", flush=True)
        browser.close()


if __name__ == "__main__":
    main()
