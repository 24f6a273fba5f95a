"""Tests of the page checks of tests/browser_check.py on small synthetic pages (no browser)."""
import base64
import io
import sys
from pathlib import Path

import pytest
from bs4 import BeautifulSoup
from PIL import Image

sys.path.insert(0, str(Path(__file__).parent))
import browser_check as bc  # noqa: E402


def png_bytes() -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", (4, 3), "red").save(buf, format="PNG")
    return buf.getvalue()


def soup(html: str) -> BeautifulSoup:
    return BeautifulSoup(html, "html.parser")


SOURCE = '<html><body><p>x <span class="math notranslate">\\(a\\)</span></p><div class="math">$$b$$</div></body></html>'


def test_math_typeset_passes_and_raw_delimiters_fail():
    good = bc.PageReport("p")
    bc.check_math(good, soup(SOURCE), soup("<html><body><mjx-container>a</mjx-container>"
                                           "<mjx-container>b</mjx-container></body></html>"))
    assert (good.math, good.typeset, good.failures) == (2, 2, [])
    bad = bc.PageReport("p")
    bc.check_math(bad, soup(SOURCE), soup(SOURCE))  # MathJax did not run
    assert any("only 0 typeset" in f for f in bad.failures) and any("'$$'" in f for f in bad.failures)
    err = bc.PageReport("p")
    bc.check_math(err, soup(SOURCE), soup("<html><mjx-container><mjx-merror>Undefined control sequence"
                                          "</mjx-merror></mjx-container><mjx-container/></html>"))
    assert any("mjx-merror" in f for f in err.failures)


def test_images_must_exist_and_decode(tmp_path):
    (tmp_path / "_images").mkdir()
    (tmp_path / "_images" / "ok.png").write_bytes(png_bytes())
    (tmp_path / "_images" / "broken.png").write_bytes(b"not a png")
    page = tmp_path / "page.html"
    data = "data:image/png;base64," + base64.b64encode(png_bytes()).decode()
    html = (f'<img src="_images/ok.png"><img src="{data}"><img src="_images/missing.png">'
            '<img src="_images/broken.png"><img src="https://example.org/x.png">')
    r = bc.PageReport("page")
    bc.check_images(r, soup(html), page)
    assert r.images == 5 and len(r.failures) == 3
    assert "missing" in r.failures[0] and "broken" in r.failures[1] and "network" in r.failures[2]


def test_animation_needs_frames_and_a_shown_frame():
    frame = "data:image/png;base64," + base64.b64encode(png_bytes()).decode()
    script = f'<script>frames[0] = "{frame}"; frames[1] = "{frame}"; var anim = new Animation(frames);</script>'
    good = bc.PageReport("p")
    bc.check_animation(good, soup(f'<img id="_anim_imgabc" src="{frame}">{script}'))
    assert good.frames == 2 and good.failures == []
    blank = bc.PageReport("p")
    bc.check_animation(blank, soup(f'<img id="_anim_imgabc">{script}'))
    assert blank.failures == ["the animation's <img> shows no frame after the scripts ran"]
    none = bc.PageReport("p")
    bc.check_animation(none, soup("<p>no player</p>"))
    assert none.frames == 0 and "no animation player" in none.failures[0]


def test_no_pages_is_bad_input(tmp_path):
    assert bc.main([str(tmp_path)]) == 2
    with pytest.raises(ValueError, match="build the book first"):
        bc.book_pages(tmp_path)
