"""The model-mismatch robots (robots/mismatch.py): the nominal kinematics bit for bit, other
dynamics (not a scalar multiple of M), checked independently (pymunk for the 3R, the AKB link
table and finite differences for the PUMA), and the same numbers on both engines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ikgym.benchmarks.paths import batch
from ikgym.benchmarks.paths.batch import Row, run_rows
from ikgym.benchmarks.paths.closed import load_paths, robot_name
from ikgym.benchmarks.paths.path_env import make_path_env
from ikgym.envs import DynamicEnv
from ikgym.envs.pymunk_arm import PymunkPlanarArm
from ikgym.fitting import Box, fit
from ikgym.inverses import dynamically_consistent_inverse
from ikgym.robots import ROBOTS, PlanarArm, Puma560, make_robot
from ikgym.robots import mismatch as P
from ikgym.robots.akb import (
    AKB_BODIES,
    akb_link_inertia,
    akb_link_potential,
    perturbed_coefficients,
    wrist_point_inertia,
    wrist_point_potential,
)
from ikgym.robots.compiled import planar_dynamics, puma_dynamics

PAIRS = {"planar3r-mismatch": "planar3r", "puma560-mismatch": "puma560"}
RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


@pytest.fixture(scope="module", params=list(PAIRS))
def pair(request):
    """(mismatch robot, its nominal robot)."""
    return make_robot(request.param), make_robot(PAIRS[request.param])


def configurations(n: int, count: int = 64, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (count, n))


def test_make_robot_lists_and_names_the_mismatch_robots():
    for name, nominal in PAIRS.items():
        assert name in ROBOTS and nominal in ROBOTS
        robot = make_robot(name)
        assert repr(robot) != repr(make_robot(nominal))  # the caches keyed by repr tell them apart
        assert robot_name(robot) == name and robot_name(make_robot(nominal)) == nominal
    assert make_robot("planar3r-mismatch").masses.tolist() == [1.3, 0.8, 1.2]
    assert make_robot("planar3r-mismatch").payload == P.PLANAR3R_PAYLOAD == 0.5
    assert not make_robot("puma560-mismatch").printed and Puma560().printed


def test_kinematics_are_the_nominal_bit_for_bit(pair):
    robot, nominal = pair
    q = configurations(robot.n)
    assert (robot.n, robot.m, robot.joint_limits) == (nominal.n, nominal.m, nominal.joint_limits)
    for f in ("forward", "jacobian", "jacobian_derivative"):
        np.testing.assert_array_equal(getattr(robot, f)(q), getattr(nominal, f)(q), err_msg=f)
    a, b = robot.terms(q), nominal.terms(q)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.J, b.J)
    qd = configurations(robot.n, seed=1)
    np.testing.assert_array_equal(robot.terms(q, qd).Jdot_qd, nominal.terms(q, qd).Jdot_qd)
    for y in robot.forward(q[:8]):
        assert robot.reaches(y) == nominal.reaches(y)


def test_inertia_is_symmetric_positive_definite_and_no_multiple_of_the_nominal(pair):
    robot, nominal = pair
    q = configurations(robot.n, 512)
    M, M0 = robot.inertia(q), nominal.inertia(q)
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), rtol=0, atol=1e-13)
    assert np.linalg.eigvalsh(M).min() > 0.01  # measured: 0.050 (3R), 0.200 (PUMA, its M44)
    # the generalised eigenvalues of (M, M0) spread: M is no scalar multiple of M0 anywhere
    L = np.linalg.cholesky(M0)
    X = np.linalg.solve(L, np.swapaxes(np.linalg.solve(L, M), -1, -2))
    lam = np.linalg.eigvalsh(X)
    assert (lam[:, -1] / lam[:, 0]).min() > 1.2
    # so the dynamically consistent inverse differs, and the gravity torque too
    J = robot.jacobian(q)
    assert np.abs(dynamically_consistent_inverse(J, M)
                  - dynamically_consistent_inverse(J, M0)).max() > 0.05
    assert np.abs(robot.gravity(q) - nominal.gravity(q)).max() > 1.0


def test_planar_mismatch_is_the_scaled_rods_plus_a_point_mass_at_the_hand():
    """Independently of the payload's B tensor: a point mass at the task point adds
    m_p J^T J to M and m_p g (dy/dq) to D."""
    robot, q = make_robot("planar3r-mismatch"), configurations(3)
    rods = PlanarArm((1.0, 1.0, 1.0), (1.3, 0.8, 1.2))
    J = robot.jacobian(q)
    np.testing.assert_allclose(robot.inertia(q) - rods.inertia(q),
                               0.5 * np.swapaxes(J, -1, -2) @ J, rtol=0, atol=1e-13)
    np.testing.assert_allclose(robot.gravity(q) - rods.gravity(q), 0.5 * 9.81 * J[:, 1],
                               rtol=0, atol=1e-13)


@pytest.mark.parametrize("name", list(PAIRS))
def test_dynamics_match_finite_differences(name):
    """dM/dq, the Coriolis vector (Lagrangian: C q' = M' q' - 1/2 d/dq (q'^T M q')) from
    differences of M, for the terms only the mismatch robots have (s2 c2, c3, ...)."""
    robot, h = make_robot(name), 1e-6
    rng = np.random.default_rng(3)
    eye = np.eye(robot.n)
    for q, qd in zip(rng.uniform(-2, 2, (6, robot.n)), 3 * rng.normal(size=(6, robot.n)),
                     strict=True):
        dM = np.stack([(robot.inertia(q + h * e) - robot.inertia(q - h * e)) / (2 * h)
                       for e in eye], -1)
        np.testing.assert_allclose(robot.inertia_derivative(q), dM, atol=1e-8)
        grad = np.array([(qd @ robot.inertia(q + h * e) @ qd - qd @ robot.inertia(q - h * e) @ qd)
                         / (2 * h) for e in eye])
        np.testing.assert_allclose(robot.coriolis(q, qd), dM @ qd @ qd - 0.5 * grad, atol=1e-7)


def test_puma_coefficients_are_the_akb_bodies_scaled_plus_the_payload():
    """The literal coefficients are perturbed_coefficients' (to their rounding), and the model
    is the AKB link table's perturbation, printed + sum_b (s_b - 1) M_b + M_payload, up to what
    the printed model drops of the wrist (M14, and a q4-dependent 1e-5 kg m^2)."""
    inertia, gravity = perturbed_coefficients(P.PUMA_LINK_SCALE, P.PUMA_PAYLOAD)
    np.testing.assert_allclose(P.PUMA_MISMATCH_INERTIA, inertia, rtol=0, atol=5.1e-7)
    np.testing.assert_allclose(P.PUMA_MISMATCH_GRAVITY, gravity, rtol=0, atol=5.1e-7)
    robot, q = make_robot("puma560-mismatch"), configurations(4, 256)
    bodies = [sum(akb_link_inertia(q, i) for i in links) for links in AKB_BODIES]
    exact = (Puma560().inertia(q) + P.PUMA_PAYLOAD * wrist_point_inertia(q)
             + sum((s - 1) * Mb for s, Mb in zip(P.PUMA_LINK_SCALE, bodies, strict=True)))
    gap = np.abs(robot.inertia(q) - exact).max(axis=0)
    assert gap[:3, :3].max() < 2e-5 and gap[3, 3] < 1e-5  # rounding and the wrist's q4 term
    assert gap[0, 3] < 0.2 * 1.7e-3  # the wrist's coupling to joint 4, as printed: none
    # the gravity torque is the gradient of the perturbed potential
    h, eye = 1e-6, np.eye(4)

    def potential(x):
        V = P.PUMA_PAYLOAD * wrist_point_potential(x)
        for s, links in zip(P.PUMA_LINK_SCALE, AKB_BODIES, strict=True):
            V = V + (s - 1) * sum(akb_link_potential(x, i) for i in links)
        return V

    dV = np.stack([(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in eye], -1)
    np.testing.assert_allclose(robot.gravity(q) - Puma560().gravity(q), dV, atol=1e-5)


def test_the_payload_at_the_wrist_centre_is_a_point_mass_there():
    """wrist_point_inertia from the AKB frames against m Jv^T Jv of the drawn wrist centre
    (Puma560.skeleton), differentiated numerically."""
    puma, q, h = Puma560(), configurations(4, 16), 1e-6
    Jv = np.stack([(puma.skeleton(q + h * e)[:, 3] - puma.skeleton(q - h * e)[:, 3]) / (2 * h)
                   for e in np.eye(4)], -1)
    np.testing.assert_allclose(wrist_point_inertia(q, 2.0), 2.0 * np.swapaxes(Jv, -1, -2) @ Jv,
                               atol=1e-9)


def test_a_puma_whose_inertia_is_not_positive_definite_is_refused():
    bad = list(P.PUMA_MISMATCH_INERTIA)
    bad[20] = -0.1  # M44
    with pytest.raises(ValueError, match="not positive definite"):
        Puma560(inertia=bad)
    with pytest.raises(ValueError, match="^inertia must be 21 coefficients"):
        Puma560(inertia=bad[:20])
    with pytest.raises(ValueError, match="^payload must be a mass"):
        PlanarArm(payload=-1.0)


# -- the 3R against pymunk (the method of tests/test_pymunk_3r.py) ------------------------------
SAMPLE_DT, SAMPLES = 0.05, 20


def _model_path(robot, q0, qd0, tau):
    n = robot.n
    sol = solve_ivp(lambda _t, x: np.concatenate([x[n:], robot.acceleration(x[:n], x[n:], tau)]),
                    (0.0, SAMPLE_DT * SAMPLES), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=1e-10, atol=1e-10, t_eval=SAMPLE_DT * np.arange(1, SAMPLES + 1))
    assert sol.success, sol.message
    return sol.y[:n].T


def _pymunk_path(robot, q0, qd0, tau, h):
    arm = PymunkPlanarArm(robot.lengths, robot.masses, robot.g, q0, qd0,
                          substeps=round(SAMPLE_DT / h), payload=robot.payload)
    out = []
    for _ in range(SAMPLES):
        arm.step(SAMPLE_DT, tau)
        out.append(arm.q)
    return np.array(out)


@pytest.mark.parametrize(("q0", "qd0", "tau"), [
    ((0.3, 0.5, 0.7), (0.5, -1.0, 1.5), (0.0, 0.0, 0.0)),
    ((-np.pi / 2, 0.2, -0.3), (0.0, 1.5, -2.0), (3.0, -1.0, 0.5)),
])
def test_planar_mismatch_matches_pymunk(q0, qd0, tau):
    """pymunk (the payload folded into the last body) converges to the model at first order,
    and its Richardson extrapolation lands close: what a wrong payload term would not do."""
    robot = make_robot("planar3r-mismatch")
    q0, qd0, tau = np.array(q0), np.array(qd0), np.array(tau)
    exact = _model_path(robot, q0, qd0, tau)
    coarse, fine = (_pymunk_path(robot, q0, qd0, tau, h) for h in (2e-4, 1e-4))
    e_coarse, e_fine = np.abs(coarse - exact).max(), np.abs(fine - exact).max()
    assert e_fine < 2e-2 and 1.9 < e_coarse / e_fine < 2.1
    assert np.abs(2 * fine - coarse - exact).max() < 1e-3
    # the nominal model is far off the perturbed plant's motion
    assert np.abs(_model_path(make_robot("planar3r"), q0, qd0, tau) - exact).max() > 0.05


def test_pymunk_holds_the_mismatch_arm_with_its_gravity_torque():
    robot, q0 = make_robot("planar3r-mismatch"), np.array([0.3, 0.5, 0.7])
    arm = PymunkPlanarArm(robot.lengths, robot.masses, q0=q0, substeps=100,
                          payload=robot.payload)
    arm.step(0.5, robot.gravity(q0))
    assert np.abs(arm.q - q0).max() < 1e-6 and np.abs(arm.qd).max() < 1e-6


# -- the compiled engine ----------------------------------------------------------------------
@pytest.mark.parametrize("name", list(PAIRS))
def test_compiled_model_equals_numpy(name):
    """The robot kernel with the robot's parameters (the same kernel as the nominal's)."""
    robot = make_robot(name)
    kind, (P1, P2, P3, P4) = robot.compiled_model()
    assert kind == make_robot(PAIRS[name]).compiled_model()[0]
    n, m = robot.n, robot.m
    rng = np.random.default_rng(5)
    for q, qd in zip(rng.uniform(-3, 3, (20, n)), 4 * rng.normal(size=(20, n)), strict=True):
        y, J, M, Jdq, bias = np.empty(m), np.empty((m, n)), np.empty((n, n)), np.empty(m), \
            np.empty(n)
        if kind == 0:
            planar_dynamics(q, qd, P1, P2, P3, P4, y, J, M, Jdq, bias, np.empty((2 * n + 2, n)))
        else:
            puma_dynamics(q, qd, P1, y, J, M, Jdq, bias, np.empty(64))
        ref = robot.terms(q, qd)
        for got, want, what in ((y, ref.y, "y"), (J, ref.J, "J"), (M, ref.M, "M"),
                                (Jdq, ref.Jdot_qd, "J'q'"), (bias, ref.bias, "bias")):
            np.testing.assert_allclose(got, want, rtol=0,
                                       atol=1e-12 * max(1.0, np.abs(want).max()), err_msg=what)


def _same_rollout(fast, slow, steps: int, seed: int = 0):
    """Rows of the compiled step equal the numpy path's to 1e-12 (the state copied over after
    each step, as in test_compiled_arms)."""
    assert fast.unwrapped.core.engine == "numba" and slow.unwrapped.core.engine == "numpy"
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        a = rng.uniform(-1, 1, fast.action_space.shape)
        (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) = fast.step(a), slow.step(a)
        np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r1, r2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(i1["leakage"], i2["leakage"], rtol=1e-11, atol=1e-12)
        assert (te1, tr1) == (te2, tr2)
        for key in ("q", "qd", "t"):
            setattr(slow.unwrapped.core, key, getattr(fast.unwrapped.core, key).copy())


@pytest.mark.parametrize("name", list(PAIRS))
def test_path_env_runs_compiled_and_equals_numpy(name):
    """A path-cycle env of the mismatch robot on a published held-out path of the nominal's
    (the kinematics are the same, so the path stays valid), inverse dc (M matters)."""
    path = load_paths(RESULTS / f"heldout_paths_{PAIRS[name]}_shifted.json", PAIRS[name])[0]
    fast, slow = (make_path_env(name, "dc", path=path, kernel=k) for k in ("numba", "numpy"))
    (o1, _), (o2, _) = fast.reset(seed=3), slow.reset(seed=3)
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
    _same_rollout(fast, slow, 12)


@pytest.mark.parametrize("name", list(PAIRS))
def test_dynamic_env_runs_compiled_and_equals_numpy(name):
    """The dynamic env (M, Coriolis and gravity in the step) on both engines."""
    fast, slow = (DynamicEnv(name, "dc", "hold", kernel=k) for k in ("numba", "numpy"))
    (o1, _), (o2, _) = fast.reset(seed=3), slow.reset(seed=3)
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-12)
    _same_rollout(fast, slow, 10)


def test_run_rows_runs_the_mismatch_robot_compiled(monkeypatch):
    """The vector path runner: compiled; under the nominal Ritz map the joint paths are the
    nominal robot's bit for bit (ej is kinematic) and only the leakage, measured in the true
    plant's M, differs."""
    engines = []
    made = batch.make_vector_env

    def spy(*args, **kwargs):
        env = made(*args, **kwargs)
        engines.append(env.engine)
        return env

    monkeypatch.setattr(batch, "make_vector_env", spy)
    paths = load_paths(RESULTS / "heldout_paths_planar3r_shifted.json", "planar3r")[:3]
    ritz = fit(make_robot("planar3r"), "linear", Box.cube(3), tol=1e-4).map
    rows = [Row(p) for p in paths]
    true = run_rows(make_robot("planar3r-mismatch"), rows, 1, ritz_map=ritz, trace=True)
    nominal = run_rows(make_robot("planar3r"), rows, 1, ritz_map=ritz, trace=True)
    assert engines and set(engines) == {"numba"}
    for a, b in zip(true, nominal, strict=True):
        np.testing.assert_array_equal(a["q"], b["q"])
        assert a["leakage"] != pytest.approx(b["leakage"], rel=1e-3)


def test_the_backends_simulate_the_perturbed_plant_or_refuse_it():
    """pymunk's arm carries the 3R's payload; MuJoCo's AKB PUMA is the printed model's twin, so
    the perturbed PUMA is refused rather than simulated as the nominal."""
    env = DynamicEnv("planar3r-mismatch", "dc", "hold", backend="pymunk", kernel="numpy")
    env.reset(seed=0)
    sim = env.core.sim
    assert sim is not None and sim.payload == 0.5 and sim.masses.tolist() == [1.3, 0.8, 1.2]
    pytest.importorskip("mujoco")
    with pytest.raises(ValueError, match="printed"):
        DynamicEnv("puma560-mismatch", "dc", "hold", backend="mujoco", kernel="numpy")


def test_a_path_agent_trains_on_its_own_plant_only(tmp_path):
    """``ikgym train-paths --plant``: the plant must be the robot's mismatch variant (the same
    kinematics), checked before anything trains or is written."""
    from ikgym.benchmarks.rl.generalize import train_path_agent

    with pytest.raises(ValueError, match="planar3r-mismatch, not 'puma560-mismatch'"):
        train_path_agent("planar3r", plant="puma560-mismatch", out=tmp_path / "agents")
    assert not (tmp_path / "agents").exists()
