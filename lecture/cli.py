"""pbr-lecture: the command line. render / probe / compare / params / lut / figures / static / handout / serve:
each subcommand parses its arguments, calls one function of the layers below and reports what it wrote."""
from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from lecture import __version__
from lecture.deck.figures import FigureError, declared_figures
from lecture.deck.slides import SLIDES_DIR, SlideError, load_deck
from lecture.export.figures import export
from lecture.gpu import gl, plotfig
from lecture.gpu.render import BACKGROUND, Renderer
from lecture.gpu.still import png_bytes, render_image, save_png
from lecture.lab import ab, brdfcheck, brdfplots
from lecture.model import brdffile, display
from lecture.model.brdffile import BrdfCompileError, BrdfError
from lecture.model.conventions import jsonable
from lecture.model.dfg import brdf_lut
from lecture.model.params import PARAMS, VIEWS, ParamError, parse_sets, validate
from lecture.model.scene import keyIntensity, keyLight, lightPosition


def _files(args) -> dict:
    """--env / --normal-map: a file of the user's, which switches its parameter to it."""
    sets = parse_sets(args.set or [])
    if getattr(args, "env", None):
        sets.setdefault("environment", "file")
    if getattr(args, "normal_map", None):
        sets.setdefault("normal_map", "image")
    return sets


USER_FILES = (("--env", "env", "PBR_ENV_FILE", "load_environment"),
              ("--normal-map", "normal_map", "PBR_NORMAL_MAP_FILE", "load_normal_map"))


def _user_files(args):
    """(flag, absolute path, environment variable, Renderer loader) of each file the user gave;
    a missing file is a clear error."""
    for flag, attr, var, loader in USER_FILES:
        path = getattr(args, attr, None)
        if path:
            if not Path(path).is_file():
                raise ValueError(f"{flag} {path}: no such file")
            yield flag, str(Path(path).resolve()), var, loader


def _renderer(args):
    """The renderer with the user's files loaded; an unreadable file is a clear error."""
    r = Renderer()
    for flag, path, _, loader in _user_files(args):
        try:
            getattr(r, loader)(path)
        except (OSError, ValueError) as e:
            raise ValueError(f"{flag} {path}: {e}") from None
    return r


def _int_in(flag: str, lo: int, hi: int):
    """An argparse type: an integer from lo to hi, the error naming the flag and the range."""
    def parse(s: str) -> int:
        try:
            n = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} {s!r} is not an integer: allowed {lo} to {hi}")
        if not lo <= n <= hi:
            raise argparse.ArgumentTypeError(f"{flag} {n} is out of range: allowed {lo} to {hi}")
        return n
    return parse


_size = _int_in("--size", 1, 4096)


def _float_in(flag: str, lo: float, hi: float):
    """An argparse type: a finite number from lo to hi, the error naming the flag and the range."""
    def parse(s: str) -> float:
        try:
            x = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} {s!r} is not a number: allowed {lo:g} to {hi:g}")
        if not (lo <= x <= hi):  # also NaN
            raise argparse.ArgumentTypeError(f"{flag} {s} is out of range: allowed {lo:g} to {hi:g}")
        return x
    return parse


def _at(s: str) -> tuple[int, int]:
    try:
        x, y = (int(v) for v in s.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--at {s!r} is not X,Y (two integers, column and row from the top left)")
    return x, y


def _common(p: argparse.ArgumentParser, term: bool = True):
    if term:
        p.add_argument("term", choices=VIEWS, help="the view: " + ", ".join(VIEWS))
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="set a parameter (repeatable); `pbr-lecture params` lists them")
    p.add_argument("--size", type=_size, default=512, help="image size in pixels (square), 1 to 4096")
    p.add_argument("--env", metavar="FILE.hdr", help="an HDR environment of your own (sets environment=file)")
    p.add_argument("--normal-map", metavar="IMAGE", help="a tangent-space normal map image (sets normal_map=image)")


def cmd_render(args):
    P = validate({**_files(args), "view": args.term})
    r = _renderer(args)
    if args.supersample > 1:
        img = render_image(r, P, args.size, args.supersample)
    else:
        img = r.render(P, args.size)
    save_png(img, args.out)
    print(f"wrote {args.out}")
    if args.raw:
        np.save(args.raw, r.render(P, args.size, raw=True))
        print(f"wrote {args.raw} (float32 H x W x 4: linear value rgb, coverage)")


def cmd_probe(args):
    P = validate({**_files(args), "view": args.term})
    out = _renderer(args).probe(P, args.size, *args.at)
    lights = [{"position": [float(c) for c in keyLight(P)], "intensity": keyIntensity(P)}]
    if P["fill_intensity"] > 0:
        pos = lightPosition(P["fill_theta"], P["fill_phi"], P["fill_distance"])
        lights.append({"position": [float(c) for c in pos], "intensity": P["fill_intensity"]})
    print(json.dumps({"params": jsonable(P), "lights": lights, **out}, indent=2))


def cmd_compare(args):
    """A and B of the same state, and their difference: one labelled PNG, a JSON sidecar."""
    base = {**_files(args), "view": args.term}
    a, b = parse_sets(args.a or [], "--a"), parse_sets(args.b or [], "--b")
    try:
        A, B = ab.ab_params(base, a, b)
    except ParamError as e:
        raise ParamError(f"--{e}") from None
    if args.size > ab.MAX_SIZE:
        raise ValueError(f"--size {args.size} is out of range for compare: allowed 1 to {ab.MAX_SIZE}")
    r = _renderer(args)
    cmp = ab.compare(r, A, B, args.size, args.diff_max, args.diff_log)
    img, layout = ab.figure(cmp, args.a_label or "", args.b_label or "", args.title or "")
    out = Path(args.out)
    out.write_bytes(png_bytes(img))

    side = {"command": shlex.join(["pbr-lecture", *args.argv]),
            "version": __version__, "gl_renderer": gl.describe(r.ctx)["GL_RENDERER"],
            "image": out.name, "image_size": [int(img.shape[1]), int(img.shape[0])], "layout": layout,
            **ab.sidecar(cmp, args.a_label or "", args.b_label or "")}
    sidecar = out.with_suffix(".json")
    sidecar.write_text(json.dumps(side, indent=2) + "\n")
    st = cmp.stats
    print(f"wrote {out} and {sidecar}: |A - B| max {st['max']:.4g}, mean {st['mean']:.4g} {st['unit']}; "
          f"{100 * st['share_over_one_code']:.1f}% of pixels over one 8-bit code")
    if args.raw:
        np.savez_compressed(args.raw, a=cmp.a_linear, b=cmp.b_linear, coverage=cmp.coverage,
                            difference=cmp.difference.astype("f4"), a_display=cmp.a_display,
                            b_display=cmp.b_display)
        print(f"wrote {args.raw} (a, b: float32 H x W x 3 linear values; coverage; difference in "
              f"{st['unit']}; a_display, b_display: uint8)")


def _brdf_file(path: str):
    """A .brdf file, or its refusal printed (file, line, what is allowed)."""
    try:
        return brdffile.load(path)
    except BrdfError as e:
        print(f"pbr-lecture: error: {e}", file=sys.stderr)
        return None


def _compile_failed(e: BrdfCompileError) -> int:
    for line in str(e).splitlines():
        print(f"pbr-lecture: error: {line}", file=sys.stderr)
    return 2


def cmd_brdf(args):
    """A .brdf file on the lecture's ball under its point lights: one PNG and its JSON sidecar."""
    b = _brdf_file(args.file)
    if b is None:
        return 2
    values = brdffile.check_values(b, parse_sets(args.set or []))
    P = validate({**b.defaults(), **values, "view": args.term}, b.declared())
    r = Renderer()
    try:
        img = r.render(P, args.size, brdf=b)
    except BrdfCompileError as e:
        return _compile_failed(e)
    out = Path(args.out)
    save_png(img, out)
    side = {"command": shlex.join(["pbr-lecture", *args.argv]), "version": __version__,
            "gl_renderer": gl.describe(r.ctx)["GL_RENDERER"], "image": out.name,
            "image_size": [int(img.shape[1]), int(img.shape[0])],
            "brdf": {"file": str(Path(args.file)), "sha256": b.digest, "params": [p.public() for p in b.params],
                     "lecture_params_read": [n for n, _ in b.bound]},
            "view": args.term, "what": "L_o under the point lights with the file's BRDF as f_r" if args.term == "full"
            else "the file's BRDF at the key light (what BRDF returns)",
            "scale_max": r.last_scale if args.term != "full" else None, "params": jsonable(P)}
    theta = [(i + 0.5) / 9 * 90.0 for i in range(9)]
    E = r.brdf_integrals(P, b, "albedo", len(theta))
    side["directional_albedo"] = {
        "what": "E(v) = int f (n.l) dl, the white furnace: what the surface returns towards v under radiance 1 "
                "from every direction (Renderer.brdf_integrals, a midpoint rule on the GPU)",
        "theta_v_deg": theta, "rgb": [[float(c) for c in e] for e in E]}
    if args.slice:
        side["image_slice"] = _write_slice(r, P, b, Path(args.slice))
    written = [str(out)] + ([args.slice] if args.slice else [])
    if args.plot:  # the polar plot: the file's BRDF beside the lecture's term
        term = args.term if args.term in ("D", "G", "F", "specular") else "full"
        data = brdfplots.plot_data(r, "polar", P, b, term=term)
        Path(args.plot).write_bytes(plotfig.figure("polar", P, data=data))
        side["polar_plot"] = {"file": Path(args.plot).name, "title": data["title"], "x_deg": data["x"],
                              "series": [{"label": s["label"], "y": s["y"]} for s in data["series"]]}
        written.append(args.plot)
    sidecar = out.with_suffix(".json")
    sidecar.write_text(json.dumps(side, indent=2) + "\n")
    print(f"wrote {', '.join(written)} and {sidecar}")


SLICE_SIZE = 256


def _write_slice(r, P, b, path: Path) -> dict:
    """BRDF Explorer's image slice (Renderer.brdf_slice) as a PNG on the false-colour scale of the
    lecture's terms (viridis, log10 over three decades below the top), where l or v is below the
    horizon the renderer's background grey."""
    s = r.brdf_slice(P, b, SLICE_SIZE)
    value = np.where(np.isfinite(s[..., :3]), s[..., :3], 0.0).max(axis=-1)
    inside = s[..., 3] > 0
    top = display.nice_ceiling(float(value[inside].max(initial=0.0)))
    rgb = display.falseColor_Viridis(np.clip(display.scalePosition(np.maximum(value, 1e-30), top, True), 0, 1))
    rgb = np.where(inside[..., None], rgb, np.asarray(BACKGROUND))
    save_png(np.floor(rgb * 255 + 0.5).astype(np.uint8), path)
    return {"file": path.name, "size": SLICE_SIZE,
            "what": "f at theta_h (columns, 0 to 90 deg from the left) against theta_d (rows, 0 to 90 deg from the "
                    "top), phi_d = 90 deg (Burley 2012's image slice; Rusinkiewicz 1998's coordinates)",
            "scale": {"kind": "false colour (viridis), log10", "max": top, "min": top / 10 ** display.LOG_DECADES,
                      "of": "max over r, g, b of f"}}


def cmd_brdf_check(args):
    """`pbr-lecture brdf check FILE --against D`: the verdict printed; non-zero when it fails."""
    b = _brdf_file(args.file)
    if b is None:
        return 2
    sets = brdffile.check_values(b, parse_sets(args.set or []))
    r = Renderer()
    try:
        c = brdfcheck.check(r, b, args.against, args.size, args.tolerance, sets)
    except BrdfCompileError as e:
        return _compile_failed(e)
    except brdfcheck.CheckError as e:
        print(f"pbr-lecture: error: {e}", file=sys.stderr)
        return 2
    for line in c.lines():
        print(line)
    if args.out:
        w = c.worst
        img, layout = ab.figure(w.comparison, f"the lecture's {c.term}", f"yours ({b.name})",
                                f"{b.name} against the lecture's {c.term}: {'PASS' if c.passed else 'FAIL'}")
        out = Path(args.out)
        out.write_bytes(png_bytes(img))
        side = {"command": shlex.join(["pbr-lecture", *args.argv]), "version": __version__,
                "gl_renderer": gl.describe(r.ctx)["GL_RENDERER"], "image": out.name,
                "image_size": [int(img.shape[1]), int(img.shape[0])], "layout": layout,
                "figure_state": w.public()["state"], "brdf": {"file": str(Path(args.file)), "sha256": b.digest},
                "check": c.public()}
        sidecar = out.with_suffix(".json")
        sidecar.write_text(json.dumps(side, indent=2) + "\n")
        print(f"wrote {out} and {sidecar} (the state with the largest error)")
    return 0 if c.passed else 1


def cmd_params(args):
    for p in PARAMS.values():
        print(f"{p.name:16s} {p.allowed():48s} default {p.default}")


def cmd_lut(args):

    table = brdf_lut(args.size, args.samples)
    np.save(args.out, table)
    print(f"wrote {args.out} (float32 {args.size} x {args.size} x 2: rows roughness 0..1, "
          f"columns n.v 0..1, channels scale A and bias B; {args.samples} samples per texel)")


def cmd_figures(args):

    t0 = time.perf_counter()
    try:
        deck = load_deck(args.slides or SLIDES_DIR)
        figs = declared_figures(deck, args.only, args.size)  # every declaration checked first
    except (SlideError, FigureError) as e:
        for line in str(e).splitlines():
            print(f"pbr-lecture: error: {line}", file=sys.stderr)
        return 2
    if not figs:
        print("pbr-lecture: no figures declared", file=sys.stderr)
        return
    out = Path(args.out)
    try:
        results = export(figs, out, args.jobs)
    except FigureError as e:
        for line in str(e).splitlines():
            print(f"pbr-lecture: error: {line}", file=sys.stderr)
        return 1
    n = sum(len(r["files"]) for r in results)
    print(f"wrote {len(results)} figures ({n} files) under {out} in {time.perf_counter() - t0:.1f} s")


# the static copy, the handout and the server are imported by their commands only: together they
# took 0.8 s of every command's start (FastAPI, Playwright), the figures' and renders' included
def cmd_static(args):
    from lecture.export import static
    from lecture.export.static import StaticError

    try:
        r = static.build(args.out, args.only, args.steps, args.jobs)
    except (StaticError, SlideError) as e:
        for line in str(e).splitlines():
            print(f"pbr-lecture: error: {line}", file=sys.stderr)
        return 2
    print(f"wrote a static copy of the lecture to {args.out}: {r['demos']} demos, {r['states']} precomputed "
          f"states, {r['files']} files, {r['bytes'] / 1e6:.1f} MB, in {r['seconds']:.1f} s; "
          f"open {Path(args.out) / 'index.html'} in a browser (no server needed)")


def cmd_handout(args):
    from lecture.export import handout
    from lecture.export.handout import HandoutError

    try:
        r = handout.build(args.out, args.notes, args.fragments, args.url, args.only)
    except HandoutError as e:
        print(f"pbr-lecture: error: {e}", file=sys.stderr)
        return 1
    print(f"wrote {args.out}: {r['pages']} pages for {r['slides']} slides ({r['demos']} demos as stills), "
          f"{r['bytes'] / 1e6:.1f} MB, in {r['seconds']:.1f} s")


def cmd_serve(args):
    from lecture.serve.launch import serve

    # the user's files reach the render workers through the environment; checked here first
    for _, path, var, _ in _user_files(args):
        os.environ[var] = path
    serve(args.host, args.port, classroom=args.classroom, allow_origins=args.allow_origin)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="pbr-lecture", description="Interactive lecture on physically based rendering")
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("render", help="render a view to a PNG (and the linear floats with --raw)")
    _common(p)
    p.add_argument("--out", required=True, help="output PNG")
    p.add_argument("--raw", help="also write the linear float32 values to this .npy")
    p.add_argument("--supersample", type=_int_in("--supersample", 1, 4), default=1, metavar="N",
                   help="render at N x the size (at most 4096) and box-filter down in linear light, "
                        "as `pbr-lecture figures` does (default 1: none)")
    p.set_defaults(fn=cmd_render)
    p = sub.add_parser("probe", help="print, as JSON, everything the shader computed at one pixel")
    _common(p)
    p.add_argument("--at", type=_at, required=True, metavar="X,Y", help="column, row from the top left")
    p.set_defaults(fn=cmd_probe)
    p = sub.add_parser("compare", help="A and B of the same state and their difference, as one labelled PNG "
                                       "with a JSON sidecar of the difference statistics")
    _common(p)
    p.add_argument("--a", action="append", metavar="NAME=VALUE",
                   help="a parameter of side A (repeatable); preset=lecture or preset=learnopengl sets a "
                        "whole convention preset")
    p.add_argument("--b", action="append", metavar="NAME=VALUE", help="a parameter of side B (repeatable)")
    p.add_argument("--a-label", help="label of side A (default: what differs)")
    p.add_argument("--b-label", help="label of side B (default: what differs)")
    p.add_argument("--title", help="a title above the figure")
    p.add_argument("--diff-max", type=_float_in("--diff-max", 0.0, 1e5), default=0.0, metavar="X",
                   help="top of the difference's scale, 0 to 1e5 (default 0: the largest difference, rounded up)")
    p.add_argument("--diff-log", action="store_true", help="the difference on a log10 scale (three decades)")
    p.add_argument("--out", required=True, help="output PNG (the sidecar is the same name with .json)")
    p.add_argument("--raw", help="also write A, B and the difference as floats to this .npz")
    p.set_defaults(fn=cmd_compare, argv=None)
    p = sub.add_parser("brdf", help="render a .brdf file (BRDF Explorer's analytic format) on the lecture's ball "
                                    "under its point lights, with a JSON sidecar; `pbr-lecture brdf check FILE "
                                    "--against D|G|F|specular` checks it against the lecture's term")
    p.add_argument("file", metavar="FILE.brdf")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="a parameter of the file (by its name in the file) or of the lecture (repeatable)")
    p.add_argument("--term", choices=VIEWS, default="full",
                   help="full: L_o with the file's BRDF as f_r; a term's view (D, G, F, specular, ...): what BRDF "
                        "returns at the key light")
    p.add_argument("--size", type=_size, default=512, help="image size in pixels (square), 1 to 4096")
    p.add_argument("--out", required=True, help="output PNG (the sidecar is the same name with .json)")
    p.add_argument("--slice", metavar="FILE.png", help="also BRDF Explorer's image slice: theta_h against theta_d")
    p.add_argument("--plot", metavar="FILE.png", help="also the polar plot: the file's BRDF beside the lecture's term")
    p.set_defaults(fn=cmd_brdf, argv=None)
    p = sub.add_parser("brdf-check", prog="pbr-lecture brdf check",
                       help="(written `pbr-lecture brdf check`) a .brdf file against the lecture's D, G, F or "
                            "specular: the verdict, non-zero exit when it fails")
    p.add_argument("file", metavar="FILE.brdf")
    p.add_argument("--against", required=True, choices=tuple(brdfcheck.TERMS), help="the lecture's term")
    p.add_argument("--size", type=_int_in("--size", 16, brdfcheck.MAX_SIZE), default=128,
                   help=f"check image size in pixels, 16 to {brdfcheck.MAX_SIZE} (default 128)")
    p.add_argument("--tolerance", type=_float_in("--tolerance", 1e-9, 1.0), default=brdfcheck.DEFAULT_TOLERANCE,
                   help=f"the largest relative error that passes (default {brdfcheck.DEFAULT_TOLERANCE:g})")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="a value for the file's own parameters (by its name in the file; repeatable)")
    p.add_argument("--out", help="also write the figure of the state with the largest error (A, B, |A - B|) "
                                 "and its JSON sidecar")
    p.set_defaults(fn=cmd_brdf_check, argv=None)
    p = sub.add_parser("params", help="list the parameters, their ranges and defaults")
    p.set_defaults(fn=cmd_params)
    p = sub.add_parser("lut", help="write the split-sum BRDF table (Karis 2013) as a .npy")
    p.add_argument("--size", type=_int_in("--size", 2, 1024), default=64, help="table size N (N x N x 2), 2 to 1024")
    p.add_argument("--samples", type=_int_in("--samples", 2, 1024), default=1024, help="importance samples per texel")
    p.add_argument("--out", required=True, help="output .npy")
    p.set_defaults(fn=cmd_lut)
    p = sub.add_parser("figures", help="export every figure the slides declare (front matter `figures:`)")
    p.add_argument("--out", default="build/figures", help="output folder (default build/figures)")
    p.add_argument("--only", action="append", metavar="SLIDE_ID", help="only this slide's figures (repeatable)")
    p.add_argument("--size", type=_size, default=2048,
                   help="render size in pixels (default 2048); sweep and grid tiles are a quarter of it")
    p.add_argument("--slides", help="the slides folder (default: the deck's slides/)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: the number of cores)")
    p.set_defaults(fn=cmd_figures)
    p = sub.add_parser("static", help="write a static copy of the lecture (no server: file:// or any static host)")
    p.add_argument("--out", default="build/static", help="output folder (default build/static; replaced)")
    p.add_argument("--only", action="append", metavar="SLIDE_ID", help="only this slide's demo (repeatable)")
    p.add_argument("--steps", type=_int_in("--steps", 2, 101), default=33,
                   help="values per slider, min to max (default 33)")
    p.add_argument("--jobs", type=_int_in("--jobs", 1, 16), default=None,
                   help="render processes (default: the number of cores)")
    p.set_defaults(fn=cmd_static)
    p = sub.add_parser("handout", help="print the lecture to a PDF, one page per slide, demos as stills")
    p.add_argument("--out", default="build/handout.pdf", help="output PDF (default build/handout.pdf)")
    p.add_argument("--notes", action="store_true", help="the speaker notes under each slide")
    p.add_argument("--fragments", action="store_true", help="a page for each fragment state of a slide")
    p.add_argument("--url", help="print from this running server (default: start one, as make serve does)")
    p.add_argument("--only", action="append", metavar="SLIDE_ID", help="only this slide (repeatable)")
    p.set_defaults(fn=cmd_handout)
    p = sub.add_parser("serve", help="serve the lecture")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--env", metavar="FILE.hdr", help="an HDR environment of your own for environment=file")
    p.add_argument("--normal-map", metavar="IMAGE", help="a normal map image of your own for normal_map=image")
    p.add_argument("--allow-origin", action="append", metavar="ORIGIN",
                   help="also accept WebSocket handshakes from this page origin, e.g. http://lecture.example:8080 "
                        "(repeatable; by default only the lecture's own origin)")
    p.add_argument("--classroom", action="store_true",
                   help="classroom mode: prints a presenter link (with a secret token) and an audience "
                        "link; the audience follows the presenter's slides and demos live")
    p.set_defaults(fn=cmd_serve)
    given = list(sys.argv[1:] if argv is None else argv)
    argv = given
    if argv[:2] == ["brdf", "check"]:  # `brdf check FILE`: its own subcommand (`brdf FILE` renders)
        argv = ["brdf-check", *argv[2:]]
    args = ap.parse_args(argv)
    if hasattr(args, "argv"):
        args.argv = given
    try:
        rc = args.fn(args)
    except ParamError as e:
        print(f"pbr-lecture: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:  # RenderError and friends: bad input named in the message
        print(f"pbr-lecture: error: {e}", file=sys.stderr)
        return 2
    return rc or 0


if __name__ == "__main__":
    sys.exit(main())
