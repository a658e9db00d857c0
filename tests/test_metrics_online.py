"""Metrics accumulated at every logged sample (online) against the numpy functions over the
stored rows (the oracle); runs that keep no rows; controller states logged as norms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import short_run

from neuroarm import PD, JointSinusoid, simulate
from neuroarm import metrics as m
from neuroarm.controllers import CMACController, FATAdaptive
from neuroarm.errors import ConfigError
from neuroarm.plants import arm_from_preset
from neuroarm.scenarios import load_scenario, run_scenario
from neuroarm.sim import SimResult
from neuroarm.sim import metric_kernels as mk

PAINTER = arm_from_preset("painter-2dof")


# ---------------------------------------------------------------------------- the oracle
def oracle_summary(result, *, rms_window=None, max_window=None, t_final=None) -> dict:
    """metrics.json as the numpy functions of neuroarm.metrics give it from the stored rows
    (the definitions the accumulated figures must reproduce)."""
    warnings: list[str] = []
    horizon = float(result.t_stop if t_final is None else t_final)
    rms_window = m._clip("rms_window", rms_window, horizon, warnings)
    max_window = m._clip("max_window", max_window, horizon, warnings)

    def lst(a):
        return [float(v) for v in np.asarray(a)]

    def windowed(fn, window, key):
        if window is not None:
            held = int(result.window(*window).sum())
            if held < 2:
                why = f" (the run stopped at t = {result.t_stop:.6g} s)" if not result.ok else ""
                warnings.append(f"{key}: null, its window [{window[0]:g}, {window[1]:g}] s holds {held} logged "
                                f"sample{'s' * (held != 1)}{why}")
                return [None] * result.n_dof
        return lst(fn(result, window))

    fraction, first = m.joint_limit_excursions(result)
    figures = {
        "status": result.status, "message": result.message, "t_final_s": float(result.t_stop),
        "dt_s": float(result.dt), "control_period_s": result.control_period,
        "rms_window_s": None if rms_window is None else list(rms_window),
        "max_window_s": None if max_window is None else list(max_window),
        "rms_error_rad": windowed(m.rms_error, rms_window, "rms_error_rad"),
        "max_error_rad": windowed(m.max_error, max_window, "max_error_rad"),
        "mean_error_rad": windowed(m.mean_error, rms_window, "mean_error_rad"),
        "rms_error_full_rad": lst(m.rms_error(result)),
        "ise_rad2s": lst(m.integrated_squared_error(result)),
        "effort_nm2s": lst(m.effort(result)),
        "peak_torque_nm": lst(m.peak_torque(result)),
        "peak_torque_cmd_nm": lst(m.peak_torque(result, commanded=True)),
        "saturation_fraction": lst(m.saturation_fraction(result)),
        "q_limit_exceeded_fraction": lst(fraction),
        "q_limit_first_exceed_s": first,
        "state_norm_max": m.state_norm_max(result),
    }
    figures = {k: m._finite_or_null(v, k, warnings) for k, v in figures.items()}
    figures["warnings"] = warnings + m.run_warnings(result, figures)
    return figures


def assert_agrees(got: dict, want: dict, rtol: float = 1e-12) -> None:
    """Same keys in the same order, same texts and nulls, numbers within ``rtol``."""
    assert list(got) == list(want)
    for key, w in want.items():
        g = got[key]
        if isinstance(w, dict):
            assert list(g) == list(w), key
            for k in w:
                assert g[k] == pytest.approx(w[k], rel=rtol, abs=0), f"{key}.{k}"
        elif isinstance(w, list) and w and isinstance(w[0], (float, type(None))):
            assert [v is None for v in g] == [v is None for v in w], key
            assert [v for v in g if v is not None] == pytest.approx([v for v in w if v is not None], rel=rtol,
                                                                     abs=1e-300), key
        else:
            assert g == w, key


def _stripped(result: SimResult) -> SimResult:
    """The same rows without the engine's running figures: summary must take the compiled pass."""
    return dataclasses.replace(result, accumulated=None)


# ---------------------------------------------------------------------------- cases
def _scenario(sid, *sets):
    sc = load_scenario(sid, list(sets))
    s, w = sc.config.sim, sc.config.metrics
    return sc, dict(rms_window=w.rms_window, max_window=w.max_window, t_final=s.t_final)


def _coast_diverged():
    # the coasting painter arm leaves its travel [-pi, pi] at 1.68 s, then |q| <= 6 at 2.76 s:
    # an RMS window with no sample, a final error larger than the initial one
    windows = {"rms_window": (2.8, 3.0), "max_window": (0.0, 1.0)}
    res = simulate(PAINTER, PD(kp=0.0, kd=0.0), JointSinusoid(amplitude=0.0), t_final=3.0, dt=1e-3, q0=[0.0, 0.0],
                   qd0=[3.0, -5.0], bound=6.0, metric_windows=windows)
    assert res.status == "diverged" and 2.7 < res.t_stop < 2.8
    return res, dict(**windows, t_final=3.0)


def _saturating(save_every=1):
    # stiff PD far from the reference: the 1 N m limit is hit most of the time; window past the horizon
    windows = dict(rms_window=(0.25, 2.0), max_window=(0.1, 0.7))
    res = simulate(PAINTER, PD(kp=400.0, kd=2.0), JointSinusoid(amplitude=[0.5, 0.5], omega=[1.0, 2.0]),
                   t_final=1.0, dt=1e-4, q0=[-0.3, 0.3], save_every=save_every, metric_windows=windows)
    return res, dict(**windows, t_final=1.0)


def _from_scenario(sid, *sets):
    sc, kw = _scenario(sid, *sets)
    return run_scenario(sc)[0], kw


CASES = {
    "cmac-fig6b": lambda: _from_scenario("kim-lewis-2000/fig6b", *short_run(1.0, 0.4)),
    "cmac-fig6b-every-4": lambda: _from_scenario("kim-lewis-2000/fig6b", *short_run(1.0, 0.4), "sim.save_every=4"),
    "coast-diverged": _coast_diverged,
    "pd-saturating-clipped": _saturating,
    "pd-saturating-every-3": lambda: _saturating(save_every=3),
    "fat-n-planar3-every-4": lambda: _from_scenario("arms/planar3-fat", *short_run(0.4, 0.1)),
    "lewis-nn-painter": lambda: _from_scenario("painter-2dof/e2-nn-b-p-1khz", *short_run(0.5, 0.1)),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    return request.param, *CASES[request.param]()


def test_accumulated_metrics_equal_the_numpy_functions(case):
    name, result, kw = case
    want = oracle_summary(result, **kw)
    online = m.summary(result, **kw)
    assert result.accumulated is not None and result.accumulated.matches(online["rms_window_s"],
                                                                           online["max_window_s"])
    assert_agrees(online, want)
    # the compiled pass over the stored rows is the same function: equal bit for bit
    assert m.summary(_stripped(result), **kw) == online
    # windows the engine did not accumulate: one pass over the rows, still the numpy figures
    other = dict(rms_window=(0.0, 0.3), max_window=None)
    assert_agrees(m.summary(result, **other), oracle_summary(result, **other))
    if name == "coast-diverged":
        assert online["rms_error_rad"] == [None, None] and online["q_limit_first_exceed_s"][0] is not None
        assert any("holds 0 logged samples" in w for w in online["warnings"])
        assert any(w.startswith("final tracking error") for w in online["warnings"])
    if name.startswith("pd-saturating"):
        assert any("reaches past the horizon" in w for w in online["warnings"])
        assert any("torque at its 1 N m limit" in w for w in online["warnings"])
    if name.startswith("cmac") or name.startswith("fat") or name.startswith("lewis"):
        assert online["state_norm_max"] and all(v > 0 for v in online["state_norm_max"].values())


def test_the_cases_cover_what_they_claim():
    res, _ = _from_scenario("arms/planar3-fat", *short_run(0.4, 0.1))
    assert res.n_dof == 3 and res.plant.n_dof == 3
    assert np.allclose(np.diff(res.t), 4e-3)  # save_every = 4
    lewis, _ = _from_scenario("painter-2dof/e2-nn-b-p-1khz", *short_run(0.5, 0.1))
    assert list(lewis.state_norms) == ["W", "V", "Z"]
    np.testing.assert_allclose(lewis.state_norms["Z"], np.hypot(lewis.state_norms["W"], lewis.state_norms["V"]),
                               rtol=1e-14)


def test_block_norms_equal_numpy_bit_for_bit(rng):
    for n in [*range(0, 140), 161, 162, 255, 256, 257, 1000, 4099]:
        xc = rng.normal(size=(3, n + 5)) * 10.0 ** rng.uniform(-4, 4)
        mp = mk.metric_parameters(2, [(2, 2 + n), (0, 2)], torque_limit=np.inf)
        want = np.linalg.norm(xc[:, 2:2 + n], axis=1), np.linalg.norm(xc[:, :2], axis=1)
        for i in range(3):
            out = np.empty(2)
            mk.block_norms(mp, xc[i], 0, out)
            assert out[0] == want[0][i] and out[1] == want[1][i], n


def test_synthetic_rows_with_nan_and_limits(rng):
    """Rows made up to reach every branch: NaN torque (np.max propagates it), ties at the limit,
    travel left and re-entered, the window edges at the 1e-9 tolerance."""
    n, rows = 3, 40
    t = np.arange(rows) * 0.05
    q = rng.normal(size=(rows, n))
    q_ref = rng.normal(size=(rows, n))
    tau_cmd = rng.normal(size=(rows, n)) * 3.0
    tau_cmd[7, 2] = 2.0  # exactly at the limit: counts as saturated
    tau_cmd[11, 1] = np.nan
    tau = np.clip(tau_cmd, -2.0, 2.0)
    lo, hi = -1.0, 1.2
    windows = (t[5] + 0.9e-9, t[20] - 0.9e-9), (t[3], t[30])
    mp = mk.metric_parameters(n, [], torque_limit=2.0, q_min=lo, q_max=hi, rms_window=windows[0],
                              max_window=windows[1])
    acc = mk.new_accumulator(mp)
    mk.accumulate_rows(mp, acc, t, q, q_ref, tau_cmd, tau, np.empty((rows, 0)), np.empty((rows, 0)), np.empty(0))
    a = mk.unpack(mp, acc)
    e = q_ref - q
    rms = (t >= windows[0][0] - 1e-9) & (t <= windows[0][1] + 1e-9)
    mx = (t >= windows[1][0] - 1e-9) & (t <= windows[1][1] + 1e-9)
    assert a["count"] == rows and a["count_rms"] == rms.sum() == 16 and a["count_max"] == mx.sum()
    assert np.array_equal(np.sqrt(a["sum_e2_rms"] / a["count_rms"]), np.sqrt(np.mean(e[rms] ** 2, axis=0)))
    assert np.array_equal(a["sum_e_rms"] / a["count_rms"], np.mean(e[rms], axis=0))
    assert np.array_equal(a["max_abs_e"], np.max(np.abs(e[mx]), axis=0))
    assert np.array_equal(a["ise"], np.trapezoid(e ** 2, t, axis=0))
    assert np.array_equal(a["effort"], np.trapezoid(tau ** 2, t, axis=0), equal_nan=True)
    assert np.array_equal(a["peak_tau_cmd"], np.max(np.abs(tau_cmd), axis=0), equal_nan=True)
    assert np.isnan(a["peak_tau_cmd"][1]) and np.isfinite(a["peak_tau_cmd"][0])
    assert np.array_equal(a["n_saturated"], np.sum(np.abs(tau_cmd) >= 2.0, axis=0))
    outside = (q < lo) | (q > hi)
    assert np.array_equal(a["n_outside"], outside.sum(axis=0))
    assert [float(t[np.argmax(c)]) if c.any() else -1.0 for c in outside.T] == a["first_outside"].tolist()
    assert np.array_equal(a["e_first"], e[0]) and np.array_equal(a["e_last"], e[-1]) and a["t_last"] == t[-1]


# ---------------------------------------------------------------------------- no rows kept
@pytest.mark.parametrize("sid, sets", [
    ("kim-lewis-2000/fig6b", short_run(1.0, 0.4)),
    ("kim-lewis-2000/fig6b", [*short_run(1.0, 0.4), "sim.bound=45"]),  # a weight passes 45 at 0.131 s
    ("sanchez-2002/s1", short_run(0.3, 0.1)),  # norms of its own: the rows are kept for the metrics
    ("painter-2dof/e2-nn-b-p", short_run(0.2, 0.05)),  # lsoda: no running figures
    ("arms/planar3-fat", short_run(0.4, 0.1)),
])
def test_keep_logs_false_gives_the_same_metrics(sid, sets):
    sc = load_scenario(sid, sets)
    logged, want = run_scenario(sc)
    bare, got = run_scenario(sc, keep_logs=False)
    assert got == {**want, "wall_time_s": got["wall_time_s"]}
    assert m.summary(bare, **_scenario(sid, *sets)[1]) == {k: v for k, v in want.items()
                                                          if k not in ("scenario", "wall_time_s")}
    assert not bare.rows_kept and bare.t.shape == (0,) and bare.q.shape == (0, logged.n_dof)
    assert bare.status == logged.status and bare.t_stop == logged.t_stop
    assert np.array_equal(bare.x_stop, logged.x_stop)
    for what in (bare.diagnostics, bare.csv_columns):
        with pytest.raises(ConfigError, match="keep_logs=True"):
            what()
    if sid.endswith("fig6b") and "sim.bound=45" in sets:
        assert want["status"] == "diverged"


def test_run_without_rows_allocates_no_log():
    sc, kw = _scenario("kim-lewis-2000/fig6b", *short_run(1.0, 0.4))
    s = sc.config.sim
    args = dict(t_final=s.t_final, dt=s.dt, q0=s.q0, disturbance=sc.config.disturbance, changes=sc.config.plant.changes,
                metric_windows={"rms_window": kw["rms_window"], "max_window": kw["max_window"]})
    full = simulate(sc.plant, sc.controller, sc.reference, **args)
    bare = simulate(sc.plant, sc.controller, sc.reference, keep_logs=False, **args)
    assert bare.t.base is None or bare.t.base.size == 0  # a 0-row log, not a view of a 1,001-row one
    assert np.array_equal(bare.accumulated.acc, full.accumulated.acc)
    assert np.array_equal(bare.x_stop, full.x_stop)
    assert m.summary(bare, **kw) == m.summary(full, **kw)
    with pytest.raises(ConfigError, match="kept no logged sample"):
        m.summary(bare, rms_window=(0.0, 0.5), t_final=1.0)


# ---------------------------------------------------------------------------- log_states
@pytest.fixture(scope="module")
def cmac_pair():
    arm = arm_from_preset("lewis-2link", fv=0.2, fc=1.0)
    kw = dict(t_final=0.5, dt=1e-3, q0=(0.0, np.pi / 2), metric_windows={})
    ref = load_scenario("kim-lewis-2000/fig6b").reference
    return (simulate(arm, CMACController(), ref, **kw),
            simulate(arm, CMACController(), ref, log_states="all", **kw))


def test_cmac_logs_norms_by_default(cmac_pair):
    norms, full = cmac_pair
    assert not norms.states_logged and norms.xc.shape == (501, 0)
    assert full.states_logged and full.xc.shape == (501, 162)
    # logging less changes nothing of the run
    for name in ("t", "q", "qd", "tau_cmd", "tau", "x_stop"):
        assert np.array_equal(getattr(norms, name), getattr(full, name)), name
    assert np.array_equal(norms.accumulated.acc, full.accumulated.acc)
    # the logged norm is numpy's norm of the states, bit for bit, and every diagnostic follows
    assert np.array_equal(norms.state_norms["W"], np.linalg.norm(full.xc, axis=1))
    a, b = norms.diagnostics(), full.diagnostics()
    assert list(a) == list(b) == ["norm_W", "lyapunov_L", "lyapunov_V", "cost_rate"]
    for name in a:
        np.testing.assert_allclose(a[name], b[name], rtol=1e-14, atol=0, err_msg=name)
    wsq = np.sum(full.xc ** 2, axis=1)  # L = V + |W|^2 / (2 gamma), from the states themselves
    np.testing.assert_allclose(b["lyapunov_L"], b["lyapunov_V"] + 0.5 * wsq / 8000.0, rtol=1e-14)
    assert norms.state_norms["W"][-1] > 1.0  # the weights did move
    assert m.summary(norms) == m.summary(full)
    assert m.summary(_stripped(norms)) == m.summary(full)  # norms from the norm log, from xc: the same


def test_what_needs_the_states_says_how_to_get_them(cmac_pair):
    norms, full = cmac_pair
    assert full.controller.weights(full).shape == (501, 81, 2)
    with pytest.raises(ConfigError, match='log_states = "all"'):
        norms.controller.weights(norms)
    with pytest.raises(ConfigError, match='sim.log_states = "all"'):
        norms.require_states("the weights")
    # a controller whose diagnostics need the states logs them by default ...
    fat_sc = load_scenario("painter-2dof/e2-fat-s-1khz", short_run(0.1))
    res, _ = run_scenario(fat_sc)
    assert type(fat_sc.controller) is FATAdaptive and res.states_logged and res.xc.shape[1] > 0
    assert "M_hat_11" in res.diagnostics()
    # ... and, told to log norms only, keeps its metrics but cannot give its estimates
    lean, metrics = run_scenario(load_scenario("painter-2dof/e2-fat-s-1khz", [*short_run(0.1), "sim.log_states=norms"]))
    assert not lean.states_logged and metrics["state_norm_max"] == run_scenario(fat_sc)[1]["state_norm_max"]
    with pytest.raises(ConfigError, match="FAT estimates .* log_states"):
        lean.diagnostics()


def test_log_states_is_checked():
    with pytest.raises(ConfigError, match="sim.log_states"):
        load_scenario("kim-lewis-2000/fig6b", ["sim.log_states=weights"])
    sc = load_scenario("kim-lewis-2000/fig6b")
    with pytest.raises(ConfigError, match="sim.log_states must be one of norms, all; got 'some'"):
        simulate(sc.plant, sc.controller, sc.reference, t_final=0.01, dt=1e-3, log_states="some")
    with pytest.raises(ConfigError, match="metric_windows: unknown window 'rms'"):
        simulate(sc.plant, sc.controller, sc.reference, t_final=0.01, dt=1e-3, metric_windows={"rms": (0, 1)})


def test_saved_result_keeps_norms_and_running_figures(cmac_pair, tmp_path):
    norms, _ = cmac_pair
    norms.save(tmp_path / "run.npz")
    back = SimResult.load(tmp_path / "run.npz")
    assert not back.states_logged and back.xc.shape == (501, 0)
    assert np.array_equal(back.state_norms["W"], norms.state_norms["W"])
    assert np.array_equal(back.accumulated.acc, norms.accumulated.acc)
    assert m.summary(back) == m.summary(norms)
    with pytest.raises(ConfigError, match='log_states = "all"'):
        back.controller.weights(back)
