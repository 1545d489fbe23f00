"""This code against an older one, in turns, in one run: `python -m bench.versus OLD_TREE`.

OLD_TREE is a checkout of an older commit with its own set-up (`git worktree add ../old REV`,
then `make setup` in it). In turns, each measured ``--rounds`` times with nothing else running:

- crowd: 40 page-like clients (bench/server.py page_client) dragging at once against the server
  each tree starts as the README does (`make serve`); the older tree's clients send the fixed
  320 px drafts its page sent (PBR_BENCH_DRAFT=320; ``--old-drafts 0``: an older tree whose page
  sizes its drafts as this one's does), this tree's size them as its page does;
- figures: `pbr-lecture figures` of the slides both decks declare figures for;
- static: `pbr-lecture static` of the demos both decks have (``--static``: a few minutes each).

Writes build/versus.json: every figure of every round, the medians, and this over the older.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

from bench import server as crowd
from lecture.deck.slides import load_deck
from tests.harness import ROOT, free_port


@contextlib.contextmanager
def serve(tree: Path):
    """`make serve` in ``tree``; yields its URL once its workers are warm."""
    port = free_port()
    proc = subprocess.Popen(["make", "-s", "serve", f"PORT={port}"], cwd=tree, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        t0 = time.monotonic()
        while True:
            try:
                with urllib.request.urlopen(url + "/healthz", timeout=2) as r:
                    if json.loads(r.read()).get("warm", True):
                        break
            except OSError:
                pass
            if time.monotonic() - t0 > 180:
                raise TimeoutError(f"the server of {tree} did not start")
            time.sleep(0.3)
        yield url
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(30)


def _deck_ids(tree: Path, what: str) -> set[str]:
    """The slide ids of ``tree``'s deck that declare figures (what="figures") or have a demo."""
    test = "s.meta.get('figures')" if what == "figures" else "s.demo is not None"
    code = ("import json\ntry:\n from lecture.deck.slides import load_deck\nexcept ImportError:\n"
            " from lecture.slides import load_deck\n"  # the code before the layers
            f"print(json.dumps([s.id for s in load_deck() if {test}]))")
    py = tree / ".venv" / "bin" / "python"
    return set(json.loads(subprocess.run([str(py), "-c", code], cwd=tree, capture_output=True, text=True,
                                         check=True).stdout))


def _cli(tree: Path, args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([str(tree / ".venv" / "bin" / "pbr-lecture"), *args], cwd=tree, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _crowd(tree: Path, old: bool, clients: int, old_drafts: int = 320) -> dict:
    if old and old_drafts:
        os.environ["PBR_BENCH_DRAFT"] = str(old_drafts)
    else:
        os.environ.pop("PBR_BENCH_DRAFT", None)
    with serve(tree) as url:
        crowd.run_clients(url, 1, 1.0)
        r: dict = {}
        crowd._summary(r, "c", crowd.run_clients(url, clients, 4.0))
    os.environ.pop("PBR_BENCH_DRAFT", None)
    return {k[2:]: v for k, v in r.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="the older tree, set up")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--clients", type=int, default=40)
    ap.add_argument("--static", action="store_true", help="the static copy too (minutes per round)")
    ap.add_argument("--skip", action="append", default=[], choices=["crowd", "figures"])
    ap.add_argument("--old-drafts", type=int, default=320,
                    help="the older tree's clients' fixed draft size (its page's); 0: sized as this page sizes them")
    a = ap.parse_args(argv)
    trees = {"old": a.old.resolve(), "new": ROOT}
    figs = sorted(_deck_ids(trees["old"], "figures") & {s.id for s in load_deck() if s.meta.get("figures")})
    demos = sorted(_deck_ids(trees["old"], "demos") & {s.id for s in load_deck() if s.demo is not None})
    rounds: list[dict] = []
    out = {"old": str(trees["old"]), "figures_slides": figs, "static_slides": demos, "rounds": rounds}
    for i in range(a.rounds):
        for name, tree in trees.items():
            r: dict = {"round": i, "tree": name, "load_before": os.getloadavg()[0]}
            if "crowd" not in a.skip:
                r["crowd"] = _crowd(tree, name == "old", a.clients, a.old_drafts)
            with tempfile.TemporaryDirectory() as d:
                if "figures" not in a.skip:
                    r["figures_s"] = _cli(tree, ["figures", "--out", d + "/f", *sum((["--only", s] for s in figs), [])])
                if a.static:
                    r["static_s"] = _cli(tree, ["static", "--out", d + "/s", *sum((["--only", s] for s in demos), [])])
            r["load_after"] = os.getloadavg()[0]
            rounds.append(r)
            print(json.dumps(r), flush=True)

    def med(name, get):
        xs = [get(r) for r in rounds if r["tree"] == name]
        return float(np.median(xs)) if xs and None not in xs else None
    keys = {"crowd_fps_total": lambda r: r.get("crowd", {}).get("fps_total"),
            "crowd_fps_min": lambda r: r.get("crowd", {}).get("fps_min"),
            "crowd_ms_p95": lambda r: r.get("crowd", {}).get("ms_p95"),
            "figures_s": lambda r: r.get("figures_s"), "static_s": lambda r: r.get("static_s")}
    for k, get in keys.items():
        old, new = med("old", get), med("new", get)
        if old is not None and new is not None:
            out[f"{k}_old"], out[f"{k}_new"], out[f"{k}_new_over_old"] = old, new, new / old
    (ROOT / "build").mkdir(exist_ok=True)
    (ROOT / "build" / "versus.json").write_text(json.dumps(out, indent=1))
    print(json.dumps({k: v for k, v in out.items() if k != "rounds"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
