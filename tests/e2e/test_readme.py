"""Every command and every Python block of README.md runs as written.

The commands of the ``sh`` block after "## Command line" are taken from the README itself (so the
README cannot list a command or an example that does not exist): placeholders are replaced by real
files (``deck.bdf`` -> a Nastran deck of tests/data, ``study.toml`` -> the exported beam study,
``DIR`` -> a temporary directory) and optional ``[...]`` arguments are left out. The Python blocks
run one after the other in one namespace, as a reader would paste them. ``make demo`` and
``make test`` (the set-up block) are the beam demo and this suite: not run from here.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from recalage.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()
DECK = ROOT / "tests" / "data" / "nastran" / "beam_modes" / "beam_modes.dat"
#: commands and Python blocks that run for minutes (28,000 DOF) or near one (demo beam-frf, 46 s here,
#: in the slow tier like tests/e2e/test_beam_frf_demo.py): the slow tier
SLOW = ("demo sylda", "demo beam-frf", "sylda_example(28_000)", 'load_example("beam-frf")')


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README, re.S | re.M)


def _commands() -> list[str]:
    section = README.split("## Command line", 1)[1]
    block = re.search(r"^```sh\n(.*?)^```", section, re.S | re.M).group(1)
    out = []
    for line in block.splitlines():
        cmd = line.split("#", 1)[0].strip()
        if cmd.startswith("recalage "):
            out.append(re.sub(r"\s*\[[^\]]*\]", "", cmd))
    return out


COMMANDS = _commands()


def test_the_readme_lists_the_commands_it_promises():
    names = {c.split()[1] for c in COMMANDS}
    assert {"modes", "evaluate", "sensors", "run", "demo", "example"} <= names
    assert len(_blocks("python")) >= 2


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    assert main(["example", "export", "beam", str(d / "study")]) == 0   # the README's own export command
    return d


def _argv(cmd: str, workdir: Path, k: int) -> list[str]:
    out = []
    for a in shlex.split(cmd)[1:]:
        if a == "deck.bdf":
            a = str(DECK)
        elif a == "study.toml":
            a = str(workdir / "study" / "study.toml")
        elif a == "DIR":
            a = str(workdir / f"out{k}")
        out.append(a)
    return out


@pytest.mark.parametrize("k, cmd", [pytest.param(k, c, marks=[pytest.mark.slow] if any(s in c for s in SLOW) else [],
                                                 id=c) for k, c in enumerate(COMMANDS)])
def test_every_readme_command_runs(k, cmd, workdir, capsys):
    assert main(_argv(cmd, workdir, k)) == 0, cmd
    out = capsys.readouterr().out
    assert out.strip(), f"{cmd} printed nothing"


def test_the_python_blocks_of_the_default_tier_run_in_order():
    """The blocks that run in seconds (the beam, its noise floor and intervals), as pasted in order."""
    from recalage.examples.beam import E_REF

    ns: dict = {}
    fast = [b for b in _blocks("python") if not any(s in b for s in SLOW)]
    assert len(fast) >= 2
    for i, block in enumerate(fast):
        exec(compile(block, f"README.md[python {i + 1}]", "exec"), ns)
        if i == 0:   # the API block: the beam updated with the defaults
            h = ns["history"]
            assert h.stop_reason == "converged" and "E_7" in h.parameters
            assert abs(h.parameters["E_7"] / E_REF - 1) < 0.01          # the planted +10 % corrected
            assert ns["result"].xi_T > h.final.xi_T
        if i == 1:   # the noise block: a stated level (1 % of each reading) the data do not have
            h = ns["history"]
            assert h.stop_reason != "converged" and not h.at_bounds
            assert "times the stated noise" in h.noise_check and abs(h.parameters["E_7"] / E_REF - 1) < 0.01
    assert ns["fl"].low <= ns["fl"].value <= ns["fl"].high and "E_7" in ns["u"].to_dict()


@pytest.mark.slow
def test_every_python_block_runs_in_order():
    ns: dict = {}
    for i, block in enumerate(_blocks("python")):
        exec(compile(block, f"README.md[python {i + 1}]", "exec"), ns)
    assert ns["history"].parameters["E_7"] > 0 and ns["history"].final.xi_T < ns["history"].iterations[0].result.xi_T
