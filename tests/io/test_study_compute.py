"""The [compute] table of a study file."""

import pytest

from recalage.cli.commands import _compute_settings, resolve
from recalage.errors import InputError
from recalage.study import export_example, load_study


@pytest.fixture()
def study(tmp_path):
    files = export_example("beam", tmp_path)
    return next(f for f in files if str(f).endswith(".toml"))


def test_compute_table_is_read_and_the_command_line_overrides_it(study):
    study.write_text(study.read_text() + '\n[compute]\nworkers = 3\nmemory_limit = "2GiB"\n')
    assert load_study(study).compute == {"workers": 3, "memory_limit": "2GiB"}
    src = resolve(str(study), need_data=True)

    class A:
        scheduler = None
        workers = None

    s = _compute_settings(A(), src)
    assert (s.workers, s.memory_limit, s.scheduler) == (3, "2GiB", None)
    a = A()
    a.scheduler = "tcp://10.0.0.1:8786"
    s = _compute_settings(a, src)
    assert (s.scheduler, s.workers) == ("tcp://10.0.0.1:8786", None)
    assert [lab for lab, _ in src.inputs][0] == "study file" and len(src.inputs) >= 2


def test_unknown_compute_key_names_the_file_and_key(study):
    study.write_text(study.read_text() + "\n[compute]\nworker = 3\n")
    with pytest.raises(InputError, match=r"compute\.worker.*workers"):
        load_study(study)


def test_bad_worker_count_is_an_input_error(study):
    study.write_text(study.read_text() + "\n[compute]\nworkers = 0\n")

    class A:
        scheduler = None
        workers = None

    with pytest.raises(InputError, match="study.toml: compute.workers = 0 must be in"):
        _compute_settings(A(), resolve(str(study), need_data=True))  # refused when the study is read
