"""`quadftc paper`: report and figures exist, and every number and verdict comes from its runs."""

import json
import re

import pytest

from quadftc.cli import main
from quadftc.studies.paper import leaves, tracks


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("p") / "paper"
    assert main(["paper", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def report(paper_out):
    return (paper_out / "REPORT.md").read_text()


@pytest.fixture(scope="module")
def metrics(paper_out):
    return json.loads((paper_out / "paper_metrics.json").read_text())


def test_report_and_figures_exist(paper_out, report):
    for fig in ("fig2_no_switching.png", "fig3_aftc.png", "fig4_pid.png",
                "residuals_theorem1.png", "residuals_luenberger.png", "motors_aftc.png",
                "spin_tracking.png"):
        assert (paper_out / fig).stat().st_size > 10_000
        assert f"]({fig})" in report


def claim_row(report: str, start: str) -> list[str]:
    line = next(line for line in report.splitlines() if line.startswith(f"| {start}"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_verdicts_are_computed_from_the_runs(report, metrics):
    t1, lu = metrics["fig3_aftc_theorem1"], metrics["fig3_aftc_luenberger"]
    row = claim_row(report, "MSSC tracks the path")
    assert row[3].startswith("yes" if tracks(t1) else "no")
    assert claim_row(report, "Fig. 2")[3] == ("yes" if leaves(metrics["fig2_no_switching"])
                                              else "no")
    fig3 = claim_row(report, "Fig. 3")[3]
    assert fig3 == ("no" if t1["crashed"] and lu["crashed"] else "yes")
    assert claim_row(report, "Fault isolated")[3] == (
        "yes" if t1["isolated_motor"] == 1 and lu["isolated_motor"] == 1 else "no")


def test_verdict_rules():
    assert tracks({"rmse_pre_fault_m": 0.01, "max_error_pre_fault_m": 0.05})
    assert not tracks({"rmse_pre_fault_m": 0.03, "max_error_pre_fault_m": 0.05})
    assert not tracks({"rmse_pre_fault_m": 0.01, "max_error_pre_fault_m": 0.2})
    assert leaves({"crashed": True, "max_error_post_fault_m": 0.1})
    assert leaves({"crashed": False, "max_error_post_fault_m": 0.6})
    assert not leaves({"crashed": False, "max_error_post_fault_m": 0.2})


def test_report_numbers_match_metrics(report, metrics):
    t1, lu = metrics["fig3_aftc_theorem1"], metrics["fig3_aftc_luenberger"]
    assert f"{t1['detection_delay_s']:.3f} s" in report
    assert f"{lu['detection_delay_s']:.3f} s" in report
    assert f"RMSE {t1['rmse_pre_fault_m']:.3f} m" in report
    assert f"{t1['crash_reason']} at {t1['crash_time_s']:.3f} s" in report
    for k in (1, 2, 3, 4):
        mk = metrics[f"motor{k}_luenberger"]
        assert f"| {k} | luenberger | yes | {mk['detection_delay_s']:.3f} | {k} |" in report


def test_paper_findings(metrics):
    """What the physics says: the paper's allocation does not keep the vehicle (Fig. 3 fails),
    the MSSC without switching is lost (Fig. 2), detection isolates motor 1, the spinning
    controller flies on."""
    assert metrics["fig2_no_switching"]["crashed"]
    assert metrics["fig3_aftc_theorem1"]["isolated_motor"] == 1
    assert metrics["fig3_aftc_theorem1"]["crashed"]
    assert not metrics["healthy_theorem1"]["false_alarm"]
    assert not any(metrics[f"spin_motor{k}_t22"]["crashed"] for k in (1, 2, 3, 4))


def test_rounding_sensitivity_is_shown(report, metrics):
    """The literal runs' flips move by milliseconds under one ulp of b (the tumble after it,
    by tens: measured 45 ms on the ground time); the robust run does not move."""
    a = metrics["fig3_aftc_theorem1"]["flip_time_s"]
    for tag in ("minus", "plus"):
        other = metrics[f"fig3_aftc_theorem1_b_{tag}_ulp"]["flip_time_s"]
        assert abs(other - a) < 0.01
        robust = metrics[f"spin_motor1_t22_b_{tag}_ulp"]["rmse_post_fault_m"]
        assert robust == pytest.approx(metrics["spin_motor1_t22"]["rmse_post_fault_m"], rel=1e-6)
    assert re.search(r"\| robust MSSC, spinning controller .*flew to 50 s \|", report)
