"""Attribution of a campaign's losses: the same flight with one source of trouble removed."""


import pandas as pd
import pytest

from quadftc.cli import main
from quadftc.studies.attribution import attribute, sources
from quadftc.studies.campaign import flight, parse_spec, run_campaign

SPEC = """
[campaign]
name = "attribution test"
seed = 5
duration_s = 9.0
healthy_runs = 1
faulty_runs = 12
chunk_size = 20
vehicles = ["physical"]
paths = ["paper"]
switch_delay_s = {delay}

[uncertainty]
mass = 0.02
inertia = 0.08

[sensors]
angle_noise_rad = 0.002
rate_noise_rad_s = 0.01
gyro_range_deg_s = 2000.0

[wind]
mean_speed_m_s = {wind}
turbulence = "{turbulence}"

[faults]
motors = [1, 2, 3, 4]
time_window_s = [4.0, 6.0]
types = ["off"]

[[pairs]]
name = "spin"
controller = "spin"
observer = "luenberger"
observer_limits = false
detector = "rate"
robust_mssc = true
"""


def spec(delay="[0.12, 0.2]", wind="[0.0, 1.5]", turbulence="light"):
    return parse_spec(SPEC.format(delay=delay, wind=wind, turbulence=turbulence))


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    s = spec()
    out = tmp_path_factory.mktemp("att") / "c"
    return s, run_campaign(s, out), out


def test_sources_are_the_ones_the_spec_has():
    assert list(sources(spec())) == ["uncertainty", "inertia", "mass", "wind", "switch delay"]
    calm = spec(delay="0.0", wind="0.0", turbulence="none")
    assert list(sources(calm)) == ["uncertainty", "inertia", "mass"]
    one = parse_spec(SPEC.format(delay="0.0", wind="0.0", turbulence="none")
                     .replace("mass = 0.02\n", ""))
    assert list(sources(one)) == ["uncertainty"]  # one spread: "inertia" would repeat it


@pytest.mark.parametrize("name", ["inertia", "mass", "wind", "switch delay", "uncertainty"])
def test_removing_a_source_keeps_every_other_draw(name):
    s = spec()
    g = s.groups[0]
    removed = sources(s)[name](s)
    for i in range(1, 13):
        a, b = flight(s, g, i)[0], flight(removed, g, i)[0]
        assert a.faults == b.faults and a.seed == b.seed
        assert (b.switch_delay == 0.0) if name == "switch delay" else (
            a.switch_delay == b.switch_delay)
        assert (b.wind.mean_speed_m_s == 0.0 and b.wind.turbulence == "none") if name == "wind" \
            else a.wind == b.wind
        pa, pb = a.plant, b.plant
        same_inertia = pa.inertia_kg_m2 == pb.inertia_kg_m2
        same_mass = pa.mass_kg == pb.mass_kg
        if name == "inertia":
            assert not same_inertia and same_mass and pb.inertia_kg_m2 == a.model.inertia_kg_m2
        elif name == "mass":
            assert same_inertia and not same_mass and pb.mass_kg == a.model.mass_kg
        elif name == "uncertainty":
            assert pb == a.model
        else:
            assert pa == pb


def test_flights_lost_to_the_latency_survive_an_instant_switch(campaign):
    s, table, _ = campaign
    lost = table[~table.healthy & table.crashed]
    att = attribute(s, table)
    # Measured: 6 of the 12 faulty flights lost at 131-182 ms on the 1 m path, every one
    # surviving the switch at the isolation (physical survives every motor at 0 ms). At 60-100
    # ms none is lost since the raised rate weight (5 at 69-91 ms before it, 8 at 61-91 ms
    # before the MSSC's incremental form).
    assert len(att) == len(lost) >= 4
    assert list(att.flight) == sorted(lost.flight)
    assert att["without switch delay"].all()
    assert not att["without wind"].all()


def test_attribute_cli_writes_its_report_and_refuses_bad_folders(campaign, tmp_path, capsys):
    _, table, out = campaign
    assert main(["attribute", str(out)]) == 0
    csv = pd.read_csv(out / "attribution.csv")
    assert len(csv) == int((~table.healthy & table.crashed).sum())
    md = (out / "ATTRIBUTION.md").read_text()
    assert "| spin / physical / paper |" in md and "switch delay" in md
    capsys.readouterr()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["attribute", str(empty)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("quadftc: error:") and "spec.toml" in err and "\n" not in err
    assert list(empty.iterdir()) == []
    other = tmp_path / "other"
    other.mkdir()
    (other / "spec.toml").write_text((out / "spec.toml").read_text())
    table.assign(flight=table.flight + 100).to_parquet(other / "flights.parquet")
    assert main(["attribute", str(other)]) == 2
    err = capsys.readouterr().err.strip()
    assert "does not belong to this spec" in err and "\n" not in err
    assert sorted(p.name for p in other.iterdir()) == ["flights.parquet", "spec.toml"]
    assert main(["attribute", str(out), "--max-lost", "0"]) == 2
    capsys.readouterr()
    older = tmp_path / "older"
    older.mkdir()
    (older / "spec.toml").write_text((out / "spec.toml").read_text())
    table.assign(build_digest="0123456789abcdef").to_parquet(older / "flights.parquet")
    assert main(["attribute", str(older)]) == 2
    err = capsys.readouterr().err.strip()
    assert "another quadftc build (build digest 0123456789abcdef" in err and "\n" not in err
    assert sorted(p.name for p in older.iterdir()) == ["flights.parquet", "spec.toml"]
