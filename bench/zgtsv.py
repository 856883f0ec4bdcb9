#!/usr/bin/env python3
"""qcar's chain sweep against a loop of LAPACK's zgtsv, as whole processes (issue 16).

    python3 bench/zgtsv.py [N ...]          (default 99999 999999; 50 frequencies)

For each N, the chain-tire quarter car (`models/tire/quarter_car_chain_tire.qcar --set
N=...`, N + 1 free coordinates) is exported with `qcar matrices --format mtx` (peers.py's
`export`), and two processes are timed in alternation (median of QCAR_BENCH_REPEATS,
default 5; wall clock, CPU time and peak memory of each child from `wait4`):

- qcar: `qcar frf MODEL --set N=... --points 50 --log --format csv -o FILE` (parse,
  compile, sweep with refinement, CSV);
- the peer: `python3 bench/zgtsv.py --peer ...`, which reads the same Matrix Market files,
  finds the chain's order (scipy's reverse Cuthill-McKee), takes the three diagonals of
  `M`, `C`, `K` once, then for each frequency forms `Z(w)`'s diagonals and calls
  `scipy.linalg.lapack.zgtsv` (partial pivoting, no refinement) and keeps the body's
  response. Its in-process time (reading the files aside) is printed too.

The answers are compared at every frequency (relative difference of `T = body / road`).
zgtsv solves the assembled matrix without refinement, whose wheel diagonal
`N ktr + ks` holds the suspension spring to fewer digits as N grows: the two agree to
1e-12 at N = 99 and 4e-10 at N = 1999, and differ by 1.4e-6 at N = 99999 and 1.4e-4 at
N = 999999, where qcar's refined answer is the accurate one (bench/chain_reference.py).
The qcar binary is `target/release/qcar` unless QCAR is set.
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import peers  # noqa: E402

REPEATS = int(os.environ.get("QCAR_BENCH_REPEATS", "5"))
POINTS = 50
F0, F1 = 0.1, 5000.0


def peer(prefix, out):
    """The peer process: read, order, loop over the frequencies with zgtsv."""
    import scipy.io
    import scipy.sparse as sp
    from scipy.linalg import lapack
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    mats = {k: sp.csc_matrix(scipy.io.mmread(f"{prefix}_{k}.mtx")) for k in "MCK"}
    names, n = [], 0
    with open(f"{prefix}_coords.txt") as fh:
        for line in fh:
            if not line.startswith("#"):
                _, name, kind = line.split()
                names.append(name)
                n += kind != "input"
    t = time.perf_counter()
    road, body = names.index("road"), names.index("body")
    ff = slice(0, n)
    perm = reverse_cuthill_mckee(
        (abs(mats["K"][ff, ff]) + abs(mats["M"][ff, ff]) + abs(mats["C"][ff, ff])).tocsr(),
        symmetric_mode=True,
    )
    where = np.empty(n, dtype=int)
    where[perm] = np.arange(n)
    diags = {}
    for k, m in mats.items():
        a = m[ff, ff].tocsr()[perm][:, perm].tocsr()
        bw = abs(sp.triu(a, 2)).sum() + abs(sp.tril(a, -2)).sum()
        assert bw == 0, "not a chain"
        diags[k] = (a.diagonal(-1), a.diagonal(0), a.diagonal(1))
        diags[k + "p"] = np.asarray(m[ff, road].todense()).ravel()[perm]
    out_row = where[body]
    freqs = peers.log_grid(F0, F1, POINTS)
    result = np.empty(len(freqs), dtype=complex)
    (ml, md, mu), (cl, cd, cu), (kl, kd, ku) = diags["M"], diags["C"], diags["K"]
    for i, f in enumerate(freqs):
        w = 2 * np.pi * f
        dl = kl + 1j * w * cl - w * w * ml
        d = kd + 1j * w * cd - w * w * md
        du = ku + 1j * w * cu - w * w * mu
        b = -(diags["Kp"] + 1j * w * diags["Cp"] - w * w * diags["Mp"])
        _, _, _, x, info = lapack.zgtsv(dl, d, du, b, overwrite_dl=1, overwrite_d=1,
                                        overwrite_du=1, overwrite_b=1)
        result[i] = x[out_row] if info == 0 else np.nan
    elapsed = time.perf_counter() - t
    np.save(out, result)
    print(f"{elapsed:.6f}")


def timed(args):
    """Wall time, CPU time (user + system) and peak RSS (MB) of one child process."""
    t = time.perf_counter()
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t
    out = p.stdout.read().decode()
    p.stdout.close()
    if status != 0:
        raise RuntimeError(f"{args[0]} failed")
    return wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024, out


def main(sizes):
    qcar = os.environ.get("QCAR", peers.QCAR)
    print(f"qcar {qcar}; median of {REPEATS} runs each, taken in alternation\n")
    print(f"{'N':>8} {'who':<24} {'wall s':>8} {'cpu s':>8} {'peak MB':>8} {'in-proc s':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            sets = [f"N={n}"]
            prefix = os.path.join(tmp, "m")
            peers.QCAR = qcar
            peers.export(peers.CHAIN, sets, prefix)
            csv = os.path.join(tmp, "q.csv")
            npy = os.path.join(tmp, "z.npy")
            q_args = [qcar, "frf", peers.CHAIN, "--set", sets[0], "--from", str(F0), "--to",
                      str(F1), "--points", str(POINTS), "--log", "--format", "csv", "-o", csv]
            p_args = [sys.executable, os.path.abspath(__file__), "--peer", prefix, npy]
            rq, rp = [], []
            for _ in range(REPEATS):
                rq.append(timed(q_args))
                rp.append(timed(p_args))
            med = lambda rows, k: statistics.median(r[k] for r in rows)  # noqa: E731
            inproc = statistics.median(float(r[3]) for r in rp)
            print(f"{n:>8} {'qcar frf process':<24} {med(rq, 0):8.3f} {med(rq, 1):8.3f} "
                  f"{med(rq, 2):8.0f}")
            print(f"{n:>8} {'zgtsv loop process':<24} {med(rp, 0):8.3f} {med(rp, 1):8.3f} "
                  f"{med(rp, 2):8.0f} {inproc:10.3f}")
            print(f"{'':>8} ratio (zgtsv / qcar, wall): {med(rp, 0) / med(rq, 0):.2f}x")
            _, tq = peers.read_qcar_csv(csv)
            tz = np.load(npy)
            rel = np.abs(tq - tz) / np.abs(tq)
            good = np.abs(tq) > 1e-6
            print(f"{'':>8} answers: max rel diff {rel.max():.1e} over all {POINTS}; "
                  f"{rel[good].max():.1e} where |T| > 1e-6 ({good.sum()} freq)\n")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--peer":
        peer(sys.argv[2], sys.argv[3])
    else:
        main([int(a) for a in sys.argv[1:]] or [99999, 999999])
