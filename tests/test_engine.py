"""The closed-loop engine: integrator order, compiled against uncompiled, the C benchmark
workload, saturation, parameter changes, divergence, input validation, result files, batches."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import LOGGED, assert_identical, max_abs_diff
from numpy.testing import assert_allclose

from neuroarm import (PD, ComputedTorque, ConstantTorque, JointSinusoid, ParameterChange, PDGravity, PulseTrain,
                      SineTorque, TaskCircle, simulate)
from neuroarm.controllers.baselines import _KP
from neuroarm.errors import ConfigError
from neuroarm.metrics import summary
from neuroarm.plants import arm_from_preset
from neuroarm.plants import kernels as pk
from neuroarm.sim import SimResult, prepare, simulate_batch

LEWIS = arm_from_preset("lewis-2link")

# final state x(20 s) of the hand-written C reference of the speed benchmark
BENCH_FINAL = np.array([-0.014845717290412567, 0.25698278201438046, -0.21014179684094764, 0.46517398849179259])


def _bench_setup(**arm_overrides):
    """The speed-reference workload: Lewis arm with fv = 2, computed torque on the nominal
    frictionless model, q_d = [0.1 sin t, 0.1 cos t], load [8 sin 2t, 8 cos 2t]."""
    plant = arm_from_preset("lewis-2link", fv=2.0, **arm_overrides)
    ctl = ComputedTorque(kp=100.0, kd=20.0, model=arm_from_preset("lewis-2link"), friction=False)
    ref = JointSinusoid(amplitude=0.1, omega=1.0, phase=(0.0, np.pi / 2))
    dist = [SineTorque(joint=1, amplitude=8.0, omega=2.0),
            SineTorque(joint=2, amplitude=8.0, omega=2.0, phase=np.pi / 2)]
    return plant, ctl, ref, dict(dt=1e-3, control_period=1e-3, q0=[0.0, 0.0], qd0=[0.0, 0.0], disturbance=dist)


class DestabilisingPD(PD):
    """PD whose position gain enters with the wrong sign, ``tau = -Kp e + Kd de`` (test double:
    the public PD rejects negative gains)."""

    def parameters(self, arm):
        cp = super().parameters(arm)
        cp[_KP:_KP + arm.n_dof] *= -1.0
        return cp


# ---------------------------------------------------------------------------- integrator order
def test_integrator_convergence_order():
    """RK4 about 4, Euler about 1, on PD control of the frictionless Lewis arm (a smooth loop)."""
    ref = JointSinusoid(offset=(0.2, 1.0), amplitude=(0.3, 0.4), omega=(2.0, 3.0))
    ctl = PD(kp=100.0, kd=20.0)

    def final(dt, method):
        res = simulate(LEWIS, ctl, ref, t_final=1.0, dt=dt, method=method, q0=[0.5, 0.6], qd0=[0.0, 1.0],
                       save_every=10 ** 6)
        assert res.ok and res.t[-1] == 1.0
        return res.x_stop

    dt = 0.005
    x_ref = final(dt / 8, "rk4")
    orders = {}
    for method in ("rk4", "euler"):
        err = np.array([np.abs(final(dt / 2 ** i, method) - x_ref).max() for i in range(3)])
        assert np.all(err > 1e-13)  # above round-off, so the ratios mean something
        orders[method] = np.log2(err[:-1] / err[1:])
    assert np.all((3.6 < orders["rk4"]) & (orders["rk4"] < 4.4)), orders
    assert np.all((0.8 < orders["euler"]) & (orders["euler"] < 1.2)), orders


# ---------------------------------------------------------------------------- compiled vs python
def _rich_problem(controller):
    plant = arm_from_preset("lewis-2link", fv=(0.2, 0.3), fc=(0.5, 0.4), tau_max=(32.0, 8.0))
    ref = TaskCircle(center=(1.0, 1.0), radius=0.05, omega=4 * np.pi)
    dist = [SineTorque(joint=1, amplitude=8.0, omega=2.0),
            PulseTrain(joint=2, amplitude=3.0, width=0.03, period=0.08, start=0.05, acts="input"),
            ConstantTorque(joint=1, amplitude=-2.0, start=0.12)]
    changes = [ParameterChange(t=0.1, param="m2", value=3.5), ParameterChange(t=0.15, param="fv1", value=0.6)]
    return plant, controller, ref, dict(t_final=0.2, dt=1e-3, q0=[0.08, 1.45], qd0=[0.3, -0.2], disturbance=dist,
                                        changes=changes)


CONTROLLERS = {
    "pd": PD(kp=400.0, kd=40.0),
    "pd_gravity": PDGravity(kp=300.0, kd=30.0, model=arm_from_preset("lewis-2link", m2=2.0)),
    "computed_torque": ComputedTorque(kp=100.0, kd=20.0, model=arm_from_preset("lewis-2link", fv=0.1, fc=0.2)),
}


@pytest.mark.parametrize("control_period", [None, 2e-3], ids=["continuous", "sampled"])
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_compiled_equals_python_engine(name, control_period):
    plant, ctl, ref, kw = _rich_problem(CONTROLLERS[name])
    fast = simulate(plant, ctl, ref, control_period=control_period, metric_windows={}, **kw)
    slow = simulate(plant, ctl, ref, control_period=control_period, engine="python", metric_windows={}, **kw)
    assert fast.ok and slow.ok
    assert fast.meta["engine"] == "compiled" and slow.meta["engine"] == "python"
    assert len(fast.t) == 201
    assert max_abs_diff(fast, slow) <= 1e-12
    # the metrics the engine accumulates at each logged sample, by both engines
    np.testing.assert_allclose(fast.accumulated.acc, slow.accumulated.acc, rtol=1e-12, atol=1e-12)
    bare = simulate(plant, ctl, ref, control_period=control_period, engine="python", keep_logs=False, **kw)
    assert np.array_equal(bare.accumulated.acc, slow.accumulated.acc) and bare.t.shape == (0,)
    # given no windows, a run that keeps its rows accumulates nothing; its figures come from one
    # pass over the rows, equal to the engine's
    plain = simulate(plant, ctl, ref, control_period=control_period, **kw)
    assert plain.accumulated is None
    assert summary(plain) == summary(fast)
    # the run exercises what it claims: the limit bites somewhere, the disturbance is on
    assert np.any(fast.tau_cmd != fast.tau)
    assert np.abs(fast.tau_d).max() > 1.0


def test_compiled_runs_are_bit_identical():
    plant, ctl, ref, kw = _rich_problem(CONTROLLERS["computed_torque"])
    for cp in (None, 2e-3):
        assert_identical(simulate(plant, ctl, ref, control_period=cp, **kw),
                         simulate(plant, ctl, ref, control_period=cp, **kw))


def test_scratch_on_the_heap_equals_scratch_on_the_stack(monkeypatch):
    """A scratch space too large for the loop's stack lives in the caller's work array instead:
    the same arithmetic, bit for bit."""
    import importlib

    sim_mod = importlib.import_module("neuroarm.sim.simulate")
    plant, ctl, ref, kw = _rich_problem(CONTROLLERS["computed_torque"])
    for cp in (None, 2e-3):
        on_stack = prepare(plant, ctl, ref, control_period=cp, **kw)
        assert "_heap" not in on_stack.engine().ENGINE_PATH.name
        stack = simulate(plant, ctl, ref, control_period=cp, **kw)
        monkeypatch.setattr(sim_mod, "STACK_SCRATCH_MAX", 10)
        on_heap = prepare(plant, ctl, ref, control_period=cp, **kw)
        assert "_heap" in on_heap.engine().ENGINE_PATH.name
        assert_identical(simulate(plant, ctl, ref, control_period=cp, **kw), stack)
        monkeypatch.undo()


def test_log_arrays_are_reused_only_when_nothing_refers_to_them():
    plant, ctl, ref, kw = _bench_setup()

    def run():
        return simulate(plant, ctl, ref, t_final=0.5, **kw)

    first = run()
    kept = {name: getattr(first, name).copy() for name in LOGGED}
    second = run()  # the first result still views its logs: new ones
    assert not np.shares_memory(first.q, second.q)
    q = second.qd_ref  # a view outlives its result
    del second
    third = run()
    assert not np.shares_memory(q, third.qd_ref)
    assert_identical(first, third)
    for name in LOGGED:
        assert np.array_equal(getattr(first, name), kept[name]), name
    assert np.array_equal(q, kept["qd_ref"])
    address = third.t.__array_interface__["data"][0]
    del third
    fourth = run()  # nothing refers to the third run's logs any longer: the same memory
    assert fourth.t.__array_interface__["data"][0] == address
    assert_identical(first, fourth)


def test_prepare_packs_the_same_objects_once_and_hands_out_copies():
    plant, ctl, ref, kw = _bench_setup()
    first = prepare(plant, ctl, ref, t_final=1.0, **kw)
    for vector in (first.pp, first.rp, first.cp, first.dp, first.tau_max):
        vector[...] = -1.0  # what one problem does to its vectors reaches no other
    again = prepare(plant, ctl, ref, t_final=1.0, **kw)
    assert np.array_equal(again.pp, plant.parameters()) and np.array_equal(again.rp, ref.parameters(plant))
    assert np.array_equal(again.cp, ctl.parameters(plant)) and np.array_equal(again.tau_max, plant.torque_limit())
    assert again.dp[0, 3] == 8.0
    other = ctl.model_copy(update={"kp": 50.0})  # a new object: packed anew
    changed = prepare(plant, other, ref, t_final=1.0, **kw)
    assert np.array_equal(changed.cp, other.parameters(plant)) and changed.cp[_KP] == 50.0
    assert again.cp[_KP] == 100.0


# ---------------------------------------------------------------------------- C benchmark
def test_benchmark_workload_final_state():
    plant, ctl, ref, kw = _bench_setup()
    res = simulate(plant, ctl, ref, t_final=20.0, save_every=1000, **kw)
    assert res.ok and res.t_stop == 20.0 and res.t[-1] == 20.0
    assert_allclose(res.x_stop, BENCH_FINAL, rtol=0, atol=1e-12)
    assert_allclose(np.concatenate([res.q[-1], res.qd[-1]]), BENCH_FINAL, rtol=0, atol=1e-12)
    # the reference is q_d = [0.1 sin t, 0.1 cos t]
    assert_allclose(res.q_ref, 0.1 * np.stack([np.sin(res.t), np.cos(res.t)], 1), rtol=0, atol=1e-15)


def test_batch_equals_single_runs():
    plant, ctl, ref, kw = _bench_setup()
    problem = prepare(plant, ctl, ref, t_final=2.0, **kw)
    m2 = np.array([2.3, 2.9, 3.6, 4.0])
    pps = np.tile(problem.pp, (m2.size, 1))
    pps[:, pk.M2] = m2
    x_final, status = simulate_batch(problem, pps)
    assert x_final.shape == (4, 4) and np.all(status == 0)
    for i, v in enumerate(m2):
        p_i, c_i, r_i, kw_i = _bench_setup(m2=v)
        single = simulate(p_i, c_i, r_i, t_final=2.0, **kw_i)
        assert np.array_equal(x_final[i], single.x_stop), (v, x_final[i] - single.x_stop)
    assert np.all(np.abs(np.diff(x_final, axis=0)).max(axis=1) > 1e-4)  # the plant mass matters
    with pytest.raises(ConfigError, match="plant_parameters"):
        simulate_batch(problem, pps[:, :10])


# ---------------------------------------------------------------------------- logging semantics
@pytest.mark.parametrize("control_period", [None, 2e-3], ids=["continuous", "sampled"])
def test_logs_follow_the_time_grid(control_period):
    ref = JointSinusoid(amplitude=(0.2, 0.3), omega=(3.0, 2.0), offset=(0.0, 1.0))
    dist = [SineTorque(joint=2, amplitude=1.5, omega=7.0, phase=0.3)]
    res = simulate(LEWIS, PDGravity(kp=200.0, kd=20.0), ref, t_final=0.5, dt=1e-3, control_period=control_period,
                   disturbance=dist, q0=[0.1, 0.9])
    k = np.arange(501)
    assert np.array_equal(res.t, k * 1e-3)
    q_d, qd_d, qdd_d = ref.evaluate(res.t, LEWIS)
    assert_allclose(res.q_ref, q_d, rtol=0, atol=1e-15)
    assert_allclose(res.qd_ref, qd_d, rtol=0, atol=1e-15)
    assert_allclose(res.qdd_ref, qdd_d, rtol=0, atol=1e-15)
    assert_allclose(res.tau_d[:, 1], 1.5 * np.sin(7.0 * res.t + 0.3), rtol=0, atol=1e-15)
    assert np.all(res.tau_d[:, 0] == 0.0)
    assert res.xc.shape == (501, 0)
    if control_period is not None:
        # torque computed at even steps, held over the following odd step
        assert np.array_equal(res.tau[1:-1:2], res.tau[0:-2:2])
        assert np.all(res.tau[2:-1:2] != res.tau[1:-2:2])
    else:
        assert np.all(res.tau[1:] != res.tau[:-1])
    sub = simulate(LEWIS, PDGravity(kp=200.0, kd=20.0), ref, t_final=0.5, dt=1e-3, control_period=control_period,
                   disturbance=dist, q0=[0.1, 0.9], save_every=7)
    assert np.array_equal(sub.t, np.concatenate([k[::7], [500]]) * 1e-3)
    assert np.array_equal(sub.q, res.q[np.concatenate([k[::7], [500]])])


@pytest.mark.parametrize("control_period", [None, 1e-3], ids=["continuous", "sampled"])
def test_saturation_clips_tau_not_tau_cmd(control_period):
    limit = np.array([20.0, 5.0])
    plant = arm_from_preset("lewis-2link", tau_max=tuple(limit))
    ref = JointSinusoid(offset=(0.0, 1.0))
    kw = dict(t_final=0.5, dt=1e-3, control_period=control_period, q0=[0.5, 0.5])
    res = simulate(plant, PD(kp=500.0, kd=50.0), ref, **kw)
    assert np.all(np.abs(res.tau) <= limit)
    assert np.array_equal(res.tau, np.clip(res.tau_cmd, -limit, limit))
    assert np.all(np.abs(res.tau_cmd).max(axis=0) > 2 * limit)
    free = simulate(LEWIS, PD(kp=500.0, kd=50.0), ref, **kw)
    assert np.array_equal(free.tau, free.tau_cmd)
    assert np.abs(free.q - res.q).max() > 1e-2


# ---------------------------------------------------------------------------- parameter changes
def test_parameter_change_takes_effect_at_its_time():
    ref = JointSinusoid(amplitude=0.3, omega=2.0, offset=(0.0, 1.0))
    ctl = PDGravity(kp=200.0, kd=20.0, model=LEWIS)
    kw = dict(t_final=0.3, dt=1e-3)
    base = simulate(LEWIS, ctl, ref, **kw)
    changed = simulate(LEWIS, ctl, ref, changes=[ParameterChange(t=0.1, param="m2", value=4.0)], **kw)
    before = base.t <= 0.1 + 1e-12
    for name in ("q", "qd", "tau"):
        assert np.array_equal(getattr(base, name)[before], getattr(changed, name)[before]), name
    after = base.t >= 0.101 - 1e-12
    assert np.all(np.abs(base.q - changed.q).max(axis=1)[after] > 0)
    assert np.abs(base.q - changed.q).max() > 1e-4
    # a change at t = 0 is a plant with the new value from the start
    at_zero = simulate(LEWIS, ctl, ref, changes=[ParameterChange(t=0.0, param="m2", value=4.0)], **kw)
    heavy = simulate(arm_from_preset("lewis-2link", m2=4.0), ctl, ref, **kw)
    assert_identical(at_zero, heavy)
    # off the step grid: the first step starting at or after t
    off_grid = simulate(LEWIS, ctl, ref, changes=[ParameterChange(t=0.1005, param="m2", value=4.0)], **kw)
    on_grid = simulate(LEWIS, ctl, ref, changes=[ParameterChange(t=0.101, param="m2", value=4.0)], **kw)
    assert_identical(off_grid, on_grid)
    # changes out of order are applied in time order
    two = [ParameterChange(t=0.2, param="m2", value=2.3), ParameterChange(t=0.1, param="m2", value=4.0)]
    assert_identical(simulate(LEWIS, ctl, ref, changes=two, **kw),
                     simulate(LEWIS, ctl, ref, changes=two[::-1], **kw))


def test_bad_parameter_change_rejected():
    ref = JointSinusoid()
    with pytest.raises(ConfigError, match="'mass'"):
        simulate(LEWIS, PD(), ref, t_final=0.01, dt=1e-3, changes=[ParameterChange(t=0.0, param="mass", value=1.0)])
    with pytest.raises(ConfigError, match="m2 must stay > 0"):
        simulate(LEWIS, PD(), ref, t_final=0.01, dt=1e-3, changes=[ParameterChange(t=0.0, param="m2", value=-1.0)])


# ---------------------------------------------------------------------------- divergence
def test_destabilising_controller_diverges():
    res = simulate(LEWIS, DestabilisingPD(kp=1000.0, kd=0.0), JointSinusoid(offset=(0.0, 1.0)), t_final=5.0,
                   dt=1e-3, q0=[0.01, 1.0])
    assert res.status == "diverged" and not res.ok
    assert 0.0 < res.t_stop < 5.0
    assert f"t = {res.t_stop:.6g} s" in res.message and "diverged" in res.message
    assert len(res.t) > 10 and res.t[-1] < res.t_stop
    for name in LOGGED:
        if name != "x_stop":
            assert np.all(np.isfinite(getattr(res, name))), name
    assert not np.all(np.isfinite(res.x_stop)) or np.abs(res.x_stop).max() > 1e6
    # with a tight bound it stops earlier, for the bound
    tight = simulate(LEWIS, DestabilisingPD(kp=1000.0, kd=0.0), JointSinusoid(offset=(0.0, 1.0)), t_final=5.0,
                     dt=1e-3, q0=[0.01, 1.0], bound=10.0)
    assert tight.status == "diverged" and "bound" in tight.message
    assert tight.t_stop < res.t_stop
    assert np.abs(tight.x_stop).max() > 10.0
    assert np.abs(np.concatenate([tight.q, tight.qd], axis=1)).max() <= 10.0


def test_negative_gain_rejected():
    with pytest.raises(ConfigError, match="kp"):
        simulate(LEWIS, PD(kp=-1000.0), JointSinusoid(), t_final=0.1, dt=1e-3)


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("overrides, key", [
    (dict(dt=0.0), "sim.dt"),
    (dict(dt=-1e-3), "sim.dt"),
    (dict(t_final=0.1005), "sim.t_final"),
    (dict(t_final=0.0), "sim.t_final"),
    (dict(control_period=1.5e-3), "sim.control_period"),
    (dict(method="rk45"), "sim.method"),
    (dict(q0=[0.0, 0.0, 0.0]), "sim.q0"),
    (dict(qd0=[0.0]), "sim.qd0"),
    (dict(q0=[np.nan, 0.0]), "sim.q0"),
    (dict(save_every=0), "sim.save_every"),
    (dict(bound=0.0), "sim.bound"),
    (dict(engine="gpu"), "engine"),
    (dict(disturbance=[SineTorque(joint=3, amplitude=1.0)]), "disturbance[0].joint"),
])
def test_bad_simulation_input(overrides, key):
    kw = dict(t_final=0.1, dt=1e-3)
    kw.update(overrides)
    with pytest.raises(ConfigError) as err:
        simulate(LEWIS, PD(), JointSinusoid(), **kw)
    assert key in str(err.value)


# ---------------------------------------------------------------------------- result files
def _small_result():
    plant, ctl, ref, kw = _rich_problem(CONTROLLERS["computed_torque"])
    return simulate(plant, ctl, ref, control_period=2e-3, meta={"scenario": "test/rich"}, **kw)


def test_save_load_round_trip(tmp_path):
    res = _small_result()
    path = tmp_path / "run.npz"
    res.save(path)
    back = SimResult.load(path)
    for name in LOGGED:
        assert np.array_equal(getattr(back, name), getattr(res, name)), name
    assert (back.status, back.message, back.t_stop, back.dt, back.control_period) == \
        (res.status, res.message, res.t_stop, res.dt, res.control_period)
    assert back.plant == res.plant
    assert back.controller == res.controller
    assert back.reference == res.reference
    assert back.meta == res.meta and back.meta["scenario"] == "test/rich"
    assert not back.q.flags.writeable
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a result")
    with pytest.raises(ConfigError, match="not a neuroarm result file"):
        SimResult.load(bad)


def test_csv_header_and_values(tmp_path):
    res = _small_result()
    path = tmp_path / "trajectory.csv"
    res.to_csv(path)
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    for name in ("t_s", "q1_rad", "q2_rad", "qd1_rad_s", "q1_ref_rad", "tau1_cmd_nm", "tau1_nm", "tau2_nm"):
        assert name in header, name
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (len(res.t), len(header))
    col = {name: data[:, i] for i, name in enumerate(header)}
    assert np.array_equal(col["t_s"], res.t)
    assert np.array_equal(col["q1_rad"], res.q[:, 0])
    assert np.array_equal(col["qd2_rad_s"], res.qd[:, 1])
    assert np.array_equal(col["tau1_cmd_nm"], res.tau_cmd[:, 0])
    assert np.array_equal(col["tau2_nm"], res.tau[:, 1])
    assert np.array_equal(col["e1_rad"], res.q_ref[:, 0] - res.q[:, 0])


def test_nonfinite_state_is_reported_with_its_entries():
    arm = arm_from_preset("lewis-2link")
    res = simulate(arm, PD(kp=1e300, kd=1e300), JointSinusoid(amplitude=0.5), t_final=1.0, dt=1e-3, q0=[0.3, 0.2])
    assert res.status == "diverged" and res.t_stop < 1.0
    assert "became NaN or infinite" in res.message and "state entries [" in res.message
    assert np.all(np.isfinite(res.q)), "the kept samples are the finite ones"


@pytest.mark.parametrize("overrides, message", [
    (dict(t_final="20"), "sim.t_final must be a number; got '20'"),
    (dict(dt=None), "sim.dt must be a number; got None"),
    (dict(bound=True), "sim.bound must be a number; got True"),
    (dict(save_every="2"), "sim.save_every must be a number; got '2'"),
    (dict(q0="ab"), "sim.q0 must be a sequence of numbers, one per joint; got 'ab'"),
    (dict(disturbance=[{"type": "sine", "joint": 1}]), "disturbance[0] must be a SineTorque, PulseTrain or"),
])
def test_arguments_of_the_wrong_type_are_config_errors(overrides, message):
    kw = dict(t_final=0.1, dt=1e-3)
    kw.update(overrides)
    with pytest.raises(ConfigError) as err:
        simulate(LEWIS, PD(), JointSinusoid(), **kw)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)
