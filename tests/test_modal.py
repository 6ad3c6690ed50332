"""Modal analysis: closed forms, invariants, the reference datasets and mode naming."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mountopt.model.modal import (
    DEGENERATE_RTOL,
    UnrestrainedDofError,
    kinetic_energy_fractions,
    solve_modes,
    torque_roll_axis,
)
from mountopt.model.problem import load_problem
from mountopt.model.system import AXES, Body, Element, System, rotation_matrix, stiffness_matrix

TWO_PI = 2 * math.pi
DIAG = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def hz(omega2: float) -> float:
    return math.sqrt(omega2) / TWO_PI


# ---------------------------------------------------------------------------- closed forms


def test_single_mass_on_a_spring():
    # closed form: one mass m on a spring k has f = sqrt(k/m) / 2π
    m, k = 30.0, 2.0e5
    wheel = Body("wheel", m, (0.0, 0.7, 0.3), DIAG, ("z",))
    tyre = Element("tyre", "wheel", None, (0.0, 0.7, 0.3), (1e3, 1e3, k))
    modes = solve_modes(System((wheel,), (tyre,)))
    assert modes.frequencies_hz == pytest.approx([hz(k / m)], rel=1e-12)
    assert modes.names == ["wheel vertical"]


def test_point_mass_on_one_rotated_three_rate_spring():
    # closed form: K = A diag(k) Aᵀ with A orthogonal and M = m I₃, so ω² = k_i / m for any
    # orientation A (the eigenvectors are the spring's local axes)
    m, k = 12.0, (3.0e4, 7.0e4, 1.1e5)
    body = Body("mass", m, (0.2, -0.1, 0.4), DIAG, ("x", "y", "z"))
    spring = Element("s", "mass", None, (0.5, 0.5, 0.5), k, (0.3, -0.7, 1.9))
    modes = solve_modes(System((body,), (spring,)))
    assert modes.frequencies_hz == pytest.approx([hz(ki / m) for ki in k], rel=1e-12)
    # the mode shapes are the columns of A (up to sign), scaled by 1/sqrt(m)
    a = rotation_matrix(spring.angles)
    assert np.abs(modes.shapes.T @ a * math.sqrt(m)) == pytest.approx(np.eye(3), abs=1e-12)


def test_two_masses_between_three_springs():
    # closed form (any vibration textbook): two masses m between three springs k have
    # w1 = sqrt(k/m) (in phase) and w2 = sqrt(3k/m) (out of phase), each 50/50 in energy
    m, k = 20.0, 5.0e4
    a = Body("a", m, (0.0, 0.0, 0.0), DIAG, ("x",))
    b = Body("b", m, (1.0, 0.0, 0.0), DIAG, ("x",))
    springs = (
        Element("left", "a", None, (-0.5, 0.0, 0.0), (k, 9e4, 9e4)),
        Element("middle", "a", "b", (0.5, 0.0, 0.0), (k, 9e4, 9e4)),
        Element("right", "b", None, (1.5, 0.0, 0.0), (k, 9e4, 9e4)),
    )
    modes = solve_modes(System((a, b), springs))
    assert modes.frequencies_hz == pytest.approx([hz(k / m), hz(3 * k / m)], rel=1e-12)
    assert modes.kef == pytest.approx(np.full((2, 2), 50.0), abs=1e-9)
    # in phase: same sign; out of phase: opposite signs
    assert modes.shapes[0, 0] * modes.shapes[1, 0] > 0 > modes.shapes[0, 1] * modes.shapes[1, 1]


M_BODY, I_XX, I_YY, I_ZZ = 120.0, 4.0, 5.0, 6.0
KX, KY, KZ = 1.0e5, 1.5e5, 2.0e5
HALF_X, HALF_Y = 0.30, 0.20
CG = (0.5, -0.2, 0.8)


def four_mount_body(height: float = 0.0, kx=KX, ky=KY, kz=KZ, a=HALF_X, b=HALF_Y,
                    inertia=(I_XX, I_YY, I_ZZ), order=(0, 1, 2, 3)) -> System:
    """A body with diagonal inertia on four identical mounts at CG + (±a, ±b, height)."""
    body = Body("engine", M_BODY, CG, tuple(tuple(r) for r in np.diag(inertia)))
    corners = [(a, b), (-a, b), (-a, -b), (a, -b)]
    mounts = [Element(f"m{i}", "engine", None, (CG[0] + x, CG[1] + y, CG[2] + height),
                      (kx, ky, kz)) for i, (x, y) in enumerate(corners)]
    return System((body,), tuple(mounts[i] for i in order), "four_mounts")


def test_symmetric_body_on_four_mounts_in_the_cg_plane_decouples():
    # closed form: a mount at offset s = (sx, sy, 0) from the CG moves d = t + θ × s =
    # (tx − θz·sy, ty + θz·sx, tz + θx·sy − θy·sx). Summed over (±a, ±b, 0) every term odd in
    # sx or sy, and the sx·sy terms, cancel, so the energy Σ ½(kx dx² + ky dy² + kz dz²) is
    # diagonal: K = diag(4kx, 4ky, 4kz, 4kz·b², 4kz·a², 4(kx·b² + ky·a²)), M = diag(m, m, m,
    # Ixx, Iyy, Izz); the six modes are pure DOFs with ω² = K_ii / M_ii.
    modes = solve_modes(four_mount_body())
    expected = {
        "engine.x": 4 * KX / M_BODY,
        "engine.y": 4 * KY / M_BODY,
        "engine.z": 4 * KZ / M_BODY,
        "engine.rx": 4 * KZ * HALF_Y**2 / I_XX,
        "engine.ry": 4 * KZ * HALF_X**2 / I_YY,
        "engine.rz": 4 * (KX * HALF_Y**2 + KY * HALF_X**2) / I_ZZ,
    }
    order = sorted(expected, key=expected.get)
    assert modes.frequencies_hz == pytest.approx([hz(expected[d]) for d in order], rel=1e-12)
    assert modes.dominant_dofs == order
    assert modes.decoupling == pytest.approx(np.full(6, 100.0), abs=1e-9)
    names = {"x": "fore-aft", "y": "lateral", "z": "vertical", "rx": "roll", "ry": "pitch",
             "rz": "yaw"}
    assert modes.names == [f"engine {names[d.split('.')[1]]}" for d in order]


def test_four_mounts_below_the_cg_couple_translation_and_rotation():
    # closed form: with the mounts at height sz = −h below the CG, θ × s gains θy·sz in dx and
    # −θx·sz in dy. Summing over the four corners, z and yaw stay decoupled
    # (ω² = 4kz/m, 4(kx·b² + ky·a²)/Izz) and two 2×2 blocks appear:
    #   (x, ry): K = [[4kx, 4kx·sz], [4kx·sz, 4kz·a² + 4kx·sz²]],  M = diag(m, Iyy)
    #   (y, rx): K = [[4ky, −4ky·sz], [−4ky·sz, 4kz·b² + 4ky·sz²]], M = diag(m, Ixx)
    # whose ω² solve det(K − ω²M) = 0: ω² = (p ± sqrt(p² − 4q)) / 2 with p = K11/M11 + K22/M22,
    # q = det K / (M11·M22).
    sz = -0.15
    modes = solve_modes(four_mount_body(height=sz))

    def pair(k11, k12, k22, m11, m22):
        p, q = k11 / m11 + k22 / m22, (k11 * k22 - k12**2) / (m11 * m22)
        root = math.sqrt(p * p - 4 * q)
        return [(p - root) / 2, (p + root) / 2]

    omega2 = [
        4 * KZ / M_BODY,
        4 * (KX * HALF_Y**2 + KY * HALF_X**2) / I_ZZ,
        *pair(4 * KX, 4 * KX * sz, 4 * KZ * HALF_X**2 + 4 * KX * sz**2, M_BODY, I_YY),
        *pair(4 * KY, -4 * KY * sz, 4 * KZ * HALF_Y**2 + 4 * KY * sz**2, M_BODY, I_XX),
    ]
    assert modes.frequencies_hz == pytest.approx(sorted(hz(w) for w in omega2), rel=1e-12)
    # the coupled modes really are coupled: no single DOF carries all the energy
    assert modes.decoupling.min() < 99.0


# ------------------------------------------------------------------------------ invariants


@pytest.mark.parametrize("seed", range(5))
def test_mass_and_stiffness_are_symmetric_and_definite(random_system, seed):
    system = random_system(seed)
    m, k = system.mass_matrix(), stiffness_matrix(system)
    scale = np.abs(k).max()
    assert np.array_equal(m, m.T)
    assert np.abs(k - k.T).max() <= 1e-12 * scale
    assert np.linalg.eigvalsh(m).min() > 0
    # K = Σ Dᵀ diag(k) D with k > 0 is PSD; with three ground mounts per body it is PD
    assert np.linalg.eigvalsh(k).min() > 1e-9 * scale


def test_stiffness_without_ground_is_psd_and_singular(random_system):
    # only elements between bodies: K ⪰ 0 with the rigid motions of the whole set in its kernel
    system = random_system(3, n_bodies=3, full_dofs=True, n_links=6)
    links = [e for e in system.elements if e.body_b is not None]
    k = stiffness_matrix(system.replace_elements(links))
    eig = np.linalg.eigvalsh(k)
    scale = np.abs(k).max()
    assert eig.min() >= -1e-10 * scale
    assert np.sum(np.abs(eig) < 1e-9 * scale) >= 6  # six rigid-body motions of the assembly


def engine_on_a_vertical_line(free: bool = False, side_mount: bool = False) -> System:
    """An engine on two mounts on the vertical line through its CG (plus, optionally, a third
    mount off that line). Without the side mount nothing holds rz: a point on the z axis does
    not move when the body turns about that axis."""
    cg = (0.1, 0.2, 0.5)
    engine = Body("engine", 100.0, cg, ((4.0, 0.2, -0.1), (0.2, 3.0, 0.3), (-0.1, 0.3, 5.0)),
                  free=free)
    mounts = [
        Element("lower", "engine", None, (cg[0], cg[1], cg[2] - 0.1), (8e4, 8e4, 1e5)),
        Element("upper", "engine", None, (cg[0], cg[1], cg[2] + 0.2), (8e4, 8e4, 1e5)),
    ]
    if side_mount:
        mounts.append(Element("side", "engine", None, (cg[0] + 0.3, cg[1], cg[2]), (8e4, 8e4, 1e5)))
    return System((engine,), tuple(mounts), "vertical_line")


def test_removing_a_spring_leaves_an_unheld_dof_that_is_named():
    held = solve_modes(engine_on_a_vertical_line(side_mount=True))
    assert held.frequencies_hz.min() > 1.0
    with pytest.raises(UnrestrainedDofError, match=r"engine\.rz is held by no spring") as exc:
        solve_modes(engine_on_a_vertical_line(side_mount=False))
    assert exc.value.dofs == ["engine.rz"]


def test_body_with_no_element_is_named():
    # the second wheel has no tyre: its z is held by nothing
    w1 = Body("wheel_FL", 30.0, (0.0, 0.7, 0.3), DIAG, ("z",))
    w2 = Body("wheel_FR", 30.0, (0.0, -0.7, 0.3), DIAG, ("z",))
    tyre = Element("tyre_FL", "wheel_FL", None, (0.0, 0.7, 0.3), (1.0, 1.0, 2e5))
    with pytest.raises(UnrestrainedDofError) as exc:
        solve_modes(System((w1, w2), (tyre,)))
    assert exc.value.dofs == ["wheel_FR.z"]


def test_free_body_gives_a_zero_hz_mode():
    modes = solve_modes(engine_on_a_vertical_line(free=True))
    assert modes.frequencies_hz[0] == 0.0
    assert modes.kef[AXES.index("rz"), 0] == pytest.approx(100.0, abs=1e-6)
    assert np.all(modes.frequencies_hz[1:] > 1.0)
    # closed form: on the z axis d_z = t_z, so z is decoupled with ω² = (k_w + k_w) / m
    assert np.isclose(modes.frequencies_hz, hz(2 * 1e5 / 100.0), rtol=1e-12, atol=0).sum() == 1


def test_free_body_without_any_element_has_six_zero_modes():
    body = Body("load", 50.0, (0.0, 0.0, 0.0), DIAG, free=True)
    modes = solve_modes(System((body,), ()))
    assert np.array_equal(modes.frequencies_hz, np.zeros(6))


@pytest.mark.parametrize("seed", range(4))
def test_kef_columns_sum_to_100(random_system, seed):
    modes = solve_modes(random_system(seed))
    assert modes.kef.sum(axis=0) == pytest.approx(np.full(modes.kef.shape[1], 100.0), abs=1e-9)
    assert modes.body_energy.sum(axis=0) == pytest.approx(np.full(len(modes), 100.0), abs=1e-9)
    # KEF is the full-mass-matrix formula of model.modal (definition recomputed here)
    m = random_system(seed).mass_matrix()
    energy = modes.shapes * (m @ modes.shapes)
    assert modes.kef == pytest.approx(100 * energy / energy.sum(axis=0), abs=1e-9)


def _translated(system: System, t) -> System:
    t = np.asarray(t, dtype=float)
    bodies = tuple(Body(b.name, b.mass, tuple(np.asarray(b.cg) + t), b.inertia, b.dofs, b.free,
                        b.crank_axis) for b in system.bodies)
    elements = tuple(Element(e.name, e.body_a, e.body_b, tuple(np.asarray(e.point) + t), e.rates,
                             e.angles) for e in system.elements)
    return System(bodies, elements, system.name)


def euler_angles(a: np.ndarray) -> tuple[float, float, float]:
    """(φ, θ, ψ) with A = Rz(ψ)Ry(θ)Rx(φ): A[2,0] = −sin θ, A[2,1:] = cos θ (sin φ, cos φ),
    A[:2,0] = cos θ (cos ψ, sin ψ)."""
    theta = math.asin(-max(-1.0, min(1.0, a[2, 0])))
    return math.atan2(a[2, 1], a[2, 2]), theta, math.atan2(a[1, 0], a[0, 0])


def _rotated(system: System, r: np.ndarray) -> System:
    bodies = tuple(Body(b.name, b.mass, tuple(r @ b.cg), tuple(map(tuple, r @ b.inertia_matrix
                                                                  @ r.T)), b.dofs)
                   for b in system.bodies)
    elements = []
    for e in system.elements:
        a = r @ rotation_matrix(e.angles)
        angles = euler_angles(a)
        assert rotation_matrix(angles) == pytest.approx(a, abs=1e-12)
        elements.append(Element(e.name, e.body_a, e.body_b, tuple(r @ e.point), e.rates, angles))
    return System(bodies, tuple(elements), system.name)


@pytest.mark.parametrize("seed", range(3))
def test_translating_the_origin_leaves_modes_unchanged(random_system, seed):
    system = random_system(seed)  # with DOF subsets: a translation keeps every axis direction
    base = solve_modes(system)
    moved = solve_modes(_translated(system, np.random.default_rng(seed).uniform(-5, 5, 3)))
    assert moved.frequencies_hz == pytest.approx(base.frequencies_hz, rel=1e-9)
    assert moved.kef == pytest.approx(base.kef, abs=1e-6)


@pytest.mark.parametrize("seed", range(3))
def test_rotating_the_whole_model_leaves_frequencies_unchanged(random_system, seed):
    system = random_system(seed, full_dofs=True)  # a DOF subset is tied to the global axes
    q, _ = np.linalg.qr(np.random.default_rng(100 + seed).standard_normal((3, 3)))
    r = q * np.sign(np.linalg.det(q))  # a proper rotation
    assert np.linalg.det(r) == pytest.approx(1.0)
    base = solve_modes(system)
    turned = solve_modes(_rotated(system, r))
    assert turned.frequencies_hz == pytest.approx(base.frequencies_hz, rel=1e-9)
    # and the check has teeth: the same rotation of the inertia alone changes them
    bodies = tuple(Body(b.name, b.mass, b.cg, tuple(map(tuple, r @ b.inertia_matrix @ r.T)))
                   for b in system.bodies)
    skewed = solve_modes(System(bodies, system.elements))
    assert np.abs(skewed.frequencies_hz / base.frequencies_hz - 1).max() > 1e-3


# ------------------------------------------------------------------------- reference data


def test_dataset_a_frequencies_and_kef(problems_dir):
    modes = solve_modes(load_problem(problems_dir / "nvhteam_6dof.yaml").system)
    # datasets.md, dataset A (computed, engine on a rigid base), Hz
    assert modes.frequencies_hz == pytest.approx(
        [7.4515, 7.9442, 9.4101, 11.9821, 16.7923, 22.5776], rel=1e-4)
    # datasets.md, dataset A: KEF (%) rows x, y, z, rx, ry, rz, columns the modes. The table
    # has 3 decimals (rounding error ≤ 5e-4 points): compare with 6e-4 percentage points.
    table = np.array([
        [2.386, 27.457, 60.230, 9.330, 0.000, 0.597],
        [75.064, 19.783, 2.406, 0.432, 2.301, 0.013],
        [15.092, 32.046, 36.078, 12.240, 4.399, 0.144],
        [4.127, 0.004, 1.236, 1.778, 91.817, 1.038],
        [2.536, 14.459, 0.031, 37.431, 1.544, 43.999],
        [0.796, 6.250, 0.019, 38.788, -0.062, 54.209],
    ])
    assert np.abs(modes.kef - table).max() <= 6e-4


def test_dataset_b_frequencies_and_dominant_kef(problems_dir):
    modes = solve_modes(load_problem(problems_dir / "nvhcalc_6dof.yaml").system)
    # datasets.md, dataset B (computed, rigid base, rates × 1.30), Hz
    assert modes.frequencies_hz == pytest.approx(
        [5.923, 7.720, 8.981, 15.344, 17.223, 27.545], rel=1e-4)
    # datasets.md, dataset B: dominant DOF and its full-M KEF, given to 2 decimals (rounding
    # ≤ 5e-3 points): compare with 6e-3 percentage points
    assert modes.dominant_dofs == [f"engine.{a}" for a in ("y", "z", "x", "rx", "rz", "ry")]
    assert np.abs(modes.decoupling - [95.47, 90.45, 99.28, 51.54, 93.55, 54.73]).max() <= 6e-3


def test_torque_roll_axis_of_the_forum_tensor():
    # datasets.md, torque-roll-axis check: [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] = [2.519, 4.458, 4.409,
    # −0.1678, 0.5385, −0.0947] as tensor entries, torque about x: TRA ≈ (0.99211, 0.03479,
    # −0.12043) (5 decimals, so 1e-4 of the unit vector covers the rounding)
    ixx, iyy, izz, ixy, ixz, iyz = 2.519, 4.458, 4.409, -0.1678, 0.5385, -0.0947
    tensor = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
    body = Body("engine", 100.0, (0.0, 0.0, 0.0), tensor, crank_axis=(1.0, 0.0, 0.0))
    tra = torque_roll_axis(body)
    assert tra == pytest.approx([0.99211, 0.03479, -0.12043], abs=1e-4)
    assert np.linalg.norm(tra) == pytest.approx(1.0, rel=1e-12)
    # the flipped product-of-inertia sign gives a clearly different axis (the convention matters)
    flipped = Body("engine", 100.0, (0.0, 0.0, 0.0),
                   ((ixx, -ixy, -ixz), (-ixy, iyy, -iyz), (-ixz, -iyz, izz)), crank_axis=(1, 0, 0))
    assert np.abs(torque_roll_axis(flipped) - tra).max() > 0.05


# ----------------------------------------------------------------------------- mode names


def _perturbed(k: np.ndarray, rng: np.random.Generator, rel: float) -> np.ndarray:
    e = rng.standard_normal(k.shape)
    return k + (e + e.T) * rel * np.abs(k).max()


@pytest.mark.parametrize("height", [0.0, -0.15], ids=["cg-plane", "below-cg"])
def test_names_and_kef_are_deterministic_in_a_degenerate_eigenspace(height):
    # a = b, kx = ky and Ixx = Iyy: the body is symmetric under x ↔ y, so (in the CG plane)
    # fore-aft = lateral and roll = pitch exactly, and (below the CG) the coupled (x, ry) and
    # (y, rx) pairs repeat. Each run permutes the element order and adds a symmetric
    # perturbation of 1e-12·max|K| (far below DEGENERATE_RTOL), so LAPACK returns a different
    # basis inside each repeated eigenspace; the canonical basis must not depend on it.
    def system(order):
        return four_mount_body(height, kx=KX, ky=KX, a=HALF_X, b=HALF_X,
                               inertia=(I_XX, I_XX, I_ZZ), order=order)

    reference = solve_modes(system((0, 1, 2, 3)))
    lam = reference.eigenvalues
    gaps = np.diff(lam) / lam.max()
    assert np.sum(gaps <= DEGENERATE_RTOL) == 2  # two exactly repeated pairs
    assert 1e-12 * 10 < DEGENERATE_RTOL
    rng = np.random.default_rng(7)
    for _ in range(20):
        s = system(tuple(rng.permutation(4)))
        k = _perturbed(stiffness_matrix(s), rng, 1e-12)
        modes = solve_modes(s, k)
        assert modes.names == reference.names
        assert modes.dominant_dofs == reference.dominant_dofs
        assert np.abs(modes.kef - reference.kef).max() < 1e-6
        assert np.abs(modes.shapes - reference.shapes).max() < 1e-6 * np.abs(modes.shapes).max()
    # declaration order decides inside a cluster: x before y, rx before ry
    dom = reference.dominant_dofs
    assert dom.index("engine.x") < dom.index("engine.y")
    assert dom.index("engine.rx") < dom.index("engine.ry")


def test_canonical_cluster_basis_is_still_an_eigenbasis():
    s = four_mount_body(-0.15, kx=KX, ky=KX, a=HALF_X, b=HALF_X, inertia=(I_XX, I_XX, I_ZZ))
    m, k = s.mass_matrix(), stiffness_matrix(s)
    modes = solve_modes(s)
    phi, lam = modes.shapes, modes.eigenvalues
    assert phi.T @ m @ phi == pytest.approx(np.eye(6), abs=1e-12)
    residual = k @ phi - m @ phi * lam
    assert np.abs(residual).max() <= 1e-10 * np.abs(k).max() * np.abs(phi).max()


def test_identical_wheels_keep_their_names_whatever_the_declaration_order():
    # two identical wheels on identical tyres: one exactly repeated eigenvalue, and each mode of
    # the canonical basis is one wheel (KEF 100 %), named after it
    def system(names):
        bodies = tuple(Body(n, 30.0, (0.0, y, 0.3), DIAG, ("z",)) for n, y in names)
        tyres = tuple(Element(f"tyre_{b.name}", b.name, None, b.cg, (1.0, 1.0, 2e5))
                      for b in bodies)
        return System(bodies, tyres)

    rng = np.random.default_rng(3)
    results = []
    for names in ((("wheel_FL", 0.7), ("wheel_FR", -0.7)), (("wheel_FR", -0.7), ("wheel_FL", 0.7))):
        s = system(names)
        for _ in range(5):
            modes = solve_modes(s, _perturbed(stiffness_matrix(s), rng, 1e-12))
            by_name = {name: (round(float(f), 9), {lab: round(float(modes.kef[i, j]), 6)
                                                   for i, lab in enumerate(modes.dof_labels)})
                       for j, (name, f) in enumerate(zip(modes.names, modes.frequencies_hz,
                                                         strict=True))}
            results.append(by_name)
            # declaration order decides the order inside the cluster
            assert modes.names == [f"{n.replace('_', ' ')} vertical" for n, _ in names]
    assert all(r == results[0] for r in results)
    assert results[0]["wheel FL vertical"][1] == {"wheel_FL.z": 100.0, "wheel_FR.z": 0.0}


def test_kinetic_energy_fractions_use_the_full_mass_matrix():
    # independent computation: one shape, a mass matrix with a product of inertia
    m = np.array([[2.0, 0.5], [0.5, 1.0]])
    phi = np.array([[1.0], [-1.0]])
    # Mφ = (1.5, −0.5), so φ_i (Mφ)_i = (1.5, 0.5) of 2.0: 75 % and 25 % (the diagonal of M
    # alone would give 2 and 1 of 3: 66.7 % and 33.3 %)
    assert kinetic_energy_fractions(m, phi)[:, 0] == pytest.approx([75.0, 25.0], rel=1e-12)


def test_nearly_repeated_soft_modes_keep_their_own_eigenvectors():
    # four identical mounts yawed 45° at (±a, ±b, 0), u = kh(1 + ε), v = kh, w = 3200 kh: the
    # horizontal block is K_xy = 4·[[kh(1 + ε/2), kh·ε/2], [kh·ε/2, kh(1 + ε/2)]] (A diag(u, v)
    # Aᵀ summed over the mounts, A a 45° yaw), so the two translation modes are x ± y, each
    # 50 % x and 50 % y, with ω² = 4kh(1 + ε)/m and 4kh/m: a relative gap ε, far above
    # round-off, in a model whose frequencies span 80×. Neither is repeated.
    kh, eps = 1.0e4, 1.0e-4
    body = Body("engine", M_BODY, CG, tuple(tuple(r) for r in np.diag((I_XX, I_YY, I_ZZ))))
    corners = [(HALF_X, HALF_Y), (-HALF_X, HALF_Y), (-HALF_X, -HALF_Y), (HALF_X, -HALF_Y)]
    mounts = tuple(Element(f"m{i}", "engine", None, (CG[0] + x, CG[1] + y, CG[2]),
                           (kh * (1 + eps), kh, 3200 * kh), (0.0, 0.0, math.radians(45)))
                   for i, (x, y) in enumerate(corners))
    s = System((body,), mounts)
    modes = solve_modes(s)
    f = modes.frequencies_hz
    assert f[:2] == pytest.approx([hz(4 * kh / M_BODY), hz(4 * kh * (1 + eps) / M_BODY)],
                                  rel=1e-12)
    assert f.max() / f.min() > 80
    assert modes.kef[:2, :2] == pytest.approx(np.full((2, 2), 50.0), abs=1e-6)
    # each mode is its own eigenvector to round-off
    k, m = stiffness_matrix(s), s.mass_matrix()
    residual = k @ modes.shapes - m @ modes.shapes * modes.eigenvalues
    assert np.abs(residual).max() <= 1e-12 * np.abs(k).max() * np.abs(modes.shapes).max()
