"""The motion constraints as one table (uav_secrecy.motion): every back end derives its rows from it, refuses a row
it cannot take in one line, and takes a new row family of an existing form without any code of its own; the fast
back end's kernels (row layout, derivatives, the energy row's border and climb slacks) against finite differences and
a dense solve; the endpoint form."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uav_secrecy import load_scenario
from uav_secrecy.initial import (MissionInfeasibleError, check_feasibility, fly_hover_fly, least_energy_j,
                                 shortest_feasible_duration, straight_line)
from uav_secrecy.mobile import solve_mobile
from uav_secrecy.motion import MotionTable, Row, SlotLinear
from uav_secrecy.power import optimal_power
from uav_secrecy.problem import LENGTH_UNIT_M, TrajectoryProblem
from uav_secrecy.scenario import ScenarioError
from uav_secrecy.trajectory import fast
from uav_secrecy.trajectory.feasibility import within_budget

_NO_ROWS = np.zeros((0, 3))   # the kernels' jammer node-row gradients: none without a jammer


def _problem(mode="non-colluding", **over):
    return TrajectoryProblem.from_scenario(load_scenario("paper").with_overrides(over) if over else
                                           load_scenario("paper"), mode=mode)


def _independent_violations(pb, traj):
    """Eqs. (13)-(14), the 2D altitude and the endpoint written out directly (metres)."""
    L = LENGTH_UNIT_M
    path = np.vstack([pb.start, traj] + ([] if pb.final_at_end else [pb.end]))
    d = np.diff(path, axis=0)
    out = {"speed_m": (np.hypot(d[:, 0], d[:, 1]) - pb.max_step).max() * L,
           "climb_m": (d[:, 2] - pb.max_climb).max() * L, "descent_m": (-d[:, 2] - pb.max_descent).max() * L,
           "altitude_min_m": (pb.z_min - traj[:, 2]).max() * L, "altitude_max_m": (traj[:, 2] - pb.z_max).max() * L}
    free = traj[:-1] if pb.final_at_end else traj
    if pb.fixed_altitude is not None:
        out["fixed_altitude_m"] = np.abs(free[:, 2] - pb.fixed_altitude).max() * L
    if pb.final_at_end:
        out["endpoint_m"] = np.abs(traj[-1] - pb.end).max() * L
    return out


@pytest.mark.parametrize("over, fixed", [({}, None), ({}, 200.0), ({"mission.final_waypoint_at_end": True}, None),
                                         ({"mission.final_waypoint_at_end": True}, 200.0)])
def test_violations_match_the_equations(over, fixed):
    sc = load_scenario("paper").with_overrides(over) if over else load_scenario("paper")
    pb = TrajectoryProblem.from_scenario(sc, fixed_altitude_m=fixed)
    rng = np.random.default_rng(0)
    for _ in range(20):
        traj = fly_hover_fly(pb) + rng.normal(0.0, 0.05, (pb.num_slots, 3)) * rng.integers(0, 2)
        got, want = pb.violations(traj), _independent_violations(pb, traj)
        assert set(got) == set(want)
        for key in want:
            assert got[key] == pytest.approx(want[key], rel=1e-12, abs=1e-12), key


def test_endpoint_form_flight_and_shortest_duration():
    sc = load_scenario("paper").with_overrides({"mission.final_waypoint_at_end": True})
    assert shortest_feasible_duration(sc) == 41.0 and shortest_feasible_duration(load_scenario("paper")) == 40.5
    pb = TrajectoryProblem.from_scenario(sc)
    assert pb.num_moves == pb.num_slots == 100 and pb.free_slots == 99
    for traj in (fly_hover_fly(pb), straight_line(pb)):
        assert np.array_equal(traj[-1], pb.end) and pb.is_feasible(traj, tol_m=1e-9)
    with pytest.raises(MissionInfeasibleError) as err:
        check_feasibility(sc.with_overrides({"mission.duration_s": 40.5}))
    assert "81 moves of 12.5 m cover 1012.5 m < 1025.0 m" in str(err.value) and "is 41 s" in str(err.value)
    for mode in ("non-colluding", "colluding"):
        res = solve_mobile(sc, mode=mode, duration_s=41.0, init="fhf")
        path = res.full_trajectory_m()
        assert np.array_equal(res.trajectory_m[-1], res.end_m) and len(path) == res.slots + 1
        assert np.max(np.hypot(*np.diff(path[:, :2], axis=0).T)) <= 12.5 + 1e-6


def test_results_without_the_extensions_keep_their_fields():
    res = solve_mobile(load_scenario("paper"), "fhf-adaptive", duration_s=41)
    d = res.to_dict()
    assert "propulsion_energy_j" not in d and "energy_budget_j" not in d and "final_waypoint_at_end" not in d


# -- a new row family of an existing form: no back-end code ---------------------------------------------------------- #
def _with_rows(pb: TrajectoryProblem, *rows: Row) -> TrajectoryProblem:
    """The problem with more rows in its table (the table is what every back end reads)."""
    t = pb.table
    out = dataclasses.replace(pb)
    out.__dict__["table"] = MotionTable(t.start, t.end, t.num_slots, t.rows + rows, at_end=t.at_end, scale=t.scale)
    return out


def test_a_geofence_row_is_taken_by_every_back_end():
    """A geofence ``x <= -50 m`` west of the central receiver (a slot-linear row on a horizontal coordinate) holds in
    the fast and the reference back ends' steps, in the projection and the feasibility check, with no back-end code."""
    pb = _problem()
    x_max = -50.0 / LENGTH_UNIT_M
    fence = SlotLinear("geofence_m", coef=np.array([1.0, 0.0, 0.0]), limit=x_max)
    pf = _with_rows(pb, fence)
    x = straight_line(pf)
    assert pf.is_feasible(x) and not pf.is_feasible(fly_hover_fly(pf))   # fly-hover-fly crosses the fence
    for _ in range(15):   # a few AO iterations on the fast back end: the plan runs into the fence
        p = optimal_power(*pf.gains(x), pf.average_power_w, pf.peak_power_w).power_w
        x = fast.sca_step(pf, x, p).trajectory
        assert pf.violations(x)["geofence_m"] <= 1e-6
    assert np.max(x[:, 0]) > x_max - 1e-4    # it binds
    p = optimal_power(*pf.gains(x), pf.average_power_w, pf.peak_power_w).power_w
    from uav_secrecy.trajectory import reference
    steps = {}
    for name, step in (("fast", fast.sca_step), ("reference", reference.sca_step)):
        out = step(pf, x, p)
        assert out.success and pf.is_feasible(out.trajectory), name
        assert pf.violations(out.trajectory)["geofence_m"] <= 1e-6
        steps[name] = out
    assert steps["fast"].surrogate_value == pytest.approx(steps["reference"].surrogate_value, rel=1e-6)
    from uav_secrecy.bounds.projection import project
    proj = project(pf, fly_hover_fly(pf))
    assert proj is not None and pf.violations(proj)["geofence_m"] <= 1e-6
    with pytest.raises(ScenarioError, match="^geofence_m: the certificate"):
        from uav_secrecy.bounds.geometry import check_rows
        check_rows(pf)


@dataclasses.dataclass(frozen=True, eq=False)
class _Separation(Row):
    """A row of a form no back end knows yet (issue #26's separation between two UAVs)."""

    form = "slot-pair"

    def residuals(self, moves, slots):
        return np.zeros(slots.shape[0])


def test_a_row_of_an_unknown_form_is_refused_in_one_line():
    pf = _with_rows(_problem(), _Separation("separation_m"))
    x = straight_line(pf)
    p = np.full(pf.num_slots, pf.average_power_w)
    from uav_secrecy.bounds.geometry import check_rows
    from uav_secrecy.bounds.projection import projection_qp
    from uav_secrecy.trajectory import reference
    for call in (lambda: fast.sca_step(pf, x, p), lambda: reference.sca_step(pf, x, p), lambda: check_rows(pf),
                 lambda: projection_qp(pf, x)):
        with pytest.raises(ScenarioError) as err:
            call()
        text = str(err.value)
        assert text.startswith("separation_m: the ") and "cannot take a slot-pair row" in text and "\n" not in text


def test_the_fast_back_end_refuses_a_move_row_on_both_axes():
    from uav_secrecy.motion import MoveLinear
    pf = _with_rows(_problem(), MoveLinear("glide_m", coef=np.array([0.1, 0.0, 1.0]), limit=1.0))
    x = straight_line(pf)
    with pytest.raises(ScenarioError, match="^glide_m: the fast back end's banded Newton matrix"):
        fast.sca_step(pf, x, np.ones(pf.num_slots))


# -- the fast kernels with the energy block -------------------------------------------------------------------------- #
def _kernel_state(budget_scale=1.05):
    from uav_secrecy.trajectory import fast_kernels as K
    sc = load_scenario("paper").with_overrides({"uav.propulsion": {}, "mission.duration_s": 5,
                                                "mission.end_m": [-280.0, 700.0, 170.0]})
    pb0 = TrajectoryProblem.from_scenario(sc)
    x = fly_hover_fly(pb0)
    pb = dataclasses.replace(pb0, energy_budget_j=pb0.energy_j(x) * budget_scale)
    p = optimal_power(*pb.gains(x), pb.average_power_w, pb.peak_power_w).power_w
    d = fast._Data(pb, x, p)
    Xi, oxy, oz = fast._interior(pb)
    lay, cf = fast.layout(pb, 2, oz)
    cf, eg = fast._energy_data(pb, lay, cf, x)
    N = pb.num_slots
    on = K.row_mask(lay, cf, N, 2, d.act, d.emode, oxy, oz)
    X0 = np.zeros((N, 4))
    X0[:, :3] = 0.7 * x + 0.3 * Xi
    K.init_epigraph(X0, x, d.act, d.Ec, d.G)
    M = on.size
    fb, dd, et = np.full(M, -1.0), np.zeros((N + 1, 3)), np.zeros((N + 1, 6))
    ex = (d.lc, d.rconst, d.Wr, d.law, d.apw, d.pnum, _NO_ROWS)   # the jammer's data (none here)
    U0 = fast._climb_slacks(lay, cf, X0, x, d, pb.start, pb.end, eg, on, fb, dd, et, ex)
    assert K.constraints(X0, U0, x, d.act, d.emode, d.Ec, d.G, pb.start, pb.end, lay, cf, eg, on, fb, dd, et, *ex)
    assert U0.size == N + 1     # a climb slack per move

    def rows(X, U):
        f, D, e = np.full(M, -1.0), np.zeros((N + 1, 3)), np.zeros((N + 1, 6))
        K.constraints(X, U, x, d.act, d.emode, d.Ec, d.G, pb.start, pb.end, lay, cf, eg, on, f, D, e, *ex)
        return f, D, e

    def jac(X, U):
        f, D, e = rows(X, U)
        J = np.zeros((M, 4 * N + U.size))
        for k in np.nonzero(on)[0]:
            w = np.zeros(M)
            w[k] = 1.0
            o, ou = np.zeros(4 * N), np.zeros(U.size)
            K.cons_accum(D, d.G, lay, cf, e, on, w, o, ou, d.emode, _NO_ROWS)
            J[k] = np.concatenate([o, ou])
        return J

    return dict(pb=pb, x=x, d=d, lay=lay, cf=cf, eg=eg, on=on, X0=X0, U0=U0, rows=rows, jac=jac, N=N, M=M, ex=ex)


def _perturb(X, U, j, h):
    X, U = X.copy(), U.copy()
    if j < X.size:
        X.flat[j] += h
    else:
        U[j - X.size] += h
    return X, U


def test_fast_rows_gradients_and_directions_match_finite_differences():
    from uav_secrecy.trajectory import fast_kernels as K
    s = _kernel_state()
    X0, U0, on, M, N = s["X0"], s["U0"], s["on"], s["M"], s["N"]
    nvar = 4 * N + U0.size
    J = s["jac"](X0, U0)
    free = np.concatenate([~((np.arange(4 * N) % 4 == 3) & ~np.repeat(s["d"].act, 4)), np.ones(U0.size, bool)])
    h = 1e-7
    fd = np.column_stack([(s["rows"](*_perturb(X0, U0, j, h))[0] - s["rows"](*_perturb(X0, U0, j, -h))[0]) / (2 * h)
                          for j in range(nvar)])
    assert np.abs((fd - J)[on][:, free]).max() <= 1e-6 * np.abs(J).max()
    f, D, e = s["rows"](X0, U0)
    rng = np.random.default_rng(1)
    dX, dU = rng.normal(size=(N, 4)), rng.normal(size=U0.size)
    g = np.zeros(M)
    K.cons_dir(D, dX, dU, s["d"].G, s["lay"], s["cf"], e, on, g, s["d"].emode, _NO_ROWS)
    np.testing.assert_allclose(g[on], (J @ np.concatenate([dX.ravel(), dU]))[on], rtol=1e-12, atol=1e-12)
    # the energy row's primal step: the root of the convex row along its gradient
    eo = int(s["lay"][s["lay"][:, 0] == 4][0, 1])
    only = np.zeros(M, bool)
    only[eo] = True
    up = J[eo, :4 * N].reshape(N, 4) * free[:4 * N].reshape(N, 4)
    root = K.primal_max_step(X0, U0, D, up, np.zeros(U0.size), s["d"].act, s["d"].emode, s["d"].Ec, s["x"],
                             s["d"].G, s["lay"], s["cf"], s["eg"], only, f, np.zeros(M), *s["ex"][:6], True)[0]
    lo, hi = 0.0, 2.0   # the exact root by bisection: the kernel's step is at most 0.3 % beyond it
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if s["rows"](X0 + mid * up, U0)[0][eo] < 0.0 else (lo, mid)
    assert 0.0 < hi <= root <= 1.003 * hi and s["rows"](X0 + 0.99 * root * up, U0)[0][eo] < 0.0


def test_fast_newton_direction_with_the_energy_border_matches_a_dense_solve():
    """The banded factor with the climb slacks eliminated and the energy row as a border (plus the refinement step)
    gives the direction of the dense reduced Newton system built from the exact gradients."""
    from uav_secrecy.trajectory import fast_ipm as I
    from uav_secrecy.trajectory import fast_kernels as K
    s = _kernel_state()
    X0, U0, on, M, N, lay, cf, d = s["X0"], s["U0"], s["on"], s["M"], s["N"], s["lay"], s["cf"], s["d"]
    nu, nvar = U0.size, 4 * N + U0.size
    f, D, e = s["rows"](X0, U0)
    J = s["jac"](X0, U0)
    rng = np.random.default_rng(2)
    lam = (np.abs(rng.normal(size=M)) + 0.1) * on
    tau = np.abs(rng.normal(size=M)) * on
    frozen = np.zeros((N, 4), bool)
    frozen[:, 3] = ~d.act if d.emode == 1 else True
    frozen = frozen.ravel()
    g0 = np.zeros(4 * N)
    I.obj_grad(X0, s["x"], d.act, d.apw, d.lc, d.Ec, d.G, d.Wr, d.law, d.emode, g0, d.pnum)
    # dense: Hessian of the Lagrangian by finite differences of its gradient, plus the barrier terms
    h = 1e-6

    def lag_grad(X, U):
        g = np.zeros(4 * N)
        I.obj_grad(X, s["x"], d.act, d.apw, d.lc, d.Ec, d.G, d.Wr, d.law, d.emode, g, d.pnum)
        return np.concatenate([g, np.zeros(nu)]) + lam @ s["jac"](X, U)

    H = np.column_stack([(lag_grad(*_perturb(X0, U0, j, h)) - lag_grad(*_perturb(X0, U0, j, -h))) / (2 * h)
                         for j in range(nvar)])
    H = 0.5 * (H + H.T)
    for k in np.nonzero(on)[0]:
        H += lam[k] / (-f[k]) * np.outer(J[k], J[k])
    fr = np.concatenate([frozen, np.zeros(nu, bool)])
    H[fr, :] = H[:, fr] = 0.0
    H[fr, fr] = 1.0
    r = -(np.concatenate([g0, np.zeros(nu)]) + (np.where(on, tau / (-f), 0.0) @ J))
    r[fr] = 0.0
    dense = np.linalg.solve(H, r)
    # the kernels
    ab, abl = np.zeros((6, 4 * N)), np.zeros((6, 4 * N))
    I.newton_matrix(X0, s["x"], d.act, d.apw, d.lc, d.Ec, d.G, d.Wr, d.law, d.emode, D, lay, cf, e, on, frozen, f, lam,
                    ab, 0.0, abl, d.pnum, _NO_ROWS)
    Ld, Lo = np.zeros((N, 4, 4)), np.zeros((N, 4, 4))
    assert I.block_cholesky(ab, Ld, Lo)
    eo = int(lay[lay[:, 0] == 4][0, 1])
    w = np.zeros(M)
    w[eo] = 1.0
    ge, geu = np.zeros(4 * N), np.zeros(nu)
    K.cons_accum(D, d.G, lay, cf, e, on, w, ge, geu, d.emode, _NO_ROWS)
    ge[frozen] = 0.0
    ze, zeu = ge.copy(), geu.copy()
    I._ksolve(Ld, Lo, f, lam, eo, nu, frozen, ze, zeu)
    den = lam[eo] * (ge @ ze + geu @ zeu) - f[eo]
    rd = np.zeros(4 * N)
    rd[:] = g0
    rdu = np.zeros(nu)
    K.cons_accum(D, d.G, lay, cf, e, on, lam, rd, rdu, d.emode, _NO_ROWS)
    dX, dU = np.zeros((N, 4)), np.zeros(nu)
    for refine in (np.zeros((6, 0)), abl):
        I._direction(Ld, Lo, g0, D, d.G, lay, cf, e, on, frozen, f, lam, tau, np.zeros(4 * N), np.zeros(nu), dX, dU,
                     np.zeros(M), np.zeros(M), np.zeros(M), eo, nu, den, ge, geu, ze, zeu, refine, rd, rdu, d.emode, _NO_ROWS)
        got = np.concatenate([dX.ravel(), dU])
        assert np.linalg.norm(got - dense) <= 1e-5 * np.linalg.norm(dense)


# -- the energy budget in the AO -------------------------------------------------------------------------------------- #
def test_within_budget_is_the_least_blend_and_keeps_the_motion_rows():
    pb = _problem(**{"mission.energy_budget_j": 10500.0})
    start = fly_hover_fly(pb)
    x = within_budget(pb, start)
    assert pb.energy_j(x) <= 10500.0 and pb.is_feasible(x)
    assert pb.energy_j(0.999 * x + 0.001 * start) > 10500.0 - 1e-6     # (almost) no farther than needed
    assert least_energy_j(pb) == pytest.approx(9169.924742199735, rel=1e-12)
    assert math.isclose(least_energy_j(load_scenario("paper")), least_energy_j(pb), rel_tol=1e-12)
