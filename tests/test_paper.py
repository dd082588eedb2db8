"""`quadftc paper`: report and figures exist, and the report shows the metrics it was made from."""

import json

import pytest

from quadftc.cli import main


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("p") / "paper"
    assert main(["paper", "--out", str(out)]) == 0
    return out


def test_report_and_figures_exist(paper_out):
    report = (paper_out / "REPORT.md").read_text()
    for fig in ("fig2_no_switching.png", "fig3_aftc.png", "fig4_pid.png",
                "residuals_theorem1.png", "residuals_luenberger.png", "motors_aftc.png"):
        assert (paper_out / fig).stat().st_size > 10_000
        assert f"]({fig})" in report


def test_report_numbers_match_metrics(paper_out):
    report = (paper_out / "REPORT.md").read_text()
    m = json.loads((paper_out / "paper_metrics.json").read_text())
    t1, lu = m["fig3_aftc_theorem1"], m["fig3_aftc_luenberger"]
    assert f"{t1['detection_delay_s']:.3f} s" in report
    assert f"{lu['detection_delay_s']:.3f} s" in report
    assert f"RMSE {t1['rmse_pre_fault_m']:.3f} m" in report
    if t1["crashed"]:
        assert f"{t1['crash_reason']} at {t1['crash_time_s']:.3f} s" in report
    for k in (1, 2, 3, 4):
        mk = m[f"motor{k}_luenberger"]
        assert f"| {k} | luenberger | yes | {mk['detection_delay_s']:.3f} | {k} |" in report


def test_paper_findings(paper_out):
    """What the physics says: the paper's allocation does not keep the vehicle (Fig. 3 fails),
    the MSSC without switching is lost (Fig. 2), and detection isolates motor 1."""
    m = json.loads((paper_out / "paper_metrics.json").read_text())
    assert m["fig2_no_switching"]["crashed"]
    assert m["fig3_aftc_theorem1"]["isolated_motor"] == 1
    assert m["fig3_aftc_theorem1"]["crashed"]
    assert not m["healthy_theorem1"]["false_alarm"]
