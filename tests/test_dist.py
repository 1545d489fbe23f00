"""The wheel (`make dist`) installed into a fresh venv, run from a folder that is not the
repository: it serves the lecture without npm (its page, reveal.js/KaTeX/uPlot/CodeMirror, frames) and its
`pbr-lecture handout` prints a PDF with its own server started in-process."""
from __future__ import annotations

import re

import dist


def test_the_wheel_serves_the_lecture_and_prints_a_handout(tmp_path):
    wheel = dist.build(tmp_path / "dist")
    got = dist.check(wheel, tmp_path / "check")
    assert "site-packages" in got["lecture_from"]  # the installed copy, not the repository's
    for path in ("/", "/vendor/katex/katex.min.css", "/vendor/reveal.js/reveal.js", "/vendor/uplot/uPlot.min.css",
                 "/vendor/codemirror/codemirror.js", "/static/deck/main.js", "/api/still/ggx.jpg?size=64"):
        status, n = got[path]
        assert status == 200 and n > 500, (path, status, n)
    hand = got["handout"]
    assert hand["returncode"] == 0, hand["output"]
    assert hand["pdf"].startswith(b"%PDF-"), hand["output"]
    pages = len(re.findall(rb"/Type\s*/Page(?!s)", hand["pdf"]))
    assert pages >= 1, "the handout of one slide has its page"
