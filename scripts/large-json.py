#!/usr/bin/env python3
"""Writes a large JSON input for the bounded-memory measurement (issue: reliability).

usage: python3 scripts/large-json.py SIZE_MB > big.json

Random 2D cubics, each within a box of about 8 units somewhere in [0, 4096)^2,
six significant digits per coordinate, about 90 bytes per segment; one path per
64 segments. Deterministic (seed 1).
"""
import random
import sys

def main():
    size = int(float(sys.argv[1]) * 1e6) if len(sys.argv) > 1 else 500_000_000
    rng = random.Random(1)
    out = sys.stdout
    out.write('{"segments":[\n')
    written = 16
    i = 0
    parts = []
    while written < size:
        x, y = rng.uniform(0, 4096), rng.uniform(0, 4096)
        pts = ",".join(
            "[%.6g,%.6g]" % (x + rng.uniform(-4, 4), y + rng.uniform(-4, 4)) for _ in range(4)
        )
        line = '%s{"bezier":[%s],"path":%d}\n' % ("," if i else "", pts, i // 64)
        parts.append(line)
        written += len(line)
        i += 1
        if len(parts) >= 10000:
            out.write("".join(parts))
            parts.clear()
    out.write("".join(parts))
    out.write("]}\n")

if __name__ == "__main__":
    main()
