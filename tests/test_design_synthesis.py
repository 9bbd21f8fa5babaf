"""γ-iteration synthesis (§7.5): γ vs an independent H∞ norm, structure of the controllers,
fast-mode removal, discretisation."""
import control
import numpy as np
import pytest
import slycot

from obm_control.design import plants, synthesis as syn, weights as W

ONE = control.ss([], [], [], [[1.0]])


@pytest.fixture(scope="module")
def designs():
    return {n: syn.design_siso(n) for n in syn.CONTROLLER_NAMES}


def sigma_max(sys, w):
    return np.linalg.norm(np.atleast_2d(np.asarray(sys(1j * w))), 2)


def hinf_norm_bruinsma(sys, tol=1e-7):
    """Independent H∞ norm (D = 0): Boyd–Balakrishnan / Bruinsma–Steinbuch Hamiltonian iteration."""
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    assert np.abs(D).max() < 1e-12
    cand = np.concatenate([[0.0], np.abs(np.linalg.eigvals(A)), np.logspace(-3, 4, 50)])
    lb = max(sigma_max(sys, w) for w in cand)
    for _ in range(50):
        g = (1 + 2 * tol) * lb
        H = np.block([[A, B @ B.T / g], [-C.T @ C / g, -A.T]])
        lam = np.linalg.eigvals(H)
        om = np.sort(np.abs(lam[np.abs(lam.real) < 1e-6 * np.maximum(1.0, np.abs(lam))].imag))
        if om.size < 2:
            return lb
        new = max(sigma_max(sys, w) for w in 0.5 * (om[:-1] + om[1:]))
        if new <= lb * (1 + tol):
            return lb
        lb = new
    return lb


def weighted_closed_loop(d):
    """[ws S; −wu K S] (·[1, wn] for configuration 2) built from the loop transfer functions."""
    P, ws, wu = plants.virtual_plant(d.F), W.ws_for_model(d.model), W.wu()
    S = control.feedback(ONE, P * d.K)
    z = control.append(ws * S, -(wu * d.K * S)) * control.ss([], [], [], [[1.0], [1.0]])
    if d.config == "2":
        z = z * (control.ss([], [], [], [[1.0, 1.0]]) * control.append(ONE, W.wn()))
    return z


@pytest.mark.parametrize("name", syn.CONTROLLER_NAMES)
def test_gamma_is_the_closed_loop_hinf_norm(designs, name):
    d = designs[name]
    cl = weighted_closed_loop(d)
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    assert d.gamma == pytest.approx(hinf_norm_bruinsma(cl), rel=1e-5)
    assert d.gamma_opt < d.gamma <= d.gamma_bound * (1 + 1e-9)
    g = (1 + syn.DEFAULT_MARGIN) * d.gamma_opt           # rounded up to 4 significant digits
    assert g <= d.gamma_bound < g + 10.0 ** (np.floor(np.log10(g)) - 3) and float(f"{d.gamma_bound:.4g}") == d.gamma_bound


@pytest.mark.parametrize("name", ["K12", "K21"])
def test_gamma_opt_is_near_optimal(name):
    """No admissible central controller 1 % below γ_opt (sb10ad raises); one exists 1 % above."""
    config, model = syn.parse_name(name)
    P = syn.CONFIGS[config](model)
    g = syn.gamma_iteration(P)
    K, _ = syn.central_controller(P, 1.01 * g)
    assert K.nstates == P.nstates
    with pytest.raises(slycot.exceptions.SlycotError):
        syn.central_controller(P, 0.99 * g)


def test_orders_and_fast_poles(designs):
    orders = {n: d.order for n, d in designs.items()}
    assert orders == {"K11": 6, "K12": 8, "K13": 8, "K21": 7, "K22": 9, "K23": 9}
    for d in designs.values():
        assert d.removed_poles.size == 0
        assert np.abs(d.poles()).max() < np.pi / d.Ts     # realisable at 100 Hz (docs/hinf.md)


@pytest.mark.parametrize("name", syn.CONTROLLER_NAMES)
def test_structure_of_controllers_7_5(designs, name):
    """ws poles ⊂ K poles; plant and wu poles ⊂ K zeros (rel. 1e-6). The wn pole −37π is only
    approached by a zero (rel. 7–10 %): a deviation from the spec's claim, see docs/hinf.md."""
    d = designs[name]
    poles, zeros = d.poles(), d.zeros()
    for p in W.ws_poles(W.oscillation_frequencies(d.model)):
        assert np.min(np.abs(poles - p)) <= 1e-6 * abs(p)
    for p in [*np.roots([1, 24, 66]), -1e3]:
        assert np.min(np.abs(zeros - p)) <= 1e-6 * abs(p)
    if d.config == "2":
        rel = np.min(np.abs(zeros - (-37 * np.pi))) / (37 * np.pi)
        assert 0.01 < rel < 0.12
    chk = syn.structural_check(d)
    assert max(chk["ws_poles_in_K_poles"].values()) < 1e-6


@pytest.mark.parametrize("name", ["K11", "K22"])
def test_discrete_controller_stable_and_matches(designs, name):
    d = designs[name]
    assert d.Kd.dt == d.Ts == 0.01
    rho = np.abs(np.linalg.eigvals(d.Kd.A))
    assert rho.max() < 1.0
    # FOH maps poles exactly: z = exp(λ Ts)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(d.Kd.A)),
                               np.sort_complex(np.exp(d.poles() * d.Ts)), rtol=1e-9, atol=1e-12)
    assert np.abs(syn.discrete_loop_poles(d.Kd)).max() < 0.98
    wN = np.pi / d.Ts
    ch = syn.design_checks(d)
    assert ch["match_rel_err_max_to_wN_over_10"] < 0.03
    assert ch["match_gain_db_max_to_wN_over_2"] < 2.5
    assert ch["match_phase_deg_max_to_wN_over_2"] < 2.0
    assert ch["match_gain_db_max_to_0.9wN"] < 12.0           # FOH droop near Nyquist (docs)
    assert ch["nyquist_rad_s"] == pytest.approx(wN)


def test_remove_fast_modes_residualises():
    d = syn.design_siso("K22", margin=0.01)          # 1 % margin leaves a pole near −2000 rad/s
    assert d.removed_poles.size == 1 and d.removed_poles[0].real < -1500
    assert d.order == 8
    full = -syn.central_controller(syn.CONFIGS["2"]("double"), d.gamma_bound)[0]
    for w in (0.05, 1.0, 10.0):                       # low-frequency response kept
        assert complex(d.K(1j * w)) == pytest.approx(complex(full(1j * w)), rel=2e-2 * max(w / 10, 0.01))
    # exact DC gain on a stable random system
    rng = np.random.default_rng(1)
    A = np.diag([-1.0, -3.0, -5000.0]) + 0.1 * rng.standard_normal((3, 3))
    sys = control.ss(A, rng.standard_normal((3, 1)), rng.standard_normal((1, 3)), [[0.3]])
    red, removed = syn.remove_fast_modes(sys, 100.0)
    assert red.nstates == 2 and removed.size == 1
    assert complex(red(0.0)) == pytest.approx(complex(sys(0.0)), rel=1e-10)


def test_parse_name():
    assert syn.parse_name("K23") == ("2", "bretschneider")
    with pytest.raises(ValueError, match="K11"):
        syn.parse_name("K1b2")


def test_round_up_sig():
    assert syn.round_up_sig(0.5342859774827957) == 0.5343
    assert syn.round_up_sig(0.5343) == 0.5343 and syn.round_up_sig(1.0) == 1.0
    assert syn.round_up_sig(0.09999999) == 0.1 and syn.round_up_sig(123456.0) == 123500.0


def test_ss_balance_keeps_the_transfer_function_and_scales_the_realisation():
    """Balancing K22 (an unbalanced realisation: a random diagonal similarity of 10^±4 applied first)
    changes its frequency response by no more than the badly scaled input's own rounding (1e-8), and brings the spread of the
    off-diagonal magnitudes of [A B; C 0] down by orders of magnitude; T is a power of two per state."""
    import control
    d = syn.design_siso("K22")
    K = d.K
    t = 10.0 ** np.random.default_rng(0).uniform(-4, 4, K.nstates)
    Ku = control.ss(np.diag(1 / t) @ K.A @ np.diag(t), np.diag(1 / t) @ K.B, K.C @ np.diag(t), K.D)
    Kb = syn.ss_balance(Ku)
    w = np.logspace(-2, 2.5, 200)
    a, b = np.asarray(Ku(1j * w)).ravel(), np.asarray(Kb(1j * w)).ravel()
    assert np.max(np.abs(a - b) / np.abs(a)) < 1e-8

    def decades(S):
        M = np.block([[np.asarray(S.A), np.asarray(S.B)], [np.asarray(S.C), np.zeros((1, 1))]])
        v = np.abs(M[(M != 0) & ~np.eye(M.shape[0], dtype=bool)])
        return np.log10(v.max() / v.min())
    assert decades(Kb) < decades(Ku) - 4
    bu, bb = np.asarray(Ku.B).ravel(), np.asarray(Kb.B).ravel()
    nz = bu != 0
    assert np.allclose(np.log2(bu[nz] / bb[nz]), np.round(np.log2(bu[nz] / bb[nz])))
