"""Sweeps on a real Dask LocalCluster: kill and resume, worker deaths (slow: cluster start-ups)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flexctl.sweep import draw_samples, load_sweep, make_client, read_rows, run_sweep

ROOT = Path(__file__).resolve().parents[1]

CHEAP = '''
import math, os, time
from pathlib import Path

def evaluate(sample, ctx):
    """Deterministic closed form (first frequency of a tip-loaded cantilever, Rayleigh) + a delay."""
    time.sleep(0.25)
    m = sample.values["payload_mass"]
    k = 1.0 + sample.values["link1_E_pct"] / 100.0
    f = math.sqrt(k / (1.0 + 4.2 * m / 0.0473))
    return {"f_ratio": f, "pass.f_ratio": f > 0.8, "margin.f_ratio": f / 0.8 - 1.0}

def die_once(sample, ctx):
    """Kills its worker process the first time it runs sample index 3."""
    marker = Path(ctx) / f"{sample.id}.attempt"
    if sample.index == 3 and not marker.exists():
        marker.write_text("1")
        os._exit(1)
    return {"index": float(sample.index), "pass.ok": True}

def always_die(sample, ctx):
    if sample.index == 1:
        os._exit(1)
    return {"index": float(sample.index), "pass.ok": True}
'''

SWEEP = '''[sweep]
name = "kill"
design = "design.toml"
seed = 11
samples = 20
[parameters.payload_mass]
distribution = "uniform"
low = 0.0
high = 0.05
[parameters.link1_E_pct]
distribution = "uniform"
low = -10.0
high = 10.0
'''


@pytest.fixture()
def work(tmp_path, monkeypatch):
    (tmp_path / "arm.toml").write_text((ROOT / "designs" / "seed_arm.toml").read_text())
    (tmp_path / "design.toml").write_text('[design]\nname = "t"\nplant = "arm.toml"\ncontroller = "lqg"\n')
    (tmp_path / "sweep.toml").write_text(SWEEP)
    (tmp_path / "cheapmod.py").write_text(CHEAP)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def _cmd(out):
    return [sys.executable, "-m", "flexctl", "sweep", "sweep.toml", "--workers", "2", "--out", str(out),
            "--evaluate", "cheapmod:evaluate", "--no-progress"]


def _env(work):
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(work), str(ROOT), os.environ.get("PYTHONPATH", "")])}


@pytest.mark.slow
def test_killed_and_resumed_sweep_gives_the_same_results_file(work):
    env = _env(work)
    full = subprocess.run(_cmd(work / "A"), cwd=work, env=env, capture_output=True, text=True, timeout=180)
    assert full.returncode in (0, 1), full.stderr
    rows_a = (work / "A" / "results.jsonl").read_text().splitlines()
    assert len(rows_a) == 20

    proc = subprocess.Popen(_cmd(work / "B"), cwd=work, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    path = work / "B" / "results.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and (not path.exists() or len(read_rows(path)) < 6):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)                  # the sweep, its cluster and its workers
    proc.wait(timeout=30)
    n_killed = len(read_rows(path))
    assert 6 <= n_killed < 20

    resumed = subprocess.run(_cmd(work / "B") + ["--json"], cwd=work, env=env, capture_output=True, text=True,
                             timeout=180)
    assert resumed.returncode in (0, 1), resumed.stderr
    rows_b = path.read_text().splitlines()
    assert sorted(rows_b) == sorted(rows_a)              # same rows, byte for byte, in any order
    assert len({r["id"] for r in read_rows(path)}) == 20
    import json
    info = json.loads(resumed.stdout)
    assert info["skipped"] >= n_killed and info["ran"] == 20 - info["skipped"] and info["missing"] == 0


@pytest.mark.slow
def test_worker_death_is_retried_and_written_once(work):
    import cheapmod

    samples = draw_samples(load_sweep(work / "sweep.toml"))[:8]
    run = run_sweep(samples, cheapmod.die_once, str(work), work / "C", workers=2)
    rows = read_rows(work / "C" / "results.jsonl")
    assert (work / f"{samples[3].id}.attempt").exists()  # the first attempt did kill its worker
    assert sorted(r["id"] for r in rows) == sorted(s.id for s in samples)
    assert all(r["status"] == "ok" for r in rows) and run.ran == 8


@pytest.mark.slow
def test_a_sample_that_keeps_killing_workers_is_recorded_failed(work):
    import dask
    import cheapmod

    samples = draw_samples(load_sweep(work / "sweep.toml"))[:4]
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        client = make_client(workers=2)
        try:
            run_sweep(samples, cheapmod.always_die, None, work / "D", client=client)
        finally:
            client.close()
            client.cluster.close()
    rows = {r["index"]: r for r in read_rows(work / "D" / "results.jsonl")}
    assert len(rows) == 4 and rows[1]["status"] == "failed" and "KilledWorker" in rows[1]["reason"]
    assert all(rows[i]["status"] == "ok" for i in (0, 2, 3))


@pytest.mark.slow
def test_existing_scheduler_address_runs_the_same_sweep(work, capsys):
    from distributed import LocalCluster

    from flexctl.cli import main

    from flexctl.sweep.runner import LOCAL_HTTP_ADDRESS

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=LOCAL_HTTP_ADDRESS,
                      silence_logs=40) as cluster:
        rc = main(["sweep", str(work / "sweep.toml"), "--scheduler", cluster.scheduler_address, "--out",
                   str(work / "E"), "--evaluate", "cheapmod:evaluate", "--no-progress", "--json"])
    import json
    info = json.loads(capsys.readouterr().out)
    assert rc in (0, 1) and info["ran"] == 20 and info["missing"] == 0
    assert main(["sweep", str(work / "sweep.toml"), "--scheduler", "tcp://127.0.0.1:1", "--out", str(work / "F"),
                 "--evaluate", "cheapmod:evaluate", "--no-progress"]) == 2
    assert "--scheduler" in capsys.readouterr().err


@pytest.mark.slow
def test_local_clusters_at_once_take_free_loopback_ports():
    """Two local clusters running at once (two sweeps on one machine) serve HTTP on two free ports
    of the loopback interface, with no warning about a port in use."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        clients = [make_client(workers=1), make_client(workers=1)]
    try:
        servers = [c.cluster.scheduler.http_server for c in clients]
        assert servers[0].port != servers[1].port
        assert all(s.address == "127.0.0.1" for s in servers)
        assert not [w for w in caught if "already in use" in str(w.message)]
    finally:
        for c in clients:
            c.close()
            c.cluster.close()
