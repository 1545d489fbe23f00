"""Stills: a render supersampled and box-filtered in linear light, tiles composed with labels, and
deterministic PNG bytes, for the figures, the A/B lab and the page's export.

Renders are drawn at ``supersample`` times the size (at most the renderer's MAX_SIZE) and
box-filtered in linear light (the sRGB / gamma 2.2 encoding undone, averaged in float, encoded
again); numeric views (false colour, grey, normals) are averaged as they are displayed. The same
inputs give the same bytes.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from lecture.gpu.render import BACKGROUND
from lecture.model.display import resolve_display

MAX_SIZE = 4096  # lecture.gpu.render.MAX_SIZE (not imported: this module needs no GL context)
SUPERSAMPLE = 2
FONT_DIR = Path("/usr/share/fonts/truetype/dejavu")
LABEL_COLOR = (225, 225, 225)
GAP = 4  # pixels between tiles


def _decode_lut(encoding: str) -> np.ndarray:
    c = np.arange(256, dtype=np.float64) / 255.0
    if encoding == "srgb":
        lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    else:  # gamma22
        lin = c ** 2.2
    return lin.astype(np.float32)


def _encode(x: np.ndarray, encoding: str) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    if encoding == "srgb":
        return np.where(x >= np.float32(0.0031308),
                        np.float32(1.055) * np.power(x, np.float32(1 / 2.4)) - np.float32(0.055),
                        np.float32(12.92) * x)
    return np.power(x, np.float32(1 / 2.2))


def linear_light(P: dict) -> str | None:
    """The encoding to undo before averaging: only colour images with a non-linear encoding."""
    if resolve_display(P) == 1 and P["encoding"] in ("srgb", "gamma22"):
        return P["encoding"]
    return None


def downsample(img: np.ndarray, ss: int, encoding: str | None) -> np.ndarray:
    """Box filter ss x ss of a display image (uint8 H x W x 3+), in linear light when ``encoding``
    names the curve to undo; uint8 H/ss x W/ss x 3, rounded half up. Deterministic."""
    rgb = img[..., :3]
    if ss == 1:
        return np.ascontiguousarray(rgb)
    h, w = rgb.shape[0] // ss, rgb.shape[1] // ss
    lut = _decode_lut(encoding) if encoding else np.arange(256, dtype=np.float32) / np.float32(255.0)
    # the ss x ss samples of each output pixel decoded and summed as ss^2 strided views, in a fixed
    # order, never the whole supersampled image in float (a mean over the axes of it, reshaped,
    # took 1.9 s of a 2048 px figure's 3 s)
    rgb = rgb[:h * ss, :w * ss]
    total = np.zeros((h, w, 3), np.float32)
    for i in range(ss):
        for j in range(ss):
            total += lut[rgb[i::ss, j::ss]]
    x = total / np.float32(ss * ss)
    if encoding:
        x = _encode(x, encoding)
    return np.floor(np.clip(x, 0.0, 1.0) * np.float32(255.0) + np.float32(0.5)).astype(np.uint8)


def render_image(renderer, P: dict, size: int, supersample: int = SUPERSAMPLE) -> np.ndarray:
    """The display image of P at size x size (uint8 RGB), supersampled: the one path behind
    figures, the page's Export button and ``pbr-lecture render --supersample``."""
    ss = effective_supersample(size, supersample)
    img = renderer.render(P, size * ss)
    return downsample(img, ss, linear_light(P))


# zlib level 1: a 2048 px figure encodes in 0.21 s and 0.84 MB, where level 6 (Pillow's default)
# took 0.46 s for 0.53 MB; the same pixels either way
PNG_LEVEL = 1


def png_bytes(img: np.ndarray) -> bytes:
    """Deterministic PNG (lecture.gpu.still.save_png's encoding), as bytes."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img[..., :3])).save(buf, format="PNG", optimize=False,
                                                             compress_level=PNG_LEVEL)
    return buf.getvalue()


# -- composing sweeps and grids ---------------------------------------------------------------------
def _font(px: int):
    f = FONT_DIR / "DejaVuSans.ttf"
    if f.exists():
        return ImageFont.truetype(str(f), px)
    try:
        return ImageFont.load_default(size=px)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def compose(tiles: list[list[np.ndarray]], labels: list[list[str]], title: str = "") -> tuple[np.ndarray, list]:
    """Tiles (uint8 s x s x 3) in rows, each with its label (one or two lines) under it, on the
    demo's background; a title above when given. Returns the image and each tile's box
    [x, y, width, height] (rows of them)."""

    s = tiles[0][0].shape[0]
    line = max(12, s // 14)
    font = _font(max(9, int(line * 0.8)))
    lines = max(len(lb.split("\n")) for row in labels for lb in row)
    band = line * lines + line // 2
    head = 2 * line if title else 0
    nr, nc = len(tiles), max(len(r) for r in tiles)
    W = nc * s + (nc + 1) * GAP
    H = head + nr * (s + band) + (nr + 1) * GAP
    bg = tuple(int(round(c * 255)) for c in BACKGROUND)
    canvas = Image.new("RGB", (W, H), bg)
    draw = ImageDraw.Draw(canvas)
    boxes = []
    if title:
        draw.text((W / 2, GAP + head / 2), title, fill=LABEL_COLOR, font=_font(max(10, line)), anchor="mm")
    for r, row in enumerate(tiles):
        boxes.append([])
        for c, t in enumerate(row):
            x = GAP + c * (s + GAP)
            y = head + GAP + r * (s + band + GAP)
            boxes[-1].append([x, y, s, s])
            canvas.paste(Image.fromarray(np.ascontiguousarray(t[..., :3])), (x, y))
            for k, text in enumerate(labels[r][c].split("\n")):
                while draw.textlength(text, font=font) > s and len(text) > 4:
                    text = text[:-2] + "…"  # drop the last character (and the previous ellipsis)
                draw.text((x + s / 2, y + s + line * (k + 0.75)), text, fill=LABEL_COLOR if k == 0 else
                          (160, 160, 160), font=font, anchor="mm")
    return np.asarray(canvas), boxes

def save_png(img: np.ndarray, path) -> None:
    """Deterministic PNG (no timestamps in the file: same pixels, same bytes)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(img[..., :3])).save(path, format="PNG", optimize=False,
                                                             compress_level=PNG_LEVEL)



# -- supersampled rendering -------------------------------------------------------------------------
def effective_supersample(size: int, ss: int = SUPERSAMPLE) -> int:
    """The factor actually used: the render (size * factor) must fit the renderer's MAX_SIZE."""
    return max(1, min(int(ss), MAX_SIZE // int(size)))
