"""`pedestal tune` as a user runs it: real subprocesses, a real process pool, a real Dask
LocalCluster on 127.0.0.1, and `pedestal simulate` reproducing the written result."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SHORT = ("--duration", "2", "--validate-duration", "2", "--popsize", "6")


def command(*args: str) -> list[str]:
    exe = shutil.which("pedestal") or sys.executable
    return [exe, *args] if exe.endswith("pedestal") else [exe, "-m", "backend.cli", *args]


def run(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command(*args), capture_output=True, text=True, timeout=timeout)


def test_tune_writes_a_result_that_simulate_reproduces_exactly(tmp_path: Path) -> None:
    out = tmp_path / "fpi.json"
    r = run("tune", "--coding", "feature", "--generations", "2", "--seed", "1", *SHORT,
            "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "gen 2/2" in r.stderr and "best ITAE" in r.stderr and "left" in r.stderr
    data = json.loads(out.read_text())
    assert data["coding"]["name"] == "feature" and data["trajectory"] == "paper-sim"
    assert data["validation_trajectory"] == "paper-exp" and data["seed"] == 1
    assert [h["generation"] for h in data["history"]] == [1, 2]
    assert data["score"] == "measured" and data["plant_seeds"] == [0]
    assert data["held_out_plant_seeds"] == [1, 2, 3, 4]
    itae = data["itae"]
    assert itae["tuned"]["measured"]["total"] <= itae["start"]["measured"]["total"]
    assert set(itae["validation"]) == {"measured", "true"}
    assert {"pitch", "azimuth", "total"} <= set(itae["held_out"]["true"])
    sim = run("simulate", "--params", str(out), "--trajectory", "paper-sim", "--duration", "2",
              "--json")
    assert sim.returncode == 0, sim.stderr
    got = json.loads(sim.stdout)["scores"]
    for pose in ("measured", "true"):
        for axis in ("pitch", "azimuth"):
            assert got[pose][axis]["itae"] == itae["tuned"][pose][axis]


PI_ARGS = ("tune", "--coding", "pi", "--generations", "2", "--seed", "4", *SHORT)


@pytest.fixture(scope="module")
def serial_pi(tmp_path_factory: pytest.TempPathFactory) -> list[float]:
    out = tmp_path_factory.mktemp("serial") / "a.json"
    r = run(*PI_ARGS, "--out", str(out))
    assert r.returncode == 0, r.stderr
    return json.loads(out.read_text())["z"]


def test_two_workers_give_the_serial_result(tmp_path: Path, serial_pi: list[float]) -> None:
    pooled = tmp_path / "b.json"
    r = run(*PI_ARGS, "--workers", "2", "--out", str(pooled))
    assert r.returncode == 0, r.stderr
    assert json.loads(pooled.read_text())["z"] == serial_pi


def test_dask_cluster_gives_the_serial_result(tmp_path: Path, serial_pi: list[float]) -> None:
    distributed = pytest.importorskip("dask.distributed")
    remote = tmp_path / "b.json"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        r = run(*PI_ARGS, "--dask", cluster.scheduler_address, "--out", str(remote))
    assert r.returncode == 0, r.stderr
    assert json.loads(remote.read_text())["z"] == serial_pi


def test_resume_goes_on_from_the_checkpoint_and_refuses_other_settings(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    args = ("tune", "--coding", "pi", "--seed", "2", *SHORT, "--out", str(out))
    assert run(*args, "--generations", "1").returncode == 0
    checkpoint = tmp_path / "r.checkpoint.json"
    assert json.loads(checkpoint.read_text())["checkpoint"]["generation"] == 1
    first = json.loads(out.read_text())
    r = run(*args, "--generations", "3", "--resume")
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    assert [h["generation"] for h in data["history"]] == [1, 2, 3]
    assert data["history"][0] == first["history"][0]
    assert data["itae"]["best_during_tuning"] <= first["itae"]["best_during_tuning"]
    other = run("tune", "--coding", "pi", "--seed", "5", *SHORT, "--out", str(out),
                "--generations", "4", "--resume")
    assert other.returncode == 2 and "seed" in other.stderr


def test_ctrl_c_stops_after_the_generation_and_writes_the_best_so_far(tmp_path: Path) -> None:
    out = tmp_path / "c.json"
    checkpoint = tmp_path / "c.checkpoint.json"
    proc = subprocess.Popen(
        command("tune", "--coding", "pi", "--generations", "500", *SHORT, "--out", str(out)),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        deadline = time.monotonic() + 180
        while not checkpoint.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        assert checkpoint.exists(), "no generation finished"
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    data = json.loads(out.read_text())
    assert data["status"] == "stopped" and 1 <= data["generations_done"] < 500
    assert "stopped" in stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--generations", "2", "--popsize", "3"), "--popsize"),
        (("--generations", "2", "--trajectory", "nowhere"), "--trajectory"),
    ],
)
def test_bad_arguments_exit_2_naming_the_argument(
    tmp_path: Path, args: tuple[str, ...], needle: str
) -> None:
    r = run("tune", "--coding", "pi", *args, "--out", str(tmp_path / "x.json"))
    assert r.returncode == 2 and needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_paper_tune_adds_fig12_table_iii_and_the_reductions_against_pi(tmp_path: Path) -> None:
    out = tmp_path / "report"
    r = run("paper", "--tune", "--tune-generations", "2", "--tune-popsize", "5",
            "--sim-duration", "2", "--exp-duration", "2", "--out", str(out), timeout=400)
    assert r.returncode == 0, r.stderr
    report = (out / "report.md").read_text()
    assert "## Tuning by differential evolution" in report and "-12.96 %" in report
    assert "| pitch kp0 | 35.516 |" in report and "FPI, full coding" in report
    assert (out / "fig12_tuning.png").stat().st_size > 10_000
    tune = json.loads((out / "results.json").read_text())["tune"]
    assert set(tune["history"]) == {"pi", "feature", "full"}
    assert all(len(h) == 2 for h in tune["history"].values())
    assert set(tune["reduction_vs_tuned_pi"]) == {"untuned_fpi", "feature", "full"}
