"""Why a campaign's flights were lost: each one flown again with one source of trouble removed.

A flight of a campaign is fixed by (seed, vehicle, path, flight index): its fault, wind,
latency, noise and true vehicle come from one random stream, drawn in a fixed order whether a
spread is zero or not (`campaign.flight`, `Uncertainty.sample`). So setting one spread of the
spec to zero gives the same flight with that one source gone and every other draw unchanged:

- "uncertainty": the true vehicle is the model (every spread of [uncertainty] zero);
- "inertia", "mass", "thrust_factor", "drag_factor", "motor_time_constant": that spread zero;
- "wind": no mean wind and no turbulence;
- "switch delay": the switch at the isolation.

Only the sources the spec has are tried. A lost flight that survives without a source was lost
to it (alone or with the others); one that survives none of them was lost to the sum, or to
what no spec can remove (the fault itself). The flights run through `simulate_batch`, the
campaign's own compiled loop.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .._build import build_digest
from ..plant.disturbances import Uncertainty
from ..simulation import simulate_batch
from .campaign import Spec, SpecError, flight

PARAMETERS = ("inertia", "mass", "thrust_factor", "drag_factor", "motor_time_constant")
MAX_LOST = 10_000  # lost flights re-flown at most (each costs one flight per source)


def _without_uncertainty(spec: Spec) -> Spec:
    return dataclasses.replace(spec, uncertainty=Uncertainty())


def _without(name: str) -> Callable[[Spec], Spec]:
    def f(spec: Spec) -> Spec:
        return dataclasses.replace(spec, uncertainty=dataclasses.replace(spec.uncertainty,
                                                                         **{name: 0.0}))
    return f


def _without_wind(spec: Spec) -> Spec:
    return dataclasses.replace(spec, wind=dataclasses.replace(
        spec.wind, mean_speed_m_s=(0.0, 0.0), turbulence="none"))


def _without_delay(spec: Spec) -> Spec:
    return dataclasses.replace(spec, campaign=dataclasses.replace(spec.campaign,
                                                                  switch_delay_s=(0.0, 0.0)))


def sources(spec: Spec) -> dict[str, Callable[[Spec], Spec]]:
    """The sources of trouble the spec has, each as the spec without it."""
    out: dict[str, Callable[[Spec], Spec]] = {}
    u = spec.uncertainty
    spreads = [name for name in PARAMETERS if getattr(u, name) > 0.0]
    if spreads:
        out["uncertainty"] = _without_uncertainty
    if len(spreads) > 1:
        for name in spreads:
            out[name] = _without(name)
    if spec.wind.mean_speed_m_s != (0.0, 0.0) or spec.wind.turbulence != "none":
        out["wind"] = _without_wind
    if spec.campaign.switch_delay_s != (0.0, 0.0):
        out["switch delay"] = _without_delay
    return out


def lost_flights(table: Any) -> Any:
    """The rows of a flights table that are faulty flights lost (ground, divergence, NaN)."""
    missing = {"group", "flight", "healthy", "crashed"} - set(table.columns)
    if missing:
        raise SpecError(f"the flights table lacks the columns {sorted(missing)}")
    return table[(~table["healthy"].astype(bool)) & table["crashed"].astype(bool)]


def attribute(spec: Spec, table: Any, max_lost: int = MAX_LOST,
              progress: Callable[[int], Any] | None = None) -> Any:
    """One row per lost faulty flight of `table` (a campaign's flights table; the first
    max_lost in flight order): its group, vehicle, path, flight, motor, switch delay [s], and
    per source a column `without <source>`, True where the flight survives without it."""
    import pandas as pd

    if not 1 <= max_lost <= MAX_LOST:
        raise SpecError(f"max_lost must be 1 to {MAX_LOST}, got {max_lost}")
    builds = set(table["build_digest"]) if "build_digest" in table.columns else {None}
    if builds != {build_digest()}:
        raise SpecError(f"the flights table was flown by another quadftc build (build digest "
                        f"{', '.join(sorted(map(str, builds)))}, this build {build_digest()}): "
                        "its lost flights are not this code's; run the campaign again")
    groups = {g.index: g for g in spec.groups}
    lost = lost_flights(table).sort_values(["group", "flight"]).head(max_lost)
    bad = sorted(set(int(g) for g in lost["group"]) - set(groups))
    if bad or (lost["flight"] >= lost["group"].map(lambda g: groups[int(g)].n)).any():
        raise SpecError("the flights table does not belong to this spec (group or flight "
                        "out of range)")
    keep = ["group", "pair", "vehicle", "path", "flight", "fault_motor", "switch_delay_s"]
    out = lost[[c for c in keep if c in lost.columns]].reset_index(drop=True)
    for name, remove in sources(spec).items():
        s = remove(spec)
        scns = [flight(s, groups[int(g)], int(i))[0]
                for g, i in zip(lost["group"], lost["flight"], strict=True)]
        results = simulate_batch(scns) if scns else []
        out[f"without {name}"] = pd.Series([r.metrics["crash_reason"] is None
                                            for r in results], dtype=bool)
        if progress is not None:
            progress(len(scns))
    return out


def markdown(spec: Spec, att: Any, n_lost: int) -> str:
    """ATTRIBUTION.md: per pair, vehicle and path, how many lost flights each source's removal
    saves."""
    cols = [c for c in att.columns if c.startswith("without ")]
    lines = [f"# Why flights were lost: {spec.campaign.name}", "",
             "Each lost faulty flight was flown again with one source of trouble removed, every "
             "other random draw unchanged (`quadftc.studies.attribution`). A cell counts the "
             "lost flights that survive without that source; a flight can be saved by several.",
             ""]
    if len(att) < n_lost:
        lines += [f"The first {len(att)} of {n_lost} lost flights (in flight order).", ""]
    if att.empty:
        return "\n".join(lines + ["No faulty flight was lost.", ""])
    head = ["Pair / vehicle / path", "Lost", *[c.removeprefix("without ") for c in cols],
            "none of them"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by = [c for c in ("pair", "vehicle", "path") if c in att.columns]
    for key, part in att.groupby(by, sort=True):
        label = " / ".join(str(k) for k in (key if isinstance(key, tuple) else (key,)))
        saved = [int(part[c].sum()) for c in cols]
        none = int((~part[cols].any(axis=1)).sum()) if cols else len(part)
        lines.append(f"| {label} | {len(part)} | " + " | ".join(str(n) for n in saved)
                     + f" | {none} |")
    return "\n".join(lines + [""])


def run_attribution_cli(folder: Path, max_lost: int, write_staged, say, bar) -> int:
    """`quadftc attribute`: read a finished campaign folder, re-fly, write ATTRIBUTION.md and
    attribution.csv into it."""
    import pandas as pd

    from .campaign import load_spec

    spec_file, table_file = folder / "spec.toml", folder / "flights.parquet"
    for f in (spec_file, table_file):
        if not f.is_file():
            raise SpecError(f"{str(f)!r} does not exist: attribute needs a finished campaign "
                            "folder (quadftc campaign SPEC --out DIR)")
    spec = load_spec(spec_file)
    try:
        table = pd.read_parquet(table_file)
    except (OSError, ValueError) as e:
        raise SpecError(f"{str(table_file)!r} is not a flights table: "
                        f"{str(e).splitlines()[0]}") from None
    n_lost = len(lost_flights(table))
    todo = min(n_lost, max_lost)
    srcs = list(sources(spec))
    say(f"quadftc attribute: {todo} lost flights x {len(srcs)} sources "
        f"({', '.join(srcs) or 'none in the spec'})")
    with bar(todo * len(srcs)) as b:
        att = attribute(spec, table, max_lost, progress=b.update)

    def write(stage: Path) -> None:
        att.to_csv(stage / "attribution.csv", index=False)
        (stage / "ATTRIBUTION.md").write_text(markdown(spec, att, n_lost))

    write_staged(folder, write)
    cols = [c for c in att.columns if c.startswith("without ")]
    best = ", ".join(f"{c.removeprefix('without ')} {int(att[c].sum())}" for c in cols)
    say(f"quadftc attribute: of {len(att)} lost flights, saved without: {best or '-'} -> "
        f"{folder / 'ATTRIBUTION.md'}")
    return 0


__all__ = ["PARAMETERS", "attribute", "lost_flights", "markdown", "sources"]
