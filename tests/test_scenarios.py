"""Scenario files: strict loading, overrides, and conformance of every shipped scenario."""

import math

import numpy as np
import pytest

from neuroarm.errors import ConfigError
from neuroarm.scenarios import check_expected, load_scenario, run_scenario, scenario_ids

IDS = scenario_ids()


def test_registry_has_the_baselines():
    assert {"baseline/ct-lewis-bench", "baseline/ct-lewis-circle", "baseline/pd-painter-e1"} <= set(IDS)


@pytest.mark.parametrize("sid", IDS)
def test_every_scenario_loads_and_round_trips(sid, tmp_path):
    sc = load_scenario(sid)
    assert sc.id == sid, "the id in the file must equal its path"
    assert sc.config.source, "every scenario names its source"
    again = tmp_path / "again.toml"
    again.write_text(sc.to_toml())
    sc2 = load_scenario(again)
    assert sc2.plant == sc.plant and sc2.controller == sc.controller and sc2.reference == sc.reference
    assert sc2.config.sim == sc.config.sim and sc2.config.disturbance == sc.config.disturbance


@pytest.mark.parametrize("sid", IDS)
def test_every_scenario_runs_a_short_horizon_deterministically(sid):
    sc = load_scenario(sid)
    dt = sc.config.sim.dt
    cp = sc.config.sim.control_period
    step = cp if cp else dt
    horizon = step * max(1, round(0.05 / step))
    sc = load_scenario(sid, [f"sim.t_final={horizon!r}", f"metrics.rms_window=[0, {horizon!r}]",
                             f"metrics.max_window=[0, {horizon!r}]"])
    a, ma = run_scenario(sc)
    b, mb = run_scenario(sc)
    if sc.config.expected.get("status") == "diverged":
        assert a.status in ("ok", "diverged")
    else:
        assert a.status == "ok", a.message
        assert np.all(np.isfinite(a.q)) and np.all(np.isfinite(a.tau_cmd))
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau) and np.array_equal(a.xc, b.xc)
    assert (a.state_norms or {}).keys() == (b.state_norms or {}).keys()
    assert all(np.array_equal(v, b.state_norms[k]) for k, v in (a.state_norms or {}).items())
    assert ma == {**mb, "wall_time_s": ma["wall_time_s"]}


def test_baseline_scenarios_meet_their_bands():
    for sid in [i for i in IDS if i.startswith("baseline/")]:
        sc = load_scenario(sid)
        _, metrics = run_scenario(sc)
        assert check_expected(metrics, sc.config.expected) == [], sid


def test_overrides_change_numbers_and_types():
    sc = load_scenario("baseline/ct-lewis-circle", ["controller.kp=[50, 60]", "sim.t_final=1.0",
                                                     "reference.omega=6.28"])
    assert sc.controller.kp == (50.0, 60.0)
    assert sc.config.sim.t_final == 1.0
    assert sc.reference.omega == 6.28


def _write(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


BASE = """id = "bad"
[source]
paper = "test"
[plant]
preset = "lewis-2link"
[controller]
type = "pd"
kp = 10.0
[reference]
type = "joint_sine"
amplitude = 0.1
[sim]
t_final = 1.0
dt = 0.001
"""


def test_unknown_key_names_key_and_line(tmp_path):
    path = _write(tmp_path, BASE.replace("kp = 10.0", "kp = 10.0\nkpp = 3.0"))
    with pytest.raises(ConfigError, match=r"bad.toml line 9: controller.kpp: unknown key"):
        load_scenario(path)


def test_nan_and_infinity_are_rejected_with_the_line(tmp_path):
    with pytest.raises(ConfigError, match=r"line 8: controller.kp must be a finite number"):
        load_scenario(_write(tmp_path, BASE.replace("kp = 10.0", "kp = nan")))
    with pytest.raises(ConfigError, match=r"sim.dt must be a finite number"):
        load_scenario(_write(tmp_path, BASE.replace("dt = 0.001", "dt = inf")))


def test_non_positive_mass_and_dt(tmp_path):
    with pytest.raises(ConfigError, match=r"line 6: plant.m2: Input should be greater than 0; got -1.0"):
        load_scenario(_write(tmp_path, BASE.replace('preset = "lewis-2link"', 'preset = "lewis-2link"\nm2 = -1.0')))
    with pytest.raises(ConfigError, match=r"sim.dt: Input should be greater than 0; got 0.0"):
        load_scenario(_write(tmp_path, BASE.replace("dt = 0.001", "dt = 0.0")))


def test_unknown_types_list_the_choices(tmp_path):
    with pytest.raises(ConfigError, match=r"controller.type: unknown controller 'pid'; choose one of .*computed_torque"):
        load_scenario(_write(tmp_path, BASE.replace('type = "pd"', 'type = "pid"')))
    with pytest.raises(ConfigError, match=r"unknown scenario 'kim/fig9'"):
        load_scenario("kim/fig9")


def test_bad_override_syntax():
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        load_scenario("baseline/ct-lewis-circle", ["controller.kp"])


def test_check_expected_reports_each_failure():
    metrics = {"status": "ok", "rms_error_rad": [0.1, 0.2], "peak_torque_nm": [3.0, 4.0]}
    assert check_expected(metrics, {"status": "ok", "rms_error_rad": [0.0, 0.3]}) == []
    fails = check_expected(metrics, {"rms_error_rad": [[0, 0.05], [0, 0.3]], "status": "diverged", "nope": [0, 1]})
    assert any("rms_error_rad[0] = 0.1 outside" in f for f in fails)
    assert any("status = 'ok', expected 'diverged'" in f for f in fails)
    assert any("nope: no such metric" in f for f in fails)
    assert not math.isnan(metrics["rms_error_rad"][0])


def test_a_string_where_a_number_belongs_is_refused_with_the_line(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_scenario(_write(tmp_path, BASE.replace("t_final = 1.0", 't_final = "20"')))
    assert str(err.value) == "bad.toml line 13: sim.t_final: must be a number, not a string; got '20'"
    with pytest.raises(ConfigError, match=r"line 8: controller.kp: must be a number or a list of numbers, not true"):
        load_scenario(_write(tmp_path, BASE.replace("kp = 10.0", "kp = true")))
    with pytest.raises(ConfigError, match=r"sim.q0: entry 1 must be a number, not a string; got \[0.0, '1'\]"):
        load_scenario(_write(tmp_path, BASE + 'q0 = [0.0, "1"]\n'))


def test_an_override_that_is_no_number_is_one_clean_line():
    with pytest.raises(ConfigError) as err:
        load_scenario("baseline/ct-lewis-circle", ["controller.kp=abc"])
    msg = str(err.value)
    assert msg == ("--set controller.kp=abc: controller.kp: must be a number or a list of numbers, not a string; "
                   "got 'abc'")
    assert "float" not in msg and "tuple" not in msg and "\n" not in msg


def test_a_bad_window_prints_its_value_once(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_scenario(_write(tmp_path, BASE + "[metrics]\nrms_window = [30, 20]\n"))
    msg = str(err.value)
    assert msg.startswith("bad.toml line 16: metrics.rms_window: a window is [t0, t1]")
    assert msg.count("30") == 1, msg


@pytest.mark.parametrize("extra, key, line", [
    ("dt = 0.001", "sim.t_final = 1.0 s must be a positive whole multiple of dt = 0.0007 s", 13),
    ("q0 = [0.1, 0.2, 0.3]", "sim.q0 must be 2 finite numbers", 15),
])
def test_errors_found_preparing_the_run_name_file_and_line(tmp_path, extra, key, line):
    text = BASE.replace("dt = 0.001", "dt = 0.0007") if "dt" in extra else BASE + extra + "\n"
    sc = load_scenario(_write(tmp_path, text))
    with pytest.raises(ConfigError) as err:
        run_scenario(sc)
    assert str(err.value).startswith(f"bad.toml line {line if 'dt' not in extra else 13}: {key}"), str(err.value)


def test_an_unreachable_reference_names_file_and_line(tmp_path):
    text = BASE.replace('type = "joint_sine"\namplitude = 0.1',
                        'type = "circle"\ncenter = [3.0, 0.0]\nradius = 0.5\nomega = 1.0')
    sc = load_scenario(_write(tmp_path, text))
    with pytest.raises(ConfigError) as err:
        run_scenario(sc)
    msg = str(err.value)
    assert msg.startswith("bad.toml line 9: reference: ") and "reach" in msg and "\n" not in msg, msg


def test_errors_of_overridden_values_name_the_override():
    with pytest.raises(ConfigError, match=r"^--set sim.dt=0.0007: sim.t_final = 20.0 s must be a positive whole"):
        run_scenario(load_scenario("baseline/ct-lewis-circle", ["sim.dt=0.0007"]))


def test_windows_are_cut_at_the_horizon_and_need_two_samples():
    sc = load_scenario("kim-lewis-2000/fig6b", ["sim.t_final=10"])
    with pytest.raises(ConfigError) as err:
        run_scenario(sc)
    assert str(err.value).startswith("--set sim.t_final=10: metrics.rms_window = [10, 20] s keeps 1 logged sample "
                                     "within the horizon sim.t_final = 10 s")
    with pytest.raises(ConfigError, match=r"metrics.rms_window = \[10, 20\] s keeps 0 logged samples"):
        run_scenario(load_scenario("kim-lewis-2000/fig6b", ["sim.t_final=5"]))
    with pytest.raises(ConfigError, match=r"metrics.max_window = \[0, 0.001\] s keeps 1 logged sample"):
        run_scenario(load_scenario("baseline/ct-lewis-circle", ["sim.save_every=2", "metrics.max_window=[0, 0.001]"]))


def test_a_log_too_large_is_refused_before_allocating():
    with pytest.raises(ConfigError) as err:
        run_scenario(load_scenario("baseline/ct-lewis-circle", ["sim.t_final=1e9", "metrics.rms_window=[0, 1]",
                                                               "metrics.max_window=[0, 1]"]))
    msg = str(err.value)
    assert msg.startswith("--set sim.t_final=1e9: sim.t_final = 1e+09 s at dt = 0.001 s logs 1e+12 samples, ")
    rows, n_values = 10 ** 12 + 1, 1 + 4 + 6 * 2  # t, the arm's state, q_d, qd_d, qdd_d and three torques
    assert f"{rows * n_values * 8 / 1e9:.3g} GB in memory" in msg and "sim.save_every = " in msg


def test_the_written_scenario_records_its_overrides(tmp_path):
    sc = load_scenario("kim-lewis-2000/fig6b", ["sim.t_final=15.0", "controller.kz=4"])
    assert sc.bands == {} and sc.config.expected, "the file's bands stay in the config but do not apply"
    path = tmp_path / "scenario.toml"
    path.write_text(sc.to_toml())
    again = load_scenario(path)
    assert again.id == "kim-lewis-2000/fig6b"
    assert again.config.overrides == {"sim.t_final": 15.0, "controller.kz": 4}
    assert again.config.description.endswith("(modified with --set sim.t_final=15.0, controller.kz=4)")
    assert again.config.expected == {} and again.bands == {}
    assert again.config.sim == sc.config.sim and again.controller == sc.controller
    # a second round of overrides adds to the record
    twice = load_scenario(path, ["sim.dt=0.0005"])
    path.write_text(twice.to_toml())
    assert load_scenario(path).config.overrides == {"sim.t_final": 15.0, "controller.kz": 4, "sim.dt": 0.0005}
    assert load_scenario("kim-lewis-2000/fig6b").bands == load_scenario("kim-lewis-2000/fig6b").config.expected


def test_library_constructors_raise_one_line_config_errors():
    from neuroarm import PD, SineTorque, TwoLinkArm

    for build, text in [(lambda: TwoLinkArm(m1=1.0, m2=-1.0, l1=1.0, l2=1.0),
                         "TwoLinkArm.m2: Input should be greater than 0; got -1.0"),
                        (lambda: PD(kp="abc"), "PD.kp: must be a number or a list of numbers, not a string; got 'abc'"),
                        (lambda: SineTorque(joint=1, amplitude=1.0, acts="output"), "SineTorque.acts: Input should be"),
                        (lambda: PD.model_validate({"kp": 1.0, "gain": 2.0}), "PD.gain: unknown key")]:
        with pytest.raises(ConfigError) as err:
            build()
        assert str(err.value).startswith(text) and "\n" not in str(err.value), str(err.value)
