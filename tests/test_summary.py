"""Campaign statistics on a hand-made table whose answers are known."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadftc.studies.summary import (
    DELAY_LABEL,
    _clean,
    _f,
    _pct,
    delay_hist,
    hist_figure,
    pair_stats,
    rmse_hist,
    summarise,
    summary_figures,
    tradeoff_figure,
    type_stats,
    write_summary,
)


def row(**kw):
    base = dict(pair="p", vehicle="v", path="paper", sweep=False, healthy=True, detected=False,
                false_alarm=False, crashed=False, sim_time_s=50.0, detection_delay_s=np.nan,
                isolated_motor=np.nan, fault_motor=np.nan, fault_type=None,
                rmse_post_fault_m=np.nan, max_error_post_fault_m=np.nan,
                steady_spin_rate_rad_s=np.nan, max_spin_rate_post_fault_rad_s=np.nan,
                threshold_rad=0.02, persistence=1, confirm_loss=0.0)
    base.update(kw)
    return base


def table():
    rows = [row() for _ in range(70)]  # 72 healthy flights of 50 s = 1 flight hour
    rows += [row(detected=True, false_alarm=True), row(detected=True, false_alarm=True)]
    delays = [0.020, 0.022, 0.024, 0.030, 0.050]
    for i, d in enumerate(delays):  # five faulty flights, one isolated wrongly, one lost
        rows.append(row(healthy=False, detected=True, detection_delay_s=d, fault_motor=1 + i % 4,
                        isolated_motor=(1 + i % 4) if i != 3 else 2, fault_type="off",
                        crashed=(i == 4), rmse_post_fault_m=[0.05, 0.07, 0.09, 0.11, np.nan][i],
                        max_error_post_fault_m=0.4, steady_spin_rate_rad_s=-25.0 + i,
                        max_spin_rate_post_fault_rad_s=30.0 + i))
    rows.append(row(healthy=False, fault_motor=2, fault_type="stuck"))  # missed
    rows.append(row(healthy=False, detected=True, false_alarm=True, fault_motor=3,
                    fault_type="stuck"))  # alarm before its fault
    return pd.DataFrame(rows)


def test_pair_statistics():
    s = pair_stats(table())
    assert s["healthy_flights"] == 72 and s["healthy_flight_hours"] == pytest.approx(1.0)
    assert s["false_alarms_healthy"] == 2 and s["false_alarms_per_flight_hour"] == 2.0
    assert s["false_alarms_before_fault"] == 1
    assert s["faulty_flights"] == 7 and s["missed_detections"] == 1
    assert s["missed_detection_rate"] == pytest.approx(1 / 7)
    assert s["detection_delay_p50_s"] == pytest.approx(0.024)
    assert s["detection_delay_p95_s"] == pytest.approx(np.quantile([0.02, 0.022, 0.024, 0.03, 0.05],
                                                                   0.95))
    assert s["detection_delay_max_s"] == 0.05
    assert s["detection_rate"] == pytest.approx(5 / 7)
    assert s["isolation_accuracy"] == pytest.approx(4 / 5)
    assert s["survival_rate"] == pytest.approx(6 / 7)
    assert s["post_fault_rmse_p50_m"] == pytest.approx(0.08)  # survivors 0.05, 0.07, 0.09, 0.11
    assert s["steady_spin_p50_rad_s"] == pytest.approx(23.5)  # |-25, -24, -23, -22|
    assert s["max_spin_rad_s"] == 33.0
    c = s["isolation_confusion"]
    assert c["4"] == {"false alarm": 0, "none": 0, "1": 0, "2": 1, "3": 0, "4": 0}
    assert c["2"]["none"] == 1 and c["3"]["false alarm"] == 1 and c["1"]["1"] == 2  # i = 0, 4


def test_by_fault_type():
    t = type_stats(table())
    assert t["off"]["flights"] == 5 and t["off"]["detection_rate"] == 1.0
    assert t["off"]["isolation_accuracy"] == pytest.approx(0.8)
    assert t["off"]["survival_rate"] == pytest.approx(0.8)
    assert t["stuck"]["flights"] == 2 and t["stuck"]["detection_rate"] == 0.0
    assert t["stuck"]["detection_delay_p50_s"] is None


def test_summary_groups_and_is_json_safe(tmp_path):
    df = pd.concat([table(), table().assign(pair="q", vehicle="w")], ignore_index=True)
    s = summarise(df)
    assert list(s["pairs"]) == ["p / v / paper", "q / w / paper"]
    written = write_summary(df, tmp_path, "t")
    text = (tmp_path / "summary.json").read_text()
    assert json.loads(text) == written and "NaN" not in text
    md = (tmp_path / "SUMMARY.md").read_text()
    assert "| p / v / paper | 72 | 2 | 2.00 | 7 | 1 | 24 / 46 / 50 | 80.00 % | 85.7 % |" in md
    assert "| p / v / paper | stuck | 2 | 0.0 % | n/a / n/a | n/a | 100.0 % |" in md
    assert "| p / v / paper | stuck | 2 | 0.0 % |" in md


def test_empty_groups_give_nulls_not_nan(tmp_path):
    df = pd.DataFrame([row() for _ in range(3)])  # healthy only
    s = pair_stats(df)
    assert s["faulty_flights"] == 0 and s["survival_rate"] is None
    assert s["detection_delay_p50_s"] is None and s["isolation_accuracy"] is None
    write_summary(df, tmp_path, "h")
    for v in json.loads((tmp_path / "summary.json").read_text())["pairs"]["p / v / paper"].values():
        assert not (isinstance(v, float) and not math.isfinite(v))


def test_pair_statistics_keys_and_the_remaining_values():
    """Every key of a pair's statistics, and the values the test above leaves out."""
    s = pair_stats(table())
    assert set(s) == {
        "healthy_flights", "healthy_flight_hours", "false_alarms_healthy",
        "false_alarms_per_flight_hour", "false_alarms_before_fault", "healthy_survival_rate",
        "faulty_flights", "missed_detections", "missed_detection_rate",
        "detection_delay_p50_s", "detection_delay_p95_s", "detection_delay_max_s",
        "detection_rate", "isolation_accuracy", "isolation_confusion", "survival_rate",
        "post_fault_rmse_p50_m", "post_fault_rmse_p95_m", "max_error_p95_m",
        "steady_spin_p50_rad_s", "max_spin_rad_s"}
    assert s["healthy_survival_rate"] == 1.0
    assert s["post_fault_rmse_p95_m"] == pytest.approx(np.quantile([0.05, 0.07, 0.09, 0.11], 0.95))
    assert s["max_error_p95_m"] == pytest.approx(0.4)
    assert set(s["isolation_confusion"]) == {"1", "2", "3", "4"}


def campaign_table():
    """Three pairs in the order h, q, p (h: three healthy flights only; q: p's delays x 100,
    RMSEs x 2) and a threshold sweep of two settings (72 healthy flights each, 2 and 0 false
    alarms; faulty flights detected after 3 and 5 s plus the threshold, one missed at 0.02)."""
    h = pd.DataFrame([row(pair="h") for _ in range(3)])
    q = table().assign(pair="q", vehicle="w")
    q["detection_delay_s"] *= 100
    q["rmse_post_fault_m"] *= 2
    sw = []
    for th, fa in ((0.02, 0), (0.01, 2)):  # not in threshold order: kept as flown
        kw = dict(pair=f"s{th:g}", sweep=True, threshold_rad=th, persistence=2, confirm_loss=0.5)
        sw += [row(detected=i < fa, false_alarm=i < fa, **kw) for i in range(72)]
        sw += [row(healthy=False, detected=True, detection_delay_s=d + th, fault_motor=1,
                   isolated_motor=1, fault_type="off", **kw) for d in (3.0, 5.0)]
        if th == 0.02:
            sw.append(row(healthy=False, fault_motor=2, fault_type="off", **kw))
    return pd.concat([h, q, table(), pd.DataFrame(sw)], ignore_index=True)


TIMING = {"wall_s": 12.34, "flights_run": 100, "flights_per_s": 8.16, "scheduler": "processes"}

# SUMMARY.md of campaign_table(), every number worked out by hand: p's delays 20, 22, 24, 30,
# 50 ms give p50 24 and p95 30 + 0.8 * 20 = 46 (q: 2400 and 4600); RMSE of the four survivors
# 0.05-0.11 m give p50 0.080 and p95 0.09 + 0.85 * 0.02 = 0.107; the sweep's p95 of 3010 and
# 5010 ms is 4910, of 3020 and 5020 ms is 4920; 1 of 3 missed is 0.333.
EXPECTED_SUMMARY_MD = (Path(__file__).parent / "data" / "campaign_summary.md").read_text()


def test_summary_markdown_is_exactly_the_hand_worked_report(tmp_path):
    s = write_summary(campaign_table(), tmp_path, "t", timing=TIMING)
    assert (tmp_path / "SUMMARY.md").read_text() == EXPECTED_SUMMARY_MD
    text = (tmp_path / "summary.json").read_text()
    assert text.startswith('{\n  "flights": 310,\n  "pairs": {\n    "h / v / paper": {\n')
    assert text.endswith("}\n") and json.loads(text) == s
    assert s["timing"] == TIMING
    assert [w["setting"] for w in s["sweep"]] == ["s0.02", "s0.01"]
    assert s["sweep"][0] == {"setting": "s0.02", "threshold_rad": 0.02, "persistence": 2,
                             "confirm_loss": 0.5, "false_alarms_per_flight_hour": 0.0,
                             "false_alarm_flights": 0,
                             "detection_delay_p95_s": pytest.approx(4.92),
                             "missed_detection_rate": pytest.approx(1 / 3)}
    for name in ("detection_delays.png", "post_fault_rmse.png", "threshold_tradeoff.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_summary_json_refuses_nan_and_writes_no_sweep_figure_without_a_sweep(tmp_path):
    df = table()
    write_summary(df, tmp_path, "t")
    assert not (tmp_path / "threshold_tradeoff.png").exists()
    assert "Run time" not in (tmp_path / "SUMMARY.md").read_text()
    assert "## Threshold sweep" not in (tmp_path / "SUMMARY.md").read_text()
    assert "timing" not in json.loads((tmp_path / "summary.json").read_text())


def test_histograms_hold_every_selected_flight_per_pair_in_order():
    df = campaign_table()
    bins, vals = delay_hist(df)
    assert list(vals) == ["q", "p"]  # the table's order, not sorted; h has no faulty flight
    assert sorted(vals["q"]) == pytest.approx([2000, 2200, 2400, 3000, 5000])
    assert sorted(vals["p"]) == pytest.approx([20, 22, 24, 30, 50])
    assert len(bins) == 81 and bins[0] == 20.0 and 5000.0 < bins[-1] < 5000.0 + 1e-6
    bins, vals = rmse_hist(df)
    assert sorted(vals["p"]) == pytest.approx(np.log10([0.05, 0.07, 0.09, 0.11]))
    assert bins[0] == pytest.approx(np.log10(0.05))
    fig = hist_figure(*delay_hist(df), DELAY_LABEL)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "detection delay [ms]" and ax.get_ylabel() == "flights"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["q", "p"]
    assert sum(p.get_height() for p in ax.patches) == 10  # 5 flights per pair
    assert len(ax.patches) == 2 * 80
    assert hist_figure([0.0, 1.0], {"p": np.zeros(0)}, "x").axes[0].get_legend() is None


def test_summary_figures_are_the_three_named_plots():
    df = campaign_table()
    figs = summary_figures(df, summarise(df))
    assert list(figs) == ["detection_delays.png", "post_fault_rmse.png", "threshold_tradeoff.png"]
    assert [f.axes[0].get_xlabel() for f in figs.values()] == [
        "detection delay [ms]", "log10 post-fault RMSE [m] (survived flights)",
        "p95 detection delay [ms]"]
    assert list(summary_figures(table(), summarise(table()))) == [
        "detection_delays.png", "post_fault_rmse.png"]


def test_tradeoff_figure_plots_p95_delay_against_false_alarm_rate():
    s = summarise(campaign_table())
    ax = tradeoff_figure(s["sweep"]).axes[0]
    (line,) = ax.get_lines()
    assert list(line.get_xdata()) == pytest.approx([4910.0, 4920.0])
    assert list(line.get_ydata()) == pytest.approx([2.0, 0.0])
    assert line.get_label() == "persistence 2, confirm 0.5" and line.get_marker() == "o"
    assert ax.get_title() == "Threshold sweep (labels: sigma [rad])"
    assert [t.get_text() for t in ax.texts] == ["0.01", "0.02"]
    assert ax.get_xlabel() == "p95 detection delay [ms]"
    assert ax.get_ylabel() == "false alarms per flight hour (healthy)"


def test_clean_makes_json_values_of_numpy_scalars_and_non_finite_floats():
    out = _clean({"a": (1.5, np.int64(2), math.nan, np.float32(np.inf)), "b": [np.float64(-0.5)],
                  "c": "text", "d": None})
    assert out == {"a": [1.5, 2, None, None], "b": [-0.5], "c": "text", "d": None}
    assert type(out["a"][1]) is int and type(out["b"][0]) is float
    assert _f(None) == _f(math.inf) == "n/a" and _f(0.12345) == "0.123"
    assert _f(0.0123, 1, 1e3) == "12.3" and _pct(None) == "n/a" and _pct(0.5) == "50.0 %"


def test_statistics_edge_cases_give_none_and_keep_their_order():
    # Faulty flights only, none detected, motor 1 never lost: no rates over zero hours, no
    # delays; fault types listed sorted whatever their order in the table.
    rows = [row(healthy=False, fault_motor=2, fault_type="stuck", rmse_post_fault_m=0.0),
            row(healthy=False, fault_motor=3, fault_type="off", rmse_post_fault_m=0.2),
            row(healthy=False, fault_motor=3, fault_type="off", crashed=True,
                rmse_post_fault_m=5.0)]
    df = pd.DataFrame(rows + [row(rmse_post_fault_m=7.0)])
    s = pair_stats(df.iloc[:3])
    assert s["false_alarms_per_flight_hour"] is None and s["detection_delay_max_s"] is None
    assert s["healthy_survival_rate"] is None
    half = pd.DataFrame([row() for _ in range(35)] + [row(detected=True, false_alarm=True)])
    assert pair_stats(half)["false_alarms_per_flight_hour"] == pytest.approx(2.0)  # 1 in 0.5 h
    assert list(s["isolation_confusion"]) == ["2", "3"]
    assert s["isolation_confusion"]["3"]["none"] == 2
    assert list(type_stats(df)) == ["off", "stuck"]
    # RMSE histogram: survivors of faulty flights only, and log10 of positive values only.
    _, vals = rmse_hist(df.assign(sweep=False))
    assert list(vals["p"]) == pytest.approx([np.log10(0.2)])


def test_tradeoff_figure_draws_one_line_per_persistence_and_confirmation():
    def point(th, pe, cf, d95, fa):
        return {"threshold_rad": th, "persistence": pe, "confirm_loss": cf,
                "detection_delay_p95_s": d95, "false_alarms_per_flight_hour": fa}

    sweep = [point(0.02, 1, 0.0, 0.03, 1.0), point(0.01, 1, 0.0, 0.02, 5.0),
             point(0.01, 2, 0.0, 0.04, 0.5), point(0.01, 1, 0.3, 0.05, None)]
    lines = tradeoff_figure(sweep).axes[0].get_lines()
    assert [ln.get_label() for ln in lines] == [
        "persistence 1, confirm 0", "persistence 1, confirm 0.3", "persistence 2, confirm 0"]
    assert list(lines[0].get_xdata()) == pytest.approx([20.0, 30.0])  # by threshold
    assert list(lines[0].get_ydata()) == [5.0, 1.0]
    assert list(lines[1].get_ydata()) == [0.0]  # none per hour: drawn at 0
