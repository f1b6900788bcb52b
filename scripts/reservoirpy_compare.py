#!/usr/bin/env python3
"""Runs resq's time-series experiments again in ReservoirPy, on the same data and with the
same hyperparameters, and prints two tables for both: accuracy, and time per phase.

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
weights and scales W, so that its `Model.fit` does not also time that), from the zero
state (ReservoirPy: `Model.reset` first, untimed); "per step" is one closed-loop
generation step (output fed back as the next input); "fit + generation" is the fit plus
every generated step of the experiment (starts × horizon); "fit + warm-ups + generation"
adds the teacher-forced warm-up before each start (starts × warm-up steps), the whole
experiment after the model is built (ReservoirPy warms up its `Reservoir` node alone,
with `Reservoir.run`: the readout has no state, and resq's teacher-forced
`Esn::warm_up` does not evaluate it either).
Each phase's time is the median of `timing_repeats` runs (the examples' `--repeats`, 5
by default; this script uses the count they exported), Mackey-Glass's then averaged
over seeds; the combined rows add those medians. Each library must give the same
result in every run. All wall clock on this machine,
ReservoirPy through its public `Model.fit` / `Reservoir.run` / `Model.step`.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
from reservoirpy.mat_gen import bernoulli, uniform
from reservoirpy.nodes import Input, Reservoir, Ridge


def esn(units, sr, density, input_scale, bias_scale, leak, lam, seed):
    """A ReservoirPy ESN with input-to-readout connections, [u, x] -> Ridge, with its
    Reservoir and Ridge nodes."""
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
    return model, reservoir, readout


def repeated(repeats, run):
    """Runs `run` `repeats` times (at least once); each run returns its result and the
    seconds of each of its timed phases. Returns the first result and each phase's median
    seconds. Every run must return the same result (the timed work is deterministic)."""
    first, seconds = run()
    runs = [seconds]
    for k in range(1, max(1, repeats)):
        result, seconds = run()
        if not all(np.array_equal(a, b) for a, b in zip(result, first)):
            sys.exit(f"ReservoirPy: timing repeat {k} gave a different result than the first run")
        runs.append(seconds)
    return first, [float(np.median([r[p] for r in runs])) for p in range(len(runs[0]))]


def fit_seconds(model, readout, x, y, washout, repeats):
    """Median seconds of `Model.fit` from the zero state (the reset is not timed)."""
    def run():
        model.reset()
        t0 = time.perf_counter()
        model.fit(x, y, warmup=washout)
        seconds = time.perf_counter() - t0
        return (np.array(readout.Wout), np.array(readout.bias)), [seconds]
    return repeated(repeats, run)[1][0]


def closed_loop(model, reservoir, prefix, carried, steps):
    """Warm up the reservoir on `prefix` (teacher inputs; the readout has no state, so it
    is not run), then feed each output back as the input. Returns the outputs and the
    seconds of the warm-up and of the generation."""
    model.reset()
    t0 = time.perf_counter()
    reservoir.run(prefix)
    warmup = time.perf_counter() - t0
    out = np.empty((steps, carried.shape[-1]))
    v = carried
    t0 = time.perf_counter()
    for k in range(steps):
        v = model.step(v)
        out[k] = v
    return out, warmup, time.perf_counter() - t0


def generation(model, reservoir, starts, window, repeats):
    """Runs `closed_loop` from each start (`window(k)` gives its prefix, carried value and
    horizon), `repeats` times. Returns the outputs per start and the median seconds of all
    warm-ups and of all generated steps."""
    def run():
        outs, warmup, generate = [], 0.0, 0.0
        for k in range(starts):
            out, w, g = closed_loop(model, reservoir, *window(k))
            outs.append(out)
            warmup += w
            generate += g
        return outs, [warmup, generate]
    return repeated(repeats, run)


def mackey_glass(path):
    data = json.loads(path.read_text())
    s = data["summary"]
    hp = s["hyperparameters"]
    if hp["feedback"] is not None or hp["noise"] != 0.0:
        sys.exit("the comparison covers the run without feedback and noise")
    train, horizon, starts = s["train_steps"], s["horizon"], s["starts"]
    warmup, washout, shift = hp["warmup"], hp["washout"], hp["shift"]
    repeats = s.get("timing_repeats", 1)
    nrmse, fits, per_step, warmups = [], [], [], []
    # One network per seed for both libraries (the exported seeds start at first_seed).
    for seed, series in enumerate(data["series"], start=s.get("first_seed", 0)):
        x = np.asarray(series)[:, None] - shift
        model, reservoir, readout = esn(s["units"], hp["spectral_radius"], hp["density"], hp["input_scale"],
                             hp["bias_scale"], hp["leak_rate"], hp["lambda"], seed)
        model.initialize(x[:train], x[1:train + 1])
        fits.append(fit_seconds(model, readout, x[:train], x[1:train + 1], washout, repeats))

        def end_of_warmup(k):
            return train + k * (warmup + horizon) + warmup

        def window(k):
            b = end_of_warmup(k)
            return x[b - warmup:b], x[b], horizon
        outs, (warm_time, gen_time) = generation(model, reservoir, starts, window, repeats)
        errors = [out[horizon - 1, 0] - x[end_of_warmup(k) + horizon, 0] for k, out in enumerate(outs)]
        nrmse.append(np.sqrt(np.mean(np.square(errors))) / np.std(np.asarray(series)))
        per_step.append(gen_time / max(1, starts * horizon))
        warmups.append(warm_time / max(1, starts * warmup))
    return {
        "accuracy": (np.mean(nrmse), np.std(nrmse)),
        "resq_accuracy": (s["nrmse84"]["mean"], s["nrmse84"]["std"]),
        "fit": np.mean(fits), "resq_fit": s["fit_seconds"],
        "step": np.mean(per_step), "resq_step": s["generate_seconds_per_step"],
        "warmup": np.mean(warmups), "resq_warmup": s.get("warmup_seconds_per_step", np.nan),
        "generated": starts * horizon, "warmup_steps": starts * warmup,
    }


def forecast(path):
    data = json.loads(path.read_text())
    s = data["summary"]
    units = s["units"]
    repeats = s.get("timing_repeats", 1)
    # ReservoirPy's weights are drawn from seeds that follow the exported seed, as resq's
    # (100 + seed for NARMA, 200 + seed for Lorenz): each seed is another network for both.
    seed = s.get("seed", 0)
    results = {}
    # NARMA-10: one-step, open loop.
    n = data["narma10"]
    u, y, train = np.asarray(n["inputs"])[:, None], np.asarray(n["targets"])[:, None], n["train"]
    model, _, readout = esn(units, 0.9, 0.05, 0.5, 0.2, 1.0, 1e-8, 100 + seed)
    model.initialize(u[:train], y[:train])
    fit = fit_seconds(model, readout, u[:train], y[:train], 100, repeats)
    model.reset()
    predicted = model.run(u)[train:]
    nrmse = np.sqrt(np.mean((predicted - y[train:]) ** 2)) / np.std(y[train:])
    results["narma"] = {"accuracy": (nrmse, 0.0), "resq_accuracy": (s["narma10"]["nrmse"], 0.0),
                        "fit": fit, "resq_fit": s["narma10"]["fit_seconds"]}
    # Lorenz: closed loop, valid time in Lyapunov times.
    lz, ls = data["lorenz"], s["lorenz"]
    x = np.asarray(lz["series"]).reshape(-1, 3)
    train, warmup, horizon, starts = lz["train"], lz["warmup"], lz["horizon"], lz["starts"]
    model, reservoir, readout = esn(units, ls["radius"], 0.05, ls["input_scale"], 0.2, 1.0, ls["lambda"], 200 + seed)
    model.initialize(x[:train], x[1:train + 1])
    fit = fit_seconds(model, readout, x[:train], x[1:train + 1], 100, repeats)

    def window(k):
        b = train + k * (warmup + horizon) + warmup
        return x[b - warmup:b], x[b], horizon
    outs, (warm_time, gen_time) = generation(model, reservoir, starts, window, repeats)
    times = []
    for k, out in enumerate(outs):
        b = train + k * (warmup + horizon) + warmup
        truth = x[b + 1:b + 1 + horizon]
        err = np.sqrt(np.sum((out - truth) ** 2, axis=1) / np.sum(np.var(truth, axis=0)))
        bad = np.nonzero(err > ls["threshold"])[0]
        valid = bad[0] if len(bad) else horizon
        times.append(valid * ls["dt"] * ls["lyapunov_exponent"])
    vt = ls["valid_lyapunov_times"]
    results["lorenz"] = {"accuracy": (np.mean(times), np.std(times)), "resq_accuracy": (vt["mean"], vt["std"]),
                         "fit": fit, "resq_fit": ls["fit_seconds"],
                         "step": gen_time / max(1, starts * horizon), "resq_step": ls["generate_seconds_per_step"],
                         "warmup": warm_time / max(1, starts * warmup), "resq_warmup": ls.get("warmup_seconds_per_step", np.nan),
                         "generated": starts * horizon, "warmup_steps": starts * warmup}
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
    print("| experiment | resq | ReservoirPy |")
    print("|---|---|---|")
    for name, r in rows:
        acc = lambda m, sd: f"{m:.3g} ± {sd:.2g}" if sd else f"{m:.3g}"
        print(f"| {name} | {acc(*r['resq_accuracy'])} | {acc(*r['accuracy'])} |")
    print()
    print("| experiment | time of | resq | ReservoirPy | speed-up |")
    print("|---|---|---|---|---|")
    for name, r in rows:
        task = name.split(" ")[0]
        lines = [("fit", r["resq_fit"], r["fit"], "s")]
        if "step" in r:
            ours = r["resq_fit"] + r["generated"] * r["resq_step"]
            theirs = r["fit"] + r["generated"] * r["step"]
            lines += [("one generated step", r["resq_step"], r["step"], "µs"),
                      (f"fit + generation ({r['generated']} steps)", ours, theirs, "s"),
                      (f"fit + warm-ups ({r['warmup_steps']} steps) + generation",
                       ours + r["warmup_steps"] * r["resq_warmup"],
                       theirs + r["warmup_steps"] * r["warmup"], "s")]
        for what, ours, theirs, unit in lines:
            show = (lambda v: f"{1e6 * v:.3g} µs") if unit == "µs" else (lambda v: f"{v:.3g} s")
            print(f"| {task} | {what} | {show(ours)} | {show(theirs)} | {theirs / ours:.1f}× |")

if __name__ == "__main__":
    main()
