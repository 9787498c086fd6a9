#!/usr/bin/python3
"""Checks X screenshots (xwd -root) against what a projector window should show.

usage: screen_shows.py PATTERN.png X Y SHOT.xwd...   every shot is all black (before the
                                                     pattern) or exactly PATTERN at X, Y on a
                                                     black screen, in every colour channel,
                                                     and at least one shows it
       screen_shows.py --black SHOT.xwd...           every shot is all black
Prints one line per shot ("black", "pattern", or how it differs); exit 1 when a check fails.
"""
import struct
import sys

import numpy as np
from PIL import Image


def read_xwd(path):
    """The RGB pixels of an XWD file of a 24-bit true-colour screen (Z pixmap, 32 bpp)."""
    data = open(path, "rb").read()
    if len(data) < 100:
        raise SystemExit(f"{path}: not an XWD file ({len(data)} bytes)")
    h = struct.unpack(">25I", data[:100])
    header, fmt, depth, width, height = h[0], h[2], h[3], h[4], h[5]
    byte_order, bpp, bpl, red, green, blue, ncolors = h[7], h[11], h[12], h[14], h[15], h[16], h[19]
    if fmt != 2 or depth != 24 or bpp != 32:
        raise SystemExit(f"{path}: format {fmt}, depth {depth}, {bpp} bpp; expected a 24-bit Z pixmap")
    start = header + ncolors * 12
    raw = np.frombuffer(data[start:start + bpl * height], dtype=np.uint8).reshape(height, bpl)
    px = raw[:, :width * 4].copy().view("<u4" if byte_order == 0 else ">u4").reshape(height, width)
    channels = []
    for mask in (red, green, blue):
        shift = (mask & -mask).bit_length() - 1
        channels.append(((px & mask) >> shift).astype(np.uint8))
    return np.stack(channels, axis=-1)


def describe(shot, pattern, x, y):
    if not shot.any():
        return "black"
    if pattern is None:
        return f"not black: {int(shot.any(axis=-1).sum())} lit pixels"
    want = np.zeros_like(shot)
    h, w = pattern.shape
    if y + h > shot.shape[0] or x + w > shot.shape[1]:
        return f"the {w}x{h} pattern at {x}, {y} does not fit the {shot.shape[1]}x{shot.shape[0]} screen"
    want[y:y + h, x:x + w, :] = pattern[:, :, None]
    wrong = (shot != want).any(axis=-1)
    if not wrong.any():
        return "pattern"
    ys, xs = np.nonzero(wrong)
    return (f"differs from the pattern at {x}, {y} in {int(wrong.sum())} pixels "
            f"(first at {xs[0]}, {ys[0]}: {shot[ys[0], xs[0]].tolist()} instead of "
            f"{want[ys[0], xs[0]].tolist()})")


def main(argv):
    if argv[:1] == ["--black"]:
        pattern, x, y, shots = None, 0, 0, argv[1:]
    else:
        if len(argv) < 4:
            raise SystemExit(__doc__)
        pattern = np.array(Image.open(argv[0]))
        if pattern.dtype == np.uint16:
            pattern = ((pattern.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
        x, y, shots = int(argv[1]), int(argv[2]), argv[3:]
    seen = []
    for path in shots:
        verdict = describe(read_xwd(path), pattern, x, y)
        print(f"{path}: {verdict}")
        seen.append(verdict)
    ok = all(v in ("black", "pattern") for v in seen)
    if pattern is not None:
        ok = ok and "pattern" in seen
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
