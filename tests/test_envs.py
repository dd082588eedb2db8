"""The gymnasium environments: API conformance, seeding, the same loop as simulate(),
vector = single, autoreset, termination, rendering; quadftc animate."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="the 'gym' extra (gymnasium) is not installed")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import quadftc  # noqa: E402
import quadftc.envs  # noqa: E402,F401 - registers the ids
from quadftc import Fault, simulate  # noqa: E402
from quadftc.cli import main  # noqa: E402
from quadftc.envs import BuiltinPolicy  # noqa: E402
from quadftc.envs.core import draw_scenario, from_rotor_speeds  # noqa: E402
from quadftc.simulation import C_X  # noqa: E402


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("env_id,kwargs", [
    ("quadftc/HoverFault-v0", {}), ("quadftc/TrackFault-v0", {"render_mode": "rgb_array"}),
    ("quadftc/HoverFault-v0", {"action_mode": "rates", "observe_detector": True})])
def test_envs_pass_gymnasiums_checker(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped)
    assert env.observation_space.shape == ((21,) if kwargs.get("observe_detector") else (12,))


def test_builtin_policy_through_the_env_reproduces_simulate():
    """Motor 2 lost at 12 s on the paper's path, spinning controller at 1 kHz: the same
    metrics as simulate() of the same scenario and seed (to 1e-9; they differ in the last
    bits from the action's normalisation)."""
    env = gym.make("quadftc/TrackFault-v0", control_hz=1000.0, duration_s=25.0)
    scn = draw_scenario(env.unwrapped.cfg, env.unwrapped.vehicle,
                        np.random.default_rng(0)).with_(faults=(Fault(2, 12.0),))
    obs, info = env.reset(options={"scenario": scn})
    policy = BuiltinPolicy(env)
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(policy(obs, info))
        done = term or trunc
    m_env, m_sim = info["metrics"], simulate(scn).metrics
    assert m_sim["isolated_motor"] == 2 and not m_sim["crashed"]
    for key, value in m_sim.items():
        if key == "wall_time_s":
            continue
        if isinstance(value, float):
            assert m_env[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        else:
            assert m_env[key] == value, key


def test_seeding_is_deterministic_and_draws_faults():
    env = gym.make("quadftc/TrackFault-v0")
    faults = []
    for seed in (1, 1, 2):
        _, info = env.reset(seed=seed)
        a = np.full(4, 0.3, dtype=np.float32)
        obs = [env.step(a)[0] for _ in range(20)]
        faults.append((info["fault"], np.array(obs)))
    assert faults[0][0] == faults[1][0] and np.array_equal(faults[0][1], faults[1][1])
    assert faults[0][0] != faults[2][0]


def test_vector_env_steps_the_same_flights_as_the_single_env():
    seeds = [3, 4, 5]
    venv = gym.make_vec("quadftc/TrackFault-v0", num_envs=3,
                        vectorization_mode="vector_entry_point")
    assert type(venv.unwrapped).__name__ == "FaultVectorEnv"
    vobs, _ = venv.reset(seed=seeds)
    env = gym.make("quadftc/TrackFault-v0")
    rng = np.random.default_rng(7)
    actions = rng.uniform(-0.2, 0.6, size=(30, 3, 4)).astype(np.float32)
    single = []
    for i, s in enumerate(seeds):
        o, _ = env.reset(seed=s)
        seq = [o] + [env.step(actions[k, i])[0] for k in range(30)]
        single.append(np.array(seq))
    vec = [vobs] + [venv.step(actions[k])[0] for k in range(30)]
    vec = np.array(vec)
    for i in range(3):
        assert np.array_equal(vec[:, i], single[i][: len(vec)])


def test_vector_autoreset_is_next_step():
    venv = gym.make_vec("quadftc/HoverFault-v0", num_envs=2, duration_s=0.05,
                        vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=0)
    a = np.zeros((2, 4), dtype=np.float32)
    for _ in range(4):
        _, r, term, trunc, _ = venv.step(a)
        assert not trunc.any()
    _, r, term, trunc, infos = venv.step(a)  # 5 x 10 ms: the end
    assert trunc.all() and not term.any() and "metrics" in infos
    obs2, r2, term2, trunc2, _ = venv.step(a)  # the reset step
    assert (r2 == 0).all() and not term2.any() and not trunc2.any()
    assert all(venv.unwrapped.flight(i).t == 0.0 for i in range(2))  # new episodes, not run
    _, r3, _, _, _ = venv.step(a)
    assert (r3 > 0).all() and all(venv.unwrapped.flight(i).t == 0.01 for i in range(2))


def test_cutting_the_rotors_in_flight_terminates_on_the_ground():
    env = gym.make("quadftc/HoverFault-v0", control_hz=1000.0,
                   faults={"none_probability": 1.0})
    obs, info = env.reset(seed=0)
    policy = BuiltinPolicy(env)
    for _ in range(5000):  # 5 s: take off to the hover point
        obs, r, term, trunc, info = env.step(policy(obs, info))
    assert env.unwrapped.flight.st[C_X + 2] > 0.3 and r > 0.9  # hovering at 0.5 m
    off = from_rotor_speeds(env.unwrapped.vehicle, np.zeros(4))
    for _ in range(5000):
        obs, r, term, trunc, info = env.step(off)
        if term:
            break
    assert term and not trunc and r == 0.0
    assert info["metrics"]["crash_reason"] == "ground"


def test_rgb_array_render_shows_the_vehicle():
    env = gym.make("quadftc/TrackFault-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(4, dtype=np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (400, 400, 3)
    assert frame.std() > 10  # not a blank canvas


@pytest.mark.parametrize("kwargs,needle", [({"control_hz": 300.0}, "control_hz"),
                                          ({"vehicle": "nope"}, "nope"),
                                          ({"action_mode": "torques"}, "action_mode"),
                                          ({"observe_detector": 1}, "observe_detector"),
                                          ({"wind_speed_m_s": (5.0, 1.0)},
                                           r"wind_speed_m_s must have min <= max, got \[5"),
                                          ({"faults": {"severity": (1.0, 0.3)}},
                                           "faults.severity must have min <= max"),
                                          ({"faults": {"onset_s": (9.0, 6.0)}},
                                           r"faults.onset_s must have min <= max, got \[9")])
def test_bad_env_options_are_refused_naming_them(kwargs, needle):
    with pytest.raises(Exception, match=needle):
        gym.make("quadftc/HoverFault-v0", **kwargs)


def test_animate_writes_a_gif_and_refuses_bad_input(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["run", "--duration", "2", "--fault-motor", "none", "--no-figures",
                 "--animate", "--out", str(run_dir)]) == 0
    from PIL import Image

    gif = Image.open(run_dir / "animation.gif")
    assert gif.n_frames == 51  # 2 s at 25 frames per second, both ends
    assert main(["animate", str(run_dir), "--out", str(tmp_path / "a" / "b.gif"),
                 "--fps", "5"]) == 0
    assert Image.open(tmp_path / "a" / "b.gif").n_frames == 11
    for args in (["animate", str(tmp_path / "nothing"), "--out", str(tmp_path / "x.gif")],
                 ["animate", str(run_dir), "--out", str(tmp_path / "x.avi")]):
        capsys.readouterr()
        assert main(args) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
        assert not (tmp_path / "x.gif").exists() and not (tmp_path / "x.avi").exists()


def test_single_run_batch_env_and_vector_env_share_one_compiled_loop():
    """A single flight, a batch, an env and a vector env call the same compiled
    core_advance with the same argument types: one specialisation, not one per caller (each
    is a ~75 s compile from a cold cache; a read-only path table or a literal source
    argument made four)."""
    from quadftc import simulate_batch
    from quadftc.envs import FaultVectorEnv
    from quadftc.simulation import core_advance, core_finish, run_core

    scn = quadftc.Scenario(duration=0.05, log_every=1)
    simulate(scn)
    simulate_batch([scn.with_(seed=s) for s in range(2)])
    env = gym.make("quadftc/HoverFault-v0")
    env.reset(seed=1)
    env.step(env.action_space.sample())
    venv = FaultVectorEnv(num_envs=2)
    venv.reset(seed=1)
    venv.step(venv.action_space.sample())
    assert len(core_advance.signatures) == 1
    assert len(run_core.signatures) == 1 and len(core_finish.signatures) == 1


def test_a_recorded_path_file_is_flown_smoothed_by_the_env():
    """path = a CSV path file (examples/recorded_loop.toml: noise_m = 2 mm): the episode's
    scenario flies the smoothed path, and the built-in controller keeps the x450 on it where
    the raw samples flip it (flipped 10.56 s, on the ground 11.23 s; docs/paths.md)."""
    from pathlib import Path

    from quadftc import load_path

    examples = Path(__file__).parents[1] / "examples"
    ends = {}
    for name in ("recorded_loop.toml", "recorded_loop.csv"):
        env = gym.make("quadftc/TrackFault-v0", vehicle="x450", path=str(examples / name),
                       duration_s=14.0, control_hz=1000.0, faults={"none_probability": 1.0})
        policy = BuiltinPolicy(env)
        _, info = env.reset(seed=0)
        assert env.unwrapped.flight.scn.path == load_path(examples / name)
        while True:
            _, _, term, trunc, info = env.step(policy(None, info))
            if term or trunc:
                break
        ends[name] = (term, info["metrics"]["crash_reason"])
    assert ends == {"recorded_loop.toml": (False, None), "recorded_loop.csv": (True, "ground")}


@pytest.mark.parametrize("mode", ["single", "vector"])
def test_a_path_the_vehicle_cannot_fly_is_refused_at_make(tmp_path, mode):
    """As `quadftc run` refuses it, naming the demand, before any episode (it was a pydantic
    ValidationError of Scenario at the first reset)."""
    from quadftc import InputError

    rows = [(0.0, 0.0), (0.001, 0.0), (0.002, 1.0), (0.003, 0.0), (0.004, 0.0)]
    (tmp_path / "blip.csv").write_text("t,x,y,z\n" + "".join(f"{t},{x},0,1\n" for t, x in rows))
    with pytest.raises(InputError, match=r"path 'csv blip\.csv' asks for .* deg of tilt"):
        if mode == "single":
            gym.make("quadftc/HoverFault-v0", path=str(tmp_path / "blip.csv"))
        else:
            gym.make_vec("quadftc/HoverFault-v0", num_envs=2, path=str(tmp_path / "blip.csv"),
                         vectorization_mode="vector_entry_point")


@pytest.mark.parametrize("duration,onset,late", [(0.05, (5.0, 15.0), 100), (10.0, (5.0, 15.0), 50),
                                                 (20.0, (5.0, 15.0), None),
                                                 (15.0, (5.0, 15.0), None)])
def test_fault_onsets_past_the_episode_are_warned_of_with_their_share(duration, onset, late):
    """A fault drawn after the end is no fault: say how many episodes that makes healthy."""
    import warnings

    from quadftc._schema import PhysicsWarning
    from quadftc.envs.env import make_config

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        make_config(duration_s=duration, faults={"onset_s": onset})
    said = [str(w.message) for w in seen if issubclass(w.category, PhysicsWarning)]
    expected = [] if late is None else [
        f"faults.onset_s {onset} s reaches past duration_s = {duration:g} s: {late} % of the "
        "drawn onsets fall after the episode, which then flies without a fault"]
    assert said == expected
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        make_config(duration_s=duration, faults={"onset_s": onset, "none_probability": 1.0})
    assert not [w for w in seen if issubclass(w.category, PhysicsWarning)]
