"""The survival envelope: its flights, its summary, its CLI."""

import csv

import pytest

from quadftc import preset
from quadftc.cli import main
from quadftc.paths import PATH_NAMES
from quadftc.studies.envelope import Envelope, envelope_scenarios, markdown, run_envelope

PHYSICAL = preset("physical")


def test_scenarios_cover_the_grid_with_the_rules_settings():
    scns = envelope_scenarios(PHYSICAL, PATH_NAMES["paper"], [0.0, 0.1], [12.0, 22.0], (1, 3))
    assert len(scns) == 8
    assert {(s.faults[0].motor, s.faults[0].at, s.switch_delay) for s in scns} == {
        (k, t, d) for k in (1, 3) for t in (12.0, 22.0) for d in (0.0, 0.1)}
    assert all(s.scheme == "spin" and s.detector.kind == "rate" for s in scns)
    assert all(s.duration == s.faults[0].at + 10.0 for s in scns)


def test_largest_survived_is_the_last_delay_survived_at_every_fault_time():
    rows = [{"motor": 1, "switch_delay_s": d, "survived": ok}
            for d, ok in ((0.0, True), (0.0, True), (0.05, True), (0.05, False),
                          (0.1, True), (0.1, True))]
    env = Envelope(PHYSICAL, PATH_NAMES["paper"], rows)
    assert env.largest_survived(1) == (0.0, 0.1)
    rows = [{"motor": 2, "switch_delay_s": 0.0, "survived": False}]
    assert Envelope(PHYSICAL, PATH_NAMES["paper"], rows).largest_survived(2) == (None, None)


def test_a_longer_latency_does_not_help_and_zero_latency_survives():
    """physical on the paper's path (1 m up): every motor survives an instant switch; at
    300 ms none does (measured: all up to 25 ms, none from 75 ms)."""
    env = run_envelope(PHYSICAL, PATH_NAMES["paper"], [0.0, 0.3], [22.0])
    by = {(r["motor"], r["switch_delay_s"]): r for r in env.rows}
    for k in (1, 2, 3, 4):
        assert by[(k, 0.0)]["survived"] and not by[(k, 0.3)]["survived"]
        assert by[(k, 0.3)]["latency_s"] > by[(k, 0.0)]["latency_s"] >= 0.0
    text = markdown(env, figure=None)
    assert "| 1 | 0 ms | 0 ms | 1 of 2 |" in text


def test_envelope_cli_writes_table_figure_and_summary(tmp_path):
    out = tmp_path / "env"
    assert main(["envelope", "--vehicle", "x450", "--max-delay", "0.05", "--delay-step",
                 "0.05", "--fault-times", "15", "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "envelope.csv")))
    assert len(rows) == 8 and {r["motor"] for r in rows} == {"1", "2", "3", "4"}
    assert (out / "envelope.png").stat().st_size > 10_000
    assert "Largest switch delay survived" in (out / "ENVELOPE.md").read_text()
    assert {r["survived"] for r in rows} <= {"True", "False"}


@pytest.mark.parametrize("args,needle", [
    (["--vehicle", "nope"], "nope"), (["--delay-step", "0"], "delay step"),
    (["--max-delay", "5", "--delay-step", "0.001"], "delays"),
    (["--fault-times", "x"], "not a number"), (["--fault-times", "1e9"], "fault times")])
def test_envelope_bad_input_exits_2(tmp_path, capsys, args, needle):
    out = tmp_path / "env"
    assert main(["envelope", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not out.exists()
