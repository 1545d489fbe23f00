"""The wheel (`make dist`) installed into a fresh venv serves the lecture from anywhere, without
npm: its page, reveal.js/KaTeX/uPlot, and frames. Building and installing take a minute or two
on this machine, so it runs with PBR_TEST_DIST=1 (and always as part of `make dist`)."""
from __future__ import annotations

import os

import pytest


@pytest.mark.skipif(os.environ.get("PBR_TEST_DIST") != "1",
                    reason="the wheel check takes minutes: `make dist` runs it (or PBR_TEST_DIST=1 make test)")
def test_wheel_serves_the_lecture_without_npm(tmp_path):
    from lecture import dist
    wheel = dist.build(tmp_path / "dist")
    got = dist.check(wheel, tmp_path / "check")
    assert "site-packages" in got["lecture_from"]  # the installed copy, not the repository's
    for path in ("/", "/vendor/katex/katex.min.css", "/vendor/reveal.js/reveal.js", "/vendor/uplot/uPlot.min.css",
                 "/static/main.js", "/api/still/ggx.jpg?size=64"):
        status, n = got[path]
        assert status == 200 and n > 500, (path, status, n)
