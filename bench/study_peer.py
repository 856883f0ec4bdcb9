"""A parameter study of the 5-DOF paper model: `qcar sweep` against a numpy/scipy loop.

Both sides run the same study, `beta` = 1 .. 200 in N linear steps (default 500), on the
model's own grid (0.1 Hz .. 1 kHz, 2000 points, log), and per value compute:

- the frequency response T = body / road on the grid;
- the poles: the eigenvalues of the pencil of the first-order form
  `s [I 0; 0 M] - [0 I; -K -C]` (scipy.linalg.eigvals, QZ; K complex: hysteretic tire);
- the zeros of the channel: the finite eigenvalues of the Rosenbrock pencil
  `[A - s E, b; c, 0]` of that first-order form (QZ);
- the peaks and notches: local extrema of |T| on the grid, each refined by a bounded
  scalar minimisation in log f on |T| (5x5 dense solves), as qcar refines its own.

Timed: qcar = the whole `qcar sweep ... --format csv > FILE` process (start, compile of
every value, all of the above, on all cores); numpy = the loop over the values in-process,
the matrices of each value prepared beforehand with `qcar matrices` and NOT timed (so the
peer's time leaves out any model assembly: it is the cheaper side of the comparison).
The peaks and poles of both are compared.

Usage: python3 bench/study_peer.py [N]   (QCAR_BIN overrides the qcar binary,
QCAR_BENCH_REPEATS the qcar runs, default 5)
"""

import csv
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy
import scipy.io
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
QCAR = os.environ.get("QCAR_BIN", os.path.join(ROOT, "target", "release", "qcar"))
PAPER = os.path.join(ROOT, "models", "paper", "antiresonant_5dof.qcar")
REPEATS = int(os.environ.get("QCAR_BENCH_REPEATS", "5"))


def export(beta, prefix):
    subprocess.run([QCAR, "matrices", PAPER, "--set", f"beta={beta!r}", "--format", "mtx",
                    "-o", prefix], check=True, stdout=subprocess.DEVNULL)
    mats = {k: scipy.io.mmread(f"{prefix}_{k}.mtx").toarray() for k in "MCK"}
    names = []
    with open(f"{prefix}_coords.txt") as fh:
        for line in fh:
            if not line.startswith("#"):
                names.append(line.split()[1])
    n = len(names) - 1  # free coordinates first, the road last
    road, out = names.index("road"), names.index("body")
    M, C, K = (mats[k].astype(complex) for k in "MCK")
    return dict(M=M[:n, :n], C=C[:n, :n], K=K[:n, :n], Mp=M[:n, road], Cp=C[:n, road],
                Kp=K[:n, road], out=out, n=n)


def transfer(s, w):
    """T(i w) on an array of w (rad/s), batched."""
    Z = s["K"][None] + 1j * w[:, None, None] * s["C"][None] - (w * w)[:, None, None] * s["M"][None]
    b = -(s["Kp"][None] + 1j * w[:, None] * s["Cp"][None] - (w * w)[:, None] * s["Mp"][None])
    return np.linalg.solve(Z, b[..., None])[:, s["out"], 0]


def transfer1(s, w):
    Z = s["K"] + 1j * w * s["C"] - w * w * s["M"]
    b = -(s["Kp"] + 1j * w * s["Cp"] - w * w * s["Mp"])
    return np.linalg.solve(Z, b)[s["out"]]


def study_point(s, grid_hz):
    n = s["n"]
    w = 2 * np.pi * grid_hz
    t = np.abs(transfer(s, w))
    # Poles: the first-order pencil (the prescribed road contributes only to b).
    I, O = np.eye(n), np.zeros((n, n))
    A = np.block([[O, I], [-s["K"], -s["C"]]])
    E = np.block([[I, O], [O, s["M"]]])
    lam = sla.eigvals(A, E)
    poles = lam[np.isfinite(lam)]
    # Zeros: the Rosenbrock pencil; the road drives through Kp (no Cp, Mp in this model).
    b = np.concatenate([np.zeros(n), -s["Kp"]])[:, None]
    c = np.zeros((1, 2 * n))
    c[0, s["out"]] = 1.0
    R = np.block([[A, b], [c, np.zeros((1, 1))]])
    F = np.block([[E, np.zeros((2 * n, 1))], [np.zeros((1, 2 * n + 1))]])
    z = sla.eigvals(R, F)
    zeros = z[np.isfinite(z) & (np.abs(z) < 1e12)]
    # Peaks and notches: grid extrema, refined in log f.
    lf = np.log(grid_hz)
    extrema = []
    for k in range(1, len(t) - 1):
        peak = t[k] > t[k - 1] and t[k] >= t[k + 1]
        notch = t[k] < t[k - 1] and t[k] <= t[k + 1]
        if not (peak or notch):
            continue
        sign = -1.0 if peak else 1.0
        r = minimize_scalar(lambda x: sign * abs(transfer1(s, 2 * np.pi * np.exp(x))),
                            bounds=(lf[k - 1], lf[k + 1]), method="bounded",
                            options={"xatol": 1e-10})
        extrema.append(("peak" if peak else "notch", float(np.exp(r.x)), abs(r.fun)))
    return poles, zeros, extrema


def main():
    n_values = int(sys.argv[1]) if len(sys.argv) > 1 else 500
    betas = [1.0 + (200.0 - 1.0) * k / (n_values - 1) for k in range(n_values)]
    grid = 0.1 * (1000.0 / 0.1) ** (np.arange(2000) / 1999)
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, scipy {scipy.__version__}; "
          f"{os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        out_csv = os.path.join(tmp, "study.csv")
        args = [QCAR, "sweep", PAPER, "--param", f"beta=1..200:{n_values}", "--format", "csv"]
        # The peer's matrices, prepared beforehand (untimed).
        systems = [export(b, os.path.join(tmp, "m")) for b in betas]
        q_times, p_times = [], []
        results = None
        # Paired runs: qcar, numpy, qcar, numpy, ... (numpy's loop is long: fewer runs).
        p_runs = max(1, min(3, REPEATS))
        q_cpu, p_cpu = [], []

        def children_cpu():
            r = resource.getrusage(resource.RUSAGE_CHILDREN)
            return r.ru_utime + r.ru_stime

        for r in range(REPEATS):
            c0, t0 = children_cpu(), time.perf_counter()
            with open(out_csv, "w") as fh:
                subprocess.run(args, check=True, stdout=fh)
            q_times.append(time.perf_counter() - t0)
            q_cpu.append(children_cpu() - c0)
            if r < p_runs:
                c0, t0 = time.process_time(), time.perf_counter()
                results = [study_point(s, grid) for s in systems]
                p_times.append(time.perf_counter() - t0)
                p_cpu.append(time.process_time() - c0)
        with open(out_csv) as fh:
            rows = list(csv.DictReader(fh))
    q, p = statistics.median(q_times), statistics.median(p_times)
    print(f"{n_values} values of beta, 2000-point grid, frf + poles + zeros + peaks/notches")
    print(f"  qcar sweep (whole process): median {q:.4f} s, best {min(q_times):.4f} s "
          f"({1e3 * q / n_values:.3f} ms per value), {REPEATS} runs")
    print(f"  numpy/scipy loop:           median {p:.4f} s, best {min(p_times):.4f} s "
          f"({1e3 * p / n_values:.3f} ms per value), {p_runs} runs")
    qc, pc = statistics.median(q_cpu), statistics.median(p_cpu)
    print(f"  CPU time (user + sys, all threads): qcar {qc:.4f} s, numpy loop {pc:.4f} s")
    print(f"  qcar is {p / q:.1f}x the numpy loop (wall), {pc / qc:.1f}x (CPU); load average "
          f"{os.getloadavg()[0]:.1f}")
    # Agreement: every refined peak frequency of qcar against the peer's, and the poles'
    # natural frequencies.
    worst_peak, worst_pole = 0.0, 0.0
    for row, (poles, _zeros, extrema) in zip(rows, results):
        q_peaks = [float(x) for x in row["peaks_hz"].split(";") if x]
        p_peaks = [f for kind, f, _ in extrema if kind == "peak"]
        for f in q_peaks:
            worst_peak = max(worst_peak, min(abs(f - g) / f for g in p_peaks))
        q_poles = [float(x) for x in row["poles_hz"].split(";") if x]
        p_hz = np.abs(poles) / (2 * np.pi)
        for f in q_poles:
            worst_pole = max(worst_pole, float(np.min(np.abs(p_hz - f)) / f))
    print(f"  agreement: peaks {worst_peak:.1e}, poles {worst_pole:.1e} relative "
          "(qcar's CSV lists them to 7 digits)")


if __name__ == "__main__":
    main()
