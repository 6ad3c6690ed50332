"""Batched modal evaluation equals model.modal.solve_modes design by design."""

from __future__ import annotations

import numpy as np
import pytest
from mountopt.model.batch import BatchModal
from mountopt.model.modal import DEGENERATE_RTOL, kinetic_energy_fractions, solve_modes
from mountopt.model.problem import load_problem
from mountopt.model.system import rate_basis, stiffness_matrix


def _rates_dict(system, row):
    return {e.name: row[3 * i:3 * i + 3] for i, e in enumerate(system.elements)}


def _check_against_solve_modes(system, rates, out):
    mass = system.mass_matrix()
    freqs, shapes, kef = out
    for j, row in enumerate(rates):
        k = stiffness_matrix(system, _rates_dict(system, row))
        ref = solve_modes(system, k)
        lam = ref.eigenvalues
        # away from degeneracies: a repeated eigenvalue has no unique shape or KEF
        assert np.diff(lam).min() > 1e3 * DEGENERATE_RTOL * lam.max()
        assert freqs[j] == pytest.approx(ref.frequencies_hz, rel=1e-10)
        assert kef[j] == pytest.approx(ref.kef, abs=1e-8)
        assert kef[j] == pytest.approx(kinetic_energy_fractions(mass, shapes[j]), abs=1e-9)
        assert np.abs(shapes[j] - ref.shapes).max() <= 1e-8 * np.abs(ref.shapes).max()


@pytest.mark.parametrize("seed", range(3))
def test_batch_equals_solve_modes_on_random_models(random_system, seed):
    system = random_system(seed)
    batch = BatchModal(system, chunk_size=7)  # several chunks and a ragged last one
    rng = np.random.default_rng(seed)
    rates = batch.scaled_rates(rng.uniform(0.3, 3.0, (20, len(batch.labels))))
    out = batch.modes(rates)
    _check_against_solve_modes(system, rates, out)
    assert batch.eigenvalues(rates) == pytest.approx(
        (2 * np.pi * out.frequencies_hz) ** 2, rel=1e-10)
    assert batch.frequencies_hz(rates) == pytest.approx(out.frequencies_hz, rel=1e-12)


def test_batch_on_dataset_a(problems_dir):
    system = load_problem(problems_dir / "nvhteam_6dof.yaml").system
    batch = BatchModal(system)
    # the nominal rates reproduce datasets.md, dataset A (computed, rigid base), Hz
    assert batch.frequencies_hz(batch.nominal_rates[None, :])[0] == pytest.approx(
        [7.4515, 7.9442, 9.4101, 11.9821, 16.7923, 22.5776], rel=1e-4)
    rng = np.random.default_rng(5)
    rates = batch.scaled_rates(rng.uniform(0.5, 2.0, (40, len(batch.labels))))
    _check_against_solve_modes(system, rates, batch.modes(rates))


def test_shapes_are_mass_normalised_eigenvectors(random_system):
    system = random_system(4, n_bodies=2)
    batch = BatchModal(system)
    m = system.mass_matrix()
    rates = batch.scaled_rates(np.random.default_rng(4).uniform(0.5, 2.0, (5, len(batch.labels))))
    freqs, shapes, kef = batch.modes(rates)
    lam = (2 * np.pi * freqs) ** 2
    for j, row in enumerate(rates):
        k = stiffness_matrix(system, _rates_dict(system, row))
        phi = shapes[j]
        assert phi.T @ m @ phi == pytest.approx(np.eye(system.n), abs=1e-10)
        assert np.abs(k @ phi - m @ phi * lam[j]).max() <= 1e-9 * np.abs(k).max() * np.abs(
            phi).max()
        assert kef[j].sum(axis=0) == pytest.approx(np.full(system.n, 100.0), abs=1e-9)


def test_labels_follow_the_rate_basis(random_system):
    system = random_system(2)
    batch = BatchModal(system)
    basis, labels = rate_basis(system)
    assert batch.labels == labels
    assert len(labels) == 3 * len(system.elements)
    # K = B diag(k) Bᵀ with the columns in label order
    k = stiffness_matrix(system)
    assert basis @ np.diag(batch.nominal_rates) @ basis.T == pytest.approx(k, abs=1e-9 * np.abs(
        k).max())


def test_scaled_rates_broadcasts_per_design_element_and_rate(random_system):
    system = random_system(1, n_bodies=2)
    batch = BatchModal(system)
    n_el, nominal = len(system.elements), batch.nominal_rates
    per_design = batch.scaled_rates(np.array([1.0, 2.0]))
    assert per_design == pytest.approx(np.vstack([nominal, 2 * nominal]))
    per_element = batch.scaled_rates(np.arange(1.0, n_el + 1)[None, :])
    assert per_element[0] == pytest.approx(np.repeat(np.arange(1.0, n_el + 1), 3) * nominal)
    f = np.random.default_rng(0).uniform(0.5, 2, (3, 3 * n_el))
    assert batch.scaled_rates(f) == pytest.approx(f * nominal)
    with pytest.raises(ValueError, match="expected"):
        batch.scaled_rates(np.ones((2, n_el + 1)))
    # stiffening every rate by s scales every eigenvalue by s
    lam = batch.eigenvalues(per_design)
    assert lam[1] == pytest.approx(2 * lam[0], rel=1e-10)


def test_chunks_and_worker_processes_do_not_change_results(random_system, monkeypatch):
    import mountopt.model.batch

    system = random_system(6)
    rates = BatchModal(system).scaled_rates(
        np.random.default_rng(6).uniform(0.5, 2.0, (101, 3 * len(system.elements))))
    serial = BatchModal(system, chunk_size=4096).modes(rates)
    chunked = BatchModal(system, chunk_size=10).modes(rates)
    # parallel even for 101 rows
    monkeypatch.setattr(mountopt.model.batch, "MIN_ROWS_PER_PROCESS", 1)
    with BatchModal(system, chunk_size=8, processes=2) as parallel:
        in_workers = parallel.modes(rates)
        eigenvalues = parallel.eigenvalues(rates)
        assert parallel._pool is not None  # the work really went to the worker processes
    assert parallel._pool is None  # closed by the context manager
    for other in (chunked, in_workers):
        for a, b in zip(serial, other, strict=True):
            assert a.shape == b.shape
            assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max()
    assert eigenvalues == pytest.approx((2 * np.pi * serial.frequencies_hz) ** 2, rel=1e-10)


def test_bad_rate_shape_is_rejected(random_system):
    batch = BatchModal(random_system(0))
    with pytest.raises(ValueError, match=r"expected \(N, \d+\) in N/m"):
        batch.eigenvalues(np.ones((4, 5)))
    with pytest.raises(ValueError, match="chunk_size must be >= 1"):
        BatchModal(random_system(0), chunk_size=0)
