"""The Slurm job backend (utils/slurm.sh) against a real one-node Slurm cluster that the tests start
(utils/setup_slurm.sh: Debian's slurm-wlm and munge, slurmctld and slurmd on localhost) and stop."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    """The environment of a running one-node cluster; skipped, with the reason, only where it cannot
    be started (no root to install it, no Debian package to install, daemons that do not come up)."""
    d = tmp_path_factory.mktemp("slurm")
    env = dict(os.environ, VSYNTH_SLURMCTLD_PORT=str(_free_port()), VSYNTH_SLURMD_PORT=str(_free_port()))
    proc = subprocess.run([str(ROOT / "utils/setup_slurm.sh"), str(d)], env=env, capture_output=True, text=True)
    if proc.returncode != 0:  # the setup installs it where it can (as root, from Debian's packages)
        pytest.skip(f"a one-node Slurm cannot be started here: {proc.stderr.strip()}")
    env["SLURM_CONF"] = proc.stdout.strip().split("=", 1)[1]
    yield env
    subprocess.run([str(ROOT / "utils/setup_slurm.sh"), "--stop", str(d)], env=env, capture_output=True)


def _slurm(env, *args, **kw):
    return subprocess.run([str(ROOT / "utils/slurm.sh"), *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, **kw)


def test_an_array_runs_on_the_cluster_its_logs_are_collected_and_a_failed_task_is_named(slurm, tmp_path):
    """One JOB=1:3 array (each Slurm array costs seconds of scheduling): tasks 1 and 3 succeed, and
    their logs are where run_local.sh puts them; task 2 exits 1, which fails the call, naming it alone."""
    proc = _slurm(slurm, "JOB=1:3", tmp_path / "log/hello.JOB.log", "echo hello from JOB | tr a-z A-Z; [ JOB -ne 2 ]")
    assert proc.returncode == 1
    for k in (1, 3):
        log = (tmp_path / f"log/hello.{k}.log").read_text()
        assert f"HELLO FROM {k}" in log and "(Slurm job " in log and f"task {k} on " in log
        assert log.rstrip().splitlines()[-1].startswith("# Ended (code 0)")
        assert f"job {k} failed" not in proc.stderr
    assert (tmp_path / "log/hello.2.log").read_text().rstrip().splitlines()[-1].startswith("# Ended (code 1)")
    assert f"job 2 failed, log is in {tmp_path}/log/hello.2.log" in proc.stderr and "HELLO FROM 2" in proc.stderr
    assert "1 / 3 failed (Slurm array " in proc.stderr
    assert (tmp_path / "log/q/hello.sh").is_file()


def test_max_jobs_run_is_honoured(slurm, tmp_path):
    proc = _slurm(slurm, "--max-jobs-run", 1, "JOB=1:2", tmp_path / "log/s.JOB.log",
                  "date +%s.%N; sleep 1; date +%s.%N")
    assert proc.returncode == 0, proc.stderr  # a call whose tasks all succeed succeeds
    assert all((tmp_path / f"log/s.{k}.log").read_text().rstrip().endswith("seconds") for k in (1, 2))
    spans = []
    for k in (1, 2):
        times = [float(x) for x in (tmp_path / f"log/s.{k}.log").read_text().split() if x[:1].isdigit() and "." in x]
        spans.append((times[0], times[-1]))
    spans.sort()
    assert all(a[1] <= b[0] for a, b in zip(spans, spans[1:])), spans  # one at a time


def test_interrupting_the_caller_cancels_the_array(slurm, tmp_path):
    args = ["--max-jobs-run", "1", "JOB=1:4", str(tmp_path / "log/c.JOB.log"), "sleep", "60"]
    # As from a terminal, where Ctrl-C reaches the caller: a suite run in the background (nohup, &)
    # has SIGINT ignored, and a shell cannot trap a signal that it was started with ignored.
    p = subprocess.Popen([str(ROOT / "utils/slurm.sh"), *args], cwd=ROOT, env=slurm, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    for _ in range(100):  # until the first task runs
        if (tmp_path / "log/c.1.log").is_file():
            break
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 130 and "interrupted: cancelled Slurm array" in err, err
    array = err.split("cancelled Slurm array ")[1].split()[0]
    for _ in range(50):
        queue = subprocess.run(["squeue", "-h", "-j", array], env=slurm, capture_output=True, text=True).stdout
        if not queue.strip():
            break
        time.sleep(0.2)
    assert not queue.strip(), queue


def test_bad_settings_are_named(slurm, tmp_path):
    conf = tmp_path / "slurm.conf"
    conf.write_text("partition=local\nqueue=fast\n")
    proc = _slurm(slurm, "--config", conf, "JOB=1:2", tmp_path / "log/x.JOB.log", "true")
    assert proc.returncode == 1 and f"{conf}: cannot read the line 'queue=fast'" in proc.stderr
    conf.write_text("partition=nosuchpartition\n")
    proc = _slurm(slurm, "--config", conf, "JOB=1:2", tmp_path / "log/x.JOB.log", "true")
    assert proc.returncode == 1 and "sbatch did not submit the array" in proc.stderr
    assert "partition" in proc.stderr.lower()
