"""The sweep runner: grids, the local process pool, other executors (threads, Dask), failures,
interrupts and resuming. Functions the pool runs are defined at the top level of this module so
the spawned workers can import them."""

from __future__ import annotations

import json
import math
import multiprocessing
import subprocess
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import tissue
from conftest import ROOT
from tissue import sweep, tensile
from tissue.errors import InvalidParameterError
from tissue.tensile import stretch_run

TIMING = ("seconds", "wall_seconds")
# Tiny strips: 18 cells, ~50 ms a test. max_stretch 1.5 goes through T1s to rupture (at 1.42).
# Clamped: this 6 x 3 strip ruptures by 1.5 in them (not in the default sliding grips).
STRETCH_GRID = sweep.grid(chi=[3.6, 3.7], max_stretch=[1.3, 1.5], length=6, width=3, step=0.02, grip="clamp")


def cheap(p: dict) -> dict:
    x = p["x"]
    if x == 5:
        raise ValueError(f"x={x} is out of range")
    if x == 6:
        return {"y": np.arange(3)}  # not a scalar: must be reported, not written
    return {"y": x * x, "root": math.sqrt(x), "even": x % 2 == 0, "label": f"x{x}"}


CALLS: list[int] = []
CALLS_LOCK = threading.Lock()
ABORT_AT: set[int] = set()
FAIL_AT: set[int] = set()


def logged(p: dict) -> dict:
    """cheap(), recording each call; raises KeyboardInterrupt (a crash / Ctrl-C) or ValueError
    for the inputs listed in ABORT_AT / FAIL_AT. Thread-pool only (module state)."""
    with CALLS_LOCK:
        CALLS.append(p["x"])
    if p["x"] in ABORT_AT:
        time.sleep(0.3)  # let the sweep collect the runs before this one first
        raise KeyboardInterrupt
    if p["x"] in FAIL_AT:
        raise ValueError("flaky")
    return {"y": p["x"] * p["x"], "root": math.sqrt(p["x"])}


def comparable(rows: list[dict], drop=TIMING) -> list[str]:
    """Rows as exact text (floats by repr, NaN included), timing columns left out."""
    return [json.dumps({k: v for k, v in r.items() if k not in drop}, sort_keys=True) for r in rows]


@pytest.fixture(autouse=True)
def fresh_log():
    """Each test starts with an empty call log and no planted failures."""
    for state in (CALLS, ABORT_AT, FAIL_AT):
        state.clear()
    yield


@pytest.fixture(scope="module")
def stretch_serial() -> list[dict]:
    return [{**p, **stretch_run(p)} for p in STRETCH_GRID]


def test_grid_is_the_cartesian_product_in_argument_order():
    g = sweep.grid(chi=[3.5, 3.6], kappa=[0.16], seed=range(3))
    assert g == [{"chi": c, "kappa": 0.16, "seed": s} for c in (3.5, 3.6) for s in range(3)]
    assert sweep.grid(chi=np.array([3.5, 3.6]), solver="fire", length=6) == [
        {"chi": 3.5, "solver": "fire", "length": 6},
        {"chi": 3.6, "solver": "fire", "length": 6},
    ]
    assert type(sweep.grid(n=np.arange(2))[1]["n"]) is int
    assert sweep.grid() == [{}]
    with pytest.raises(InvalidParameterError, match="'chi' is empty"):
        sweep.grid(chi=[], kappa=[0.1])


def test_default_pool_keeps_order_and_reports_failures_with_their_parameters(capsys):
    params = sweep.grid(x=range(8), tag="t")
    table = sweep.run(cheap, params, workers=2)  # progress on: the bar is quiet off a terminal
    assert "sweep: failed x=5, tag='t': ValueError: x=5 is out of range" in capsys.readouterr().err
    assert [r["x"] for r in table.rows] == list(range(8))
    assert [r["status"] for r in table.rows] == ["ok"] * 5 + ["failed"] * 2 + ["ok"]
    bad = {r["x"]: r for r in table.failed}
    assert bad[5]["tag"] == "t" and bad[5]["error"] == "ValueError: x=5 is out of range"
    assert bad[6]["error"].startswith("TypeError: fn returned ndarray for 'y'")
    assert bad[5]["y"] is None and bad[5]["seconds"] >= 0
    assert [r["x"] for r in table.ok] == [0, 1, 2, 3, 4, 7]
    assert table.columns == ["x", "tag", "even", "label", "root", "y", "status", "error", "seconds"]
    expected = [{**p, **cheap(p), "status": "ok", "error": None} for p in params if p["x"] not in (5, 6)]
    assert comparable(table.ok, drop=("seconds",)) == comparable(expected)
    y = table.column("y")
    assert y.dtype == float and np.isnan(y[5]) and y[7] == 49.0
    assert table.column("label").dtype == object


def test_stretch_run_on_the_pool_is_bitwise_the_serial_run(stretch_serial):
    table = sweep.run(stretch_run, STRETCH_GRID, workers=2, progress=False)
    assert [r["status"] for r in table.rows] == ["ok"] * 4
    assert comparable(table.rows, drop=(*TIMING, "status", "error")) == comparable(stretch_serial)
    assert table.column("ruptured").tolist() == [False, True, False, True]
    assert np.all(table.column("n_transitions")[[1, 3]] > 0)
    assert set(tensile.STRETCH_COLUMNS) <= set(table.columns)


def test_any_executor_gives_the_same_table(stretch_serial):
    with ThreadPoolExecutor(max_workers=2) as pool:
        table = sweep.run(stretch_run, STRETCH_GRID, executor=pool, progress=False)
    assert comparable(table.rows, drop=(*TIMING, "status", "error")) == comparable(stretch_serial)


def test_dask_client_gives_the_same_table(stretch_serial):
    distributed = pytest.importorskip("distributed")
    # processes=False: the worker is a thread of this process, so the cluster starts in ~1 s.
    with (
        distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
        distributed.Client(cluster) as client,
    ):
        table = sweep.run(stretch_run, STRETCH_GRID, executor=client, progress=False)
        failing = sweep.run(cheap, sweep.grid(x=[4, 5]), executor=client, progress=False)
    assert comparable(table.rows, drop=(*TIMING, "status", "error")) == comparable(stretch_serial)
    assert [r["status"] for r in failing.rows] == ["ok", "failed"]
    assert failing.rows[1]["error"] == "ValueError: x=5 is out of range"


def test_resume_computes_only_the_missing_runs(tmp_path):
    out = tmp_path / "sweep.csv"
    params = sweep.grid(x=[0, 1, 2, 3, 4, 7, 8, 9])
    with ThreadPoolExecutor(max_workers=2) as pool:  # resuming does not depend on the executor
        first = sweep.run(cheap, params[:4], executor=pool, progress=False, out=out)
    assert out.is_file() and not (tmp_path / "sweep.csv.partial").exists()
    full = sweep.run(cheap, params, workers=2, progress=False, out=out)
    # The first four rows were read back, not recomputed: their worker timings are unchanged.
    assert [r["seconds"] for r in full.rows[:4]] == [r["seconds"] for r in first.rows]
    again = sweep.run(cheap, params, workers=2, progress=False, out=out)  # all done: no pool at all
    assert [r["seconds"] for r in again.rows] == [r["seconds"] for r in full.rows]
    with ThreadPoolExecutor(max_workers=2) as pool:
        fresh = sweep.run(cheap, params, executor=pool, progress=False)
    assert comparable(sweep.read_csv(out).rows) == comparable(fresh.rows)
    assert comparable(full.rows) == comparable(fresh.rows)


def test_a_crash_mid_sweep_loses_nothing_finished(tmp_path):
    out = tmp_path / "sweep.csv"
    journal = tmp_path / "sweep.csv.partial"
    params = sweep.grid(x=range(10))
    ABORT_AT.add(4)
    with ThreadPoolExecutor(max_workers=1) as pool, pytest.raises(KeyboardInterrupt) as exc:
        sweep.run(logged, params, executor=pool, progress=False, out=out)
    assert not out.exists()
    journalled = [json.loads(line)["row"]["x"] for line in journal.read_text().splitlines()]
    # The runs before the abort were collected; the one-thread pool may have run a few after it
    # before the sweep cancelled the rest, but those are not collected.
    assert {0, 1, 2, 3} <= set(journalled) and 4 not in journalled
    assert sorted(r["x"] for r in exc.value.table.rows) == sorted(journalled)
    journal.write_text(journal.read_text() + '{"key": "{\\"x\\": 9')  # a line cut short by the crash

    ABORT_AT.clear()
    CALLS.clear()
    with ThreadPoolExecutor(max_workers=2) as pool:
        resumed = sweep.run(logged, params, executor=pool, progress=False, out=out)
    assert sorted(CALLS) == sorted(set(range(10)) - set(journalled))
    assert not journal.exists()
    with ThreadPoolExecutor(max_workers=2) as pool:
        fresh = sweep.run(logged, params, executor=pool, progress=False)
    assert comparable(sweep.read_csv(out).rows) == comparable(fresh.rows) == comparable(resumed.rows)


def test_failed_runs_are_retried_on_resume(tmp_path):
    out = tmp_path / "sweep.csv"
    params = sweep.grid(x=range(6))
    FAIL_AT.update({1, 4})
    with ThreadPoolExecutor(max_workers=2) as pool:
        first = sweep.run(logged, params, executor=pool, progress=False, out=out)
        assert [r["x"] for r in first.failed] == [1, 4]
        assert [r["x"] for r in sweep.read_csv(out).failed] == [1, 4]
        FAIL_AT.clear()
        CALLS.clear()
        second = sweep.run(logged, params, executor=pool, progress=False, out=out)
    assert sorted(CALLS) == [1, 4]
    assert len(second.ok) == 6 and [r["status"] for r in sweep.read_csv(out).rows] == ["ok"] * 6
    # resume=False starts afresh
    CALLS.clear()
    with ThreadPoolExecutor(max_workers=2) as pool:
        sweep.run(logged, params, executor=pool, progress=False, out=out, resume=False)
    assert sorted(CALLS) == list(range(6))


def test_csv_round_trip(tmp_path):
    rows = [
        {
            "chi": 3.6,
            "seed": 0,
            "solver": "fire",
            "s_T": 0.038053828491569304,
            "tiny": 1e-300,
            "big": 2**40,
            "ruptured": True,
            "note": 'a, "quoted"\nline',
            "lambda_U": math.nan,
            "status": "ok",
            "error": None,
            "seconds": 0.25,
        },
        {
            "chi": 3.7,
            "seed": 1,
            "solver": "fire",
            "s_T": -math.inf,
            "tiny": 0.1,
            "big": -3,
            "ruptured": False,
            "note": "x",
            "lambda_U": 1.0,
            "status": "ok",
            "error": None,
            "seconds": 0.5,
        },
        {
            "chi": 3.8,
            "seed": 2,
            "solver": "fire",
            "status": "failed",
            "error": "TopologyError: cascade",
            "seconds": 1.5,
        },
    ]
    table = sweep.SweepTable(rows)
    back = sweep.read_csv(table.to_csv(tmp_path / "t.csv"))
    assert back.columns == table.columns and back.columns[-3:] == ["status", "error", "seconds"]
    assert comparable(back.rows, drop=()) == comparable(table.rows, drop=())
    assert back.column("seed").dtype == np.int64 and back.column("ruptured").dtype == object
    assert np.isnan(back.column("lambda_U")[[0, 2]]).all()
    with pytest.raises(KeyError, match="no column 'nope'"):
        back.column("nope")


def test_bad_input_is_refused_before_any_work():
    with pytest.raises(InvalidParameterError, match="cannot be sent to worker processes"):
        sweep.run(lambda p: {}, [{"x": 1}], progress=False)
    with pytest.raises(InvalidParameterError, match=r"params\[0\] and params\[2\] are the same"):
        sweep.run(cheap, [{"x": 1}, {"x": 2}, {"x": 1}], progress=False)
    with ThreadPoolExecutor(1) as pool, pytest.raises(InvalidParameterError, match="size the executor"):
        sweep.run(cheap, [{"x": 1}], executor=pool, workers=2, progress=False)
    fork_pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))  # starts no process yet
    with fork_pool, pytest.raises(InvalidParameterError, match="forks its workers"):
        sweep.run(cheap, [{"x": 1}], executor=fork_pool, progress=False)
    with pytest.raises(InvalidParameterError, match="executor must be"):
        sweep.run(cheap, [{"x": 1}], executor=object(), progress=False)
    with pytest.raises(InvalidParameterError, match="reserved"):
        sweep.run(cheap, [{"x": 1, "status": "new"}], progress=False)
    with pytest.raises(InvalidParameterError, match="unknown tensile-test parameter.*'seed'"):
        stretch_run({"chi": 3.6, "seed": 0})


def test_results_that_clash_with_parameters_fail_that_run_only():
    def echo(p: dict) -> dict:
        return {"x": p["x"] if p["x"] else 99, "z": 1}

    with ThreadPoolExecutor(1) as pool:
        table = sweep.run(echo, sweep.grid(x=[0, 1]), executor=pool, progress=False)
    assert table.rows[1]["status"] == "ok" and table.rows[1]["z"] == 1
    assert table.rows[0]["error"] == "ValueError: fn returned x=99, which clashes with the parameter x=0"


def test_a_custom_key_decides_what_is_already_done(tmp_path):
    out = tmp_path / "sweep.csv"
    with ThreadPoolExecutor(max_workers=2) as pool:
        sweep.run(
            logged,
            sweep.grid(x=range(4), note="first"),
            executor=pool,
            progress=False,
            out=out,
            key=lambda p: str(p["x"]),
        )
        CALLS.clear()
        table = sweep.run(
            logged,
            sweep.grid(x=range(6), note="second"),
            executor=pool,
            progress=False,
            out=out,
            key=lambda p: str(p["x"]),
        )
    assert sorted(CALLS) == [4, 5]
    assert [r["note"] for r in table.rows] == ["second"] * 6  # the parameters are today's


def test_ensemble_on_a_dask_scheduler(tmp_path):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        distributed.Client(cluster) as client,
    ):
        out = tmp_path / "e.csv"
        p = subprocess.run(
            [
                sys.executable,
                "-m",
                "tissue",
                "ensemble",
                "--samples",
                "2",
                "--cells",
                "20",
                "--aspect",
                "2",
                "--step",
                "0.02",
                "--max-stretch",
                "1.5",
                "--quiet",
                "--out",
                str(out),
                "--scheduler",
                cluster.scheduler_address,
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=300,
        )
        assert p.returncode == 0, p.stderr[-2000:]
        table = sweep.read_csv(out)
        assert [r["seed"] for r in table.rows] == [0, 1] and not table.failed
        # The worker's engine pool was sized to its one thread by the plugin, before any task.
        assert list(client.run(tissue._core.set_num_threads, 7).values()) == [1]
    p = subprocess.run(
        [sys.executable, "-m", "tissue", "ensemble", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert p.returncode == 2 and "--workers sizes the local process pool" in p.stderr
