"""qcar against its Python peers on the same generated models, in one run.

For each case the model's matrices are exported with `qcar matrices --format mtx`, so
both sides solve exactly the same system `Z_ff(w) x = -Z_fp(w) e_road`, with
`Z(w) = K + i w C - w^2 M` (K complex: hysteretic springs). Timed:

- qcar: the whole `qcar frf ... --format csv -o FILE` process (start, parse, compile,
  sweep, writing the CSV), wall clock;
- numpy: one batched dense solve `np.linalg.solve(Z[f], b[f])` over all frequencies,
  building the `(n_freq, n, n)` stack included (small models only: it is O(n^2) memory
  per frequency);
- scipy: a loop over frequencies of `splu(K + 1j w C - w^2 M).solve(b)` (forming the
  matrix each time, as a user would);
- python-control: `frequency_response` of the state-space model `(A, B, C, D)`. It has
  no complex stiffness (it casts `A` to real), so it runs on the lossless variant of the
  model (`--set gamma=0`), against qcar on that same variant; 5-DOF only (the dense
  state-space evaluation is O(n^3) per frequency).

The peers' in-process times exclude Python's start and imports; qcar's include its
process start. Each answer is checked against qcar's CSV at a few frequencies.

Run through bench/peers.sh, which sets up the environment.
"""

import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy
import scipy.io
import scipy.sparse as sp
import scipy.sparse.linalg as spla

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
QCAR = os.environ.get("QCAR_BIN", os.path.join(ROOT, "target", "release", "qcar"))
CHAIN = os.path.join(ROOT, "models", "tire", "quarter_car_chain_tire.qcar")
PAPER = os.path.join(ROOT, "models", "paper", "antiresonant_5dof.qcar")
REPEATS = int(os.environ.get("QCAR_BENCH_REPEATS", "5"))


def log_grid(f0, f1, n):
    return f0 * (f1 / f0) ** (np.arange(n) / (n - 1))


def run_qcar_frf(model, sets, f0, f1, points, out):
    args = [QCAR, "frf", model, "--from", str(f0), "--to", str(f1), "--points", str(points),
            "--log", "--format", "csv", "-o", out]
    for s in sets:
        args += ["--set", s]
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t)
    return statistics.median(times), min(times)


def read_qcar_csv(path, output="T"):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    # Columns are OUTPUT/INPUT_QUANTITY: the first input of `output`.
    re_col = next(k for k, h in enumerate(header) if h.startswith(f"{output}/") and h.endswith("_re"))
    im_col = re_col + 1
    f = np.array([float(r[0]) for r in rows[1:]])
    v = np.array([complex(float(r[re_col]), float(r[im_col])) for r in rows[1:]])
    return f, v


def export(model, sets, prefix):
    args = [QCAR, "matrices", model, "--format", "mtx", "-o", prefix]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
    return read_export(prefix)


def read_export(prefix):
    """The matrices, coordinate names and free count `qcar matrices --format mtx` wrote."""
    mats = {k: sp.csc_matrix(scipy.io.mmread(f"{prefix}_{k}.mtx")) for k in "MCKB"}
    names = []
    n_free = 0
    with open(f"{prefix}_coords.txt") as fh:
        for line in fh:
            if line.startswith("#"):
                continue
            _, name, kind = line.split()
            names.append(name)
            n_free += kind != "input"
    return mats, names, n_free


class System:
    """Z_ff, Z_fp e_road and the output row, from the exported matrices."""

    def __init__(self, mats, names, n_free, output="body"):
        f = slice(0, n_free)
        road = names.index("road")
        self.M = mats["M"][f, f].tocsc()
        self.C = mats["C"][f, f].tocsc()
        self.K = mats["K"][f, f].tocsc().astype(complex)
        self.Mp = mats["M"][f, road].toarray().ravel()
        self.Cp = mats["C"][f, road].toarray().ravel()
        self.Kp = mats["K"][f, road].toarray().ravel().astype(complex)
        self.out = names.index(output)
        self.n = n_free

    def rhs(self, w):
        return -(self.Kp + 1j * w * self.Cp - w * w * self.Mp)


def numpy_batched(sys_, freqs):
    t = time.perf_counter()
    w = 2 * np.pi * freqs
    M, C, K = sys_.M.toarray(), sys_.C.toarray(), sys_.K.toarray()
    Z = K[None] + 1j * w[:, None, None] * C[None] - (w * w)[:, None, None] * M[None]
    b = -(sys_.Kp[None] + 1j * w[:, None] * sys_.Cp[None] - (w * w)[:, None] * sys_.Mp[None])
    x = np.linalg.solve(Z, b[..., None])[..., 0]
    out = x[:, sys_.out]
    return time.perf_counter() - t, out


def scipy_splu_loop(sys_, freqs):
    t = time.perf_counter()
    out = np.empty(len(freqs), dtype=complex)
    for k, f in enumerate(freqs):
        w = 2 * np.pi * f
        Z = (sys_.K + 1j * w * sys_.C - (w * w) * sys_.M).tocsc()
        out[k] = spla.splu(Z).solve(sys_.rhs(w))[sys_.out]
    return time.perf_counter() - t, out


def control_response(sys_, freqs):
    import control
    import warnings

    if np.any(sys_.Cp) or np.any(sys_.Mp) or np.any(sys_.K.imag.toarray()):
        raise ValueError("needs a lossless model driven through springs only")
    t = time.perf_counter()
    n = sys_.n
    M, C, K = sys_.M.toarray(), sys_.C.toarray(), sys_.K.real.toarray()
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    B = np.concatenate([np.zeros(n), -Minv @ sys_.Kp.real])[:, None]
    Cm = np.zeros((1, 2 * n))
    Cm[0, sys_.out] = 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ss = control.ss(A, B, Cm, np.zeros((1, 1)))
        r = control.frequency_response(ss, 2 * np.pi * freqs)
    out = np.asarray(r.complex).ravel()
    return time.perf_counter() - t, out


def best_of(fn, *args, repeats=REPEATS):
    times, out = [], None
    for _ in range(repeats):
        dt, out = fn(*args)
        times.append(dt)
    return statistics.median(times), min(times), out


def agreement(a, b):
    """The largest relative difference at 7 frequencies spread over the grid."""
    idx = np.linspace(0, len(a) - 1, 7).astype(int)
    return max(abs(a[i] - b[i]) / max(abs(b[i]), 1e-300) for i in idx)


def main():
    cases = [
        # name, model, sets, dof (for the label), f0, f1, points, peers
        ("5-DOF paper model", PAPER, [], 0.1, 1000.0, 20_000, ["numpy", "scipy"]),
        ("5-DOF paper model, lossless", PAPER, ["gamma=0"], 0.1, 1000.0, 20_000,
         ["numpy", "scipy", "control"]),
        ("2,000-DOF chain", CHAIN, ["N=1999"], 0.1, 5000.0, 2_000, ["scipy"]),
        ("100,000-DOF chain", CHAIN, ["N=99999"], 0.1, 5000.0, 50, ["scipy"]),
    ]
    only = os.environ.get("QCAR_BENCH_CASES")
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, scipy {scipy.__version__}",
          end="")
    try:
        import control
        print(f", control {control.__version__}")
    except ImportError:
        print()
    print(f"median of {REPEATS} runs each; qcar = whole `qcar frf` process, peers in-process\n")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, model, sets, f0, f1, points, peers) in enumerate(cases):
            if only and str(k) not in only.split(","):
                continue
            out_csv = os.path.join(tmp, "qcar.csv")
            q_med, q_min = run_qcar_frf(model, sets, f0, f1, points, out_csv)
            freqs, q_vals = read_qcar_csv(out_csv)
            mats, names, n_free = export(model, sets, os.path.join(tmp, "m"))
            sys_ = System(mats, names, n_free)
            label = f"{name} ({n_free} DOF, {points} freq)"
            rows.append((label, "qcar frf", q_med, q_min, None, None))
            for peer in peers:
                fn = {"numpy": numpy_batched, "scipy": scipy_splu_loop,
                      "control": control_response}[peer]
                repeats = REPEATS if n_free * points <= 5e6 else 3
                p_med, p_min, p_vals = best_of(fn, sys_, freqs, repeats=repeats)
                rows.append((label, peer, p_med, p_min, p_med / q_med, agreement(p_vals, q_vals)))
            print_rows(rows[-1 - len(peers):])
    print("\nsummary")
    print_rows(rows)


def print_rows(rows):
    print(f"{'case':<52} {'solver':<9} {'median s':>9} {'best s':>9} {'qcar x':>8} {'max rel diff':>12}")
    for label, solver, med, best, ratio, diff in rows:
        r = f"{ratio:8.1f}" if ratio is not None else f"{'':8}"
        d = f"{diff:12.1e}" if diff is not None else f"{'':12}"
        print(f"{label:<52} {solver:<9} {med:9.4f} {best:9.4f} {r} {d}")


if __name__ == "__main__":
    main()
