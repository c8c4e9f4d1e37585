"""Fuzz campaign: mutated real inputs through the API and the command line, with an outcome table.

Fixtures (built from the bundled beam example and the real files of tests/data): study files with
an npz, a UFF, a csv and a Nastran (with INCLUDE) source, the UFF files alone, the Nastran deck
alone, and command lines. Each case copies one fixture set into a fresh folder, mutates one of its
files (characters, lines, numeric tokens, TOML values, npz arrays, bytes) with a seeded generator,
runs it through the API (``load_study`` + a CRE evaluation, ``read_uff``, ``read_bdf``) or the
CLI ``main(argv)`` (``evaluate --json``, ``modes --json``, ``run``), and classifies the outcome:

- ``ok``: success, and every number of the output is finite (strict JSON for the CLI);
- ``clean error``: :class:`recalage.errors.RecalageError` / exit 2, one line naming a file or key;
- ``unclear error``: the same, but the message is several lines or names neither a file nor a key;
- ``traceback``: any other exception, or another exit code;
- ``hang``: over the per-case timeout (the worker process is killed and replaced);
- ``non-finite success``: success with NaN or infinity in the output.

Usage::

    python studies/fuzz_campaign.py --n 10000 [--workers 2] [--timeout 30] [--seed 0]
    python studies/fuzz_campaign.py --replay study-npz:1234      # one case, with its traceback
    python studies/fuzz_campaign.py --n 10000 --first 2000 --count 1000 --json s2.json  # cases 2000-2999
    python studies/fuzz_campaign.py --merge s*.json               # the table of the shards together
    (with --json a shard saves its result every 100 cases; --resume runs the rest of a killed shard)

A case is reproducible from its family and seed. ``tests/io/test_fuzz_campaign.py`` runs a few
hundred cases in the test suite.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import multiprocessing as mp
import os
import random
import re
import shutil
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"

OUTCOMES = ("ok", "clean error", "unclear error", "traceback", "hang", "non-finite success")
FAILURES = ("traceback", "hang", "non-finite success")

# --------------------------------------------------------------------------- fixtures
DECK = DATA / "nastran" / "beam_modes"


def build_fixtures(d: Path) -> dict:
    """Fixture sets ``{family: {file name: bytes}}`` and the entry file of each, written under ``d``."""
    from recalage.examples.registry import load_example
    from recalage.fe.eigen import modes
    from recalage.io.bdf import read_bdf
    from recalage.study import export_example

    d.mkdir(parents=True, exist_ok=True)
    sets: dict[str, dict[str, bytes]] = {}
    ex = d / "export"
    export_example("beam", ex)
    base = (ex / "study.toml").read_text()
    npz = (ex / "test.npz").read_bytes()
    uff = (ex / "test.uff").read_bytes()
    sets["study-npz"] = {"study.toml": base.encode(), "test.npz": npz}
    uff_study = base.replace('source = "npz"            # exact data; test.uff holds the same modes (UFF 15 + 55)',
                             'source = "uff"').replace('path = "test.npz"', 'path = "test.uff"')
    sets["study-uff"] = {"study.toml": uff_study.encode(), "test.uff": uff}
    data = load_example("beam").data
    s = data.sensors
    freqs = "\n".join(repr(float(f)) for f in data.frequencies_hz) + "\n"
    shapes = "\n".join(", ".join(repr(float(v)) for v in row) for row in data.shapes) + "\n"
    sens = "label, node, direction\n" + "\n".join(f"{l}, {n}, +Y" for l, n in zip(s.labels, s.nodes)) + "\n"
    csv_study = base.replace('source = "npz"            # exact data; test.uff holds the same modes (UFF 15 + 55)',
                             'source = "csv"').replace('path = "test.npz"',
                                                       'frequencies = "freqs.csv"\nshapes = "shapes.csv"\n'
                                                       'sensors = "sensors.csv"')
    sets["study-csv"] = {"study.toml": csv_study.encode(), "freqs.csv": freqs.encode(), "shapes.csv": shapes.encode(),
                         "sensors.csv": sens.encode()}
    # a Nastran model (with its INCLUDE) and test data made from its own modes at 4 nodes, T2
    deck = {"beam_modes.dat": (DECK / "beam_modes.dat").read_bytes(),
            "cbar_cbeam.blk": (DECK / "cbar_cbeam.blk").read_bytes()}
    r = read_bdf(DECK / "beam_modes.dat")
    nodes = sorted({int(n) for n, c in r.model.dofmap.free_labels() if c == 1})[1:7]
    from recalage.measurement import Sensors

    sn = Sensors(np.array([f"{n}:{c}" for n in nodes for c in "YZ"]), np.repeat(nodes, 2),
                 np.tile([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], (len(nodes), 1)))
    md = modes(r.model.stiffness(), r.model.mass(), 4)
    sh = sn.observation(r.model.dofmap) @ md.shapes
    keep = np.abs(sh).max(axis=0) > 1e-9 * np.abs(sh).max()
    buf = io.BytesIO()
    np.savez(buf, frequencies_hz=md.frequencies_hz[keep], shapes=sh[:, keep], sensor_labels=sn.labels,
             sensor_nodes=sn.nodes, sensor_directions=sn.directions)
    bdf_study = "\n".join(['[study]', 'name = "deck"', '', '[model]', 'source = "bdf"', 'path = "beam_modes.dat"', '',
                           '[test]', 'source = "npz"', 'path = "test.npz"', '', '[settings]', 'xi_0 = 1.0', ''])
    sets["study-bdf"] = {"study.toml": bdf_study.encode(), "test.npz": buf.getvalue(), **deck}
    sets["bdf"] = dict(deck)
    for i, name in enumerate(sorted(p.name for p in (DATA / "uff").glob("*.uff"))):
        sets[f"uff-{i}"] = {"test.uff": (DATA / "uff" / name).read_bytes()}
    sets["cli"] = dict(sets["study-npz"])
    # FRFs (UFF 58 ASCII and 58b binary) of the beam-frf example, read onto its model
    from recalage.io.uff_frf import write_frf_uff

    ex = frf_example()
    dm = ex.model.dofmap
    xyz = {int(n): np.pad(np.asarray(c, float), (0, 3 - len(c))) for n, c in zip(dm.node_ids, dm.coords)}
    for fam, binary in (("frf-58", False), ("frf-58b", True)):
        write_frf_uff(d / f"{fam}.uff", ex.data, xyz, binary=binary)
        sets[fam] = {"test.uff": (d / f"{fam}.uff").read_bytes()}
    sets["cli-frf"] = {}
    sets["study-matrices"] = matrix_study(d / "matrices")
    return sets


def matrix_study(d: Path) -> dict:
    """A study on a matrix model (two K pieces as Matrix Market and scipy npz, M, DOF labels) and its modes."""
    import scipy.io
    import scipy.sparse as sp

    from recalage.examples.registry import load_example
    from recalage.fe.eigen import modes

    d.mkdir(parents=True, exist_ok=True)
    m = load_example("beam").model
    ka = sum(p.matrix for p in m.k_pieces if p.substructure < 4)
    kb = sum(p.matrix for p in m.k_pieces if p.substructure >= 4)
    M = m.mass()
    scipy.io.mmwrite(str(d / "ka.mtx"), sp.csr_matrix(ka), precision=17)
    sp.save_npz(d / "kb.npz", sp.csr_matrix(kb))
    scipy.io.mmwrite(str(d / "m.mtx"), sp.csr_matrix(M), precision=17)
    labels = "node, component\n" + "".join(f"{n}, {c + 1}\n" for n, c in m.dofmap.free_labels())
    md = modes(sp.csr_matrix(ka + kb), M, 4)
    dofs = np.arange(0, M.shape[0], 8)[:23]  # every 8th DOF
    buf = io.BytesIO()
    np.savez(buf, frequencies_hz=md.frequencies_hz, shapes=md.shapes[dofs], dofs=dofs + 1)
    study = "\n".join(['[study]', 'name = "matrices"', '', '[model]', 'source = "matrices"', 'm = "m.mtx"',
                       'dof_labels = "labels.csv"', '', '[model.k]', 'a = "ka.mtx"', 'b = "kb.npz"', '',
                       '[test]', 'source = "npz"', 'path = "test.npz"', '', '[settings]', 'xi_0 = 1.0', ''])
    return {"study.toml": study.encode(), "ka.mtx": (d / "ka.mtx").read_bytes(), "kb.npz": (d / "kb.npz").read_bytes(),
            "m.mtx": (d / "m.mtx").read_bytes(), "labels.csv": labels.encode(), "test.npz": buf.getvalue()}


_FRF = []


def frf_example():
    """The beam-frf example (model with loss factors, FRF data), built once per process."""
    if not _FRF:
        from recalage.examples.registry import load_example

        _FRF.append(load_example("beam-frf"))
    return _FRF[0]


ENTRY = {"study-npz": "study.toml", "study-uff": "study.toml", "study-csv": "study.toml", "study-bdf": "study.toml",
         "study-matrices": "study.toml",
         "bdf": "beam_modes.dat", "cli": "study.toml"}


def entry(family: str) -> str:
    return ENTRY.get(family, "test.uff")


# --------------------------------------------------------------------------- mutations
NUMBERS = ["nan", "NaN", "inf", "-inf", "1e300", "-1e300", "1e-300", "1e400", "0", "-0", "-1", "1.0.0", "1e",
           "99999999999999999999999", "0x10", "", "a", "1,5", "+", "-", ".", "1e-320", "2147483648", "-2147483649"]
TOML_VALUES = ["nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "0", "-1", "0.0", "1", "2", "true", '""', '"a"',
               "[]", '[1, "a"]', "[nan]", "[1e300]", '["a"]', "{}", '"../../../../etc/passwd"', '"/etc/hostname"',
               '"test.npz"', '"test.uff"', '"beam_modes.dat"', '"example"', '"npz"', '"uff"', '"csv"', '"bdf"',
               '"matrices"', '"rad/s"', '"mm"', '"velocity"', "[0, 1, 0]", "9999999999999999999999", "-0.5", "0.5",
               '"1.0.0"', "[[1, 2], [3]]", '"nonexistent.file"', "1979-05-27", '"\\u0000"']
TOML_KEYS = ["source", "path", "example", "mass", "length_unit", "frequency_unit", "quantity", "frequencies", "shapes",
             "dofs", "sensors", "geometry", "r", "gamma", "norm", "delta", "xi_0", "max_iterations", "min_progress",
             "modes", "weights", "include", "exclude", "directory", "mapping", "tolerance", "bogus", "spc_id",
             "norm_scale", "node_map", "channels", "rotations"]
_NUM = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?")
CHARS = list("0123456789.-+eEDd ,*$\t\nabcXYZ=\"'[]{}#\\") + ["nan", "inf", "-1", "    -1\n", "\x00", "\xe9", "\r\n"]


def mutate_text(text: str, rng: random.Random) -> str:
    """One to three edits: characters, lines, numeric tokens, TOML values/keys."""
    for _ in range(rng.randint(1, 3)):
        if not text:
            return text
        kind = rng.choice(["char", "char", "line", "number", "number", "toml", "toml", "truncate"])
        lines = text.splitlines(keepends=True)
        if kind == "char":
            i = rng.randrange(len(text))
            op = rng.choice(["delete", "insert", "replace"])
            ch = rng.choice(CHARS)
            text = text[:i] + ("" if op == "delete" else ch) + text[i + (0 if op == "insert" else 1):]
        elif kind == "line":
            k = rng.randrange(len(lines))
            op = rng.choice(["drop", "dup", "swap", "blank"])
            if op == "drop":
                del lines[k]
            elif op == "dup":
                lines.insert(k, lines[k])
            elif op == "swap" and len(lines) > 1:
                j = rng.randrange(len(lines))
                lines[k], lines[j] = lines[j], lines[k]
            else:
                lines[k] = "\n"
            text = "".join(lines)
        elif kind == "number":
            found = list(_NUM.finditer(text))
            if found:
                m = rng.choice(found)
                text = text[:m.start()] + rng.choice(NUMBERS) + text[m.end():]
        elif kind == "toml":
            idx = [i for i, l in enumerate(lines) if re.match(r"^\s*[\w.]+\s*=", l)]
            if idx and rng.random() < 0.7:
                k = rng.choice(idx)
                key = lines[k].split("=", 1)[0]
                lines[k] = f"{key}= {rng.choice(TOML_VALUES)}\n"
            else:
                k = rng.randrange(len(lines) + 1)
                lines.insert(k, f"{rng.choice(TOML_KEYS)} = {rng.choice(TOML_VALUES)}\n")
            text = "".join(lines)
        else:
            text = text[:rng.randrange(len(text))]
    return text


def mutate_npz(content: bytes, rng: random.Random) -> bytes:
    """Array-level edits of an npz (values, shapes, dtypes, keys) or a truncated file."""
    if rng.random() < 0.1:
        return content[:rng.randrange(len(content))]
    with np.load(io.BytesIO(content), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for _ in range(rng.randint(1, 2)):
        if not arrays:
            break
        k = rng.choice(sorted(arrays))
        a = arrays[k]
        op = rng.choice(["value", "value", "zero_d", "strings", "drop_key", "bogus_key", "transpose", "slice",
                         "scale", "empty", "int", "complex", "duplicate", "bool", "dofs"])
        if op == "value" and a.size and a.dtype.kind in "fciu":
            b = a.astype(float if a.dtype.kind != "c" else complex).copy()
            b.flat[rng.randrange(b.size)] = rng.choice([np.nan, np.inf, -np.inf, 1e300, -1e300, 1e-300, 0.0, -1.0])
            arrays[k] = b.astype(a.dtype) if a.dtype.kind in "iu" and np.all(np.isfinite(b)) else b
        elif op == "zero_d":
            arrays[k] = np.array(a.flat[0] if a.size else 0)
        elif op == "strings":
            arrays[k] = np.array([rng.choice(["a", "1", "", "nan", "1e300"]) for _ in range(max(1, a.size))]
                                 ).reshape(a.shape if a.size else (1,))
        elif op == "drop_key":
            del arrays[k]
        elif op == "bogus_key":
            arrays[rng.choice(["dofs", "weights", "extra", "sensor_rotational", "sensor_labels"])] = np.ones(3)
        elif op == "transpose":
            arrays[k] = a.T
        elif op == "slice" and a.ndim and a.shape[0] > 1:
            arrays[k] = a[:-1] if rng.random() < 0.5 else (a[:, :-1] if a.ndim > 1 and a.shape[1] > 1 else a[1:])
        elif op == "scale" and a.dtype.kind in "fc":
            arrays[k] = a * rng.choice([1e200, 1e-200, 1e160, 1e-160, -1.0, 0.0])
        elif op == "empty" and a.ndim:
            arrays[k] = a[:0]
        elif op == "int" and a.dtype.kind in "fc":
            arrays[k] = np.real(a).astype(np.int64)
        elif op == "complex" and a.dtype.kind in "fiu":
            arrays[k] = a * (1 + 1j)
        elif op == "duplicate" and a.ndim and a.shape[0] > 1:
            b = a.copy()
            b[1] = b[0]
            arrays[k] = b
        elif op == "bool":
            arrays[k] = a.astype(bool) if a.dtype.kind in "fiub" else a
        elif op == "dofs":
            arrays.pop("sensor_nodes", None)
            arrays["dofs"] = rng.choice([np.array([1, 2, 3]), np.array([0, -1]), np.array([1e9]), np.array(["a"]),
                                         np.arange(1, 24) * 2])
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def mutate_bytes(content: bytes, rng: random.Random) -> bytes:
    b = bytearray(content)
    for _ in range(rng.randint(1, 4)):
        if not b:
            break
        i = rng.randrange(len(b))
        b[i] = rng.randrange(256)
    return bytes(b)


ARGS = {"--r": ["nan", "inf", "0", "1", "-1", "1e300", "0.5", "a", "1e-300", ""],
        "--gamma": ["nan", "0", "1", "2", "0.5", "-inf"],
        "--norm-scale": ["nan", "0", "-1", "1e300", "1e-300", "inf"],
        "--delta": ["nan", "0", "2", "-1", "0.5", "inf"],
        "--xi-0": ["nan", "-1", "inf", "1e300", "0", "a"],
        "--max-iterations": ["-1", "0", "1", "a", "1e3", "99999999999999999999"],
        "--top": ["-1", "0", "a", "99999999999999"],
        "--n": ["0", "-2", "1", "a", "200", "99999999999"]}


def cli_argv(rng: random.Random, d: Path) -> list[str]:
    """A command line with hostile option values on the case's study file."""
    study = str(d / "study.toml")
    cmd = rng.choice(["evaluate", "evaluate", "modes", "sensors", "run", "example"])
    if cmd == "modes":
        argv = ["modes", rng.choice([study, "example:beam", str(d / "missing.bdf"), str(d / "test.npz")]), "--json"]
        if rng.random() < 0.8:
            argv += ["--n", rng.choice(ARGS["--n"])]
        return argv
    if cmd == "example":
        return ["example", "export", rng.choice(["beam", "beam-remark", "nope", ""]),
                rng.choice([str(d), str(d / "new"), str(d / "study.toml")])] + (["--force"] if rng.random() < 0.3 else [])
    argv = [cmd, study]
    opts = ["--r", "--gamma", "--norm-scale"] + (["--top"] if cmd != "run" else ["--delta", "--xi-0",
                                                                                  "--max-iterations"])
    for o in rng.sample(opts, rng.randint(1, 2)):
        argv += [o, rng.choice(ARGS[o])]
    if cmd == "run":
        argv += ["--quiet", "--no-figures", "--out", rng.choice([str(d / "out"), str(d / "study.toml"), str(d / "out")])]
        if "--max-iterations" not in argv:
            argv += ["--max-iterations", "1"]
    else:
        argv.append("--json")
    return argv


def cli_frf_argv(rng: random.Random, d: Path) -> list[str]:
    """A command line on the FRF example (``example:beam-frf``) with hostile option values."""
    src = "example:beam-frf"
    cmd = rng.choice(["evaluate", "evaluate", "sensors", "sensors", "modes", "run", "example"])
    if cmd == "modes":
        return ["modes", src, "--json", "--n", rng.choice(ARGS["--n"])]
    if cmd == "example":
        return ["example", "export", "beam-frf", rng.choice([str(d), str(d / "new")])]
    argv = [cmd, src]
    opts = ["--r", "--gamma", "--norm-scale"] + (["--top"] if cmd != "run" else ["--delta", "--xi-0",
                                                                                  "--max-iterations"])
    for o in rng.sample(opts, rng.randint(1, 2)):
        v = rng.choice(ARGS[o])
        if o == "--max-iterations" and v not in ("-1", "a", "1e3", "99999999999999999999"):
            v = rng.choice(["0", "1"])  # a valid count: keep the case short
        argv += [o, v]
    if cmd == "run":
        argv += ["--quiet", "--no-figures", "--out", str(d / "out")]
        if "--max-iterations" not in argv:
            argv += ["--max-iterations", "1"]
    else:
        argv.append("--json")
    return argv


# paths the system refuses or that never end (drawn by a generator of their own, so that adding them
# left every earlier case as it was)
HOSTILE_PATHS = ["p" * 300 + ".npz", "/dev/zero", "pipe", "/proc/self/mem", "/etc/passwd", "/etc", ".", "..", "/",
                 "~/recalage-nonexistent", "sub/../test.npz", "/dev/stdin", "a" * 5000]
_PATH_KEY = re.compile(r'^(\s*(?:path|geometry|frequencies|shapes|sensors|dofs|directory|k|m|a|b|dof_labels)\s*=\s*)"[^"]*"',
                       re.M)


# an output folder must never be a real folder outside the case's (the campaign would write into it)
HOSTILE_OUT = ["p" * 300, "a" * 5000, "/dev/zero", "pipe", "/proc/self/mem", "/etc/passwd", "/dev/stdin", "test.npz"]


def hostile_path(rng: random.Random, d: Path, out: bool = False) -> str:
    p = rng.choice(HOSTILE_OUT if out else HOSTILE_PATHS)
    if p == "pipe" and not (d / "pipe").exists() and hasattr(os, "mkfifo"):
        os.mkfifo(d / "pipe")
    return p


def mutate_paths(family: str, seed: int, d: Path, argv: list[str] | None) -> list[str] | None:
    """In 8 % of the study and CLI cases, one path (a study key or --out / the study argument) made hostile."""
    rng = random.Random(f"{family}:{seed}:paths")
    if rng.random() >= 0.08:
        return argv
    if family.startswith("study") and (d / "study.toml").is_file():
        text = (d / "study.toml").read_text(encoding="latin-1")
        found = list(_PATH_KEY.finditer(text))
        if found:
            m = rng.choice(found)
            text = text[:m.start()] + f'{m.group(1)}"{hostile_path(rng, d)}"' + text[m.end():]
            (d / "study.toml").write_text(text, encoding="latin-1")
    elif argv and family.startswith("cli"):
        argv = list(argv)
        spots = ([3] if argv[0] == "example" else
                 [i + 1 for i, a in enumerate(argv[:-1]) if a == "--out"] + [1])
        i = rng.choice(spots)
        if i < len(argv):
            h = hostile_path(rng, d, out=argv[i - 1] == "--out" or argv[0] in ("example", "run", "demo"))
            argv[i] = h if h.startswith(("/", "~")) else str(d / h)  # relative to the case's folder
    return argv


def make_case(family: str, seed: int, d: Path, sets: dict) -> tuple[str, list[str] | None]:
    """Write the mutated case into ``d``; returns (mutated file, argv or None for the API)."""
    target, argv = _make_case(family, seed, d, sets)
    return target, mutate_paths(family, seed, d, argv)


def _make_case(family: str, seed: int, d: Path, sets: dict) -> tuple[str, list[str] | None]:
    rng = random.Random(f"{family}:{seed}")
    files = sets[family]
    for name, content in files.items():
        (d / name).write_bytes(content)
    if family == "cli":
        return "argv", cli_argv(rng, d)
    if family == "cli-frf":
        return "argv", cli_frf_argv(rng, d)
    target = rng.choice(sorted(files)) if family.startswith("study") and rng.random() < 0.5 else entry(family)
    if family == "bdf" and rng.random() < 0.5:
        target = "cbar_cbeam.blk"
    content = files[target]
    if target.endswith(".npz"):
        new = mutate_npz(content, rng)
    elif rng.random() < 0.05:
        new = mutate_bytes(content, rng)
    else:
        new = mutate_text(content.decode("latin-1"), rng).encode("latin-1", errors="replace")
    (d / target).write_bytes(new)
    use_cli = rng.random() < 0.4
    if not use_cli:
        return target, None
    if family.startswith("study"):
        cmd = rng.choice(["evaluate"] * 13 + ["sensors"] * 6 + ["run"])
        if cmd == "run":
            return target, ["run", str(d / "study.toml"), "--quiet", "--no-figures", "--max-iterations", "1",
                            "--out", str(d / "out")]
        return target, [cmd, str(d / "study.toml"), "--json"]
    if family == "bdf":
        return target, ["modes", str(d / "beam_modes.dat"), "--json", "--n", "3"]
    return target, None


# --------------------------------------------------------------------------- classification
_KEYS = re.compile(r"'[^']+'|\"[^\"]+\"|--[a-z][\w-]*|\b[a-z_]+\.[a-z_]+\b|\b[a-z]+_[a-z_]+\b|\bline \d+|\bdataset\b"
                   r"|\b(?:frequencies|shapes|sensors|dofs|path|source|model|test|settings|mass|modes|weights|"
                   r"delta|gamma|norm|channel|node|card|GRID|MAT1|PBAR|PBEAM|CBAR|CBEAM|SPC1?|INCLUDE)\b")


def names_item(msg: str, files) -> bool:
    """Whether an error message names a file (its name) or a key/option/line."""
    if re.match(r"^(?:recalage \w+: error: )?/[^:]*: ", msg):  # an absolute path the case named (/etc/passwd: ...)
        return True
    return any(Path(f).name in msg for f in files) or bool(_KEYS.search(msg))


def non_finite(obj, depth=0) -> str | None:
    """Path of the first NaN/infinity in a result (dataclasses, arrays, containers), or None."""
    if depth > 6:
        return None
    if isinstance(obj, (float, complex, np.floating, np.complexfloating)):
        return None if np.isfinite(obj) else "value"
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fc" and not np.all(np.isfinite(obj)):
            return "array"
        if obj.dtype == object:
            for v in obj.flat:
                if non_finite(v, depth + 1):
                    return "array"
        return None
    if is_dataclass(obj) and not isinstance(obj, type):
        for f in fields(obj):
            r = non_finite(getattr(obj, f.name), depth + 1)
            if r:
                return f"{f.name}.{r}" if r not in ("value", "array") else f.name
        return None
    if isinstance(obj, dict):
        for k, v in obj.items():
            r = non_finite(v, depth + 1)
            if r:
                return f"{k}" if r in ("value", "array") else f"{k}.{r}"
        return None
    if isinstance(obj, (list, tuple)):
        for v in obj:
            r = non_finite(v, depth + 1)
            if r:
                return r
    return None


def strict_json(text: str) -> object:
    """Parse JSON refusing NaN/Infinity tokens."""
    def bad(tok):
        raise ValueError(f"non-finite JSON token {tok}")

    return json.loads(text, parse_constant=bad)


@dataclass
class Outcome:
    kind: str
    detail: str = ""


def _api(family: str, d: Path, target: str) -> Outcome:
    from recalage.errors import RecalageError

    files = [str(p) for p in d.iterdir()]
    try:
        if family.startswith("study"):
            from recalage.cre.problem import CREProblem
            from recalage.study import load_study

            st = load_study(d / "study.toml")
            bad = non_finite(st.data) or non_finite(st.model.values)
            if bad:
                return Outcome("non-finite success", f"load_study: {bad}")
            res = CREProblem(st.model, st.data, st.cre).evaluate(element_maps=False)
            try:
                json.dumps(res.to_dict(), allow_nan=False)
            except ValueError:
                return Outcome("non-finite success", f"evaluate: xi_T = {res.xi_T}")
            return Outcome("ok")
        if family == "bdf":
            from recalage.io.bdf import read_bdf

            r = read_bdf(d / "beam_modes.dat")
            K, M = r.model.stiffness(), r.model.mass()
            if not (np.all(np.isfinite(K.data)) and np.all(np.isfinite(M.data))):
                return Outcome("non-finite success", "read_bdf: K or M")
            return Outcome("ok")
        from recalage.io.uff import read_uff

        content = read_uff(d / "test.uff")
        bad = non_finite(content)
        if bad:
            return Outcome("non-finite success", f"read_uff: {bad}")
        if family.startswith("frf"):
            from recalage.cre.forced import ForcedCREProblem
            from recalage.io.uff_frf import frf_data_from_uff

            model = frf_example().model
            fd = frf_data_from_uff(content, model)
            bad = non_finite(fd)
            if bad:
                return Outcome("non-finite success", f"frf_data_from_uff: {bad}")
            res = ForcedCREProblem(model, fd).evaluate(element_maps=False)
            try:
                json.dumps(res.to_dict(), allow_nan=False)
            except ValueError:
                return Outcome("non-finite success", f"forced evaluate: xi_T = {res.xi_T}")
        return Outcome("ok")
    except RecalageError as exc:
        msg = str(exc)
        if "\n" in msg.strip() or not names_item(msg, files):
            return Outcome("unclear error", msg[:1000])
        return Outcome("clean error", msg[:1000])
    except RecursionError:
        return Outcome("traceback", "RecursionError")
    except Exception as exc:  # noqa: BLE001 - classified
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        return Outcome("traceback", f"{type(exc).__name__}: {str(exc)[:120]} at {Path(tb.filename).name}:{tb.lineno}")


def _cli(argv: list[str], d: Path) -> Outcome:
    from recalage.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    files = [str(p) for p in d.iterdir()] + argv
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    except SystemExit as exc:  # argparse: usage and one error line, exit 2
        code = exc.code if isinstance(exc.code, int) else 1
        if code == 2:
            return Outcome("clean error", err.getvalue().strip().splitlines()[-1][:1000] if err.getvalue() else "")
        return Outcome("traceback", f"SystemExit({exc.code})")
    except Exception as exc:  # noqa: BLE001 - escaped main(): a traceback for the user
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        return Outcome("traceback", f"{type(exc).__name__}: {str(exc)[:120]} at {Path(tb.filename).name}:{tb.lineno}")
    finally:
        import logging

        for h in list(logging.getLogger().handlers):  # main() configures logging on our redirected stderr
            logging.getLogger().removeHandler(h)
    lines = [l for l in err.getvalue().splitlines() if l.strip() and not re.match(r"^(WARNING|INFO|DEBUG) ", l)]
    if code == 0:
        text = out.getvalue()
        if "--json" in argv:
            try:
                obj = strict_json(text.strip().splitlines()[-1] if text.strip() else "")
            except ValueError as exc:
                return Outcome("non-finite success" if "non-finite" in str(exc) else "traceback",
                               f"stdout: {str(exc)[:100]}")
            bad = non_finite(obj)
            if bad:
                return Outcome("non-finite success", f"stdout: {bad}")
        elif "run" == argv[0]:
            try:
                out = Path(argv[argv.index("--out") + 1]) if "--out" in argv[:-1] else d / "out"
                bad = non_finite(strict_json((out / "result.json").read_text()))
            except (OSError, ValueError) as exc:
                return Outcome("non-finite success" if "non-finite" in str(exc) else "traceback",
                               f"result.json: {str(exc)[:100]}")
            if bad:
                return Outcome("non-finite success", f"result.json: {bad}")
        return Outcome("ok")
    if code == 2:  # one error line (progress lines and warnings may come before it), no traceback
        errs = [l for l in lines if ": error: " in l]
        if len(errs) != 1 or any(l.startswith("Traceback") for l in lines) or not names_item(errs[0], files):
            return Outcome("unclear error", " | ".join(lines)[:1000])
        return Outcome("clean error", errs[0][:1000])
    return Outcome("traceback", f"exit {code}: {' | '.join(lines)[-200:]}")


def run_case(family: str, seed: int, sets: dict, root: Path) -> Outcome:
    """Build, run and classify one case (in the calling process)."""
    d = Path(tempfile.mkdtemp(prefix=f"{family}-{seed}-", dir=root))
    try:
        target, argv = make_case(family, seed, d, sets)
        return _cli(argv, d) if argv is not None else _api(family, d, target)
    finally:
        shutil.rmtree(d, ignore_errors=True)


def families(sets: dict) -> list[str]:
    """Every family, the study and CLI ones weighted up."""
    fam = sorted(sets)
    return fam + [f for f in fam if f.startswith("study")] + [f for f in fam if f.startswith("cli")]


# --------------------------------------------------------------------------- worker processes
def _worker(conn, sets, root):
    os.environ.setdefault("MPLBACKEND", "Agg")
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        while True:
            job = conn.recv()
            if job is None:
                return
            fam, seed = job
            try:
                o = run_case(fam, seed, sets, root)
            except BaseException as exc:  # noqa: BLE001
                o = Outcome("traceback", f"harness: {type(exc).__name__}: {exc}")
            conn.send((o.kind, o.detail))


class Worker:
    def __init__(self, ctx, sets, root):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, sets, root), daemon=True)
        self.proc.start()
        self.job = None
        self.t0 = 0.0

    def submit(self, job):
        self.job, self.t0 = job, time.monotonic()
        self.conn.send(job)

    def kill(self):
        self.proc.kill()  # only the worker this campaign started
        self.proc.join(5)


def job_list(n: int, seed0: int, fam: list[str]) -> list[tuple[str, int]]:
    """The campaign's cases ``(family, seed)``, in order: a shard is a slice of this list."""
    return [(fam[i % len(fam)], seed0 + i) for i in range(n)]


def campaign(n: int, workers: int, timeout: float, seed0: int, progress=None, first: int = 0,
             count: int | None = None, save=None, resume: dict | None = None, budget: float | None = None) -> dict:
    """Run cases ``first .. first + count`` (default: all ``n``) of the ``n``-case job list in ``workers``
    processes; returns ``{"counts", "examples", "by_family", "seconds", "cases", "done"}``.

    ``save(result)`` is called every 100 cases with the result so far (``done``: the seeds run);
    ``resume``: such a partial result, whose cases are not run again (a shard killed half-way);
    ``budget`` [s]: no case starts after it (the cases running finish; the rest for a resume)."""
    root = Path(tempfile.mkdtemp(prefix="recalage-fuzz-"))
    sets = build_fixtures(root / "fixtures")
    fam = families(sets)
    jobs = job_list(n, seed0, fam)[first:None if count is None else first + count]
    shard = [jobs[0][1], jobs[-1][1]] if jobs else []
    counts = dict.fromkeys(OUTCOMES, 0)
    by_family: dict = {}
    examples: dict = {k: [] for k in OUTCOMES if k != "ok"}
    seeds: list[int] = []
    long_msgs: list = []  # clean errors over 200 characters once the paths are taken out
    seconds0 = 0.0
    if resume:
        counts.update(resume["counts"])
        by_family = {f: dict(c) for f, c in resume["by_family"].items()}
        examples = {k: [tuple(e) for e in v] for k, v in resume["examples"].items()}
        seeds = list(resume["done"])
        long_msgs = [tuple(e) for e in resume.get("long_messages", [])]
        seconds0 = resume["seconds"]
        ran = set(seeds)
        jobs = [j for j in jobs if j[1] not in ran]
    n = len(jobs)

    def snapshot():
        return {"counts": counts, "examples": examples, "by_family": by_family,
                "seconds": seconds0 + time.monotonic() - t0, "cases": shard, "done": seeds,
                "long_messages": long_msgs}
    ctx = mp.get_context("fork")
    pool = [Worker(ctx, sets, root) for _ in range(workers)]
    t0 = time.monotonic()
    done = 0
    queue = list(reversed(jobs))

    def record(job, kind, detail):
        nonlocal done
        counts[kind] += 1
        by_family.setdefault(job[0], dict.fromkeys(OUTCOMES, 0))[kind] += 1
        if kind in examples and (len(examples[kind]) < 12 or kind in FAILURES):  # every failure kept
            examples[kind].append((f"{job[0]}:{job[1]}", detail))
        done += 1
        seeds.append(job[1])
        if kind == "clean error" and message_length(detail) > 200:
            long_msgs.append((f"{job[0]}:{job[1]}", detail))
        if save and done % 100 == 0:
            save(snapshot())
        if progress and done % 500 == 0:
            progress(f"{done}/{n} cases, {time.monotonic() - t0:.0f} s: "
                     + ", ".join(f"{k} {v}" for k, v in counts.items() if v))

    try:
        while queue or any(w.job for w in pool):
            for i, w in enumerate(pool):
                if w.job is None and queue:
                    if budget is not None and time.monotonic() - t0 > budget:
                        queue.clear()  # out of time: the rest is for --resume
                        continue
                    w.submit(queue.pop())
                elif w.job is not None:
                    if w.conn.poll(0.01):
                        try:
                            kind, detail = w.conn.recv()
                        except EOFError:  # the worker died (e.g. a segfault): a crash counts as a traceback
                            kind, detail = "traceback", f"worker died (exit {w.proc.exitcode})"
                            w.kill()
                            pool[i] = Worker(ctx, sets, root)
                        record(w.job, kind, detail)
                        w.job = None
                    elif not w.proc.is_alive():
                        record(w.job, "traceback", f"worker died (exit {w.proc.exitcode})")
                        pool[i] = Worker(ctx, sets, root)
                    elif time.monotonic() - w.t0 > timeout * (3 if w.job[0] == "cli-frf" else 1):
                        # a run on the FRF example takes 20-60 s on two loaded cores: three times the limit
                        record(w.job, "hang", f"over {timeout:g} s")
                        w.kill()
                        pool[i] = Worker(ctx, sets, root)
    finally:
        for w in pool:
            with contextlib.suppress(Exception):
                w.conn.send(None)
            w.proc.join(2)
            if w.proc.is_alive():
                w.kill()
        shutil.rmtree(root, ignore_errors=True)
    return snapshot()


def message_length(msg: str) -> int:
    """Length of an error line without its absolute paths (a case folder's name is not the message's fault)."""
    return len(re.sub(r"/[^\s,:]*", "", msg))


def merge(results: list[dict]) -> dict:
    """One result from the shards' results (``--json`` files of ``--first/--count`` runs)."""
    out = {"counts": dict.fromkeys(OUTCOMES, 0), "examples": {k: [] for k in OUTCOMES if k != "ok"},
           "by_family": {}, "seconds": 0.0, "cases": []}
    for r in results:
        for k, v in r["counts"].items():
            out["counts"][k] += v
        for f, cc in r["by_family"].items():
            dst = out["by_family"].setdefault(f, dict.fromkeys(OUTCOMES, 0))
            for k, v in cc.items():
                dst[k] += v
        for k, ex in r["examples"].items():
            out["examples"][k] += [tuple(e) for e in ex][: None if k in FAILURES else 12 - len(out["examples"][k])]
        out["seconds"] += r["seconds"]
        out.setdefault("long_messages", []).extend(tuple(e) for e in r.get("long_messages", []))
        out["cases"].append(r.get("cases", []))
    return out


def table(result: dict) -> str:
    c = result["counts"]
    n = sum(c.values())
    lines = [f"{n} mutated inputs in {result['seconds']:.0f} s", "", "| outcome | cases | share |", "|---|---:|---:|"]
    lines += [f"| {k} | {v} | {100 * v / max(n, 1):.1f} % |" for k, v in c.items()]
    lines += ["", "| family | " + " | ".join(OUTCOMES) + " |", "|---|" + "---:|" * len(OUTCOMES)]
    for f, cc in sorted(result["by_family"].items()):
        lines.append(f"| {f} | " + " | ".join(str(cc[k]) for k in OUTCOMES) + " |")
    if "long_messages" in result:
        lm = result["long_messages"]
        lines += ["", f"clean errors over 200 characters (paths left out): {len(lm)}"]
        lines += [f"  {case}: {detail[:160]}..." for case, detail in lm[:8]]
    for k, ex in result["examples"].items():
        if ex:
            lines += ["", f"examples of '{k}' (replay: --replay FAMILY:SEED):"]
            lines += [f"  {case}: {detail}" for case, detail in ex[:8]]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=10000, help="number of mutated inputs (default 10,000)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=30.0, help="per-case timeout [s] (a hang)")
    ap.add_argument("--seed", type=int, default=0, help="first seed")
    ap.add_argument("--replay", help="FAMILY:SEED: run one case here and print its outcome and traceback")
    ap.add_argument("--json", help="also write the counts and examples to this file")
    ap.add_argument("--first", type=int, default=0,
                    help="run only cases FIRST.. of the --n-case job list (a shard; same cases as the whole run)")
    ap.add_argument("--count", type=int, help="with --first: number of cases of the shard")
    ap.add_argument("--merge", nargs="+", metavar="JSON", help="print the table of shards' --json files, run nothing")
    ap.add_argument("--budget", type=float, help="seconds after which no case starts (then --resume the rest)")
    ap.add_argument("--resume", action="store_true",
                    help="with --json: the file holds a partial result (saved every 100 cases): run the rest")
    a = ap.parse_args(argv)
    if a.merge:
        print(table(merge([json.loads(Path(f).read_text()) for f in a.merge])))
        return 0
    if a.replay:
        fam, seed = a.replay.rsplit(":", 1)
        root = Path(tempfile.mkdtemp(prefix="recalage-fuzz-"))
        sets = build_fixtures(root / "fixtures")
        d = root / "case"
        d.mkdir()
        target, args = make_case(fam, int(seed), d, sets)
        print(f"case {a.replay}: mutated {target}; {'argv ' + ' '.join(args) if args else 'API'}; files in {d}")
        o = _cli(args, d) if args is not None else _api(fam, d, target)
        print(f"{o.kind}: {o.detail}")
        return 0
    def save(res):  # atomically: a shard killed while saving keeps its previous snapshot
        tmp = Path(a.json + ".tmp")
        tmp.write_text(json.dumps(res, indent=1))
        os.replace(tmp, a.json)

    resume = json.loads(Path(a.json).read_text()) if a.resume and a.json and Path(a.json).exists() else None
    res = campaign(a.n, a.workers, a.timeout, a.seed, progress=lambda m: print(m, file=sys.stderr, flush=True),
                   first=a.first, count=a.count, save=save if a.json else None, resume=resume, budget=a.budget)
    if a.json:
        save(res)
    print(table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
