"""qcar's poles, zeros, modes and lowest modes against scipy on the chain-tire quarter car.

For each size the model `models/tire/quarter_car_chain_tire.qcar --set N=...` (N + 1 free
coordinates, hysteretic tire springs) is exported with `qcar matrices --format mtx`, so
both sides solve the same matrices. Timed:

- qcar: the whole process (`qcar poles`, `qcar zeros --output T`, `qcar modes`,
  `qcar modes --lowest 20`), wall clock, median of REPEATS runs;
- scipy, in-process (after reading the matrices):
  poles: `scipy.linalg.eig(A, B)` of the 2n first companion pencil
  `A = [[0, I], [-K, -C]]`, `B = [[I, 0], [0, M]]` (K complex);
  zeros: `scipy.linalg.eig` of the companion pencil of the bordered
  `[[Z_ff(s), Z_fp(s) e_road], [e_body^T, 0]]` (2 (n + 1), infinite eigenvalues included);
  modes: `scipy.linalg.eigh(Re K_ff, M_ff)`;
  lowest: `scipy.sparse.linalg.eigsh(Re K_ff, k=20, M=M_ff, sigma=0, which='LM')`
  (its sparse LU included), and the whole `python3 -c` process doing only that.
- accuracy: the largest relative difference of qcar's frequencies against scipy's
  (modes: all; lowest: the 20; poles: the first 10 of the Im >= 0 half by |s|).

Dense rows are run for n <= 1000 free coordinates (one run each above 100, REPEATS
below), lowest for every size. A qcar command
that takes longer than TIMEOUT seconds is reported as "> TIMEOUT s".

Usage: python3 bench/eigen.py [--sizes 10,100,400,1000,10000,100000] [--repeats 3]
       [--timeout 300] [--markdown]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy
import scipy.io
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
QCAR = os.path.join(ROOT, "target", "release", "qcar")
CHAIN = os.path.join(ROOT, "models", "tire", "quarter_car_chain_tire.qcar")
DENSE_LIMIT = 1000
LOWEST = 20


def run_timed(args, repeats, timeout):
    """Median wall time of a whole process, and the last run's stdout; None on timeout."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        try:
            p = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return None, None
        times.append(time.perf_counter() - t)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(args)}: {p.stderr}")
        out = p.stdout
    return statistics.median(times), out


def best_of(f, repeats):
    """Median in-process time of f() and its last result."""
    times, r = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        r = f()
        times.append(time.perf_counter() - t)
    return statistics.median(times), r


def export(n_seg, tmp):
    prefix = os.path.join(tmp, f"chain{n_seg}")
    subprocess.run(
        [QCAR, "matrices", CHAIN, "--set", f"N={n_seg}", "--format", "mtx", "-o", prefix],
        check=True,
        capture_output=True,
    )
    rd = lambda s: sp.csc_matrix(scipy.io.mmread(f"{prefix}_{s}.mtx"))
    names = [l.split()[1] for l in open(f"{prefix}_coords.txt") if not l.startswith("#")]
    return rd("M"), rd("C"), rd("K"), names


def upper_sorted(roots, loss):
    tol = 1e-9 + loss
    r = [z for z in roots if np.isfinite(z) and z.imag >= -tol * abs(z)]
    return sorted(r, key=lambda z: (abs(z), z.imag, z.real))


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    m = min(len(a), len(b))
    return float(np.max(np.abs(a[:m] - b[:m]) / np.maximum(np.abs(b[:m]), 1e-300)))


def fmt_t(t):
    if t is None:
        return "-"
    if isinstance(t, str):
        return t
    return f"{t * 1e3:.1f} ms" if t < 1 else f"{t:.2f} s"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="10,100,400,1000,10000,100000")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=300)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    print(f"numpy {np.__version__}, scipy {scipy.__version__}, python {sys.version.split()[0]}",
          file=sys.stderr)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for dof in [int(s) for s in args.sizes.split(",")]:
            n_seg = dof - 1
            M, C, K, names = export(n_seg, tmp)
            nf = dof
            Mf, Cf, Kf = M[:nf, :nf], C[:nf, :nf], K[:nf, :nf]
            # .real of a complex sparse matrix is a strided view; SuperLU wants a copy.
            Kr = sp.csc_matrix(Kf.real.tocoo()).astype(np.float64)
            base = [CHAIN, "--set", f"N={n_seg}"]
            row = {"dof": dof}
            late = f"> {args.timeout:.0f} s"
            if dof <= DENSE_LIMIT:
                reps = args.repeats if dof <= 100 else 1
                Md, Cd, Kd = Mf.toarray(), Cf.toarray(), Kf.toarray()
                I, Z = np.eye(nf), np.zeros((nf, nf))
                # poles
                A = np.block([[Z, I], [-Kd, -Cd]])
                B = np.block([[I, Z], [Z, Md]])
                t, lam = best_of(lambda: sla.eig(A, B, right=False), reps)
                row["poles_scipy"] = t
                tq, out = run_timed([QCAR, "poles", *base, "--format", "json"],
                                    reps, args.timeout)
                row["poles_qcar"] = tq if tq is not None else late
                if out:
                    q = [complex(p["re"], p["im"]) for p in json.loads(out)["poles"]][:10]
                    s = upper_sorted(lam, 0.1)[:10]
                    row["poles_err"] = rel(q, s)
                # zeros: bordered pencil, output T = body, input road (last coordinate)
                o = names.index("body")
                Mb, Cb, Kb = (np.zeros((nf + 1, nf + 1), complex) for _ in range(3))
                for X, S in ((Mb, M), (Cb, C), (Kb, K)):
                    X[:nf, :nf] = S[:nf, :nf].toarray()
                    X[:nf, nf] = S[:nf, nf].toarray().ravel()
                Kb[nf, o] = 1.0
                I2, Z2 = np.eye(nf + 1), np.zeros((nf + 1, nf + 1))
                A2 = np.block([[Z2, I2], [-Kb, -Cb]])
                B2 = np.block([[I2, Z2], [Z2, Mb]])
                t, _ = best_of(lambda: sla.eig(A2, B2, right=False), reps)
                row["zeros_scipy"] = t
                tq, _ = run_timed([QCAR, "zeros", *base, "--output", "T"], reps, args.timeout)
                row["zeros_qcar"] = tq if tq is not None else late
                # modes
                t, w2 = best_of(lambda: sla.eigh(Kr.toarray(), Md, eigvals_only=True), reps)
                row["modes_scipy"] = t
                tq, out = run_timed([QCAR, "modes", *base, "--format", "json"], reps,
                                    args.timeout)
                row["modes_qcar"] = tq if tq is not None else late
                if out:
                    f = [m["frequency_hz"] for m in json.loads(out)["modes"]]
                    fs = np.sqrt(np.maximum(np.sort(w2), 0)) / (2 * np.pi)
                    row["modes_err"] = rel(f, fs)
            # lowest modes, any size
            k = min(LOWEST, nf - 2)
            t, (w2, _) = best_of(
                lambda: spla.eigsh(Kr, k=k, M=Mf, sigma=0.0, which="LM"),
                args.repeats)
            row["lowest_scipy"] = t
            script = (
                "import scipy.io, scipy.sparse as sp, scipy.sparse.linalg as la\n"
                f"K = sp.csc_matrix(scipy.io.mmread('{tmp}/chain{n_seg}_K.mtx'))\n"
                f"M = sp.csc_matrix(scipy.io.mmread('{tmp}/chain{n_seg}_M.mtx'))\n"
                f"n = {nf}\n"
                f"la.eigsh(K.real[:n, :n].tocsc(), k={k}, M=M[:n, :n], sigma=0.0, which='LM')\n"
            )
            row["lowest_python"], _ = run_timed([sys.executable, "-c", script], args.repeats,
                                                args.timeout)
            tq, out = run_timed([QCAR, "modes", *base, "--lowest", str(k), "--format", "json"],
                                args.repeats, args.timeout)
            row["lowest_qcar"] = tq if tq is not None else late
            if out:
                f = [m["frequency_hz"] for m in json.loads(out)["modes"]]
                row["lowest_err"] = rel(f, np.sqrt(np.sort(w2)) / (2 * np.pi))
            print(json.dumps(row), file=sys.stderr)
            rows.append(row)
    head = ("| free coords | poles qcar | poles scipy eig | zeros qcar | zeros scipy eig "
            "| modes qcar | modes scipy eigh | lowest 20 qcar | eigsh in-process "
            "| eigsh python process | max rel diff (poles / modes / lowest) |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for r in rows:
        errs = " / ".join(
            f"{r[k]:.0e}" if k in r else "-" for k in ("poles_err", "modes_err", "lowest_err"))
        print(f"| {r['dof']:,} | {fmt_t(r.get('poles_qcar'))} | {fmt_t(r.get('poles_scipy'))} "
              f"| {fmt_t(r.get('zeros_qcar'))} | {fmt_t(r.get('zeros_scipy'))} "
              f"| {fmt_t(r.get('modes_qcar'))} | {fmt_t(r.get('modes_scipy'))} "
              f"| {fmt_t(r.get('lowest_qcar'))} | {fmt_t(r.get('lowest_scipy'))} "
              f"| {fmt_t(r.get('lowest_python'))} | {errs} |")


if __name__ == "__main__":
    main()
