"""Hands-on walk of issue 11's items (hostile and malformed input) through the command line of a checkout.

Usage: ``CLONE/.venv/bin/python studies/walk_issue11.py CLONE SCRATCH_DIR [ITEMS]`` (ITEMS: e.g.
``1,3,4``; default all ten). Each check prints ``[OK]`` or ``[FAIL]``, the item, what was tried and
the error line (or the outcome) it gave: code-block directives in a deck and its INCLUDE (no file
written), non-finite inputs and results, truncated/corrupted UFF, the eight former tracebacks, keys
that do not apply, sensors on constrained or missing DOFs, a fault in an INCLUDEd file, output
folders (no stale temporaries, umask, export refuses to overwrite), /etc/passwd as INCLUDE (not
echoed), and a run killed with a checkpoint there then ``--resume`` (same result). About 90 s.
"""
import json, os, re, shutil, signal, subprocess, sys, time
from pathlib import Path
import numpy as np

CLONE = Path(sys.argv[1]); W = Path(sys.argv[2]); W.mkdir(parents=True, exist_ok=True)
ITEMS = {int(x) for x in sys.argv[3].split(',')} if len(sys.argv) > 3 else set(range(1, 11))
RC = str(CLONE / ".venv/bin/recalage")
def run(*args, cwd=W, timeout=300):
    p = subprocess.run([RC, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=timeout)
    err = [l for l in p.stderr.splitlines() if "error" in l.lower() or "Traceback" in l]
    return p.returncode, p.stdout, p.stderr, (err[-1] if err else "")
FAILS = []


def show(item, what, ok, detail=""):
    if not ok:
        FAILS.append((item, what))
    print(f"[{'OK' if ok else 'FAIL'}] item {item}: {what}" + (f" -- {detail[:230]}" if detail else ""), flush=True)

# fixtures
ex = W / "beam"; shutil.rmtree(ex, ignore_errors=True)
run("example", "export", "beam", ex)
deckdir = W / "deck"; shutil.rmtree(deckdir, ignore_errors=True)
shutil.copytree(CLONE / "tests/data/nastran/beam_modes", deckdir)
def study_copy(name):
    d = W / name; shutil.rmtree(d, ignore_errors=True); shutil.copytree(ex, d); return d

def npz_edit(d, **kw):
    zz = dict(np.load(d / "test.npz")); zz.update(kw); np.savez(d / "test.npz", **zz)
z = dict(np.load(ex / "test.npz"))
u = (ex / "test.uff").read_text().splitlines(keepends=True)
def uff_case(name, lines):
    s = study_copy(name); t = (s / "study.toml").read_text()
    t = re.sub(r'source = "npz".*\n', 'source = "uff"\n', t, count=1).replace('path = "test.npz"', 'path = "test.uff"')
    (s / "study.toml").write_text(t); (s / "test.uff").write_text("".join(lines)); return run("evaluate", s / "study.toml", "--json")

# 1. code execution from a deck
if 1 in ITEMS:
    marker = W / "PWNED"; marker.unlink(missing_ok=True)
    main = (deckdir / "beam_modes.dat").read_text()
    hostile = f"$ pyNastran: code-block=open({str(marker)!r}, 'w').write('x')\n$ pyNastran: version=msc\n" + main
    (deckdir / "hostile.dat").write_text(hostile)
    inc = (deckdir / "cbar_cbeam.blk").read_text()
    (deckdir / "hostile.blk").write_text(f"$ pyNastran: code-block=open({str(marker)!r}, 'w').write('y')\n" + inc)
    (deckdir / "hostile_inc.dat").write_text(main.replace("cbar_cbeam.blk", "hostile.blk"))
    for f in ("hostile.dat", "hostile_inc.dat"):
        rc, out, err, last = run("modes", deckdir / f, "--json", "--n", "3")
        show(1, f"recalage modes {f} (code-block directive{' in the INCLUDE' if 'inc' in f else ''})", rc == 0 and not marker.exists(),
             f"exit {rc}, marker file exists: {marker.exists()}")
    s = study_copy("s1"); shutil.copy(deckdir / "hostile.dat", s); shutil.copy(deckdir / "cbar_cbeam.blk", s)
    t = (s / "study.toml").read_text()
    t = re.sub(r'\[model\][^\[]*', '[model]\nsource = "bdf"\npath = "hostile.dat"\n\n', t, count=1)
    (s / "study.toml").write_text(t)
    rc, out, err, last = run("evaluate", s / "study.toml", "--json")
    show(1, "study with source = bdf on the hostile deck", not marker.exists(), f"exit {rc}: {last}")

# 2. NaN results with exit 0
if 2 in ITEMS:
    import numpy as np
    def npz_edit(d, **kw):
        z = dict(np.load(d / "test.npz")); z.update(kw); np.savez(d / "test.npz", **z)
    s = study_copy("s2a"); z = dict(np.load(s / "test.npz")); sh = z["shapes"].copy(); sh[3, 1] = 1e300; npz_edit(s, shapes=sh)
    rc, out, err, last = run("evaluate", s / "study.toml", "--json")
    ok = rc == 2 or (rc == 0 and "NaN" not in out and "Infinity" not in out)
    show(2, "one shape value 1e300", ok, f"exit {rc}: {last or out.strip().splitlines()[-1][:120]}")
    for scale in (1e160, 1e-160, 1e200):
        s = study_copy("s2b"); npz_edit(s, shapes=z["shapes"] * scale)
        rc, out, err, last = run("evaluate", s / "study.toml", "--json")
        xi = json.loads(out.strip().splitlines()[-1])["xi_T"] if rc == 0 else None
        show(2, f"shapes scaled by {scale:g}", rc == 2 or (rc == 0 and np.isfinite(xi)), f"exit {rc}, xi_T {xi}")
    rc0, out0, _, _ = run("evaluate", ex / "study.toml", "--json"); xi0 = json.loads(out0.strip().splitlines()[-1])["xi_T"]
    s = study_copy("s2c"); npz_edit(s, shapes=z["shapes"] * 1e160)
    rc, out, _, _ = run("evaluate", s / "study.toml", "--json")
    show(2, "xi_T independent of the shapes' scale (1e160 vs 1)", rc == 0 and abs(json.loads(out.strip().splitlines()[-1])["xi_T"] - xi0) <= 1e-9 * abs(xi0), f"{xi0}")
    s = study_copy("s2d"); t = (s / "study.toml").read_text()
    t = re.sub(r"(?m)^r = .*$", "r = 1e-300", t) if re.search(r"(?m)^r = ", t) else t.replace("[settings]", "[settings]\nr = 1e-300", 1)
    (s / "study.toml").write_text(t)
    rc, out, err, last = run("evaluate", s / "study.toml", "--json"); show(2, "r = 1e-300", rc == 2, f"exit {rc}: {last}")
    s = study_copy("s2f"); (s / "study.toml").write_text((s / "study.toml").read_text() + '\n[[parameters]]\nname = "E_7"\nvalue = 0.0\nlower = 0.0\n')
    rc, out, err, last = run("evaluate", s / "study.toml", "--json"); show(2, "a property value of 0 (xi_T 100 %)", rc == 2 and "E_7" in last, last)
    rc, out, err, last = run("run", ex / "study.toml", "--xi-0", "nan", "--out", W / "o2", "--quiet", "--no-figures")
    show(2, "--xi-0 nan", rc == 2, f"exit {rc}: {last}")
    s = study_copy("s2e"); t = (s / "study.toml").read_text()
    rc, out, err, last = run("run", ex / "study.toml", "--out", W / "o2b", "--quiet", "--no-figures", "--max-iterations", "1")
    txt = (W / "o2b/result.json").read_text() if (W / "o2b/result.json").exists() else ""
    try:
        json.loads(txt, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c))); strict = True
    except Exception: strict = False
    show(2, "run writes strict JSON (no NaN tokens)", rc == 0 and strict, f"exit {rc}")

# 3. UFF
if 3 in ITEMS:
    u = (ex / "test.uff").read_text().splitlines(keepends=True)
    def uff_case(name, lines):
        s = study_copy(name); t = (s / "study.toml").read_text()
        t = re.sub(r'source = "npz".*\n', 'source = "uff"\n', t, count=1).replace('path = "test.npz"', 'path = "test.uff"')
        (s / "study.toml").write_text(t); (s / "test.uff").write_text("".join(lines)); return run("evaluate", s / "study.toml", "--json")
    rc, out, err, last = uff_case("s3ok", u); show(3, "the exported UFF study evaluates", rc == 0, f"exit {rc}: {last}")
    rc, out, err, last = uff_case("s3a", u[:-5]); show(3, "truncated last dataset 55", rc == 2 and "test.uff" in last and "dataset" in last, last)
    idx = [i for i, l in enumerate(u) if l.strip() == "-1"]
    bad = list(u); bad[idx[-2]] = "   -X\n"; rc, out, err, last = uff_case("s3b", bad)
    show(3, "corrupted -1 delimiter", rc == 2 and "test.uff" in last, last)
    m55 = [i for i, l in enumerate(u) if l.startswith("    55")]
    fl = m55[1] + 9  # record 8 of the second mode: its frequency
    bad = list(u); bad[fl] = bad[fl].replace(bad[fl].split()[0], "1.0.0", 1); rc, out, err, last = uff_case("s3c", bad)
    show(3, "frequency field '1.0.0'", rc == 2 and "1.0.0" in last and "line" in last, last)
    bad = list(u); del bad[m55[1] + 12:m55[1] + 14]  # node 8 (its two lines) out of mode 2 only
    rc, out, err, last = uff_case("s3d", bad)
    show(3, "a node absent from one mode (not read as 0)", rc == 2 and "8" in last, last)

# 4. tracebacks -> clean errors
if 4 in ITEMS:
    s = study_copy("s4a"); npz_edit(s, sensor_nodes=np.array(5)); rc, out, err, last = run("evaluate", s / "study.toml", "--json")
    show(4, "npz sensor_nodes 0-d", rc == 2 and "sensor_nodes" in last and "test.npz" in last, last)
    s = study_copy("s4b"); npz_edit(s, shapes=np.array(1.0)); rc, out, err, last = run("evaluate", s / "study.toml", "--json")
    show(4, "npz shapes 0-d", rc == 2 and "shapes" in last, last)
    s = study_copy("s4c"); zz = dict(np.load(s / "test.npz")); [zz.pop(k) for k in list(zz) if k.startswith("sensor")]
    zz["dofs"] = np.array(["a", "b"]); np.savez(s / "test.npz", **zz); rc, out, err, last = run("evaluate", s / "study.toml", "--json")
    show(4, "npz dofs of strings", rc == 2 and "dofs" in last, last)
    s = study_copy("s4d"); f = z["frequencies_hz"].copy(); f[0] = 1e300; npz_edit(s, frequencies_hz=f)
    rc, out, err, last = run("evaluate", s / "study.toml", "--json"); show(4, "frequency 1e300", rc == 2, last)
    for n in ("0", "-2"):
        rc, out, err, last = run("modes", "example:beam", "--n", n); show(4, f"modes --n {n}", rc == 2 and "--n" in last, last)
    (W / "afile").write_text("x")
    t0 = time.time(); rc, out, err, last = run("run", ex / "study.toml", "--out", W / "afile", "--quiet", "--no-figures")
    show(4, "run --out EXISTING_FILE refused before computing", rc == 2 and time.time() - t0 < 15, f"{time.time() - t0:.1f} s: {last}")

# 5. keys that do not apply
if 5 in ITEMS:
    s = study_copy("s5a"); t = (s / "study.toml").read_text()
    (s / "study.toml").write_text(t.replace("[model]", '[model]\npath = "my_model.bdf"', 1)); rc, out, err, last = run("evaluate", s / "study.toml")
    show(5, "[model] source=example + path", rc == 2 and "path" in last, last)
    (s / "study.toml").write_text(t.replace("[test]", '[test]\nfrequencies = [nan]', 1)); rc, out, err, last = run("evaluate", s / "study.toml")
    show(5, "test.frequencies = [nan] under an npz source", rc == 2, last)
    rc, out, err, last = uff_case("s5c", u)
    s = W / "s5c"; (s / "study.toml").write_text((s / "study.toml").read_text().replace('source = "uff"', 'source = "uff"\nfrequency_unit = "rad/s"', 1))
    rc, out, err, last = run("evaluate", s / "study.toml"); show(5, "frequency_unit = rad/s with a UFF test", rc == 2 and "frequency_unit" in last, last)

# 6. sensor on a constrained DOF
if 6 in ITEMS:
    s = study_copy("s6"); zz = dict(np.load(s / "test.npz")); nodes = zz["sensor_nodes"].copy(); nodes[0] = 0; npz_edit(s, sensor_nodes=nodes)
    rc, out, err, last = run("evaluate", s / "study.toml"); show(6, "sensor on the clamped node", rc == 2 and "constrained" in last, last)
    nodes[0] = 99999; npz_edit(s, sensor_nodes=nodes); rc, out, err, last = run("evaluate", s / "study.toml")
    show(6, "sensor on a node the model lacks", rc == 2 and "99999" in last, last)

# 7. messages: BDF fault inside an INCLUDE names the included file and line
if 7 in ITEMS:
    d7 = W / "deck7"; shutil.rmtree(d7, ignore_errors=True); shutil.copytree(deckdir, d7)
    b = (d7 / "cbar_cbeam.blk").read_text().replace("CBAR           3       1       3       4", "CBAR           3       1       3    XXXX", 1)
    (d7 / "cbar_cbeam.blk").write_text(b); rc, out, err, last = run("modes", d7 / "beam_modes.dat")
    show(7, "fault in an INCLUDEd file", rc == 2 and "cbar_cbeam.blk, line" in last and len(last) < 300, last)

# 8. outputs
if 8 in ITEMS:
    rc, out, err, last = run("example", "export", "beam", ex); show(8, "example export over an existing study refused without --force", rc == 2 and "--force" in last, last)
    o = W / "o8"; shutil.rmtree(o, ignore_errors=True)
    rc, *_ = run("run", ex / "study.toml", "--out", o, "--quiet", "--max-iterations", "1")
    (o / ".sensors.png.recalage-1a2b3c4d.png").write_text("junk")
    rc, *_ = run("run", ex / "study.toml", "--out", o, "--quiet", "--max-iterations", "1")
    modes_ = {p.name: oct(p.stat().st_mode & 0o777) for p in o.iterdir() if p.is_file()}
    show(8, "stale hidden temp removed; files follow the umask (022 -> 0644)", not (o / ".sensors.png.recalage-1a2b3c4d.png").exists()
         and all(m == "0o644" for m in modes_.values()), str(sorted(set(modes_.values()))) + " " + str(sorted(modes_)[:6]))

# 9. paths: a system file as INCLUDE is not echoed
if 9 in ITEMS:
    d9 = W / "deck9"; shutil.rmtree(d9, ignore_errors=True); shutil.copytree(deckdir, d9)
    (d9 / "beam_modes.dat").write_text((d9 / "beam_modes.dat").read_text().replace("INCLUDE 'cbar_cbeam.blk'", "INCLUDE '/etc/passwd'"))
    rc, out, err, last = run("modes", d9 / "beam_modes.dat")
    show(9, "INCLUDE /etc/passwd: no line of it echoed", rc == 2 and "root:x" not in err and "daemon" not in err and len(last) < 300, last)

# 10. resume after a kill between iterations
if 10 in ITEMS:
    o = W / "o10"; shutil.rmtree(o, ignore_errors=True)
    ref = W / "o10ref"; shutil.rmtree(ref, ignore_errors=True)
    run("run", ex / "study.toml", "--out", ref, "--quiet", "--no-figures")
    p = subprocess.Popen([RC, "run", str(ex / "study.toml"), "--out", str(o), "--quiet", "--no-figures"], cwd=W)
    t0 = time.time(); seen = []
    while time.time() - t0 < 300 and p.poll() is None:
        seen = [x for x in o.glob("**/checkpoint.npz")]
        if seen:
            break
        time.sleep(0.05)
    killed_mid_run = p.poll() is None and bool(seen)
    p.send_signal(signal.SIGKILL); p.wait()
    rc, out, err, last = run("run", ex / "study.toml", "--out", o, "--quiet", "--no-figures", "--resume")
    a = json.loads((o / "result.json").read_text()); b2 = json.loads((ref / "result.json").read_text())
    fa, fb = a.get("final", a).get("parameters", {}), b2.get("final", b2).get("parameters", {})
    show(10, "killed run --resume gives the uninterrupted result", rc == 0 and json.dumps(fa, sort_keys=True) == json.dumps(fb, sort_keys=True),
         f"exit {rc}; killed while running with a checkpoint there: {killed_mid_run} ({seen[:1]})")

print(f"{len(FAILS)} check(s) failed" if FAILS else "every check passed")
sys.exit(1 if FAILS else 0)
