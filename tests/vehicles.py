"""Vehicles for tests that are not presets (imported by the test modules)."""

import numpy as np

from quadftc import Rotor, Vehicle


def x_vehicle(name, mass, inertia, arm, kf, km, jr, tau, omax, stretch=1.0):
    """An X quadrotor in PX4 order, arm [m] from the centre, light drag, reaction torque on;
    stretch > 1 moves the front rotors forward by that factor (no diagonal through the
    centre of mass)."""
    a = arm / np.sqrt(2.0)
    f = a * stretch
    rotors = (Rotor((f, -a), "ccw"), Rotor((-a, a), "ccw"), Rotor((f, a), "cw"),
              Rotor((-a, -a), "cw"))
    return Vehicle(name=name, mass_kg=mass, inertia_kg_m2=inertia, thrust_coefficient=kf,
                   drag_torque_coefficient=km, rotor_inertia_kg_m2=jr, motor_time_constant_s=tau,
                   speed_max_rad_s=omax, rotors=rotors, translational_drag_n_s_m=(0.05, 0.05, 0.08),
                   rotational_drag_n_m_s=(5e-4, 5e-4, 5e-4), rotor_reaction_torque=True)


# A 5-inch racer (0.6 kg, thrust-to-weight 5.0, 15 ms motors) and a 3.8 kg vehicle with 14 ms
# motors and thrust-to-weight 2.3 (vehicles a random sweep lost on the paper's path).
RACER = x_vehicle("racer", 0.6, (0.0025, 0.0025, 0.0045), 0.078 * np.sqrt(2.0), 8.2e-7, 1.2e-8,
                  3e-6, 0.015, 3000.0)
HEAVY = x_vehicle("heavy", 3.8126, (0.1406, 0.1410, 0.2660), 0.29805, 2.549e-6, 2.29e-8, 8e-5,
                  0.0141, 2911.0)
# A 0.42 kg X frame whose front rotors sit 9 % further out than the rear ones (thrust-to-weight
# 4.2, 78 ms motors): the pair left after a loss has a line that misses the centre of mass.
STRETCHED = x_vehicle("stretched", 0.42, (0.0034, 0.0039, 0.0058), 0.13, 4.5e-7, 2.8e-9, 4.8e-7,
                      0.078, 3100.0, stretch=1.09)
# A 1.33 kg X frame with little thrust to spare (thrust-to-weight 2.38, 25 ms motors): the
# pair left after a loss carries the weight at 84 % of its top thrust.
LOW_TW = x_vehicle("low_tw", 1.33, (0.0245, 0.0278, 0.0520), 0.21, 2.51e-6, 1.64e-8, 5.6e-6,
                   0.025, 1757.0)
# A 1.84 kg '+' frame with slow motors (68 ms, thrust-to-weight 4.0): its uncontrollable
# spin is 1.6-2.0 rad/s, crossed 0.27-0.32 s after a loss.
PLUS = Vehicle(name="plus", mass_kg=1.84, inertia_kg_m2=(0.0389, 0.0456, 0.0723),
               thrust_coefficient=3.45e-5, drag_torque_coefficient=6.43e-7,
               rotor_inertia_kg_m2=5.14e-5, motor_time_constant_s=0.068, speed_max_rad_s=722.0,
               rotors=(Rotor((0.264, 0.0), "cw"), Rotor((0.0, 0.264), "ccw"),
                       Rotor((-0.264, 0.0), "cw"), Rotor((0.0, -0.264), "ccw")),
               translational_drag_n_s_m=(0.184, 0.184, 0.277),
               rotational_drag_n_m_s=(1.84e-3, 1.84e-3, 1.84e-3), rotor_reaction_torque=True)
# A 0.42 kg X frame with thrust-to-weight 1.8 (a random sweep's draw): its three-rotor plans
# are within the limits, but the pair left lifts only 90 % of the weight until the opposite
# rotor comes in.
SHORT_PAIR = x_vehicle("short_pair", 0.421, (0.00239, 0.00238, 0.00470), 0.1142, 4.957e-7,
                       4.31e-9, 3.39e-6, 0.049, 1938.6)
# A 0.65 kg 5-inch racer with unequal roll and pitch inertia (I_x 0.0011, I_y 0.0013) on a
# rectangular frame (0.16 x 0.20 m between rotors): after a loss it needs three rotors, and
# where its gain tables' spin settles is not the plan's steady spin (flown_spin).
RACER_XY = Vehicle(name="racer_xy", mass_kg=0.65, inertia_kg_m2=(0.0011, 0.0013, 0.0021),
                   thrust_coefficient=8.9e-7, drag_torque_coefficient=1.4e-8,
                   rotor_inertia_kg_m2=6e-7, motor_time_constant_s=0.025, speed_max_rad_s=3000.0,
                   rotors=(Rotor((0.08, -0.1), "ccw"), Rotor((-0.08, 0.1), "ccw"),
                           Rotor((0.08, 0.1), "cw"), Rotor((-0.08, -0.1), "cw")),
                   translational_drag_n_s_m=(0.1, 0.1, 0.2),
                   rotational_drag_n_m_s=(3e-4, 3e-4, 3e-4), rotor_reaction_torque=True)
# A 0.41 kg X frame with 16 ms motors and little rotor inertia (J_r 1.2e-6, thrust-to-weight
# 4.7; a random sweep's draw): its uncontrollable spin is 0.66 rad/s, so the opposite rotor
# is scheduled in from 0.86 rad/s, where its share of the thrust is still near 0.
FAST_MOTORS = x_vehicle("fast_motors", 0.4066, (0.003449, 0.004252, 0.007458), 0.1333,
                        2.211e-6, 2.303e-8, 1.215e-6, 0.0157, 1457.7)
# A 3.9 kg X frame with weak yaw drag for its size (d / b 0.014 m, thrust-to-weight 4.2, 42
# ms motors; a random sweep's draw, rounded): it spins up at about 2.5 rad/s^2 to a steady
# 30 rad/s on three rotors, so the gain table's step (1.13 rad/s) is wider than r_on's margin
# over its uncontrollable spin (3.99 against 3.07 rad/s).
SLOW_SPIN = x_vehicle("slow_spin", 3.9, (0.1176, 0.1249, 0.2236), 0.3294, 8.89e-6, 1.21e-7,
                      1.07e-4, 0.042, 2123.0)
# A 1.29 kg X whose front rotors sit 2 % further out (thrust-to-weight 3.6, 46 ms motors, a
# three-rotor plan with the opposite rotor at 1.2 times the pair's thrust; seed 5's random29 of
# bench_random_vehicles.py, rounded): near its uncontrollable spin (1.3 rad/s) the
# quasi-equilibria lean 48 degrees from body z, its steady hover 2.
LEAN = x_vehicle("lean", 1.29, (0.0303, 0.0378, 0.0662), 0.2368, 1.806e-6, 1.95e-8, 1.14e-5,
                 0.046, 2511.0, stretch=1.02)
