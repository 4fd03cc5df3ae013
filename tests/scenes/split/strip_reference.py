#!/usr/bin/env python3
"""Keep only the R, G, B planes (float32) of an uncompressed scanline EXR.

`mcstat reference` writes the mean image as the default layer beside its statistics planes;
`mcstat metrics` and `mcstat submit --reference` read only R, G, B, so the shipped reference
keeps those (48 KiB at 64 x 64 instead of 354 KiB).
Usage: python3 strip_reference.py IN.exr OUT.exr   (standard library only)
"""
import struct
import sys

MAGIC_VERSION = b'\x76\x2f\x31\x01\x02\x00\x00\x00'  # EXR magic, version 2, scanline
FLOAT = 2  # EXR pixel type of a 32-bit float
KEEP = ('B', 'G', 'R')  # channel order in the file: alphabetical


def attributes(d):
    """The header's attributes {name: (type, value)} and the offset just past the header."""
    p, out = 8, {}
    while d[p] != 0:
        fields = []
        for _ in range(2):
            e = d.index(b'\0', p)
            fields.append(d[p:e].decode())
            p = e + 1
        size, = struct.unpack_from('<i', d, p)
        out[fields[0]] = (fields[1], d[p + 4:p + 4 + size])
        p += 4 + size
    return out, p + 1


def channels(blob):
    """[(name, pixel type)] of a chlist value."""
    q, out = 0, []
    while blob[q] != 0:
        e = blob.index(b'\0', q)
        out.append((blob[q:e].decode(), struct.unpack_from('<i', blob, e + 1)[0]))
        q = e + 1 + 16
    return out


def attr(name, typ, value):
    return name.encode() + b'\0' + typ.encode() + b'\0' + struct.pack('<i', len(value)) + value


def main(src, dst):
    d = open(src, 'rb').read()
    if d[:4] != MAGIC_VERSION[:4]:
        sys.exit('%s: %s is not an EXR file' % (sys.argv[0], src))
    head, p = attributes(d)
    if head['compression'][1][0] != 0:
        sys.exit('%s: %s: only uncompressed EXR is handled' % (sys.argv[0], src))
    chans = channels(head['channels'][1])
    if any(n in KEEP and t != FLOAT for n, t in chans) or not set(KEEP) <= {n for n, _ in chans}:
        sys.exit('%s: %s: no float32 R, G, B' % (sys.argv[0], src))
    x0, y0, x1, y1 = struct.unpack('<4i', head['dataWindow'][1])
    w, h = x1 - x0 + 1, y1 - y0 + 1
    offsets = struct.unpack_from('<%dQ' % h, d, p)
    lines = []
    for o in offsets:
        y, = struct.unpack_from('<i', d, o)
        q, kept = o + 8, {}
        for n, t in chans:
            size = (2 if t == 1 else 4) * w
            if n in KEEP:
                kept[n] = d[q:q + size]
            q += size
        lines.append(struct.pack('<ii', y, 4 * w * len(KEEP)) + b''.join(kept[n] for n in KEEP))
    chlist = b''.join(n.encode() + b'\0' + struct.pack('<iBBBBii', FLOAT, 0, 0, 0, 0, 1, 1)
                      for n in KEEP) + b'\0'
    header = (MAGIC_VERSION + attr('channels', 'chlist', chlist) +
              attr('compression', 'compression', b'\0') +
              attr('dataWindow', 'box2i', head['dataWindow'][1]) +
              attr('displayWindow', 'box2i', head['displayWindow'][1]) +
              attr('lineOrder', 'lineOrder', b'\0') +
              attr('pixelAspectRatio', 'float', struct.pack('<f', 1.0)) +
              attr('screenWindowCenter', 'v2f', struct.pack('<ff', 0, 0)) +
              attr('screenWindowWidth', 'float', struct.pack('<f', 1.0)) + b'\0')
    at, table = len(header) + 8 * h, []
    for line in lines:
        table.append(struct.pack('<Q', at))
        at += len(line)
    open(dst, 'wb').write(header + b''.join(table) + b''.join(lines))


if __name__ == '__main__':
    if len(sys.argv) != 3:
        sys.exit('usage: %s IN.exr OUT.exr' % sys.argv[0])
    main(sys.argv[1], sys.argv[2])
