"""A 2-worker Dask LocalCluster gives the sequential results (per-mode solves shipped to workers)."""

import numpy as np
import pytest

pytest.importorskip("dask.distributed", reason="dask[distributed] is in the test extras")

from recalage.compute import ComputeSettings, compute_executor  # noqa: E402
from recalage.cre.problem import CREProblem  # noqa: E402
from recalage.examples.registry import beam_case  # noqa: E402
from recalage.workflow import run_procedure  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    with compute_executor(ComputeSettings(workers=2)) as ex:
        yield ex


def _close(a, b, tol=1e-12):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(np.abs(a).max(), 1e-300)
    assert np.abs(a - b).max() <= tol * scale


def test_evaluation_and_gradient_match_the_sequential_run(cluster):
    ex = beam_case("paper")
    seq = CREProblem(ex.model, ex.data)
    dist = CREProblem(ex.model, ex.data, executor=cluster)
    v = ex.model.values * np.linspace(0.9, 1.1, ex.model.values.size)  # not the model's own values
    r0, r1 = seq.evaluate(v), dist.evaluate(v)
    for name in ("xi2", "e2", "D2", "substructure", "element", "sensor", "U", "V", "W"):
        _close(getattr(r0, name), getattr(r1, name))
    c0, c1 = seq.cost(v), dist.cost(v)
    assert abs(c0.J - c1.J) <= 1e-12 * c0.J
    _close(c0.gradient, c1.gradient)
    assert len(cluster.client.scheduler_info()["workers"]) == 2


def test_shell_model_on_pardiso_matches_the_sequential_run(cluster):
    """A SYLDA-like shell model large enough for PARDISO (4.4k DOF, 4 modes): this process uses
    MKL's default threads, each worker one. Before the factorisations ran in PARDISO's
    reproducible mode (linalg.PARDISO_CNR_THREADS) they differed by 6e-12 to 3e-11 here (6.0e-11
    at 28k DOF); now they are the same to the last bit."""
    from threadpoolctl import ThreadpoolController

    from recalage.examples.sylda import sylda_example
    from recalage.fe.linalg import pardiso_available

    if not pardiso_available():
        pytest.skip("PARDISO (pypardiso + MKL) not installed: the shell model would use SuperLU")
    ex = sylda_example(4000)
    d = ex.data.select_modes(list(range(4)))
    seq = CREProblem(ex.model, d)
    dist = CREProblem(ex.model, d, executor=cluster)
    v = ex.model.values * np.linspace(0.9, 1.1, ex.model.values.size)
    with ThreadpoolController().select(internal_api="mkl").limit(limits=2):  # as on a 2-core machine
        r0, c0 = seq.evaluate(v, n_model_modes=0), seq.cost(v)
    r1, c1 = dist.evaluate(v, n_model_modes=0), dist.cost(v)
    for name in ("xi2", "e2", "D2", "substructure", "element", "sensor", "U", "V", "W"):
        _close(getattr(r0, name), getattr(r1, name))
    assert abs(c0.J - c1.J) <= 1e-12 * c0.J
    _close(c0.gradient, c1.gradient)


def test_whole_procedure_matches_the_sequential_run(cluster):
    ex = beam_case("paper")
    a = run_procedure(ex.model, ex.data, settings=ex.update, reference=ex.reference)
    b = run_procedure(ex.model, ex.data, settings=ex.update, reference=ex.reference, executor=cluster)
    assert a.update.stop_reason == b.update.stop_reason
    assert [it.corrected for it in a.update.iterations] == [it.corrected for it in b.update.iterations]
    _close(a.update.values, b.update.values)
    assert abs(a.update.final.xi_T - b.update.final.xi_T) <= 1e-12 * a.update.final.xi_T


def test_compute_settings_are_checked():
    from recalage.errors import InputError

    with pytest.raises(InputError, match="workers"):
        ComputeSettings(workers=0)
    with pytest.raises(InputError, match="scheduler"):
        ComputeSettings(scheduler=" ")


def test_unreachable_scheduler_is_a_clear_error():
    from recalage.errors import InputError

    with pytest.raises(InputError, match="cannot connect"):
        with compute_executor(ComputeSettings(scheduler="tcp://127.0.0.1:9")):
            pass


def test_static_responses_of_the_basis_match_the_one_process_solve(cluster):
    from recalage.reduction.basis import candidate_vectors

    ex = beam_case("paper")
    Pi = ex.data.sensors.observation(ex.model.dofmap)
    a = candidate_vectors(ex.model, Pi, n_modes=6, enrich=("sensors", "mass"))
    b = candidate_vectors(ex.model, Pi, n_modes=6, enrich=("sensors", "mass"), executor=cluster)
    for fam in ("sensors", "mass"):
        assert a[fam].shape == b[fam].shape == (ex.model.n_dof, ex.data.sensors.n)
        _close(a[fam], b[fam])


def test_parameter_responses_of_the_basis_on_workers_match_the_one_process_solve(cluster):
    """AdaptiveBasis.add_parameters with an executor: the responses to the parameters' pieces are
    solved in blocks on the workers (each factorises K + s M); the basis and the reduced problem's
    evaluation are those of the one-process basis. A 4.4k-DOF shell model (PARDISO where installed)."""
    from recalage.examples.sylda import sylda_example
    from recalage.reduction.adaptive import AdaptiveBasis

    ex = sylda_example(4000)
    d = ex.data.select_modes(list(range(4)))
    names = ["E1_ACU_plates", "K_ACU_lashing", "ground_Rx", "K_CUH_beam"]
    bases = []
    for executor in (None, cluster):
        b = AdaptiveBasis(ex.model, d.sensors, n_modes=8, n_parameter_modes=4, executor=executor)
        n0 = b.reduced.n_basis
        assert b.add_parameters(names)
        assert b.reduced.n_basis > n0
        bases.append(b)
    a, b = bases
    assert a.reduced.n_basis == b.reduced.n_basis and a.families == b.families
    _close(a.reduced.basis, b.reduced.basis)
    v = ex.model.values * np.linspace(0.95, 1.05, ex.model.values.size)
    ra = a.problem(d).evaluate(v, n_model_modes=0)
    rb = b.problem(d).evaluate(v, n_model_modes=0)
    for name in ("xi2", "e2", "D2", "substructure", "sensor"):
        _close(getattr(ra, name), getattr(rb, name))


def test_a_task_the_workers_cannot_import_is_a_clear_error(cluster, tmp_path, monkeypatch):
    """A function from a module only this process can import: an InputError naming it, not a hang."""
    import importlib

    from recalage.errors import InputError
    from recalage.executors import run_all

    (tmp_path / "only_here_study.py").write_text("def draw(seed):\n    return seed * 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("only_here_study")
    assert run_all(None, mod.draw, [(1,), (2,)]) == [2, 4]
    with pytest.raises(InputError, match="cannot import module 'only_here_study'"):
        run_all(cluster, mod.draw, [(1,), (2,)])
    assert run_all(cluster, int, [("3",), ("4",)]) == [3, 4]  # the cluster still works


def test_frequency_lines_of_an_frf_evaluation_on_workers_match_the_sequential_run(cluster):
    """The forced-vibration CRE: one task per frequency line on the workers, same indicators and gradient."""
    from recalage.cre.forced import problem_for
    from recalage.examples.registry import load_example

    ex = load_example("beam-frf")
    seq = problem_for(ex.model, ex.data)
    dist = problem_for(ex.model, ex.data, executor=cluster)
    v = ex.model.values * np.linspace(0.95, 1.05, ex.model.values.size)
    r0, r1 = seq.evaluate(v), dist.evaluate(v)
    for name in ("xi2", "e2", "D2", "substructure", "element", "sensor", "U"):
        _close(getattr(r0, name), getattr(r1, name))
    c0, c1 = seq.cost(v), dist.cost(v)
    assert abs(c0.J - c1.J) <= 1e-12 * c0.J
    _close(c0.gradient, c1.gradient)
