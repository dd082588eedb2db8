"""Vehicles: geometry-derived facts, presets, the vehicle file and its validation."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadftc import PRESET_NAMES, InputError, PhysicsWarning, Rotor, Vehicle, load_vehicle, preset
from quadftc.plant.model import attitude_trig
from quadftc.plant.vehicle import allocation_tables, parse_vehicle

PAPER = preset("paper")


def x_quad(**changes) -> Vehicle:
    """A 1 kg X quadrotor in PX4 order (for tests; not a preset)."""
    a = 0.15
    rotors = (Rotor((a, -a), "ccw"), Rotor((-a, a), "ccw"), Rotor((a, a), "cw"),
              Rotor((-a, -a), "cw"))
    base = dict(name="x-test", mass_kg=1.0, inertia_kg_m2=(0.01, 0.012, 0.02),
                thrust_coefficient=6e-6, drag_torque_coefficient=1e-7, rotor_inertia_kg_m2=3e-5,
                motor_time_constant_s=0.03, speed_max_rad_s=1200.0, rotors=rotors)
    base.update(changes)
    return Vehicle(**base)


def test_paper_mixer_is_eq14():
    """The '+' preset's mixer is the paper's Eq. (14) matrix, entry for entry."""
    b, d, l = 1.83e-5, 5.2e-7, 0.17
    eq14 = np.array([[b, b, b, b],
                     [0, -b * l, 0, b * l],
                     [-b * l, 0, b * l, 0],
                     [-d, d, -d, d]])
    assert np.array_equal(PAPER.mixer, eq14)


def test_eq34_tables_for_motor1_as_the_paper_derives():
    """Motor 1 lost: F = [[b, b, b], [-bl, 0, bl], [0, bl, 0]] on (O2^2, O3^2, O4^2),
    Eq. (34)-(35)."""
    b, l = 1.83e-5, 0.17
    F = np.array([[b, b, b], [-b * l, 0, b * l], [0, b * l, 0]])
    A = allocation_tables(PAPER)
    np.testing.assert_allclose(A[1][1:, :3], np.linalg.inv(F), rtol=1e-13)
    assert np.all(A[1][0] == 0) and np.all(A[1][:, 3] == 0)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_presets_hover_in_equilibrium(name):
    v = preset(name)
    s = v.hover_speeds**2
    wrench = v.mixer @ s
    assert wrench[0] == pytest.approx(v.mass_kg * v.gravity_m_s2, rel=1e-12)
    np.testing.assert_allclose(wrench[1:], 0.0, atol=1e-12 * wrench[0])
    assert v.hover_speeds.max() < v.speed_max_rad_s


def test_opposite_rotors_from_geometry():
    assert [PAPER.opposite(k) for k in (1, 2, 3, 4)] == [3, 4, 1, 2]
    x500 = preset("x500")  # PX4 order: 1 FR, 2 RL, 3 FL, 4 RR
    assert [x500.opposite(k) for k in (1, 2, 3, 4)] == [2, 1, 4, 3]
    assert x500.remaining_pair(1) == (3, 4) and x500.remaining_pair(3) == (1, 2)
    assert PAPER.remaining_pair(1) == (2, 4) and PAPER.remaining_pair(2) == (1, 3)


def test_x_layout_torques_have_the_right_signs():
    """Front-right rotor (x > 0, y < 0) alone: roll right-side-down? No: more thrust on the
    right lifts the right side: negative roll torque; on the front: nose up, negative pitch
    torque (y axis to the left); ccw rotor: clockwise (negative) reaction yaw torque."""
    v = x_quad()
    col = v.mixer[:, 0]
    assert col[0] > 0 and col[1] < 0 and col[2] < 0 and col[3] < 0


def test_torque_per_thrust_is_the_mixer_over_b():
    v = x_quad(rotors=(Rotor((0.15, -0.15), "ccw", thrust_coefficient=7e-6),
                       Rotor((-0.15, 0.15), "ccw"), Rotor((0.15, 0.15), "cw"),
                       Rotor((-0.15, -0.15), "cw", drag_torque_coefficient=2e-7)))
    tpt = v.torque_per_thrust()
    np.testing.assert_allclose(tpt.T * v.thrust_coefficients, v.mixer[1:], rtol=1e-14)


def test_asymmetric_vehicle_hovers_with_unequal_speeds():
    """A vehicle whose rotors sit off-centre hovers with the rear rotors faster."""
    rotors = (Rotor((0.20, -0.15), "ccw"), Rotor((-0.10, 0.15), "ccw"), Rotor((0.20, 0.15), "cw"),
              Rotor((-0.10, -0.15), "cw"))
    v = x_quad(rotors=rotors)
    w = v.hover_speeds
    assert w[1] > w[0] and w[3] > w[2]  # rear rotors (x = -0.10) carry more
    assert (v.mixer @ w**2)[2] == pytest.approx(0.0, abs=1e-12)


def test_rotorpy_crazyflie_inertia_loads_with_a_warning():
    """RotorPy's published inertia breaks the triangle inequality by 1 %: a warning only."""
    cf = preset("crazyflie")
    with pytest.warns(PhysicsWarning, match=r"exceeds the sum of the other two .* by 1\.0 %"):
        v = cf.with_(inertia_kg_m2=(1.43e-5, 1.43e-5, 2.89e-5))
    assert v.inertia_kg_m2[2] == 2.89e-5


def test_inertia_beyond_five_percent_is_refused():
    with pytest.raises(ValueError, match=r"by 8\.7 %"):
        PAPER.with_(inertia_kg_m2=(2.3e-3, 2.3e-3, 5.0e-3))  # Table 1's unreadable I_z


def test_a_valid_inertia_gives_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        preset("x450").with_(inertia_kg_m2=(0.01731, 0.01977, 0.03026))


BAD = [
    (dict(mass_kg=0.0), "mass_kg"),
    (dict(mass_kg=-1.0), "mass_kg"),
    (dict(mass_kg=float("nan")), "mass_kg"),
    (dict(mass_kg=True), "mass_kg"),
    (dict(mass_kg=500.0), "mass_kg"),
    (dict(inertia_kg_m2=(0.01, 0.0, 0.02)), "inertia_kg_m2"),
    (dict(products_of_inertia_kg_m2=(0.02, 0.0, 0.0)), "positive definite"),
    (dict(thrust_coefficient=0.0), "thrust_coefficient"),
    (dict(drag_torque_coefficient=-1e-7), "drag_torque_coefficient"),
    (dict(motor_time_constant_s=0.0), "motor_time_constant_s"),
    (dict(speed_max_rad_s=200.0), "cannot lift"),
    (dict(speed_min_rad_s=2000.0), "speed_min_rad_s"),
    (dict(speed_min_rad_s=700.0),
     r"speed_min_rad_s = 700 is not below the slowest hover speed, 639"),
    (dict(name=""), "name"),
    (dict(name="a\nb"), "name"),
    (dict(gravity_m_s2=0.0), "gravity_m_s2"),
    (dict(tilt_max_deg=90.0), "tilt_max_deg"),
    (dict(gyroscopic=1), "gyroscopic"),
    (dict(rotor_reaction_torque="yes"), "rotor_reaction_torque"),
]


@pytest.mark.parametrize("changes,needle", BAD)
def test_bad_values_are_refused_naming_the_key(changes, needle):
    with pytest.raises(ValueError, match=needle):
        x_quad(**changes)


def test_a_flag_takes_true_false_or_numpys_bool_and_nothing_else():
    """Vehicle files and configurations: a boolean, numpy's included (it is no bool subclass),
    and no number or string (a TOML 1 was read as true)."""
    assert x_quad(gyroscopic=np.bool_(False)).gyroscopic is False
    assert x_quad(gyroscopic=True).gyroscopic is True
    for bad in (1, 0, np.int64(1), 1.0, "true", None):
        with pytest.raises(ValueError, match="gyroscopic"):
            x_quad(gyroscopic=bad)


def test_rotor_geometry_is_checked():
    a = 0.15
    with pytest.raises(ValueError, match=r"share position_m \[0\.15, -0\.15\]"):
        x_quad(rotors=(Rotor((a, -a), "ccw"), Rotor((a, -a), "ccw"), Rotor((a, a), "cw"),
                       Rotor((-a, -a), "cw")))
    with pytest.raises(ValueError, match=r"position_m = \[0\.0, 0\.0\] is at the centre of mass"):
        x_quad(rotors=(Rotor((0.0, 0.0), "ccw"), Rotor((-a, a), "ccw"), Rotor((a, a), "cw"),
                       Rotor((-a, -a), "cw")))
    with pytest.raises(ValueError, match="one line"):
        x_quad(rotors=(Rotor((a, 0.0), "ccw"), Rotor((-a, 0.0), "ccw"), Rotor((2 * a, 0.0), "cw"),
                       Rotor((-2 * a, 0.0), "cw")))
    with pytest.raises(ValueError, match="direction"):
        Rotor(position_m=(a, a), direction="up")


def test_all_rotors_one_sense_make_no_yaw_torque():
    a = 0.15
    with pytest.raises(ValueError, match="turning ccw, ccw, ccw, ccw, .* no yaw torque"):
        x_quad(rotors=(Rotor((a, -a), "ccw"), Rotor((-a, a), "ccw"), Rotor((a, a), "ccw"),
                       Rotor((-a, -a), "ccw")))


def test_neighbours_turning_alike_make_no_yaw_torque():
    """Front rotors ccw, rear ones cw: the yaw row is the pitch row's multiple (it hovered
    with yaw uncontrolled, and the spinning controller's design raised a traceback)."""
    a = 0.15
    with pytest.raises(ValueError, match="turning ccw, cw, ccw, cw, .* no yaw torque"):
        x_quad(rotors=(Rotor((a, -a), "ccw"), Rotor((-a, a), "cw"), Rotor((a, a), "ccw"),
                       Rotor((-a, -a), "cw")))


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_vehicle_file_round_trip(name):
    v = preset(name)
    assert parse_vehicle(v.to_toml()) == v


def test_vehicle_file_errors_name_key_and_value():
    text = preset("x450").to_toml()
    with pytest.raises(InputError, match=r"key 'mass_kg'.*got -2"):
        parse_vehicle(text.replace("mass_kg = 2.0843", "mass_kg = -2"))
    with pytest.raises(InputError, match=r"key 'rotors\.1\.direction'.*'up'"):
        parse_vehicle(text.replace('direction = "ccw"\n\n[[rotors]]\nposition_m = [0.1591, 0.1591]',
                                   'direction = "up"\n\n[[rotors]]\nposition_m = [0.1591, 0.1591]')
                      .replace('position_m = [-0.1591, 0.1591]\ndirection = "ccw"',
                               'position_m = [-0.1591, 0.1591]\ndirection = "up"'))
    with pytest.raises(InputError, match=r"key 'gyroscopic': .* a valid boolean, got 1"):
        parse_vehicle(text.replace("gyroscopic = true", "gyroscopic = 1"))
    with pytest.raises(InputError, match="unknown key 'mass'"):
        parse_vehicle("mass = 3\n" + text)
    with pytest.raises(InputError, match="unknown key .throttle_map.mass."):
        parse_vehicle(text + "mass = 3\n")
    with pytest.raises(InputError, match="not valid TOML"):
        parse_vehicle("mass_kg = = 1")
    with pytest.raises(InputError, match="missing key 'name'"):
        parse_vehicle("\n".join(line for line in text.splitlines() if not line.startswith("name")))


def test_load_vehicle_by_name_and_file(tmp_path):
    assert load_vehicle("x500") == preset("x500")
    f = tmp_path / "mine.toml"
    f.write_text(preset("crazyflie").with_(name="mine", mass_kg=0.03).to_toml())
    assert load_vehicle(str(f)).mass_kg == 0.03
    with pytest.raises(InputError, match="'heavy'"):
        load_vehicle("heavy")
    with pytest.raises(InputError, match="cannot read"):
        load_vehicle(str(tmp_path / "none.toml"))
    (tmp_path / "latin.toml").write_bytes("name = 'caf\xe9'".encode("latin-1"))
    with pytest.raises(InputError, match="not UTF-8"):
        load_vehicle(str(tmp_path / "latin.toml"))


def test_throttle_map_speeds():
    tm = preset("x450").throttle_map
    assert tm is not None
    w = tm.speed(np.array([1000.0, 1040.0, 1050.0, 1265.0, 2000.0]))
    assert w[0] == 0.0 and w[1] == 0.0  # below the dead zone the motor stops
    assert w[2] == pytest.approx(1197.53 * 0.05 + 238.2)
    # At the hover PWM of the logs the model carries the vehicle (README check: 20.46 N).
    assert 4 * 1.6575e-5 * w[3] ** 2 == pytest.approx(20.46, abs=0.02)
    assert w[4] == pytest.approx(1435.73, abs=0.01)


def test_arm_and_thrust_to_weight():
    x500 = preset("x500")
    assert x500.arm_m == pytest.approx(0.174 * math.sqrt(2))
    assert x500.max_thrust_n / (x500.mass_kg * x500.gravity_m_s2) == pytest.approx(1.745, abs=1e-3)


@pytest.mark.parametrize("lost", [1, 2, 3, 4])
def test_pid_fail_safe_gives_the_pair_the_thrust_and_axis_torque_it_asks(lost):
    """PID fail-safe (Fig. 4) on an X vehicle with products of inertia: with the position on
    its reference the pair carries m g / cos(tilt) between them and a torque about the
    pair's axis e of (e^T I e)(-kp angle - kd rate), angle = e . (phi, theta). Checked with
    the torque r x F of the rotor positions, outside the package's tables."""
    from quadftc.control.pid import N_PID_STATE, PIDConfig, pid_control
    from quadftc.paths.evaluate import N_REF

    v = x_quad(products_of_inertia_kg_m2=(4e-4, -3e-4, 5e-4))
    vp = v.pack()
    cfg = PIDConfig()
    phi, theta, p, q = 0.03, -0.02, 0.1, -0.05
    y = np.zeros(12)
    y[6], y[7], y[8], y[9] = phi, p, theta, q  # E_PHI, E_P, E_THETA, E_Q
    ref = np.zeros(N_REF)
    out, u = np.zeros(4), np.zeros(4)
    att = attitude_trig(y)
    pid_control(y, att, ref, lost, vp, cfg.pack(), np.zeros(N_PID_STATE), 1e-3, np.zeros((3, 3)),
                np.zeros((3, 3)), out, u)
    opposite = {1: 2, 2: 1, 3: 4, 4: 3}[lost]  # PX4 order: 1-2 and 3-4 are diagonals
    assert out[lost - 1] == 0.0 and out[opposite - 1] == 0.0
    a, b = (i for i in range(4) if i not in (lost - 1, opposite - 1))
    thrust = v.thrust_coefficients * out**2
    assert thrust.sum() == pytest.approx(v.mass_kg * v.gravity_m_s2 / (np.cos(phi) * np.cos(theta)),
                                         rel=1e-9)
    pa, pb = (np.array(v.rotors[i].position_m) for i in (a, b))
    d = (pb - pa) / np.linalg.norm(pb - pa)
    e = np.array([d[1], -d[0], 0.0])
    torque = sum(np.cross([*v.rotors[i].position_m, 0.0], [0.0, 0.0, thrust[i]]) for i in (a, b))
    want = (e @ v.inertia_matrix @ e) * (cfg.kp_att * -(e[0] * phi + e[1] * theta)
                                         - cfg.kd_att * (e[0] * p + e[1] * q))
    assert torque @ e == pytest.approx(want, rel=1e-9)


def test_pid_altitude_loop_uses_its_own_gains():
    """PID of ref. [8], first tick, level and at rest, 0.2 m below the reference: the
    collective is m (g + kp_z e + ki_z dt e) with the altitude gains (kp_z 4 != kp_xy 2),
    and no horizontal error means no torque."""
    from quadftc.control.pid import N_PID_STATE, PIDConfig, pid_control
    from quadftc.paths.evaluate import N_REF, REF_POS

    v = x_quad()
    cfg = PIDConfig()
    assert cfg.kp_z != cfg.kp_xy and cfg.ki_z != cfg.ki_xy
    y, ref = np.zeros(12), np.zeros(N_REF)
    y[4] = 0.8  # E_Z
    ref[REF_POS + 2] = 1.0
    out, u, dt = np.zeros(4), np.zeros(4), 1e-3
    att = attitude_trig(y)
    pid_control(y, att, ref, 0, v.pack(), cfg.pack(), np.zeros(N_PID_STATE), dt, np.zeros((3, 3)),
                np.zeros((3, 3)), out, u)
    e = 0.2
    want = v.mass_kg * (v.gravity_m_s2 + cfg.kp_z * e + cfg.ki_z * dt * e)
    assert u[0] == pytest.approx(want, rel=1e-12)
    assert u[1:].tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("mode,sq", [(0, 1.0), (1, 1.0), (2, -1.0), (3, 1.0), (4, -1.0)])
def test_rate_action_is_eq8s_rate_rows_inverted_and_allocated_by_the_mode(mode, sq):
    """The environments' rate action (collective [N], body rates [rad/s]): torque
    I k (w_d - w) + w x I w, written with numpy here on an X vehicle with products of
    inertia; nominal (mode 0): the rotor speeds give back all four inputs through Eq. (14);
    rotor k lost (mode k): rotor k is off and the three left give (u1, u2, u3). sq, the
    sign of the pitch rates, is the one for which rotor k's opposite is not cut at 0."""
    from quadftc.control.allocation import allocation_tables as loop_tables
    from quadftc.plant.model import inputs_of
    from quadftc.simulation import rate_loop

    v = x_quad(products_of_inertia_kg_m2=(4e-4, -3e-4, 5e-4))
    vp = v.pack()
    w, wd, gain = np.array([0.3, -0.2 * sq, 0.5]), np.array([0.1, 0.25 * sq, 0.4]), 7.0
    y = np.zeros(12)
    y[7], y[9], y[11] = w  # E_P, E_Q, E_R
    action = np.array([v.mass_kg * v.gravity_m_s2, *wd])
    u, out = np.zeros(4), np.zeros(4)
    rate_loop(y, action, vp, gain, loop_tables(vp), mode, u, out)
    inertia = v.inertia_matrix
    want = inertia @ (gain * (wd - w)) + np.cross(w, inertia @ w)
    assert u[0] == action[0] and u[1:] == pytest.approx(want, rel=1e-12)
    on = out[np.arange(4) != mode - 1]
    assert 0.0 < on.min() and on.max() < v.speed_max_rad_s  # nothing clipped
    got = np.array(inputs_of(*out, vp)[:4])
    if mode == 0:
        assert got == pytest.approx(u, rel=1e-9)
    else:
        assert out[mode - 1] == 0.0
        assert got[:3] == pytest.approx(u[:3], rel=1e-9)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_loss_tilt_acceleration_is_what_the_plant_does_in_its_first_instant(name):
    """Vehicle.loss_tilt_acceleration (the mixer-free torque-per-thrust rows) against the
    plant's derivative (Eq. 14's mixer, full inertia) at the hover with one rotor gone; on
    an asymmetric vehicle the motors differ, and so must the numbers."""
    from quadftc.plant.model import NX, X_QUAT, X_RATE, X_ROTOR, plant_deriv

    vehicles = [preset(name), x_quad(rotors=(
        Rotor((0.20, -0.15), "ccw"), Rotor((-0.10, 0.15), "ccw"), Rotor((0.20, 0.15), "cw"),
        Rotor((-0.10, -0.15), "cw")), products_of_inertia_kg_m2=(2e-4, 0.0, 0.0))]
    for v in vehicles:
        vp = v.pack()
        x = np.zeros(NX)
        x[X_QUAT] = 1.0
        x[X_ROTOR:X_ROTOR + 4] = v.hover_speeds
        got = []
        for k in range(1, 5):
            eff = np.ones(4)
            eff[k - 1] = 0.0
            d = plant_deriv(x, v.hover_speeds.copy(), eff, np.zeros(3), vp)
            got.append(math.hypot(d[X_RATE], d[X_RATE + 1]))
            assert v.loss_tilt_acceleration(k) == pytest.approx(got[-1], rel=1e-12, abs=1e-9)
        assert min(got) > 10.0  # a real tip, not a zero that agrees with a zero
    assert len({round(a, 6) for a in got}) > 1  # the asymmetric vehicle's motors differ


@pytest.mark.parametrize("name", ["paper", "physical", "crazyflie", "x450", "x500"])
def test_hover_angular_acceleration_through_the_mixer(name):
    """Independent route: per axis, move each rotor by its headroom towards that axis's
    torque (the mixer's row sign), take Eq. (14)'s wrench and divide by the inertia."""
    v = preset(name)
    s = v.hover_squared_speeds
    room = np.minimum(s - v.speed_min_rad_s ** 2, v.speed_max_rad_s ** 2 - s)  # in O^2
    for axis in range(3):
        step = np.sign(v.mixer[1 + axis]) * room
        wrench = v.mixer @ (s + step)
        assert wrench[1 + axis] / v.inertia_kg_m2[axis] == pytest.approx(
            v.hover_angular_acceleration[axis], rel=1e-12)


def test_hover_angular_acceleration_by_hand_on_physical():
    """'+', two rotors 0.17 m out on each roll/pitch axis, down-limited (hover thrust far
    below top thrust): 2 l (m g / 4) / I."""
    v = preset("physical")
    t_hover = v.mass_kg * v.gravity_m_s2 / 4
    assert v.speed_max_rad_s ** 2 * v.thrust_coefficient > 2 * t_hover
    a = v.hover_angular_acceleration
    assert a[0] == pytest.approx(2 * 0.17 * t_hover / v.inertia_kg_m2[0], rel=1e-12)
    assert a[1] == pytest.approx(2 * 0.17 * t_hover / v.inertia_kg_m2[1], rel=1e-12)


def test_hover_angular_acceleration_shrinks_with_a_speed_floor_and_a_low_top_speed():
    v = x_quad()
    a0 = v.hover_angular_acceleration
    floor = v.with_(speed_min_rad_s=0.5 * v.hover_speed).hover_angular_acceleration
    np.testing.assert_allclose(floor, 0.75 * a0, rtol=1e-9)  # room O_h^2 - O_min^2 = 3/4
    tight = v.with_(speed_max_rad_s=1.05 * v.hover_speeds.max())
    assert np.all(tight.hover_angular_acceleration < 0.2 * a0)


def test_hover_angular_acceleration_stays_positive_at_the_speed_floors_edge():
    """The validation keeps every headroom positive: a floor just below the hover speed leaves
    a small, positive authority on each axis (1 - 0.999^2 of the room in O^2)."""
    v = x_quad()
    a0 = v.hover_angular_acceleration
    edge = v.with_(speed_min_rad_s=0.999 * v.hover_speeds.min()).hover_angular_acceleration
    assert np.all(edge > 0.0)
    np.testing.assert_allclose(edge, (1 - 0.999 ** 2) * a0, rtol=1e-6)


@pytest.mark.parametrize("stretch", [1.05, 1.3])
def test_loss_offset_of_a_stretched_x_is_the_distance_of_its_pair_line(stretch):
    """Front rotors moved forward by `stretch`: after a rear loss the rotors left are the
    pair (3, 4) and the front rotor 1 beyond their line from the centre of mass, so the
    hull's nearest point is on that line, a (s - 1) / sqrt((s + 1)^2 + 4) away (a the
    half-diagonal); after a front loss, and on the square frame, the centre is inside."""
    a = 0.15
    v = x_quad(rotors=(Rotor((a * stretch, -a), "ccw"), Rotor((-a, a), "ccw"),
                       Rotor((a * stretch, a), "cw"), Rotor((-a, -a), "cw")))
    line = a * (stretch - 1) / math.sqrt((stretch + 1) ** 2 + 4)
    for k, other in ((2, 0), (4, 2)):  # rear losses; `other`: the front rotor left (0-based)
        d, w = v.loss_offset(k)
        assert d == pytest.approx(line, rel=1e-12)
        assert w[k - 1] == 0.0 and w[other] == 0.0 and w.sum() == pytest.approx(1.0)
        assert math.hypot(*(w @ v.positions)) == pytest.approx(d, rel=1e-12)
    for k in (1, 3):
        assert v.loss_offset(k)[0] == 0.0 and v.spin_up_tilt(k) == 0.0
    assert all(x_quad().loss_offset(k)[0] == 0.0 for k in range(1, 5))


@pytest.mark.parametrize("products", [(0.0, 0.0, 0.0), (3e-4, -2e-4, 1e-4)])
def test_spin_up_tilt_is_the_plants_tilt_over_yaw_acceleration_at_the_least_torque(products):
    """Vehicle.spin_up_tilt against the plant's derivative (the mixer, full inertia) at rest
    with rotor k gone and the thrusts m g w of loss_offset: degrees(|(dp, dq)| / |dr|), and
    the roll-pitch torque those thrusts leave is m g d."""
    from quadftc.plant.model import NX, X_QUAT, X_RATE, X_ROTOR, plant_deriv

    a = 0.15
    v = x_quad(rotors=(Rotor((0.2, -a), "ccw"), Rotor((-a, a), "ccw"), Rotor((0.2, a), "cw"),
                       Rotor((-a, -a), "cw")), products_of_inertia_kg_m2=products)
    for k in (2, 4):
        d, w = v.loss_offset(k)
        speeds = np.sqrt(w * v.mass_kg * v.gravity_m_s2 / v.thrust_coefficients)
        x = np.zeros(NX)
        x[X_QUAT] = 1.0
        x[X_ROTOR:X_ROTOR + 4] = speeds
        eff = np.ones(4)
        eff[k - 1] = 0.0
        acc = np.array(plant_deriv(x, speeds.copy(), eff, np.zeros(3), v.pack())[X_RATE:X_RATE + 3])
        torque = v.inertia_matrix @ acc
        assert math.hypot(torque[0], torque[1]) == pytest.approx(
            v.mass_kg * v.gravity_m_s2 * d, rel=1e-9)
        tilt = math.degrees(math.hypot(acc[0], acc[1]) / abs(acc[2]))
        assert v.spin_up_tilt(k) == pytest.approx(tilt, rel=1e-9)
        assert tilt > 5.0  # a real offset, not a zero that agrees with a zero


triangle = st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=3,
                    max_size=3)


@settings(max_examples=300, deadline=None)
@given(triangle, st.integers(0, 2**32 - 1))
def test_hull_point_is_the_least_thrust_weighted_position(points, seed):
    """Over rotor triangles: the weights are convex, their point is at the returned
    distance, no other convex weighting (random, and each vertex) comes nearer the centre,
    and the distance is 0 exactly when the centre is inside (signs of the edges' cross
    products, an independent test)."""
    from quadftc.plant.vehicle import _nearest_hull_point

    p = np.array(points)
    w, d = _nearest_hull_point(p)
    assert np.all(w >= 0.0) and w.sum() == pytest.approx(1.0, abs=1e-12)
    assert math.hypot(*(w @ p)) == pytest.approx(d, abs=1e-12)
    others = np.vstack([np.random.default_rng(seed).dirichlet(np.ones(3), 500), np.eye(3)])
    assert np.hypot(*(others @ p).T).min() >= d - 1e-12
    cross = [p[i, 0] * p[j, 1] - p[i, 1] * p[j, 0] for i, j in ((0, 1), (1, 2), (2, 0))]
    inside = all(c > 1e-9 for c in cross) or all(c < -1e-9 for c in cross)
    outside = not (all(c > -1e-9 for c in cross) or all(c < 1e-9 for c in cross))
    assert not inside or d == 0.0
    assert not outside or d > 0.0


def test_hull_distance_is_zero_where_the_centre_is_on_the_pair_line_to_rounding():
    """An X frame with unequal arms on each diagonal (0.15 and 0.11 m), turned by any angle,
    keeps the centre of mass on every pair's line: d is exactly 0 (so no report of an
    offset), though the turned coordinates put the centre a rounding error to either side
    of the line."""
    from quadftc.plant.vehicle import _nearest_hull_point

    square = np.array([[0.15, -0.15], [-0.11, 0.11], [0.11, 0.11], [-0.15, -0.15]])
    for ang in np.linspace(0.0, 1.5, 301):
        rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        turned = square @ rot.T
        for k in range(4):
            assert _nearest_hull_point(np.delete(turned, k, axis=0))[1] == 0.0


def test_spin_up_tilt_is_what_the_plant_tilts_in_open_loop_by_the_first_radian():
    """STRETCHED's rear loss, the plant (RK4, 1 ms) from rest at the least-torque thrusts
    held, nothing controlling: by t = sqrt(2 / a_z), when the spin-up has turned the body 1
    rad, the tilt is 0.85-1.0 of Vehicle.spin_up_tilt (measured 0.92 here and 0.90 on a
    2.9 kg frame stretched 1.21: the torque turning with the body, the rotors' momentum and
    drag take the rest)."""
    from vehicles import STRETCHED as v

    from quadftc.plant.model import NX, X_QUAT, X_ROTOR, body_z, rk4_step

    for k in (2, 4):
        _, w = v.loss_offset(k)
        speeds = np.sqrt(w * v.mass_kg * v.gravity_m_s2 / v.thrust_coefficients)
        acc = np.linalg.solve(v.inertia_matrix,
                              v.mass_kg * v.gravity_m_s2 * (w @ v.torque_per_thrust()))
        x = np.zeros(NX)
        x[X_QUAT] = 1.0
        x[X_ROTOR:X_ROTOR + 4] = speeds
        eff = np.ones(4)
        eff[k - 1] = 0.0
        vp = v.pack()
        for _ in range(round(math.sqrt(2.0 / abs(acc[2])) / 1e-3)):
            rk4_step(x, speeds.copy(), eff, np.zeros(3), vp, 1e-3)
        tilt = math.degrees(math.acos(body_z(*x[X_QUAT:X_QUAT + 4])[2]))
        assert 0.85 * v.spin_up_tilt(k) < tilt < v.spin_up_tilt(k)


def test_no_drag_torque_at_all_is_a_vehicle_with_yaw_unactuated():
    """d = 0 on every rotor (the paper study's assumption) makes the mixer's yaw row zero:
    rank 3, allowed, unlike senses that tie a nonzero yaw row to the others."""
    v = preset("paper").with_(drag_torque_coefficient=0.0)
    assert np.linalg.matrix_rank(v.mixer) == 3 and not v.mixer[3].any()
    np.testing.assert_allclose(v.hover_speeds, preset("paper").hover_speeds, rtol=1e-12)
