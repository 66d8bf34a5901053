"""Compare the CSV outputs of two runs: how a refactor is checked against a frozen run.

    python tools/compare_runs.py A B [--rtol 1e-10]

A and B are run folders (``warpballoon run SCENE --out DIR``), or parent folders holding several
run folders under the same names.  Every ``*.csv`` under A (recursively) is compared with the file
at the same relative path under B; a CSV under B with no counterpart in A is a mismatch too.  Only
CSVs are compared (summary.json holds timings, which differ from run to run).  Two files match when

* they have the same header (the same columns in the same order) and the same number of rows;
* every pair of numeric cells agrees to ``rtol``: the relative difference
  ``|a-b| / max(|a|,|b|)`` is at most rtol.  Where a or b is exactly 0 the relative difference is
  undefined, so the difference is measured against the column's scale instead (the largest finite
  magnitude in that column of A or B): ``|a-b| <= rtol*scale``.  nan equals nan, inf equals an inf
  of the same sign;
* every other cell (empty, text, a number facing text) is equal as a string.

One line is printed per file: ``OK`` or ``FAIL`` with the worst column, its worst relative
difference (inf for a mismatch of text or of nan/inf) and the data row where it occurs (1 = the
first row after the header).  Exit status: 0 everything matches, 1 some file differs, 2 bad
arguments (a folder missing, or no CSV under A).
"""
import argparse
import csv
import math
import sys
from pathlib import Path


def _num(cell):
    try:
        return float(cell)
    except (TypeError, ValueError):
        return None


def _read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return (rows[0], rows[1:]) if rows else ([], [])


def _rel(a, b, sa, sb, scale):
    """Relative difference of two cells (strings sa, sb; floats a, b or None)."""
    if a is None or b is None:
        return 0.0 if sa == sb else math.inf
    if math.isnan(a) or math.isnan(b) or math.isinf(a) or math.isinf(b):
        return 0.0 if (a == b or (math.isnan(a) and math.isnan(b))) else math.inf
    d = abs(a - b)
    if d == 0.0:
        return 0.0
    if a == 0.0 or b == 0.0:
        return d / scale if scale > 0 else math.inf
    return d / max(abs(a), abs(b))


def compare_file(fa, fb, rtol):
    """(ok, message) for one pair of CSV files."""
    ha, ra = _read(fa)
    hb, rb = _read(fb)
    if ha != hb:
        only_a = [c for c in ha if c not in hb]
        only_b = [c for c in hb if c not in ha]
        return False, (f"columns only in A {only_a}, only in B {only_b}" if only_a or only_b
                       else f"column order differs: A {ha} B {hb}")
    if len(ra) != len(rb):
        return False, f"row count {len(ra)} in A, {len(rb)} in B"
    ncol = max([len(ha)] + [len(r) for r in ra + rb])
    worst = (0.0, None, None)  # (rel, column index, row)
    for j in range(ncol):
        ca = [r[j] if j < len(r) else None for r in ra]
        cb = [r[j] if j < len(r) else None for r in rb]
        na, nb = [_num(c) for c in ca], [_num(c) for c in cb]
        scale = max([abs(x) for x in na + nb if x is not None and math.isfinite(x)], default=0.0)
        for i, (a, b, sa, sb) in enumerate(zip(na, nb, ca, cb)):
            r = _rel(a, b, sa, sb, scale)
            if r > worst[0]:
                worst = (r, j, i + 1)
    rel, j, row = worst
    if rel <= rtol:
        return True, f"{len(ra)} rows x {len(ha)} columns, worst rel diff {rel:.3g}"
    name = ha[j] if j < len(ha) else f"#{j} (beyond the header)"
    sa = ra[row - 1][j] if j < len(ra[row - 1]) else "<missing>"
    sb = rb[row - 1][j] if j < len(rb[row - 1]) else "<missing>"
    return False, f"column {name!r} rel diff {rel:.3g} at row {row} (A {sa!r}, B {sb!r})"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a", type=Path, help="reference run folder (or a parent of run folders)")
    p.add_argument("b", type=Path, help="run folder to check against A")
    p.add_argument("--rtol", type=float, default=1e-10, help="relative tolerance (default 1e-10)")
    args = p.parse_args(argv)
    for d in (args.a, args.b):
        if not d.is_dir():
            print(f"error: {d} is not a folder", file=sys.stderr)
            return 2
    if not args.rtol >= 0:
        return print("error: --rtol must be >= 0", file=sys.stderr) or 2
    files_a = {f.relative_to(args.a) for f in args.a.rglob("*.csv")}
    files_b = {f.relative_to(args.b) for f in args.b.rglob("*.csv")}
    if not files_a:
        print(f"error: no CSV file under {args.a}", file=sys.stderr)
        return 2
    ok_all = True
    for rel in sorted(files_a | files_b):
        if rel not in files_b:
            ok, msg = False, "missing in B"
        elif rel not in files_a:
            ok, msg = False, "only in B (missing in A)"
        else:
            ok, msg = compare_file(args.a / rel, args.b / rel, args.rtol)
        ok_all &= ok
        print(f"{'OK  ' if ok else 'FAIL'} {rel}: {msg}")
    print("all CSV files match" if ok_all else "MISMATCH", f"(rtol {args.rtol:g})")
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
