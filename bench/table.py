"""Every row of issue 16's performance table, qcar against its strongest Python peer, in one
run, with the ratios, qcar's peak memory and the physical floor where there is one.

    bash bench/table.sh            # sets up bench/.venv, builds qcar, runs this
    python bench/table.py [--rows chain1e5,5dof] [--repeats 5] [--markdown]

qcar's time is always the whole process (start, parse, compile, solve, write the file),
wall clock, median of REPEATS runs, with its peak resident memory (ru_maxrss from wait4).
The peers' times are in-process (after reading the same matrices, which `qcar matrices
--format mtx` exports, so both sides solve exactly the same system), median of REPEATS
(fewer for the slow ones, said in the table). Every peer's answer is compared with qcar's
(`max rel diff`, at up to 7 frequencies of the grid, or over the values compared).

The physical floor (where one exists) is the time the machine needs at its measured
rates: bytes that must move over the measured memory bandwidth, and flops over the
measured dense complex matmul rate (both cores), whichever is larger; see `Machine`.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy
import scipy.linalg as sla
import scipy.linalg.lapack as lapack

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import peers  # noqa: E402  (the shared helpers: export, System, read_qcar_csv)

ROOT = peers.ROOT
QCAR = peers.QCAR
CHAIN = peers.CHAIN
PAPER = peers.PAPER


def run_process(args, repeats):
    """(median wall s, max peak RSS MB) of a whole process, run `repeats` times. The peak
    memory is GNU time's (`/usr/bin/time -f %M`): the child's own, not this Python's, whose
    pages a forked child would count until it execs."""
    times, rss = [], 0.0
    with tempfile.NamedTemporaryFile(mode="r") as mem:
        for _ in range(repeats):
            t = time.perf_counter()
            p = subprocess.run(["/usr/bin/time", "-o", mem.name, "-f", "%M"] + args,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            dt = time.perf_counter() - t
            if p.returncode != 0:
                raise RuntimeError(f"{' '.join(args)}: {p.stderr.decode()}")
            times.append(dt)
            mem.seek(0)
            rss = max(rss, float(mem.read().split()[-1]) / 1024.0)
    return statistics.median(times), rss


def timed(fn, repeats):
    """(median s, last result) of fn() in-process."""
    times, r = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        r = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), r


class Machine:
    """This machine's measured rates: memory bandwidth (a large copy, bytes read + written
    per second) and dense complex flops (a zgemm on all cores, 8 real flops per complex
    multiply-add)."""

    def __init__(self):
        a = np.ones(50_000_000)
        b = np.empty_like(a)
        t, _ = timed(lambda: np.copyto(b, a), 5)
        self.bandwidth = 2 * a.nbytes / t
        del a, b
        n = 1500
        x = np.random.default_rng(0).standard_normal((n, n)) * (1 + 1j)
        t, _ = timed(lambda: x @ x, 3)
        self.flops = 8 * n**3 / t

    def floor(self, bytes_=0.0, flops=0.0):
        return max(bytes_ / self.bandwidth, flops / self.flops)

    def __str__(self):
        return (f"memory bandwidth {self.bandwidth / 1e9:.1f} GB/s (copy), "
                f"dense complex {self.flops / 1e9:.1f} Gflop/s (zgemm, all cores)")


def qcar_frf(model, sets, f0, f1, points, out, spacing="--log"):
    args = [QCAR, "frf", model, "--from", str(f0), "--to", str(f1), "--points", str(points),
            spacing, "--format", "csv", "-o", out]
    for s in sets:
        args += ["--set", s]
    return args


def agreement(a, b):
    return peers.agreement(np.asarray(a), np.asarray(b))


# ---- the peers ---------------------------------------------------------------------------

def zgtsv_loop(sys_, freqs):
    """LAPACK zgtsv (tridiagonal, partial pivoting) over the frequencies, forming the three
    diagonals of Z(w) each time from the exported M, C, K, as a user would."""
    n = sys_.n
    idx = np.arange(n)
    diag = {k: np.asarray(m[idx, idx]).ravel() for k, m in
            (("M", sys_.M), ("C", sys_.C), ("K", sys_.K))}
    off = {k: np.asarray(m[idx[1:], idx[:-1]]).ravel() for k, m in
           (("M", sys_.M), ("C", sys_.C), ("K", sys_.K))}
    t = time.perf_counter()
    out = np.empty(len(freqs), dtype=complex)
    for k, f in enumerate(freqs):
        w = 2 * np.pi * f
        d = diag["K"] + 1j * w * diag["C"] - w * w * diag["M"]
        e = off["K"] + 1j * w * off["C"] - w * w * off["M"]
        _, _, _, x, info = lapack.zgtsv(e, d, e.copy(), sys_.rhs(w))
        out[k] = x[sys_.out]
    return time.perf_counter() - t, out


def pencil_eig(sys_):
    """scipy.linalg.eig of the 2n companion pencil A v = s B v, A = [[0, I], [-K, -C]],
    B = [[I, 0], [0, M]] (K complex): the poles."""
    n = sys_.n
    K, C, M = sys_.K.toarray(), sys_.C.toarray().astype(complex), sys_.M.toarray()
    t = time.perf_counter()
    eye, zero = np.eye(n), np.zeros((n, n))
    A = np.block([[zero, eye], [-K, -C]])
    B = np.block([[eye, zero], [zero, M]])
    s = sla.eig(A, B, right=False)
    return time.perf_counter() - t, s


# ---- the rows ----------------------------------------------------------------------------

def row_chain(machine, tmp, n_seg, repeats):
    """The chain-tire quarter car, `N = n_seg` (n_seg + 1 free coordinates), 50 freq."""
    points = 50
    out = os.path.join(tmp, "chain.csv")
    args = qcar_frf(CHAIN, [f"N={n_seg}"], 0.1, 5000.0, points, out)
    q, rss = run_process(args, repeats)
    freqs, q_vals = peers.read_qcar_csv(out)
    mats, names, n_free = peers.export(CHAIN, [f"N={n_seg}"], os.path.join(tmp, "chain"))
    sys_ = peers.System(mats, names, n_free)
    reps = repeats if n_free <= 200_000 else max(1, repeats // 2)
    p_times = [zgtsv_loop(sys_, freqs) for _ in range(reps)]
    p = statistics.median(t for t, _ in p_times)
    p_vals = p_times[-1][1]
    # A tridiagonal solve reads M, C, K on the band (3 diagonals x 2 + the complex K's
    # imaginary part: 8 doubles a row for one frequency) and writes a complex solution
    # (16 bytes); about 30 real flops a row (a complex reciprocal, two multiply-adds).
    floor = machine.floor(bytes_=points * n_free * (8 * 8 + 16), flops=points * n_free * 30)
    return dict(case=f"chain {n_free:,} DOF ({'for loop'}), {points} freq", qcar=q, rss=rss,
                peer="LAPACK zgtsv loop", peer_s=p, diff=agreement(p_vals, q_vals),
                floor=floor, elements=3 * n_seg + 4)


def row_5dof(machine, tmp, repeats):
    points = 20_000
    out = os.path.join(tmp, "five.csv")
    q, rss = run_process(qcar_frf(PAPER, [], 0.1, 1000.0, points, out), repeats)
    freqs, q_vals = peers.read_qcar_csv(out)
    mats, names, n_free = peers.export(PAPER, [], os.path.join(tmp, "five"))
    sys_ = peers.System(mats, names, n_free)
    p, p_vals = timed(lambda: peers.numpy_batched(sys_, freqs)[1], repeats)
    # The floor: the 20,000-row CSV (about 130 bytes a row) written once, and the
    # 20,000 5x5 complex solves (about 4 n^3 / 3 + 8 n^2 real flops each).
    n = n_free
    floor = machine.floor(bytes_=points * 130, flops=points * (4 * n**3 / 3 + 8 * n * n))
    return dict(case=f"5-DOF paper model, {points:,} freq", qcar=q, rss=rss,
                peer="numpy batched solve", peer_s=p, diff=agreement(p_vals, q_vals),
                floor=floor)


def row_poles(machine, tmp, n_seg, repeats):
    """`qcar poles` of the chain-tire quarter car against scipy's eig of the pencil."""
    args = [QCAR, "poles", CHAIN, "--set", f"N={n_seg}", "--format", "json"]
    q, rss = run_process(args, repeats)
    import json
    doc = json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)
    q_poles = np.array([complex(p["re"], p["im"]) for p in doc["poles"]])
    mats, names, n_free = peers.export(CHAIN, [f"N={n_seg}"], os.path.join(tmp, "poles"))
    sys_ = peers.System(mats, names, n_free)
    times = [pencil_eig(sys_) for _ in range(max(1, repeats // 2))]
    p = statistics.median(t for t, _ in times)
    s = times[-1][1]
    s = s[np.isfinite(s) & (s.imag >= -1e-9 * np.abs(s))]
    # Each of qcar's poles against scipy's nearest.
    diff = max(np.min(np.abs(s - z)) / abs(z) for z in q_poles if abs(z) > 0)
    # The floor: the dense QZ of the 2n pencil, about 66 (2n)^3 real flops of the complex
    # algorithm (Golub & Van Loan's count, eigenvalues only).
    floor = machine.floor(flops=66 * (2 * n_free) ** 3)
    return dict(case=f"poles, {n_free}-DOF chain tire (hysteretic)", qcar=q, rss=rss,
                peer="scipy.linalg.eig (pencil)", peer_s=p, diff=diff, floor=floor)


ROWS = {
    "chain1e5": lambda m, tmp, r: row_chain(m, tmp, 99_999, r),
    "chain1e6": lambda m, tmp, r: row_chain(m, tmp, 999_999, r),
    "5dof": lambda m, tmp, r: row_5dof(m, tmp, r),
    "poles200": lambda m, tmp, r: row_poles(m, tmp, 199, r),
}


def fmt_s(t):
    return "-" if t is None else (f"{t * 1e3:.1f} ms" if t < 1 else f"{t:.2f} s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", default=",".join(ROWS))
    ap.add_argument("--repeats", type=int, default=int(os.environ.get("QCAR_BENCH_REPEATS", "5")))
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    machine = Machine()
    print(f"{os.cpu_count()} cores; {machine}; numpy {np.__version__}, scipy {scipy.__version__}")
    print(f"qcar: whole process, median of {a.repeats}; peers in-process\n")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.rows.split(","):
            r = ROWS[name](machine, tmp, a.repeats)
            r["ratio"] = r["peer_s"] / r["qcar"] if r.get("peer_s") else None
            results.append(r)
            print_row(r, a.markdown, header=len(results) == 1)
            sys.stdout.flush()


def print_row(r, markdown, header):
    cols = ["case", "qcar", "peak RSS", "peer", "peer time", "ratio", "max rel diff", "floor"]
    cells = [r["case"], fmt_s(r["qcar"]), f"{r['rss']:.0f} MB", r.get("peer", "-"),
             fmt_s(r.get("peer_s")),
             f"{r['ratio']:.2f}x" if r.get("ratio") else "-",
             f"{r['diff']:.1e}" if r.get("diff") is not None else "-",
             fmt_s(r.get("floor"))]
    if markdown:
        if header:
            print("| " + " | ".join(cols) + " |")
            print("|" + "---|" * len(cols))
        print("| " + " | ".join(cells) + " |")
    else:
        if header:
            print("  ".join(f"{c:<14}" for c in cols))
        print("  ".join(f"{c:<14}" for c in cells))


if __name__ == "__main__":
    main()
