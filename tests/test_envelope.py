"""The survival envelope: its flights, its summary, its CLI."""

import csv
from dataclasses import replace

import numpy as np
import pytest

from quadftc import preset
from quadftc.cli import main
from quadftc.paths import PATH_NAMES
from quadftc.studies.envelope import COLUMNS as E_COLUMNS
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
    300 ms none does (measured: every motor up to 155 ms at the envelope's fault times, none
    from 165 ms; docs/spinning-flight.md, section 3)."""
    env = run_envelope(PHYSICAL, PATH_NAMES["paper"], [0.0, 0.3], [22.0])
    by = {(r["motor"], r["switch_delay_s"]): r for r in env.rows}
    for k in (1, 2, 3, 4):
        assert by[(k, 0.0)]["survived"] and not by[(k, 0.3)]["survived"]
        assert by[(k, 0.3)]["latency_s"] > by[(k, 0.0)]["latency_s"] >= 0.0
    text = markdown(env, figure=None)
    assert "| 1 | 0 ms | 0 ms | 1 of 2 | 90 rad/s^2 (26 deg, 9.0 rad/s at 100 ms) |" in text
    assert "the MSSC flies in its incremental form (low-pass 10.0 ms)" in text


def test_envelope_cli_writes_table_figure_and_summary(tmp_path, capsys):
    out = tmp_path / "env"
    assert main(["envelope", "--vehicle", "x450", "--max-delay", "0.05", "--delay-step",
                 "0.05", "--fault-times", "15", "--out", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err  # the x450's plans meet their limits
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


def hand_envelope(delays=(0.0, 0.5, 1.0)) -> Envelope:
    """Motors 1, 3 and 4, fault times 12 and 22 s, the given switch delays (0, 0.5, 1 s:
    whole milliseconds either side of a wrong scale); motor 1 is lost at the second delay
    after the 22 s fault only, motor 3 at the third at both times, motor 4 always.
    Detection 0.1 s (motor 1) and 0.2 s after the fault."""
    rows = []
    for k in (1, 3, 4):
        for t in (22.0, 12.0):
            for i, d in enumerate(delays):
                ok = not ((k == 1 and t == 22.0 and i == 1) or (k == 3 and i == 2) or k == 4)
                rows.append({"motor": k, "fault_time_s": t, "switch_delay_s": d,
                             "latency_s": d + 0.002, "survived": ok,
                             "crash_reason": None if ok else "ground",
                             "flip_time_s": None, "max_tilt_deg": 30.0 + d,
                             "altitude_loss_m": 0.1 if ok else None,
                             "rmse_post_fault_m": 0.05 if ok else None,
                             "detection_delay_s": 0.1 if k == 1 else 0.2,
                             "isolated_motor": k})
    return Envelope(PHYSICAL, PATH_NAMES["paper"], rows)


def test_envelope_markdown_is_exactly_the_hand_worked_summary():
    text = markdown(hand_envelope(), figure="e.png")
    assert text == (
        "# Survival envelope: `physical` on path `paper`\n\n"
        "Complete loss of one motor; the spinning controller takes over `switch delay` after "
        "the rate detector isolates it (detection 100.0-200.0 ms after the fault). Noise "
        "0.002 rad / 0.01 rad/s, gyro clipped at +-2000 deg/s; each flight runs 10 s past the "
        "fault; lost = ground contact, divergence or NaN (a flip alone is not). 18 flights. "
        "Until the switch the MSSC flies in its incremental form (low-pass 10.0 ms) with the "
        "yaw input given up first (docs/spinning-flight.md, section 3).\n\n"
        "| Motor | Largest switch delay survived at every fault time | Largest survived at "
        "any | Survived (of flights) | Tip before the switch |\n|---|---|---|---|---|\n"
        "| 1 | 0 ms | 1000 ms | 5 of 6 | 90 rad/s^2 (26 deg, 9.0 rad/s at 100 ms) |\n"
        "| 3 | 500 ms | 500 ms | 4 of 6 | 90 rad/s^2 (26 deg, 9.0 rad/s at 100 ms) |\n"
        "| 4 | none | none | 0 of 6 | 90 rad/s^2 (26 deg, 9.0 rad/s at 100 ms) |\n\n"
        "Tip before the switch: how fast the loss tips the vehicle while nothing answers it "
        "(`Vehicle.loss_tilt_acceleration`), and the tilt and rate that leaves.\n\n"
        "Survivors per switch delay (all motors and fault times):\n\n"
        "| Switch delay | 0 ms | 500 ms | 1000 ms |\n|---|---|---|---|\n"
        "| Survived | 4/6 | 3/6 | 2/6 |\n\n"
        "Fault times [s]: 12, 22. The table of every flight is envelope.csv.\n\n"
        "![envelope](e.png)\n")
    env = hand_envelope()
    one = Envelope(env.vehicle, env.path, [dict(r, detection_delay_s=0.1) for r in env.rows])
    assert "(detection 100.0 ms after the fault)" in markdown(one, figure=None)
    none = Envelope(env.vehicle, env.path, [dict(r, detection_delay_s=None) for r in env.rows])
    text = markdown(none, figure=None)
    assert "(detection never)" in text and "![envelope]" not in text
    single = markdown(hand_envelope(delays=(0.1,)), figure=None)
    assert "| Switch delay | 100 ms |" in single and "| Survived | 4/6 |" in single


def test_envelope_csv_and_grid_hold_every_flight(tmp_path):
    from quadftc.studies.envelope import COLUMNS, envelope_figure, survival_grid, write_csv

    env = hand_envelope()
    write_csv(env, tmp_path / "e.csv")
    lines = (tmp_path / "e.csv").read_text().splitlines()
    assert lines[0] == ",".join(COLUMNS) and len(lines) == 19
    assert lines[2] == "1,22.0,0.5,0.502,False,ground,,30.5,,,0.1,1"
    grid = survival_grid(env, 1)  # rows: 12 then 22 s; columns: the three delays
    assert grid.tolist() == [[1.0, 1.0, 1.0], [1.0, 0.0, 1.0]]
    assert survival_grid(env, 3).tolist() == [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]]
    assert np.isnan(survival_grid(env, 2)).all()
    fig = envelope_figure(env)
    assert [ax.get_title() for ax in fig.axes] == ["motor 1", "motor 3", "motor 4"]
    img = fig.axes[0].get_images()[0]
    assert np.array_equal(img.get_array(), survival_grid(env, 1))
    assert img.get_extent() == [-250.0, 1250.0, -0.5, 1.5]  # cells centred on the delays
    assert img.origin == "lower" and img.get_cmap().name == "RdYlGn"  # 12 s at the bottom
    assert img.get_clim() == (0, 1)  # lost red, survived green
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["12", "22"]
    assert fig.axes[0].get_xlabel() == "switch delay [ms]"
    assert fig.axes[0].get_ylabel() == "fault time [s]"
    assert fig.get_suptitle() == "physical, path paper: survived (green) or lost (red)"
    shifted = envelope_figure(hand_envelope(delays=(0.1, 0.3))).axes[0].get_images()[0]
    assert shifted.get_extent() == pytest.approx([0.0, 400.0, -0.5, 1.5])
    one = Envelope(env.vehicle, env.path, [r for r in hand_envelope((0.1,)).rows
                                           if r["motor"] == 1])
    lone = envelope_figure(one).axes[0].get_images()[0]  # one motor, one delay
    assert lone.get_extent() == pytest.approx([87.5, 112.5, -0.5, 1.5])


def test_envelope_flights_carry_the_studys_settings_and_refuse_bad_grids(monkeypatch):
    from quadftc._schema import InputError
    from quadftc.control.gains import physical_robust_mssc
    from quadftc.studies import envelope as E

    path = PATH_NAMES["figure8"]
    scns = envelope_scenarios(PHYSICAL, path, [0.05], [12.0], (2,), seed=7)
    (s,) = scns
    assert s.sensors == E.SENSORS and s.path == path and s.log_every == 0 and s.seed == 7
    assert s.observer.kind == "luenberger" and s.observer.limits is False
    assert s.mssc == replace(physical_robust_mssc(), incremental_tau=0.01)
    assert s.plant == PHYSICAL
    assert s.faults[0].motor == 2 and s.faults[0].at == 12.0 and s.switch_delay == 0.05
    assert envelope_scenarios(PHYSICAL, path, [0.0], [12.0], (1,))[0].seed == 1
    monkeypatch.setattr(E, "MAX_FLIGHTS", 4)
    assert len(envelope_scenarios(PHYSICAL, path, [0.0, 0.1], [12.0, 22.0], (1,))) == 4
    for lat, times, motors, n in (([0.0], [12.0, 22.0], (1, 2, 3), 6), ([], [12.0], (1,), 0)):
        with pytest.raises(InputError) as e:
            envelope_scenarios(PHYSICAL, path, lat, times, motors)
        assert str(e.value) == f"envelope: {n} flights (1 to 4)"
    with pytest.raises(InputError) as e:
        run_envelope(PHYSICAL, path, [0.0], [12.0], motors=(0, 5))
    assert str(e.value) == "envelope: motors must be 1-4, got [0, 5]"


def test_run_envelope_defaults_to_four_fault_times_and_reports_progress_per_chunk():
    from quadftc.studies.envelope import DEFAULT_FAULT_TIMES_S

    seen = []
    env = run_envelope(PHYSICAL, PATH_NAMES["hover"], [0.0], None, motors=(1,),
                       progress=seen.append, chunk=3)
    assert [r["fault_time_s"] for r in env.rows] == list(DEFAULT_FAULT_TIMES_S)
    assert DEFAULT_FAULT_TIMES_S == (12.0, 22.0, 32.0, 42.0) and seen == [3, 1]
    assert all(r["survived"] and r["crash_reason"] is None for r in env.rows)
    assert all(0.0 <= r["latency_s"] < 0.005 for r in env.rows)  # detection 1-3 ms
    for r in env.rows:  # a hover above the ground: a small tilt and height lost
        assert 5.0 < r["max_tilt_deg"] < 90.0 and 0.0 <= r["altitude_loss_m"] < 0.5
        assert 0.0 < r["rmse_post_fault_m"] < 0.5 and r["isolated_motor"] == 1
    assert set(env.rows[0]) == set(E_COLUMNS)


def test_envelope_figure_scale_and_axes_do_not_depend_on_the_outcomes():
    from quadftc.studies.envelope import envelope_figure

    env = hand_envelope()
    calm = Envelope(env.vehicle, env.path, [dict(r, survived=True) for r in env.rows])
    fig = envelope_figure(calm)
    assert fig.axes[0].get_images()[0].get_clim() == (0, 1)  # all green, not rescaled
    assert fig.axes[0].get_shared_y_axes().joined(fig.axes[0], fig.axes[2])
    assert "![envelope](envelope.png)" in markdown(env)


def test_envelope_says_when_flights_are_lost_before_any_detection():
    """A 10 m circle in the envelope's setting: the healthy `physical` flips in the climb
    (measured at 3.5 s), so no fault is ever detected; ENVELOPE.md must say so rather than
    read the lost cells as a latency limit."""
    from quadftc import CirclePath

    env = run_envelope(PHYSICAL, CirclePath(height_m=10.0), [0.0], [22.0], motors=(1,))
    assert not env.rows[0]["survived"] and env.rows[0]["detection_delay_s"] is None
    assert ("**1 of 1 flights were lost with their fault never detected**, most likely "
            "before it (the healthy vehicle cannot fly this path in this setting): their cells "
            "say nothing about latency.\n") in markdown(env)
    assert "never detected" not in markdown(hand_envelope())


def test_envelope_gives_each_motors_tip_from_the_vehicle():
    """The tip column is Vehicle.loss_tilt_acceleration of that motor: on a vehicle whose
    product of inertia makes the motors differ, each row carries its own."""
    v = PHYSICAL.with_(products_of_inertia_kg_m2=(0.0, 5e-4, 0.0))  # motors 1, 3, 4: 90, 90, 91
    env = hand_envelope()
    text = markdown(Envelope(v, env.path, env.rows), figure=None)
    tips = [v.loss_tilt_acceleration(k) for k in (1, 3, 4)]
    assert len({round(a) for a in tips}) > 1
    for k, a in zip((1, 3, 4), tips, strict=True):
        row = next(ln for ln in text.splitlines() if ln.startswith(f"| {k} |"))
        assert row.endswith(f"| {a:.0f} rad/s^2 ({np.degrees(a * 0.01 / 2):.0f} deg, "
                            f"{a * 0.1:.1f} rad/s at 100 ms) |")


def test_envelope_names_the_motors_whose_loss_leaves_the_centre_outside_the_rotors_left():
    """STRETCHED's rear motors (2, 4) leave the centre of mass 2.9 mm beyond the pair's line:
    ENVELOPE.md says so for them, with Vehicle.spin_up_tilt, and not for the front ones, nor
    for `physical`."""
    from vehicles import STRETCHED

    env = hand_envelope()
    motors = sorted({r["motor"] for r in env.rows})
    text = markdown(Envelope(STRETCHED, env.path, env.rows), figure=None)
    for k in motors:
        line = (f"Motor {k}: the centre of mass is 2.9 mm outside the rotors left, a torque no "
                "thrust cancels until the spin turns the body: a tilt of order "
                f"{STRETCHED.spin_up_tilt(k):.0f} deg during the spin-up whatever the latency")
        assert (line in text) == (k in (2, 4))
    assert 4 in motors and "outside the rotors left" not in markdown(env, figure=None)


def test_envelope_cli_warns_for_each_motor_whose_steady_spin_is_beyond_the_limits(tmp_path,
                                                                                 capsys):
    assert main(["envelope", "--vehicle", "x500", "--max-delay", "0", "--fault-times", "15",
                 "--out", str(tmp_path / "env")]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines()
              if line.startswith("quadftc: warning: x500: after losing motor")]
    assert [line.split("motor ")[1][0] for line in warned] == ["1", "2", "3", "4"]
