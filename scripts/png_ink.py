#!/usr/bin/env python3
"""Checks that a PNG screenshot is not blank, with the standard library only.

    png_ink.py SHOT.png [MIN_INK_FRACTION]

Decodes the PNG (8-bit RGB or RGBA, non-interlaced: what Chromium writes), counts the
pixels that are not near-white ("ink") and the distinct colours. A blank or failed page is
almost all one colour; the report with its figures has thousands of colours and several
per cent of ink. Exit 0 when both are above their floors, 1 otherwise.
"""

import struct
import sys
import zlib


def decode(path):
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        sys.exit(f"FAIL: {path}: not a PNG")
    pos, idat, header = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        pos += 12 + length
    width, height, depth, colour, _, _, interlace = header
    if depth != 8 or colour not in (2, 6) or interlace:
        sys.exit(f"FAIL: {path}: PNG kind not handled (depth {depth}, colour {colour})")
    channels = 3 if colour == 2 else 4
    raw = zlib.decompress(b"".join(idat))
    stride = width * channels
    rows, prev = [], bytearray(stride)
    for y in range(height):
        start = y * (stride + 1)
        kind, line = raw[start], bytearray(raw[start + 1 : start + 1 + stride])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b = prev[i]
            c = prev[i - channels] if i >= channels else 0
            if kind == 1:
                line[i] = (line[i] + a) & 255
            elif kind == 2:
                line[i] = (line[i] + b) & 255
            elif kind == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[i] = (line[i] + pred) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, channels, rows


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    path = sys.argv[1]
    min_ink = float(sys.argv[2]) if len(sys.argv) == 3 else 0.02
    width, height, channels, rows = decode(path)
    ink, colours = 0, set()
    for line in rows:
        for x in range(0, width * channels, channels):
            r, g, b = line[x], line[x + 1], line[x + 2]
            colours.add((r, g, b))
            if min(r, g, b) < 230:
                ink += 1
    fraction = ink / (width * height)
    verdict = fraction >= min_ink and len(colours) >= 100
    print(
        f"{'ok' if verdict else 'FAIL'}: {path}: {width}x{height}, "
        f"{100 * fraction:.1f} % ink (floor {100 * min_ink:.1f} %), {len(colours)} colours"
    )
    sys.exit(0 if verdict else 1)


if __name__ == "__main__":
    main()
