"""Load every page of the built book in headless chromium and check what a reader sees.

Usage: python tests/browser_check.py [_build/html] [--chromium chromium] [--animation-page 06_objectives]

For each HTML page the DOM is dumped after its scripts ran (chromium
``--dump-dom`` with a virtual time budget), and three things are checked:

1. the formulas are typeset: every math element of the page's source became
   MathJax output (``mjx-container``), MathJax reports no error
   (``mjx-merror``) and no raw ``$$`` or ``\\(`` delimiter is left in the text;
2. every ``<img>`` loads: a ``data:`` URI decodes, a file path exists next
   to the page, and either is an image Pillow can decode;
3. the animation's frames are there: on the animation page the player of
   ``FuncAnimation.to_jshtml`` holds its embedded frames and its ``<img>``
   shows one of them after the scripts ran.

Exit status 0 if all pages pass, 1 with a list of failures otherwise, 2 for bad input.
"""
from __future__ import annotations

import argparse
import base64
import binascii
import io
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlparse

from bs4 import BeautifulSoup
from PIL import Image

CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
)
"""Flags of every chromium run: headless, offline-friendly, no first-run or update traffic."""

SKIP_PAGES = ("genindex.html", "search.html")
"""Sphinx's generated index and search pages: no book content."""

FRAME = re.compile(r"data:image/(?:png|jpeg);base64,")
"""An embedded frame of the JavaScript animation player."""


@dataclass
class PageReport:
    """What was found on one page, and what failed."""

    page: str
    math: int = 0
    typeset: int = 0
    images: int = 0
    frames: int = 0
    failures: list[str] = field(default_factory=list)


def dump_dom(chromium: str, page: Path, budget_ms: int, timeout_s: float) -> str:
    """The DOM of ``page`` after its scripts ran, from a fresh chromium profile."""
    with tempfile.TemporaryDirectory() as profile:
        cmd = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}",
               "--dump-dom", page.resolve().as_uri()]
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    if run.returncode != 0 or "<html" not in run.stdout:
        raise RuntimeError(f"chromium failed on {page} (exit {run.returncode}): {run.stderr[-400:]}")
    return run.stdout


def math_elements(source: BeautifulSoup) -> int:
    """Math in the page's source: the elements Sphinx marks with class 'math'."""
    return len(source.select(".math"))


def visible_text(dom: BeautifulSoup) -> str:
    """The page's text outside scripts, styles, code listings and MathJax's own output."""
    copy = BeautifulSoup(str(dom), "html.parser")
    for tag in copy(["script", "style", "mjx-container", "mjx-assistive-mml", "textarea", "pre", "code"]):
        tag.decompose()
    return copy.get_text(" ")


def check_math(report: PageReport, source: BeautifulSoup, dom: BeautifulSoup) -> None:
    report.math = math_elements(source)
    report.typeset = len(dom.find_all("mjx-container"))
    if report.typeset < report.math:
        report.failures.append(f"{report.math} math elements in the source, only {report.typeset} typeset by MathJax")
    if dom.find("mjx-merror"):
        report.failures.append("MathJax reports an error (mjx-merror): " + dom.find("mjx-merror").get_text()[:80])
    text = visible_text(dom)
    for raw in ("$$", "\\(", "\\["):
        if raw in text:
            i = text.index(raw)
            report.failures.append(f"raw {raw!r} left in the text: ...{text[max(0, i - 40):i + 40]!r}")


def decode_image(data: bytes) -> None:
    """Raise unless ``data`` is an image that Pillow decodes completely."""
    with Image.open(io.BytesIO(data)) as im:
        im.load()


def image_bytes(src: str, page: Path) -> bytes:
    """The bytes an <img src> points to: a data: URI or a file relative to the page."""
    if src.startswith("data:"):
        header, _, payload = src.partition(",")
        if ";base64" not in header:
            raise ValueError(f"a data URI that is not base64: {header[:40]}")
        return base64.b64decode(payload, validate=False)
    url = urlparse(src)
    if url.scheme not in ("", "file"):
        raise ValueError(f"an image from the network ({src[:80]}): the book must read offline")
    path = (page.parent / unquote(url.path)).resolve() if url.scheme == "" else Path(unquote(url.path))
    if not path.is_file():
        raise FileNotFoundError(f"missing image file {path}")
    return path.read_bytes()


def check_images(report: PageReport, dom: BeautifulSoup, page: Path) -> None:
    for img in dom.find_all("img"):
        src = img.get("src") or ""
        report.images += 1
        if not src:
            report.failures.append(f"an <img> without src: {str(img)[:80]}")
            continue
        try:
            decode_image(image_bytes(src, page))
        except (OSError, ValueError, binascii.Error) as err:
            report.failures.append(f"image {src[:60]!r} does not load: {err}")


def check_animation(report: PageReport, dom: BeautifulSoup) -> None:
    """The to_jshtml player: a script with the embedded frames and an <img> showing one."""
    scripts = [s.get_text() for s in dom.find_all("script") if "new Animation(" in s.get_text()]
    report.frames = sum(len(FRAME.findall(s)) for s in scripts)
    if not scripts or report.frames < 2:
        report.failures.append(f"no animation player with its frames (found {report.frames} frames)")
        return
    shown = [img for img in dom.find_all("img") if (img.get("id") or "").startswith("_anim_img")]
    if not shown or not (shown[0].get("src") or "").startswith("data:image/"):
        report.failures.append("the animation's <img> shows no frame after the scripts ran")


def check_page(page: Path, chromium: str, budget_ms: int, timeout_s: float, animation: bool) -> PageReport:
    report = PageReport(page.name)
    source = BeautifulSoup(page.read_text(encoding="utf-8"), "html.parser")
    dom = BeautifulSoup(dump_dom(chromium, page, budget_ms, timeout_s), "html.parser")
    check_math(report, source, dom)
    check_images(report, dom, page)
    if animation:
        check_animation(report, dom)
    return report


def book_pages(root: Path) -> list[Path]:
    pages = sorted(p for p in root.rglob("*.html") if p.name not in SKIP_PAGES and "_static" not in p.parts
                   and "_sources" not in p.parts and "mathjax" not in p.parts)
    if not pages:
        raise ValueError(f"no HTML pages under {root}: build the book first (make book)")
    return pages


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", default="_build/html", type=Path, help="the built book")
    parser.add_argument("--chromium", default="chromium", help="the chromium executable")
    parser.add_argument("--animation-page", default="06_objectives", help="page (stem) that must hold the animation")
    parser.add_argument("--budget-ms", type=int, default=10000, help="virtual time for the page's scripts")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds before a chromium run is killed")
    args = parser.parse_args(argv)
    try:
        pages = book_pages(args.root)
    except ValueError as err:
        print(f"browser_check: {err}", file=sys.stderr)
        return 2
    if not any(p.stem == args.animation_page for p in pages):
        print(f"browser_check: no page {args.animation_page}.html under {args.root}", file=sys.stderr)
        return 2
    start, failed = time.perf_counter(), 0
    print(f"{'page':32s} {'math':>6s} {'typeset':>8s} {'images':>7s} {'frames':>7s}  result")
    for page in pages:
        r = check_page(page, args.chromium, args.budget_ms, args.timeout, page.stem == args.animation_page)
        failed += bool(r.failures)
        print(f"{str(page.relative_to(args.root)):32s} {r.math:6d} {r.typeset:8d} {r.images:7d} {r.frames:7d}  "
              f"{'FAIL' if r.failures else 'ok'}")
        for f in r.failures:
            print(f"    - {f}")
    print(f"{len(pages)} pages, {failed} failed, {time.perf_counter() - start:.0f} s")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
