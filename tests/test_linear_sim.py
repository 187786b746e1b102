"""Exact-ZOH modal simulation of the full linear plant vs python-control."""
import control
import numpy as np
import pytest

from flexctl.dynamics import LinearModalSimulator
from flexctl.plant import full_plant


@pytest.fixture(scope="module")
def plant(seed_modal):
    return full_plant(seed_modal, outputs=("theta1", "theta2", "tip", "tip_deflection"))


def _rel(a, b):
    return np.abs(a - b).max(axis=0) / np.abs(b).max(axis=0)


def test_404_states_agree_with_forced_response_step_input(seed_modal, plant):
    # a constant input is held exactly by both (forced_response interpolates linearly)
    dt, K = 1e-3, 1500
    assert plant.nstates == 404
    sim = LinearModalSimulator(seed_modal, dt, outputs=plant.output_labels)
    U = np.tile([1e-2, -4e-3], (K, 1))
    y = sim.simulate(U).y
    ref = control.forced_response(plant, np.arange(K) * dt, U.T).outputs.T
    assert _rel(y, ref).max() < 1e-8


def test_random_zoh_input_and_initial_state_vs_sampled_system(seed_modal, plant):
    dt, K = 5e-4, 1200
    rng = np.random.default_rng(1)
    U = rng.normal(size=(K, 2)) * 1e-2
    x0 = rng.normal(size=404) * 1e-5
    sim = LinearModalSimulator(seed_modal, dt, outputs=plant.output_labels)
    res = sim.simulate(U, x0)
    ref = control.forced_response(control.sample_system(plant, dt, "zoh"), np.arange(K) * dt, U.T, X0=x0)
    assert _rel(res.y, ref.outputs.T).max() < 1e-8
    # step-by-step use (closed loop) gives the same samples
    sim.reset(x0)
    ys = [sim.output()] + [sim.step(u) for u in U[:-1]]
    assert _rel(np.array(ys), res.y).max() < 1e-12


def test_statespace_input_modal_and_general_paths(plant):
    dt, K = 1e-3, 400
    U = np.random.default_rng(2).normal(size=(K, 2)) * 1e-2
    fast = LinearModalSimulator(plant, dt)
    assert fast.modal
    sel = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]             # a 12-state reduced plant, mixed by a similarity
    small = control.ss(plant.A[np.ix_(sel, sel)], plant.B[sel], plant.C[:, sel], plant.D)
    Tm = np.random.default_rng(3).normal(size=(12, 12)) + 4 * np.eye(12)
    mixed = control.similarity_transform(small, Tm)
    gen = LinearModalSimulator(mixed, dt)
    assert not gen.modal
    ref = control.forced_response(control.sample_system(mixed, dt, "zoh"), np.arange(K) * dt, U.T).outputs.T
    assert _rel(gen.simulate(U).y, ref).max() < 1e-8
    ref_full = control.forced_response(control.sample_system(plant, dt, "zoh"), np.arange(K) * dt, U.T).outputs.T
    assert _rel(fast.simulate(U).y, ref_full).max() < 1e-8


def _blocks_system(zetas, rate_outputs):
    """Rigid + modes of damping ``zetas`` (over/critically damped included), two inputs."""
    blocks = [np.array([[0.0, 1.0], [0.0, 0.0]])] + [
        np.array([[0.0, 1.0], [-w * w, -2 * z * w]]) for w, z in zip(2 * np.pi * np.array([3.0, 12.0, 40.0]), zetas)]
    k = len(blocks)
    A = np.zeros((2 * k, 2 * k))
    for i, b in enumerate(blocks):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = b
    B = np.zeros((2 * k, 2))
    rng = np.random.default_rng(8)
    B[1::2] = rng.normal(size=(k, 2))
    C = rng.normal(size=(3, 2 * k))
    if not rate_outputs:
        C[:, 1::2] = 0.0
    return control.ss(A, B, C, rng.normal(size=(3, 2)) * 0.1)


@pytest.mark.parametrize("zetas, rates", [((0.02, 1.0, 2.0), False), ((0.02, 1.0, 2.0), True),
                                          ((0.05, 0.3, 0.01), True)])
def test_every_block_class_and_rate_outputs_vs_sampled_system(zetas, rates):
    """Critically (zeta = 1) and over-damped (zeta = 2) modes, outputs reading z': the modal path
    (blocks stepped exactly) against python-control's dense ZOH, over 3 chunks plus a remainder."""
    dt, K = 1e-3, 3 * 64 + 17
    G = _blocks_system(zetas, rates)
    sim = LinearModalSimulator(G, dt)
    assert sim.modal
    rng = np.random.default_rng(9)
    U, x0 = rng.normal(size=(K, 2)), rng.normal(size=G.nstates)
    res = sim.simulate(U, x0)
    ref = control.forced_response(control.sample_system(G, dt, "zoh"), np.arange(K) * dt, U.T, X0=x0)
    assert _rel(res.y, ref.outputs.T).max() < 1e-12
    np.testing.assert_allclose(res.x_final, _final_state(G, dt, U, x0),
                               rtol=1e-11, atol=1e-12 * np.abs(res.x_final).max())
    sim.reset(x0)
    ys = [sim.output(U[0])] + [sim.step(u) + sim.D @ v for u, v in zip(U[:-1], U[1:])]
    assert _rel(np.array(ys), res.y).max() < 1e-12


def _final_state(G, dt, U, x0):
    Gd = control.sample_system(G, dt, "zoh")
    x = x0
    for u in U:
        x = Gd.A @ x + Gd.B @ u
    return x


def test_rejects_bad_arguments(seed_modal):
    with pytest.raises(ValueError, match="dt"):
        LinearModalSimulator(seed_modal, 0.0)
    with pytest.raises(TypeError):
        LinearModalSimulator(np.eye(2), 1e-3)
