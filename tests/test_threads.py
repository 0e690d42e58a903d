"""The thread policy (solvers/threads.py): the BLAS thread counts threadpoolctl reads back
inside the solver, the user's overrides, and a sweep that never runs more processes x
threads than cores. No timing here: benchmarks/thread_load.py measures."""

import logging

import pytest
import scipy.sparse.linalg as sla
from threadpoolctl import threadpool_info

from catenary_io.errors import InputError
from converters import simulate
from solvers import threads
from solvers.modes import EigenRequest, solve_modes
from solvers.statics import solve_static
from tests.lines import straight_wire


def blas_counts() -> set[int]:
    """Thread counts of every BLAS library loaded in this process, as threadpoolctl sees
    them (numpy's and scipy's OpenBLAS here)."""
    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


@pytest.fixture()
def clean_env(monkeypatch):
    for var in (threads.ENV, *threads.STANDARD_ENV):
        monkeypatch.delenv(var, raising=False)
    return monkeypatch


def test_one_blas_thread_by_default_and_restored_after(clean_env):
    before = blas_counts()
    with threads.limited() as n, threads.limited():
        assert n == 1
        assert blas_counts() == {1}
    assert blas_counts() == before


def test_catenary_threads_overrides(clean_env):
    clean_env.setenv(threads.ENV, "3")
    clean_env.setenv("OMP_NUM_THREADS", "2")  # ours wins over the standard ones
    with threads.limited() as n:
        assert n == 3
        assert blas_counts() == {3}


def test_standard_variables_are_left_as_the_user_set_them(clean_env):
    clean_env.setenv("OPENBLAS_NUM_THREADS", "2")
    before = blas_counts()
    with threads.limited() as n:
        assert n is None
        assert blas_counts() == before


@pytest.mark.parametrize("value", ["two", "0", "-1", "1.5", "100000"])
def test_a_bad_override_is_refused_by_name(clean_env, value):
    clean_env.setenv(threads.ENV, value)
    with pytest.raises(InputError, match="CATENARY_THREADS") as err:
        threads.limited().__enter__()
    assert err.value.field == threads.ENV and value in str(err.value)


def test_the_solver_runs_its_blas_calls_on_one_thread(clean_env, monkeypatch):
    """Read the count where the work is done: inside ARPACK's call and the static solve."""
    seen = []

    def spy(real):
        def call(*args, **kwargs):
            seen.append(blas_counts())
            return real(*args, **kwargs)
        return call

    monkeypatch.setattr(sla, "eigsh", spy(sla.eigsh))
    monkeypatch.setattr("solvers.statics._solve", spy(sla.spsolve))
    model = straight_wire(300.0, 10e3, h=0.5)  # one part of ~1800 DOF: ARPACK, not dense
    static = solve_static(model)
    n_static = len(seen)
    modes = solve_modes(model, static, EigenRequest(v2=3.0))
    assert len(modes) > 0 and n_static > 0 and len(seen) > n_static
    assert all(s == {1} for s in seen)


@pytest.fixture()
def two_cores(clean_env):
    clean_env.setattr(threads, "cores", lambda: 2)
    return clean_env


def test_sweep_workers_capped_at_the_cores(two_cores, caplog):
    assert threads.sweep_layout(6) == threads.SweepLayout(2, 1)
    assert threads.sweep_layout(1) == threads.SweepLayout(1, 1)
    assert threads.sweep_layout(6, workers=1) == threads.SweepLayout(1, 1)
    with caplog.at_level(logging.WARNING, logger="solvers.threads"):
        assert threads.sweep_layout(6, workers=4) == threads.SweepLayout(2, 1)
    assert "4 workers capped at 2" in caplog.text
    two_cores.setenv(threads.ENV, "2")
    assert threads.sweep_layout(6, workers=4) == threads.SweepLayout(1, 2)
    with pytest.raises(InputError, match="--workers"):
        threads.sweep_layout(6, workers=0)


def _blas_here() -> set[int]:
    return blas_counts()


@pytest.mark.parametrize("per_worker", [1, 2])
def test_sweep_workers_run_with_their_share_of_threads(clean_env, per_worker):
    with simulate._pool(threads.SweepLayout(2, per_worker)) as pool:
        assert pool.submit(_blas_here).result() == {per_worker}


def test_a_four_worker_sweep_on_two_cores_starts_two_processes(two_cores):
    from catenary_io.contact import InteractionSettings
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.presets import en50318

    started = []

    class Recording(simulate.ProcessPoolExecutor):
        def __init__(self, max_workers=None, **kwargs):
            started.append(max_workers)
            super().__init__(max_workers=max_workers, **kwargs)

    two_cores.setattr(simulate, "ProcessPoolExecutor", Recording)
    line = simulate.prepare_line(build_model(generate(en50318(3).with_changes(
        element_length=2.0))))
    base = InteractionSettings(speed_kmh=100, dt=2e-3, run_in=1, run_out=0)
    cases = simulate.run_cases(line, simulate.parse_pans(["en50318"]), base,
                               [150.0, 170.0, 190.0, 210.0], workers=4)
    assert started == [2] and len(cases) == 4
