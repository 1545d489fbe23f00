"""`make dist`: a wheel that carries everything `pbr-lecture serve` needs, so a student's
`pip install pbr-lecture && pbr-lecture serve` works without npm or a clone of the repository.

The wheel is built (pip wheel, setuptools) from a staged copy of the sources under
build/dist-src, where the files that live outside the package in the repository are put inside
it: shaders/ -> lecture/shaders/, slides/ -> lecture/slides/, and the front-end libraries the
server serves from node_modules (reveal.js, KaTeX, uPlot: their dist/ folders, pinned by
package-lock.json; CodeMirror: the one module `make setup` bundles) -> lecture/vendor/<name>/. The
modules look there when the repository's folders are absent (lecture.gpu.shaders,
lecture.deck.slides, lecture.serve.app).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import site
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# lecture.serve.app serves each one as /vendor/<name>: name -> (its folder in node_modules, the package of its licence)
VENDOR = {"reveal.js": ("reveal.js/dist", "reveal.js"), "katex": ("katex/dist", "katex"),
          "uplot": ("uplot/dist", "uplot"), "codemirror": (".bundles/codemirror", "codemirror")}


def stage(dest: Path) -> Path:
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "lecture", dest / "lecture", ignore=ignore)
    for f in ("pyproject.toml", "README.md", "constraints.txt"):
        shutil.copy2(ROOT / f, dest / f)
    shutil.copytree(ROOT / "shaders", dest / "lecture" / "shaders", ignore=ignore)
    shutil.copytree(ROOT / "slides", dest / "lecture" / "slides", ignore=ignore)
    for pkg, (folder, licensed) in VENDOR.items():
        src = ROOT / "node_modules" / folder
        if not src.is_dir():
            raise SystemExit(f"dist: {src} is missing: run `make setup` first (npm ci, the editor's bundle)")
        shutil.copytree(src, dest / "lecture" / "vendor" / pkg, ignore=ignore)
        lic = next((p for p in (ROOT / "node_modules" / licensed).glob("LICENSE*")), None)
        if lic:
            shutil.copy2(lic, dest / "lecture" / "vendor" / pkg / "LICENSE")
    return dest


def build(out: Path) -> Path:
    src = stage(ROOT / "build" / "dist-src")
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("pbr_lecture-*.whl"):
        old.unlink()
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), str(src)], check=True)
    wheel = next(out.glob("pbr_lecture-*.whl"))
    print(f"wrote {wheel} ({wheel.stat().st_size / 1e6:.1f} MB)")
    return wheel


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python tests/dist.py")
    ap.add_argument("--out", default=str(ROOT / "dist"))
    ap.add_argument("--no-check", action="store_true", help="skip installing it into a fresh venv and serving")
    args = ap.parse_args(argv)
    wheel = build(Path(args.out))
    if not args.no_check:
        got = check(wheel)
        if got["handout"]["returncode"] != 0:
            raise SystemExit("the installed pbr-lecture handout failed:\n" + got["handout"]["output"])
        print(f"checked: a fresh venv with {wheel.name} serves the page, its libraries and frames "
              f"({', '.join(f'{k} {v[0]}' for k, v in got.items() if k.startswith('/'))}) and prints a handout")


def check(wheel: Path, work: Path | None = None, timeout: float = 180.0) -> dict:
    """Install ``wheel`` into a fresh venv and serve from a folder that is not the repository:
    the page, a front-end library (KaTeX's CSS, as node_modules would have served it) and a
    rendered frame must come back. The wheel goes in with --no-deps; its pinned dependencies
    come from this venv (a .pth file), so the check needs no download and tests what the wheel
    itself carries."""
    work = Path(work or tempfile.mkdtemp(prefix="pbr-dist-"))
    env_dir = work / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    py = env_dir / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True)
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    deps = [p for p in site.getsitepackages() if Path(p).is_dir()]
    Path(purelib, "pbr-deps.pth").write_text("\n".join(deps) + "\n")  # appended after the wheel's own path
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cwd = work / "elsewhere"
    cwd.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PBR_")}
    env.update(PBR_RENDER_WORKERS="1", PBR_SPARES="0")
    proc = subprocess.Popen([str(env_dir / "bin" / "pbr-lecture"), "serve", "--port", str(port)], cwd=cwd, env=env,
                            stdout=open(work / "serve.log", "w"), stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    out = {}
    try:
        t0 = time.monotonic()
        while True:
            try:
                with urllib.request.urlopen(url + "/healthz", timeout=2) as r:
                    out["health"] = json.loads(r.read())
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() - t0 > timeout:
                    log = (work / "serve.log").read_text()[-3000:]
                    raise RuntimeError("the installed pbr-lecture did not serve:\n" + log)
                time.sleep(0.3)
        for path in ("/", "/vendor/katex/katex.min.css", "/vendor/reveal.js/reveal.js", "/vendor/uplot/uPlot.min.css",
                     "/vendor/codemirror/codemirror.js", "/static/deck/main.js", "/api/still/ggx.jpg?size=64"):
            with urllib.request.urlopen(url + path, timeout=60) as r:
                out[path] = (r.status, len(r.read()))
        mod = subprocess.run([str(py), "-c", "import lecture, sys; print(lecture.__file__)"], cwd=cwd,
                             capture_output=True, text=True, check=True).stdout.strip()
        out["lecture_from"] = mod
        # the handout from the installed command: its own server in-process, chromium through Playwright
        pdf = work / "handout.pdf"
        hand = subprocess.run([str(env_dir / "bin" / "pbr-lecture"), "handout", "--only", "ggx", "--out", str(pdf)],
                              cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
        out["handout"] = {"returncode": hand.returncode, "output": (hand.stdout + hand.stderr)[-2000:],
                          "pdf": pdf.read_bytes() if pdf.exists() else b""}
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(30)
    return out


if __name__ == "__main__":
    main()
