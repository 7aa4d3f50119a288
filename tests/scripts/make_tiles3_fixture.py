#!/usr/bin/env python3
"""Generate tests/fixtures/tiles3_reference.csv: reference outputs of Sutton's
``tiles3`` hashing tile coder, for ``horde::features::HashingTileCoder``.

The Rust unit tests in ``src/features/hashing.rs`` read the CSV with
``include_str!`` and must reproduce every row exactly.

There is no ``tiles3`` package on PyPI, so this script implements the tile
coder itself, written from its published description:

* R. S. Sutton, "Tile Coding Software -- Reference Manual, Version 3.0",
  http://incompleteideas.net/tiles/tiles3.html (the ``IHT`` index hash table
  and ``tiles(iht, numtilings, floats, ints)``);
* R. S. Sutton and A. G. Barto, *Reinforcement Learning: An Introduction*,
  2nd ed., 2018, section 9.5.4 (tile coding, the asymmetric displacement
  vector (1, 3, 5, ...)).

The description, restated:

* the floats are pre-scaled by the caller so that one tile is one unit;
  ``q_i = floor(f_i * numtilings)``;
* tiling ``t`` (0-based) has the coordinate tuple
  ``(t, (q_0 + b_0) // T, (q_1 + b_1) // T, ..., *ints)`` with ``b_0 = t`` and
  ``b_{i+1} = b_i + 2t`` (Python floor division, also for negative values);
* an index hash table of capacity ``size`` hands out ``0, 1, 2, ...`` to new
  tuples in the order it first sees them; once it holds ``size`` tuples a new
  tuple gets ``hash(tuple) % size`` (Python's built-in ``hash``, Python's
  non-negative ``%``) and is not stored;
* lookups are not read-only: every call may insert.

Overflowing tables use the real Python ``hash()``, so the fixture pins down
CPython's tuple hash (3.8+; the ``hash`` rows record raw hash values too).
Integer and tuple-of-integer hashes do not depend on ``PYTHONHASHSEED``.
This needs a 64-bit CPython >= 3.8 and nothing else. Run from the workspace
root::

    python3 tests/scripts/make_tiles3_fixture.py

CSV columns (lists are space-separated)
---------------------------------------
kind      ``hash``: ``input`` is an integer tuple, ``expected`` its ``hash()``
          ``tiles``: ``input`` are pre-scaled floats fed to ``tiles``
          ``coder``: ``input`` is a raw observation, scaled per dimension by
          ``(x - low) * (tiles / (high - low))`` (this exact operation order)
case      rows with the same case share one index hash table, in row order
size      the table's capacity
tilings   numtilings
tiles, lows, highs
          (``coder`` rows) tiles and bounds per dimension
ints      the extra integer coordinates
input     see ``kind``
expected  the indices, one per tiling, in tiling order
"""

import math
import random
import struct
import sys

OUT = "tests/fixtures/tiles3_reference.csv"


class IndexHashTable:
    """Capacity-limited table assigning consecutive indices to new keys."""

    def __init__(self, size):
        self.size = size
        self.table = {}
        self.overflowed = 0

    def index(self, key):
        found = self.table.get(key)
        if found is not None:
            return found
        if len(self.table) >= self.size:
            self.overflowed += 1
            return hash(key) % self.size
        new = len(self.table)
        self.table[key] = new
        return new


def tiles(iht, numtilings, floats, ints=()):
    quantised = [math.floor(f * numtilings) for f in floats]
    result = []
    for t in range(numtilings):
        key = [t]
        shift = t
        for q in quantised:
            key.append((q + shift) // numtilings)
            shift += 2 * t
        key.extend(ints)
        result.append(iht.index(tuple(key)))
    return result


def fmt_float(x):
    text = repr(float(x))
    assert float(text) == x and struct.pack("<d", float(text)) == struct.pack("<d", x)
    return text


def join(values, conv=str):
    return " ".join(conv(v) for v in values)


def main():
    if sys.version_info < (3, 8) or sys.maxsize != 2**63 - 1:
        sys.exit("needs a 64-bit CPython >= 3.8 (tuple hash is xxHash-based from 3.8)")
    rng = random.Random(20150610)
    rows = []

    # --- raw hashes: ints (incl. negatives, -1, 2**61 - 1 wrap) and tuples.
    hash_inputs = [
        (),
        (0,),
        (-1,),
        (-2,),
        (1,),
        (0, 3, -1),
        (0, 0, 0),
        (7, -3, 12, 5),
        (2**61 - 2,),
        (2**61 - 1,),
        (2**61,),
        (-(2**61) + 1,),
        (-(2**61),),
        (2**63 - 1,),
        (-(2**63),),
        (2**62, -(2**62), 123456789),
        tuple(range(-5, 6)),
    ]
    for _ in range(20):
        n = rng.randrange(1, 7)
        hash_inputs.append(tuple(rng.randrange(-(2**63), 2**63) for _ in range(n)))
    for _ in range(20):
        n = rng.randrange(1, 7)
        hash_inputs.append(tuple(rng.randrange(-50, 50) for _ in range(n)))
    for key in hash_inputs:
        assert all(-(2**63) <= k < 2**63 for k in key)
        rows.append(["hash", "", "", "", "", "", "", "", join(key), str(hash(key))])

    # --- tiles(): pre-scaled floats, one persistent table per case.
    def tiles_case(case, size, numtilings, points, ints=()):
        iht = IndexHashTable(size)
        for floats in points:
            idx = tiles(iht, numtilings, floats, ints)
            rows.append(["tiles", str(case), str(size), str(numtilings), "", "", "",
                         join(ints), join(floats, fmt_float), join(idx)])
        return iht

    # 0: 8 tilings, 2-D, roomy table, incl. negatives and integers/boundaries.
    pts = [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0], [-0.25, 3.75], [-3.1, -7.9],
           [2.999999, 3.000001], [10.0, -10.0], [0.125, 0.375]]
    pts += [[rng.uniform(-5, 15), rng.uniform(-5, 15)] for _ in range(40)]
    pts += pts[:5]  # repeats hit the table
    iht = tiles_case(0, 4096, 8, pts)
    assert iht.overflowed == 0

    # 1: 4 tilings, 3-D, with ints, roomy.
    pts = [[rng.uniform(-2, 2) for _ in range(3)] for _ in range(30)]
    iht = tiles_case(1, 2048, 4, pts, ints=(2, -1))
    assert iht.overflowed == 0

    # 2: 10 tilings, 1-D, a small table that overflows.
    pts = [[rng.uniform(-20, 20)] for _ in range(60)]
    pts += pts[:10]
    iht = tiles_case(2, 64, 10, pts)
    assert iht.overflowed > 100, iht.overflowed

    # 3: 8 tilings, 2-D, ints, a tiny table that overflows almost at once.
    pts = [[rng.uniform(-3, 3), rng.uniform(-3, 3)] for _ in range(25)]
    iht = tiles_case(3, 13, 8, pts, ints=(-1,))
    assert iht.overflowed > 100, iht.overflowed

    # 4: huge values (floors far from zero) and a single tiling.
    pts = [[1e15, -1e15], [123456789.5, -987654321.25], [-1e17, 0.5]]
    iht = tiles_case(4, 512, 1, pts)
    iht = tiles_case(5, 512, 16, pts)

    # --- coder: the paper's Mountain Car coder, 10 tilings of 10x10, raw
    # observations (incl. out of bounds, which tiles3 hashes like any other).
    tiles_per_dim = [10, 10]
    lows = [-1.2, -0.07]
    highs = [0.6, 0.07]

    def coder_case(case, size, points):
        iht = IndexHashTable(size)
        for obs in points:
            floats = [(x - lo) * (n / (hi - lo))
                      for x, lo, hi, n in zip(obs, lows, highs, tiles_per_dim)]
            idx = tiles(iht, 10, floats)
            rows.append(["coder", str(case), str(size), "10", join(tiles_per_dim),
                         join(lows, fmt_float), join(highs, fmt_float), "",
                         join(obs, fmt_float), join(idx)])
        return iht

    pts = [[-0.5, 0.0], [-1.2, -0.07], [0.6, 0.07], [-1.5, 0.1], [0.9, -0.2]]
    pts += [[rng.uniform(-1.2, 0.6), rng.uniform(-0.07, 0.07)] for _ in range(40)]
    iht = coder_case(100, 4096, pts)
    assert iht.overflowed == 0
    iht = coder_case(101, 150, pts)
    assert iht.overflowed > 0

    with open(OUT, "w", newline="") as f:
        f.write("kind,case,size,tilings,tiles,lows,highs,ints,input,expected\n")
        for row in rows:
            assert len(row) == 10 and all("," not in c for c in row)
            f.write(",".join(row) + "\n")
    print(f"wrote {len(rows)} rows to {OUT}")


if __name__ == "__main__":
    main()
