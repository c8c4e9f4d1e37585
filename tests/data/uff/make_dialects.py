"""Write the dialect fixtures from uff55_translation.uff (run from this folder; kept for provenance).

- dialect_d_exponent_55.uff: the same modes with Fortran D exponents in every real field.
- dialect_fused_55.uff: data records written as E12.5 without separating spaces, and node
  coordinates of a dataset 15 written as 4I10 + 3E12.5 fused, so that fields touch.
"""

import re
from pathlib import Path

here = Path(__file__).parent
src = (here / "uff55_translation.uff").read_text()
num = re.compile(r"(?<=\d)e(?=[-+]\d)")
out = []
for line in src.splitlines():
    out.append(num.sub("D", line) if re.fullmatch(r"[\s0-9.eE+-]+", line) else line)
(here / "dialect_d_exponent_55.uff").write_text("\n".join(out) + "\n")


def fused(values):
    return "".join(f"{v:12.5E}" for v in values)


lines = ["    -1", "    15"]
for n, (x, y, z) in enumerate([(-1.5, -2.25, 0.125), (1.0, -0.5, -3.0), (-0.25, 0.75, -1.0), (2.0, -1.0, -0.5)], 1):
    lines.append(f"{n:10d}{0:10d}{0:10d}{1:10d}" + fused([x, y, z]))
lines.append("    -1")
block = src.splitlines()
for line in block:
    toks = line.split()
    if len(toks) == 3 and all(re.fullmatch(r"[-+]?\d\.\d+e[-+]\d+", t) for t in toks):
        vals = [float(t) for t in toks]
        vals = [-abs(v) for v in vals]  # negative values: the fields touch
        lines.append(fused(vals))
    else:
        lines.append(line)
(here / "dialect_fused_55.uff").write_text("\n".join(lines) + "\n")
