"""Sweeps and tuning on a real two-worker Dask LocalCluster: the table's rows against serial
``neuroarm run``, independence from workers and chunking, a worker killed mid-sweep, the command
killed with SIGKILL and resumed, a tune that beats its starting point, and one-line errors."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
from conftest import set_args, short_run

for _name in ("dask", "distributed", "optuna", "pyarrow", "pandas"):
    pytest.importorskip(_name)

import pandas as pd  # noqa: E402

import neuroarm  # noqa: E402
from neuroarm.cli import main  # noqa: E402
from neuroarm.scenarios import load_scenario, run_scenario  # noqa: E402
from neuroarm.studies.axes import draw, grid_axis, random_axis, values_axis  # noqa: E402
from neuroarm.studies.cluster import open_client  # noqa: E402
from neuroarm.studies.runs import flatten  # noqa: E402
from neuroarm.studies.sweep import SweepPlan, make_plan, read_sweep, run_sweep  # noqa: E402
from neuroarm.studies.sweep_report import pareto_front, write_report  # noqa: E402
from neuroarm.studies.tune import PENALTY, best_trial, make_tune_plan, run_tune, start_trial, write_best  # noqa: E402

CT = "baseline/ct-lewis-circle"
PD = "baseline/pd-lewis-circle"
SHORT = short_run(0.5)


@pytest.fixture(scope="module")
def client():
    with open_client(workers=2) as c:
        yield c


def _frames_identical(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def _equal(x, y) -> bool:
    if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
        return True
    return x == y


def _run_cli(args, capsys):
    with pytest.raises(SystemExit) as ex:
        main(args)
    captured = capsys.readouterr()
    return ex.value.code, captured.out, captured.err


# --- axes -------------------------------------------------------------------------------------

def test_axes_values_and_draws():
    assert grid_axis("plant.m2=2:4:5").values == (2.0, 2.5, 3.0, 3.5, 4.0)
    assert grid_axis("plant.m2=3:3:1").values == (3.0,)
    axis = values_axis("controller.kp=100,2.5e2,400")
    assert axis.values == (100.0, 250.0, 400.0) and axis.texts == ("100", "2.5e2", "400")
    assert values_axis("sim.method=rk4,euler").values == ("rk4", "euler")
    u = random_axis("plant.m2=uniform(2.3,6.0)")
    x = np.array([draw(u, 11, j) for j in range(4000)])
    assert x.min() >= 2.3 and x.max() <= 6.0
    assert abs(x.mean() - 4.15) < 4 * (3.7 / math.sqrt(12)) / math.sqrt(x.size)
    lg = np.log([draw(random_axis("controller.kz=loguniform(0.1,10)"), 3, j) for j in range(4000)])
    assert lg.min() >= math.log(0.1) and lg.max() <= math.log(10) and abs(lg.mean()) < 4 * 1.33 / math.sqrt(4000)
    nrm = np.array([draw(random_axis("plant.fc=normal(1,0.5)"), 3, j) for j in range(4000)])
    assert abs(nrm.mean() - 1) < 4 * 0.5 / math.sqrt(4000) and abs(nrm.std() - 0.5) < 0.05
    # a draw depends on (seed, index, key) only: not on the other axes, not on the order of drawing
    assert draw(u, 11, 17) == x[17] and draw(u, 12, 17) != x[17]
    assert draw(random_axis("plant.m2=uniform(2.3,6.0)"), 11, 17) == x[17]


def test_plan_runs_and_manifest_round_trip():
    plan = make_plan(CT, grid=["plant.m2=2:3:3"], values=["controller.kp=50,100"],
                     random=["plant.fc=uniform(0,1)"], runs=4, seed=5, sets=SHORT)
    assert plan.n_runs == 3 * 2 * 4 and plan.chunk == 1
    assert SweepPlan.from_toml(plan.to_toml()) == plan
    a = plan.assignment(4 * 3 + 2)  # grid point 3 = (m2 index 1, kp index 1), draw 2
    assert a.row()["plant.m2"] == 2.5 and a.row()["controller.kp"] == 100.0
    assert a.row()["plant.fc"] == plan.assignment(2).row()["plant.fc"]  # the same draws at every grid point
    assert a.overrides()[:2] == ["plant.m2=2.5", "controller.kp=100"]


def test_pareto_front_against_brute_force(rng):
    x, y = rng.random(300), rng.random(300)
    front = set(pareto_front(x, y).tolist())
    dominated = {i for i in range(300) for j in range(300)
                 if x[j] <= x[i] and y[j] <= y[i] and (x[j] < x[i] or y[j] < y[i])}
    assert front == set(range(300)) - dominated


# --- sweeps on the cluster --------------------------------------------------------------------

def test_local_cluster_listens_on_localhost_only(client):
    addresses = [client.scheduler.address, *client.scheduler_info()["workers"]]
    assert len(addresses) == 3 and all(a.startswith("tcp://127.0.0.1:") for a in addresses)
    assert sorted(client.nthreads().values()) == [1, 1]


def test_sweep_rows_equal_serial_runs(client, tmp_path, capsys):
    plan = make_plan(CT, grid=["plant.m2=2:4:3"], random=["plant.fc=uniform(0,2)"], runs=2, sets=SHORT, chunk=2)
    run_sweep(plan, tmp_path / "sw", client=client)
    frame = neuroarm.read_sweep(tmp_path / "sw")
    assert frame["run"].tolist() == list(range(6)) and (frame["status"] == "ok").all()
    for i in (1, 4):
        row = frame.loc[i].to_dict()
        sets = [*SHORT, f"plant.m2={row['plant.m2']!r}", f"plant.fc={row['plant.fc']!r}"]
        out = tmp_path / f"run{i}"
        main(["run", CT, *sum((["--set", s] for s in sets), []), "--no-plots", "--out", str(out)])
        metrics = flatten(json.loads((out / "metrics.json").read_text()))
        assert metrics and all(_equal(row[k], v) for k, v in metrics.items()), \
            {k: (row[k], v) for k, v in metrics.items() if not _equal(row[k], v)}
    # the rows of a run differ from their neighbours: the values reached the scenario
    assert frame["effort_nm2s.1"].nunique() == 6


def test_sweep_table_independent_of_workers_and_chunks(client, tmp_path):
    kw = dict(values=["plant.m2=2.3,4.0"], random=["plant.fc=uniform(0,2)", "plant.fv=normal(0.2,0.05)"],
              runs=3, sets=SHORT)
    run_sweep(make_plan(CT, chunk=1, **kw), tmp_path / "a", client=client)
    run_sweep(make_plan(CT, chunk=4, **kw), tmp_path / "b")  # serially in this process
    a, b = read_sweep(tmp_path / "a"), read_sweep(tmp_path / "b")
    _frames_identical(a, b)
    # one axis more leaves the draws of the others as they were
    run_sweep(make_plan(CT, values=kw["values"], random=kw["random"][:1], runs=3, sets=SHORT), tmp_path / "c")
    assert read_sweep(tmp_path / "c")["plant.fc"].tolist() == a["plant.fc"].tolist()


def test_grid_with_diverging_and_invalid_cells_report(client, tmp_path):
    # kp = 1e7 makes RK4 at 1 ms unstable; the PD law refuses kd < 0 (an invalid run, not a crash)
    plan = make_plan(PD, grid=["controller.kd=-40:40:3"], values=["controller.kp=400,1e7"], sets=SHORT, chunk=2)
    run_sweep(plan, tmp_path / "g", client=client)
    report, counts = write_report(tmp_path / "g")
    frame = read_sweep(tmp_path / "g")
    status = dict(zip(zip(frame["controller.kd"], frame["controller.kp"]), frame["status"]))
    assert status == {(-40.0, 400.0): "invalid", (-40.0, 1e7): "invalid", (0.0, 400.0): "ok", (40.0, 400.0): "ok",
                      (0.0, 1e7): "diverged", (40.0, 1e7): "diverged"}
    diverged, ok = frame["status"] == "diverged", frame["status"] == "ok"
    assert (frame.loc[diverged, "t_final_s"] < 0.5).all() and (frame.loc[ok, "t_final_s"] == 0.5).all()
    assert "kd must be >= 0" in frame.loc[frame["status"] == "invalid", "message"].iloc[0]
    assert counts == {"ok": 2, "diverged": 2, "invalid": 2}
    text = report.read_text()
    assert "heatmap.png" in text and "pareto.png" in text and "| diverged | 2 |" in text
    for name in ("heatmap.png", "pareto.png"):
        assert (tmp_path / "g" / name).stat().st_size > 1000


def test_report_of_a_sweep_without_one_ok_run(tmp_path):
    """Every run refused (the scenario's [2, 20] s max window lies beyond the 0.5 s horizon): the
    report and its figures are still written, without a warning, and name the refusal."""
    import warnings

    plan = make_plan(CT, grid=["plant.m2=2:3:2"], random=["plant.fc=uniform(0,1)"], runs=1,
                     sets=["sim.t_final=0.5", "metrics.rms_window=[0.0,0.5]"])
    run_sweep(plan, tmp_path / "n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        report, counts = write_report(tmp_path / "n")
    assert counts == {"invalid": 2}
    text = report.read_text()
    assert "| invalid | 2 |" in text and "metrics.max_window = [2, 20] s keeps 0 logged samples" in text
    for name in ("error_vs_plant_m2.png", "error_histogram.png", "error_vs_plant_fc.png", "pareto.png"):
        assert (tmp_path / "n" / name).stat().st_size > 1000, name


def test_resume_after_sigkill_gives_the_uninterrupted_table(client, tmp_path):
    args = [CT, "--random", "plant.m2=uniform(2.3,6.0)", "--runs", "40", "--chunk", "1", "--seed", "3",
            *set_args(short_run(20.0, 10.0))]  # runs long enough that the kill comes before the last chunk
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "neuroarm", "sweep", *args, "--workers", "2", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    chunks = out / "chunks"
    try:
        deadline = time.monotonic() + 300
        while not (chunks.is_dir() and any(chunks.glob("chunk-*.parquet"))) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the command and its worker processes, at once
        proc.wait()
    done = len(list(chunks.glob("chunk-*.parquet")))
    assert 0 < done < 40, f"the kill came after {done} of 40 chunks"
    # the same command again with --resume, on the running cluster this time
    resumed = subprocess.run([sys.executable, "-m", "neuroarm", "sweep", *args, "--resume", "--out", str(out),
                              "--scheduler", client.scheduler.address], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    frame = read_sweep(out)
    assert frame["run"].tolist() == list(range(40))  # none lost, none twice
    reference = make_plan(CT, random=["plant.m2=uniform(2.3,6.0)"], runs=40, chunk=1, seed=3,
                          sets=short_run(20.0, 10.0))
    run_sweep(reference, tmp_path / "whole", client=client)
    _frames_identical(frame, read_sweep(tmp_path / "whole"))
    assert not list(chunks.glob(".chunk-*")), "a temporary chunk file was left"


def test_a_worker_killed_mid_chunk_has_its_chunk_retried(client, tmp_path):
    # 100-s runs in pairs: a chunk lasts long enough (about 50 ms) that the other worker is still
    # inside one when the first finishes (1-s runs took a few ms a chunk, too short to catch)
    plan = make_plan(CT, random=["plant.m2=uniform(2.3,6.0)"], runs=24, chunk=2, seed=9, sets=["sim.t_final=100"])
    killed = []

    def kill_a_busy_worker(done, total):
        if done and not killed:
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

    run_sweep(plan, tmp_path / "k", client=client, progress=kill_a_busy_worker)
    assert killed, "no worker was busy when a chunk finished"
    run_sweep(plan, tmp_path / "serial")
    _frames_identical(read_sweep(tmp_path / "k"), read_sweep(tmp_path / "serial"))
    client.wait_for_workers(2, timeout=120)  # the nanny restarts the worker for the tests after this one


# --- tuning -----------------------------------------------------------------------------------

def test_tune_beats_its_starting_point_and_resumes(client, tmp_path):
    plan = make_tune_plan(PD, params=["controller.kp=50:2000:log", "controller.kd=5:200:log"], trials=10,
                          sets=short_run(1.0, 0.5))
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = run_tune(plan, storage, client=client)
    start, best = start_trial(study), best_trial(study)
    assert start.params == {"controller.kp": 400.0, "controller.kd": 40.0}
    assert best.value < start.value
    done = [t for t in study.get_trials() if t.state.name == "COMPLETE"]
    assert len(done) == 10
    # the score is the sum over the joints of the scenario's rms_error_rad, run anew here
    sets = [*plan.sets, f"controller.kp={best.params['controller.kp']!r}",
            f"controller.kd={best.params['controller.kd']!r}"]
    _, metrics = run_scenario(load_scenario(PD, sets))
    assert best.value == math.fsum(metrics["rms_error_rad"])
    # a trial left running by a killed process is failed and asked again; the study ends at 12
    import optuna

    stale = optuna.load_study(study_name="neuroarm-tune", storage=storage).ask(
        {"controller.kp": optuna.distributions.FloatDistribution(50, 2000, log=True),
         "controller.kd": optuna.distributions.FloatDistribution(5, 200, log=True)})
    longer = make_tune_plan(PD, params=["controller.kp=50:2000:log", "controller.kd=5:200:log"], trials=12,
                            sets=plan.sets)
    study = run_tune(longer, storage, client=client)
    states = [t.state.name for t in study.get_trials()]
    assert states.count("COMPLETE") == 12 and states[stale.number] == "FAIL"
    again = [t for t in study.get_trials() if t.number > stale.number and t.params == stale.params]
    assert again and again[0].state.name == "COMPLETE"
    assert len(run_tune(longer, storage, client=client).get_trials()) == len(states)  # nothing left to do


def test_tune_command_penalises_divergence_and_writes_best(client, tmp_path, capsys):
    out = tmp_path / "tune"
    # kp above about 5e6 makes RK4 at 1 ms unstable, kd < 0 is refused by the PD law: both score PENALTY
    main(["tune", PD, "--param", "controller.kd=-20:60", "--param", "controller.kp=1e3:3e7:log", "--trials", "8",
          "--constraint", "peak_torque_nm.1<=20000", *set_args(SHORT), "--seed", "1", "--out", str(out),
          "--scheduler", client.scheduler.address])
    import optuna

    study = optuna.load_study(study_name="neuroarm-tune", storage=f"sqlite:///{out / 'study.db'}")
    trials = [t for t in study.get_trials() if t.state.name == "COMPLETE"]
    assert len(trials) == 8
    failed = [t for t in trials if t.user_attrs["status"] != "ok"]
    assert failed and all(t.value == PENALTY for t in failed)
    assert all(t.params["controller.kd"] < 0 for t in failed if t.user_attrs["status"] == "invalid")
    assert all(t.params["controller.kp"] > 3e6 for t in failed if t.user_attrs["status"] == "diverged")
    for t in trials:  # feasible means ok and within the constraint
        peak = t.user_attrs["constraints"]["peak_torque_nm.1<=20000.0"]
        assert t.user_attrs["feasible"] == (t.user_attrs["status"] == "ok" and peak <= 20000)
    for name in ("best.toml", "report.md", "optimization_history.png", "param_importances.png"):
        assert (out / name).is_file(), name
    best = best_trial(study)
    tuned = load_scenario(out / "best.toml")
    assert tuned.controller.kd == best.params["controller.kd"] and tuned.config.sim.t_final == 0.5
    _, metrics = run_scenario(tuned)
    assert math.fsum(metrics["rms_error_rad"]) == best.value and metrics["peak_torque_nm"][0] <= 20000
    assert "best" in capsys.readouterr().out


def test_robust_score_is_the_worst_case_over_the_same_draws(tmp_path):
    kw = dict(params=["controller.kp=100:1000:log"], robust=["plant.m2=uniform(2.3,6.0)"], robust_runs=3,
              trials=3, seed=4, sets=SHORT)
    plan = make_tune_plan(PD, **kw)
    study = run_tune(plan, f"sqlite:///{tmp_path / 'r.db'}")  # serially in this process
    masses = [float(o.split("=")[1]) for j in range(3) for o in plan.overrides({"controller.kp": 1.0}, j)
              if o.startswith("plant.m2=")]
    assert len(set(masses)) == 3 and all(2.3 <= m <= 6.0 for m in masses)
    for t in study.get_trials():
        per_draw = [math.fsum(run_scenario(load_scenario(PD, [*plan.sets, f"controller.kp={t.params['controller.kp']!r}",
                                                              f"plant.m2={m!r}"]))[1]["rms_error_rad"])
                    for m in masses]
        assert t.user_attrs["objective_per_draw"] == per_draw and t.value == max(per_draw)
    median = run_tune(make_tune_plan(PD, **{**kw, "robust_quantile": 0.5}), f"sqlite:///{tmp_path / 'm.db'}")
    t = median.get_trials()[0]
    assert t.value == float(np.median(t.user_attrs["objective_per_draw"]))


def test_cmaes_study_penalises_infeasible_trials(tmp_path):
    pytest.importorskip("cmaes")
    plan = make_tune_plan(PD, params=["controller.kp=100:1000:log", "controller.kd=10:100"], trials=5,
                          sampler="cmaes", constraints=["peak_torque_nm.1<=0.001"], seed=2,
                          sets=SHORT)
    study = run_tune(plan, f"sqlite:///{tmp_path / 'c.db'}")
    trials = study.get_trials()
    assert [t.state.name for t in trials] == ["COMPLETE"] * 5 and trials[0].params == {"controller.kp": 400.0,
                                                                                       "controller.kd": 40.0}
    assert type(study.sampler).__name__ == "CmaEsSampler"
    for t in trials:  # every run is ok but no arm follows a circle with 1 mN m: all penalised, none best
        assert t.user_attrs["status"] == "ok" and not t.user_attrs["feasible"] and t.value == PENALTY
        assert 100 <= t.params["controller.kp"] <= 1000 and 10 <= t.params["controller.kd"] <= 100
    assert best_trial(study) is None and write_best(tmp_path, plan, study) is None


# --- bad input --------------------------------------------------------------------------------

@pytest.mark.parametrize("args, message", [
    (["sweep", CT, "--grid", "controller.gain=0:1:3"], "--grid controller.gain=0:1:3: ct-lewis-circle.toml: controller.gain: unknown key"),
    (["sweep", CT, "--grid", "plant.m2=1:2:0"], "N must be a whole number >= 1; got 0"),
    (["sweep", CT, "--random", "plant.m2=uniform(3,2)"], "the lower bound 3 is above the upper bound 2"),
    (["sweep", CT, "--random", "plant.m2=gamma(1,2)"], "unknown distribution 'gamma'"),
    (["sweep", CT, "--values", "plant.m2=1,-2"], "plant.m2: Input should be greater than 0"),
    (["sweep", CT, "--grid", "plant.m2=1:2:3", "--values", "plant.m2=3"], "plant.m2 is already swept"),
    (["sweep", CT, "--grid", "plant.m2=1:2:3", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
     "--workers and --scheduler exclude each other"),
    (["tune", CT, "--param", "controller.kp=10:5"], "needs finite LOW < HIGH"),
    (["tune", CT, "--param", "controller.kp=10:50", "--objective", "rms_err"], "--objective 'rms_err': not a figure"),
    (["tune", CT, "--param", "controller.kp=10:50", "--sampler", "grid"], "--sampler must be one of tpe, cmaes"),
])
def test_bad_axes_one_line_exit_2_nothing_written(args, message, tmp_path, capsys):
    out = tmp_path / "x"
    code, _, err = _run_cli(args + ["--out", str(out)], capsys)
    assert code == 2 and message in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_sweep_folder_refuses_a_second_sweep_and_a_changed_resume(tmp_path, capsys):
    out = tmp_path / "s"
    plan = make_plan(CT, grid=["plant.m2=2:3:2"], sets=SHORT)
    run_sweep(plan, out)
    before = (out / "sweep.toml").read_text()
    code, _, err = _run_cli(["sweep", CT, "--grid", "plant.m2=2:3:2", "--out", str(out)], capsys)
    assert code == 2 and "already holds a sweep; add --resume" in err
    code, _, err = _run_cli(["sweep", CT, "--grid", "plant.m2=2:3:3", "--resume", "--out", str(out),
                             *set_args(SHORT)], capsys)
    assert code == 2 and "--resume" in err and "the axes" in err
    assert (out / "sweep.toml").read_text() == before and tomllib.loads(before)["n_runs"] == 2
