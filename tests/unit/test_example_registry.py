"""Every example the README names is registered: ``example:sylda`` included."""

from __future__ import annotations

import re
from pathlib import Path

from recalage.examples import registry, sylda
from recalage.examples.registry import load_example


def test_the_examples_the_readme_names_are_all_registered():
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    listed = re.search(r"bundled example `example:NAME` \(([^)]*)\)", readme).group(1)
    names = set(re.findall(r"`([\w-]+)`", listed))
    assert "sylda" in names
    registry._load_optional()
    assert names <= set(registry.EXAMPLES)


def test_example_sylda_carries_truth_planted_faults_and_stiffness_only_settings(monkeypatch):
    small = sylda.sylda_example
    monkeypatch.setattr(sylda, "sylda_example", lambda: small(3000))   # the registered one is 28k
    ex = load_example("sylda")
    assert ex.name == "sylda" and ex.model.n_dof < 5000 and ex.data.n_modes == 12
    assert set(ex.reference) == set(ex.model.parameter_names)
    assert ex.planted["defective_sensors"] and set(ex.planted["parameters"]) <= set(ex.model.parameter_names)
    free = ex.update.parameters
    assert free and not any(n.startswith("M_") for n in free)
    assert set(free) | {n for n in ex.model.parameter_names if n.startswith("M_")} == set(ex.model.parameter_names)
