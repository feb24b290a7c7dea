"""`pedestal paper`: the paper's comparisons rerun, written as Markdown, JSON and PNG plots."""

import json
import os
import shutil
import subprocess
import sys

from pedestal_core.control import TABLE_III_PI


def run(*args: str) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("pedestal") or os.path.join(os.path.dirname(sys.executable), "pedestal")
    return subprocess.run([exe, "paper", *args], capture_output=True, text=True, timeout=400)


def test_report_has_table_vi_the_quoted_ranges_the_verdicts_and_the_plots(tmp_path):
    out = run("--out", str(tmp_path), "--exp-duration", "12", "--sim-duration", "12",
              "--seeds", "2")
    assert out.returncode == 0, out.stderr
    report = (tmp_path / "report.md").read_text()
    assert "33,339" in report and "13,665" in report and "10,783" in report  # Table VI
    assert "[-1.50, +1.30]" in report and "[-0.70, +0.70]" in report  # section 5.2 ranges
    assert "nPCtrl accumulates pitch error" in report
    assert report.count("agree") >= 5
    for n in (15, 16, 17, 18, 20, 21, 22, 23):
        pngs = list(tmp_path.glob(f"fig{n}_*.png"))
        assert len(pngs) == 1 and pngs[0].read_bytes()[:4] == b"\x89PNG"
        assert f"({pngs[0].name})" in report
    data = json.loads((tmp_path / "results.json").read_text())
    assert set(data["eq25"]) == {"none", "pi", "fpi"}
    none, pi = data["eq25"]["none"], data["eq25"]["pi"]
    for pose in ("measured", "true"):
        assert none["scores"][pose]["pitch"]["itae"] > pi["scores"][pose]["pitch"]["itae"]
    assert "Table VI and the quoted error ranges are compared with `measured`" in report
    # the honest comparison: calibrated plant, 2 seeds with spread, where FPI and PI differ
    assert "## Controllers compared over 2 plant seeds (prototype plant)" in report
    assert "| paper, prototype: FPI | 10,783 | 0.789 | 2.50 | 1.40 |" in report
    assert "FPI (Table III) against PI, measured ITAE: paper 21.1 % lower" in report
    assert "| start-up |" in report and "| pitch reversal |" in report and "| step |" in report
    assert (tmp_path / "fpi_vs_pi_windows.png").read_bytes()[:4] == b"\x89PNG"
    cmp = data["comparison"]
    assert cmp["plant"] == "prototype" and cmp["seeds"] == [2, 3]  # held out by default
    fpi = cmp["controllers"]["FPI (Table III)"]
    for pose in ("measured", "true"):
        s = fpi[pose]["itae_total"]
        assert s["min"] <= s["mean"] <= s["max"]
    assert set(cmp["targets"]) == {
        "measured pitch width <= 1/3 of the paper's FPI band",
        "measured azimuth width <= 1/3 of the paper's FPI band",
        "true ITAE <= 10 % of Table III PI's",
    }
    assert none["pitch_error_growth_deg"] > pi["pitch_error_growth_deg"]


def test_a_compared_controller_file_joins_the_table_and_bad_specs_are_refused(tmp_path):
    ctl = tmp_path / "slow.json"
    cfg = TABLE_III_PI.to_dict()
    cfg["pitch"]["kp0"] = 3.0
    ctl.write_text(json.dumps({"controller": cfg}))
    out = run("--out", str(tmp_path / "r"), "--exp-duration", "8", "--sim-duration", "4",
              "--seeds", "1", "--compare", f"slow PI={ctl}")
    assert out.returncode == 0, out.stderr
    assert "| slow PI |" in (tmp_path / "r" / "report.md").read_text()
    bad = run("--out", str(tmp_path / "b"), "--compare", "nolabel")
    assert bad.returncode == 2 and "--compare: 'nolabel' must be LABEL=FILE" in bad.stderr


def test_bad_duration_is_refused():
    out = run("--exp-duration", "0")
    assert out.returncode == 2
    assert "--exp-duration: 0.0 must lie in (0, 3600] s" in out.stderr
