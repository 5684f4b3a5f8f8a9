"""The 3-axis live plant's cost per telemetry sample, against the planar plant measured in the same run.

The live node spends, per sample, one ``step(n)`` call and one ``outputs()`` call (or, prepared ahead, one share
of a ``samples_ahead`` burst).  At 100 Hz telemetry with dt = 10 ms that is one step and one output dict per
sample.  Measured here, per sample, the best of N loops of ``SAMPLES`` samples, the loops of every metric and
plant taking turns:

- ``outputs()`` alone, of ``config/wings_and_boom.yaml`` (two canted honeycomb wings and a two-direction boom,
  47 states, 42 columns) tumbling in full sun, and of the planar ``config/boom.yaml``;
- a 100 Hz sample, ``step(1)`` + ``outputs()`` at dt = 10 ms, for both;
- where the plants have it, a sample from ``samples_ahead(1, BURST)`` (the runtime's unlimited mode);
- ``outputs()`` against one ``step()`` of the same plant.

Ratios are planar time / 3-axis time (< 1: the 3-axis sample costs more) unless the note says otherwise.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from timing import row  # noqa: E402

SAMPLES = 500
"""Samples per timed loop."""
BURST = 64
"""Samples per ``samples_ahead`` call (the runtime's burst)."""
DT = 0.01


def plants():
    """(3-axis plant, planar plant), both at dt = 10 ms, the 3-axis one tumbling in full sun."""
    from thermal_attitude.model.params import load_yaml
    from thermal_attitude.model.planar.plant import Plant
    from thermal_attitude.model.spacecraft import SpacecraftPlant, config

    _, p = config.load_yaml(str(HERE.parent / "config/wings_and_boom.yaml"))
    p = config.validate({"initial.omega": [0.002, -0.001, 0.003], "sim.dt": DT}, base=p)
    sc = SpacecraftPlant(p)
    sc.set_illumination(1.0)
    planar = Plant(load_yaml(str(HERE.parent / "config/boom.yaml"))[1], dt=DT)
    planar.set_flux(1367.0)
    return sc, planar


def loop_us(fn) -> float:
    """Wall time of ``SAMPLES`` calls of fn (each one sample), µs per sample."""
    t0 = time.perf_counter()
    for _ in range(SAMPLES):
        fn()
    return (time.perf_counter() - t0) / SAMPLES * 1e6


def burst(plant):
    """One sample's share of ``samples_ahead(1, BURST)``: a callable that consumes one sample per call."""
    state = {"it": iter(())}

    def next_sample():
        out = next(state["it"], None)
        if out is None:
            state["it"] = plant.samples_ahead(1, BURST)
            out = next(state["it"])
        return out

    return next_sample


def measure(quick: bool) -> dict:
    """Every timing: per repetition one loop of each (metric, plant), so that both plants share the load."""
    sc, planar = plants()
    calls = {"outputs": lambda p: p.outputs, "step": lambda p: p.step,
             "sample": lambda p: (lambda: (p.step(1), p.outputs()))}
    if hasattr(sc, "samples_ahead"):
        calls["burst"] = lambda p: burst(p) if hasattr(p, "samples_ahead") else calls["sample"](p)
    fns = {(name, label): make(p) for name, make in calls.items() for label, p in (("sc", sc), ("planar", planar))}
    for fn in fns.values():  # warm: compiled code loaded, caches filled
        fn()
    runs = {key: [] for key in fns}
    for _ in range(3 if quick else 15):
        for key, fn in fns.items():
            runs[key].append(loop_us(fn))
    t = {key: {"min": min(v), "median": statistics.median(v)} for key, v in runs.items()}
    t["planar_ahead"] = hasattr(planar, "samples_ahead")
    return t


def rows(t: dict) -> list[dict]:
    """The result rows of :func:`measure`'s timings."""
    def note(key):
        return f"min of the loops, median {t[key]['median']:.3g} us; {SAMPLES} samples per loop"

    out = []
    for name, what in (("outputs", "outputs() per sample"), ("sample", "100 Hz sample at dt 10 ms, step(1) + "
                                                                       "outputs()")):
        sc, planar = t[name, "sc"]["min"], t[name, "planar"]["min"]
        out.append(row(f"3-axis plant (wings_and_boom): {what}", sc, "us/sample",
                       baseline=f"planar plant (boom.yaml): {what}", baseline_value=planar, ratio=planar / sc,
                       note=note((name, "sc"))))
    if ("burst", "sc") in t:
        sc, planar = t["burst", "sc"]["min"], t["burst", "planar"]["min"]
        how = f"samples_ahead(1, {BURST})" if t["planar_ahead"] else "step(1) + outputs() (it has no samples_ahead)"
        out.append(row(f"3-axis plant: 100 Hz sample from samples_ahead(1, {BURST})", sc, "us/sample",
                       baseline=f"planar plant: 100 Hz sample, {how}", baseline_value=planar, ratio=planar / sc,
                       note=note(("burst", "sc"))))
        step_out = t["sample", "sc"]["min"]
        out.append(row(f"3-axis plant: 100 Hz sample from samples_ahead(1, {BURST})", sc, "us/sample",
                       baseline="3-axis plant: step(1) + outputs()", baseline_value=step_out, ratio=step_out / sc))
    step = t["step", "sc"]["min"]
    out.append(row("3-axis plant: outputs() per sample", t["outputs", "sc"]["min"], "us/sample",
                   baseline="3-axis plant: one step() call", baseline_value=step,
                   ratio=t["outputs", "sc"]["min"] / step, note="ratio = outputs / step (how many steps a sample's "
                                                                 "outputs cost)"))
    return out


def run(quick: bool = False) -> dict:
    t = measure(quick)
    return {"name": "spacecraft_live",
            "scenario": f"wings_and_boom.yaml tumbling in full sun vs planar boom.yaml, dt = {DT} s, one sample per "
                        f"step (100 Hz telemetry), {SAMPLES} samples per timed loop",
            "results": rows(t)}


if __name__ == "__main__":
    json.dump(run("--quick" in sys.argv), sys.stdout, indent=1, default=float)
