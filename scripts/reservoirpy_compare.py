#!/usr/bin/env python3
"""Runs resq's time-series experiments again in ReservoirPy, on the same data and with the
same hyperparameters, and prints one table of accuracy and time for both.

Setup (once; ReservoirPy is on PyPI):

    python3 -m venv target/venv-rpy && target/venv-rpy/bin/pip install reservoirpy

Then export the data and resq's results, and compare:

    cargo run --release --example mackey_glass -- --out target/compare/mg --export target/compare
    cargo run --release --example forecast -- --out target/compare/forecast --export target/compare
    target/venv-rpy/bin/python scripts/reservoirpy_compare.py target/compare

What is the same: the series (exported by resq), the splits, washout, warm-up and
horizons, and every hyperparameter (units, spectral radius, W density, W entries ±1,
W_in uniform in ±scale and dense, bias uniform in ±scale, leak rate, ridge λ with an
unpenalized-in-resq / fitted intercept, input-to-readout connections). What differs:
each library draws its own random weights from those distributions (so the comparison
is of the method over several reservoirs, not of one network); ReservoirPy's Ridge fits
its bias as resq does. Training noise and output feedback are not compared.

Times: "fit" is harvest + ridge solve on the training sequence, after the model is
built (resq: `EsnConfig::build`; ReservoirPy: `Model.initialize`, which draws the
weights and scales W, so that its `Model.fit` does not also time that); "per step" is
one closed-loop generation step (output fed back as the next input); "fit + generation"
is the fit plus every generated step of the experiment (starts × horizon). All wall
clock on this machine, ReservoirPy through its public `Model.fit` / `Model.step`.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
from reservoirpy.mat_gen import bernoulli, uniform
from reservoirpy.nodes import Input, Reservoir, Ridge


def esn(units, sr, density, input_scale, bias_scale, leak, lam, seed):
    """A ReservoirPy ESN with input-to-readout connections: [u, x] -> Ridge."""
    rng = np.random.default_rng(seed)
    reservoir = Reservoir(
        units,
        lr=leak,
        sr=sr,
        rc_connectivity=density,
        input_connectivity=1.0,
        input_scaling=input_scale,
        W=bernoulli,
        Win=uniform,
        bias=rng.uniform(-bias_scale, bias_scale, units),
        seed=seed,
    )
    readout = Ridge(ridge=lam)
    data = Input()
    model = (data >> reservoir >> readout) & (data >> readout)
    return model


def closed_loop(model, prefix, carried, steps):
    """Warm up on `prefix` (teacher inputs), then feed each output back as the input."""
    model.reset()
    model.run(prefix)
    out = np.empty((steps, carried.shape[-1]))
    v = carried
    t0 = time.perf_counter()
    for k in range(steps):
        v = model.step(v)
        out[k] = v
    return out, time.perf_counter() - t0


def mackey_glass(path):
    data = json.loads(path.read_text())
    s = data["summary"]
    hp = s["hyperparameters"]
    if hp["feedback"] is not None or hp["noise"] != 0.0:
        sys.exit("the comparison covers the run without feedback and noise")
    train, horizon, starts = s["train_steps"], s["horizon"], s["starts"]
    warmup, washout, shift = hp["warmup"], hp["washout"], hp["shift"]
    nrmse, fits, per_step = [], [], []
    for seed, series in enumerate(data["series"]):
        x = np.asarray(series)[:, None] - shift
        model = esn(s["units"], hp["spectral_radius"], hp["density"], hp["input_scale"],
                    hp["bias_scale"], hp["leak_rate"], hp["lambda"], seed)
        model.initialize(x[:train], x[1:train + 1])
        t0 = time.perf_counter()
        model.fit(x[:train], x[1:train + 1], warmup=washout)
        fits.append(time.perf_counter() - t0)
        errors, gen_time = [], 0.0
        for k in range(starts):
            a = train + 1 + k * (warmup + horizon) - 1
            b = a + warmup
            out, dt = closed_loop(model, x[a:b], x[b], horizon)
            gen_time += dt
            errors.append(out[horizon - 1, 0] - x[b + horizon, 0])
        nrmse.append(np.sqrt(np.mean(np.square(errors))) / np.std(np.asarray(series)))
        per_step.append(gen_time / (starts * horizon))
    return {
        "accuracy": (np.mean(nrmse), np.std(nrmse)),
        "resq_accuracy": (s["nrmse84"]["mean"], s["nrmse84"]["std"]),
        "fit": np.mean(fits), "resq_fit": s["fit_seconds"],
        "step": np.mean(per_step), "resq_step": s["generate_seconds_per_step"],
        "generated": starts * horizon,
    }


def forecast(path):
    data = json.loads(path.read_text())
    s = data["summary"]
    units = s["units"]
    results = {}
    # NARMA-10: one-step, open loop.
    n = data["narma10"]
    u, y, train = np.asarray(n["inputs"])[:, None], np.asarray(n["targets"])[:, None], n["train"]
    model = esn(units, 0.9, 0.05, 0.5, 0.2, 1.0, 1e-8, 100)
    model.initialize(u[:train], y[:train])
    t0 = time.perf_counter()
    model.fit(u[:train], y[:train], warmup=100)
    fit = time.perf_counter() - t0
    model.reset()
    predicted = model.run(u)[train:]
    nrmse = np.sqrt(np.mean((predicted - y[train:]) ** 2)) / np.std(y[train:])
    results["narma"] = {"accuracy": (nrmse, 0.0), "resq_accuracy": (s["narma10"]["nrmse"], 0.0),
                        "fit": fit, "resq_fit": s["narma10"]["fit_seconds"]}
    # Lorenz: closed loop, valid time in Lyapunov times.
    lz, ls = data["lorenz"], s["lorenz"]
    x = np.asarray(lz["series"]).reshape(-1, 3)
    train, warmup, horizon, starts = lz["train"], lz["warmup"], lz["horizon"], lz["starts"]
    model = esn(units, ls["radius"], 0.05, ls["input_scale"], 0.2, 1.0, ls["lambda"], 200)
    model.initialize(x[:train], x[1:train + 1])
    t0 = time.perf_counter()
    model.fit(x[:train], x[1:train + 1], warmup=100)
    fit = time.perf_counter() - t0
    times, gen_time = [], 0.0
    for k in range(starts):
        a = train + k * (warmup + horizon)
        b = a + warmup
        out, dt = closed_loop(model, x[a:b], x[b], horizon)
        gen_time += dt
        truth = x[b + 1:b + 1 + horizon]
        err = np.sqrt(np.sum((out - truth) ** 2, axis=1) / np.sum(np.var(truth, axis=0)))
        bad = np.nonzero(err > ls["threshold"])[0]
        valid = bad[0] if len(bad) else horizon
        times.append(valid * ls["dt"] * ls["lyapunov_exponent"])
    vt = ls["valid_lyapunov_times"]
    results["lorenz"] = {"accuracy": (np.mean(times), np.std(times)), "resq_accuracy": (vt["mean"], vt["std"]),
                         "fit": fit, "resq_fit": ls["fit_seconds"],
                         "step": gen_time / (starts * horizon), "resq_step": ls["generate_seconds_per_step"],
                         "generated": starts * horizon}
    return results


def main():
    directory = Path(sys.argv[1] if len(sys.argv) > 1 else "target/compare")
    rows = []
    mg = directory / "mackey_glass.json"
    if mg.exists():
        rows.append(("Mackey-Glass NRMSE84 (lower is better)", mackey_glass(mg)))
    fc = directory / "forecast.json"
    if fc.exists():
        r = forecast(fc)
        rows.append(("NARMA-10 test NRMSE (lower is better)", r["narma"]))
        rows.append(("Lorenz valid time, Lyapunov times (higher)", r["lorenz"]))
    if not rows:
        sys.exit(f"no exported data in {directory}: run the examples with --export first")
    print("| experiment | resq | ReservoirPy | fit resq | fit ReservoirPy | fit speed-up "
          "| step resq | step ReservoirPy | step speed-up | fit + generation resq "
          "| fit + generation ReservoirPy | fit + generation speed-up |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in rows:
        acc = lambda m, s: f"{m:.3g} ± {s:.2g}" if s else f"{m:.3g}"
        step = ("—",) * 6
        if "step" in r:
            ours = r["resq_fit"] + r["generated"] * r["resq_step"]
            theirs = r["fit"] + r["generated"] * r["step"]
            step = (f"{1e6 * r['resq_step']:.2f} µs", f"{1e6 * r['step']:.1f} µs",
                    f"{r['step'] / r['resq_step']:.0f}×", f"{ours:.3f} s ({r['generated']} steps)",
                    f"{theirs:.3f} s", f"{theirs / ours:.1f}×")
        print(f"| {name} | {acc(*r['resq_accuracy'])} | {acc(*r['accuracy'])} "
              f"| {r['resq_fit']:.3f} s | {r['fit']:.3f} s | {r['fit'] / r['resq_fit']:.1f}× "
              f"| {' | '.join(step)} |")


if __name__ == "__main__":
    main()
