"""Compare two result.json files number by number (a refactor must leave them the same).

    python studies/compare_result_json.py BEFORE/result.json AFTER/result.json [--tol 1e-10]

Walks both documents together: the same keys, the same list lengths, equal strings and booleans, and
numbers equal to ``tol`` relative to max(1, |before|). Keys that record the run rather than the result
(wall times, dates, the version, host facts) are skipped; they are listed with --verbose. Prints the
number of values compared, the largest difference and every mismatch (path: before != after);
exit code 1 on any mismatch.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

#: keys whose values describe the run, not the result
SKIP = {"elapsed", "elapsed_s", "wall_time", "wall_time_s", "time", "seconds", "started", "finished", "date",
        "version", "recalage_version", "host", "python", "threads", "timings", "timings_s"}


def compare(a, b, path="$", tol=1e-10, out=None, skipped=None):
    """Append mismatches to ``out``; return (values compared, largest scaled difference)."""
    out = [] if out is None else out
    skipped = [] if skipped is None else skipped
    if isinstance(a, dict) and isinstance(b, dict):
        n, worst = 0, 0.0
        for k in sorted(set(a) | set(b)):
            if k in SKIP:
                skipped.append(f"{path}.{k}")
                continue
            if k not in a or k not in b:
                out.append(f"{path}.{k}: only in {'after' if k not in a else 'before'}")
                continue
            m, w = compare(a[k], b[k], f"{path}.{k}", tol, out, skipped)
            n, worst = n + m, max(worst, w)
        return n, worst
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} != {len(b)}")
            return 0, 0.0
        n, worst = 0, 0.0
        for i, (x, y) in enumerate(zip(a, b)):
            m, w = compare(x, y, f"{path}[{i}]", tol, out, skipped)
            n, worst = n + m, max(worst, w)
        return n, worst
    num = (int, float)
    if isinstance(a, num) and isinstance(b, num) and not isinstance(a, bool) and not isinstance(b, bool):
        if math.isnan(a) and math.isnan(b):
            return 1, 0.0
        d = abs(a - b) / max(1.0, abs(a))
        if not d <= tol:
            out.append(f"{path}: {a!r} != {b!r} (scaled difference {d:.3e})")
        return 1, d
    if a != b:
        out.append(f"{path}: {a!r} != {b!r}")
    return 1, 0.0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before")
    p.add_argument("after")
    p.add_argument("--tol", type=float, default=1e-10)
    p.add_argument("--verbose", action="store_true")
    a = p.parse_args(argv)
    with open(a.before) as f:
        before = json.load(f)
    with open(a.after) as f:
        after = json.load(f)
    mismatches, skipped = [], []
    n, worst = compare(before, after, tol=a.tol, out=mismatches, skipped=skipped)
    print(f"{a.before} vs {a.after}: {n} values compared, largest scaled difference {worst:.3e}, "
          f"{len(mismatches)} mismatches (tol {a.tol:g}), {len(skipped)} run-only keys skipped")
    for m in mismatches:
        print("  " + m)
    if a.verbose:
        for s in skipped:
            print("  skipped " + s)
    return 1 if mismatches else 0


if __name__ == "__main__":
    sys.exit(main())
