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
    """The chain-tire quarter car, `N = n_seg` (n_seg + 1 free coordinates), 50 freq, against
    bench/zgtsv.py's peer as a whole process (read the Matrix Market files, order the chain,
    a zgtsv per frequency); its in-process time is the `peer in-proc` note."""
    import zgtsv
    points = zgtsv.POINTS
    out = os.path.join(tmp, "chain.csv")
    args = qcar_frf(CHAIN, [f"N={n_seg}"], zgtsv.F0, zgtsv.F1, points, out)
    q, rss = run_process(args, repeats)
    _, q_vals = peers.read_qcar_csv(out)
    prefix = os.path.join(tmp, "chain")
    peers.export(CHAIN, [f"N={n_seg}"], prefix)
    npy = os.path.join(tmp, "z.npy")
    p_args = [sys.executable, zgtsv.__file__, "--peer", prefix, npy]
    reps = repeats if n_seg < 500_000 else max(1, repeats // 2)
    p, p_rss = run_process(p_args, reps)
    inproc = float(subprocess.run(p_args, capture_output=True, text=True, check=True).stdout)
    p_vals = np.load(npy)
    n_free = n_seg + 1
    # A tridiagonal solve reads M, C, K on the band (3 diagonals x 2 + the complex K's
    # imaginary part: 8 doubles a row for one frequency) and writes a complex solution
    # (16 bytes); about 30 real flops a row (a complex reciprocal, two multiply-adds).
    floor = machine.floor(bytes_=points * n_free * (8 * 8 + 16), flops=points * n_free * 30)
    return dict(case=f"chain {n_free:,} DOF (for loop), {points} freq", qcar=q, rss=rss,
                peer=f"zgtsv loop process ({inproc:.2f} s in-proc, {p_rss:.0f} MB)",
                peer_s=p, diff=agreement(p_vals, q_vals), floor=floor)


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


PEER_SCRIPT = """
import sys, time, numpy as np
sys.path.insert(0, sys.argv[1])
import peers, networks
prefix, spec, f0, f1, points, count = sys.argv[2], sys.argv[3], float(sys.argv[4]), \
    float(sys.argv[5]), int(sys.argv[6]), int(sys.argv[7])
mats, names, n_free = peers.read_export(prefix)
sys_ = peers.System(mats, names, n_free)
freqs = peers.log_grid(f0, f1, points)[:count]
dt, out = networks.scipy_splu(sys_, freqs, spec)
np.save(prefix + "_peer.npy", out)
print(dt)
"""

# A scipy run of one network that would take longer than this is cut short: its time is
# then extrapolated from the first frequency, and the table says so.
PEER_BUDGET_S = 60.0


def row_network(machine, tmp, name, repeats):
    """A general sparse network of bench/networks.py against scipy's splu with its best
    ordering (COLAMD and MMD_AT_PLUS_A both run; the faster is the peer). scipy runs in a
    child process so that a run past PEER_BUDGET_S can be stopped."""
    import networks
    writer, f0, f1, points = networks.CASES[name]
    model = os.path.join(tmp, f"{name}.qcar")
    writer(model)
    out = os.path.join(tmp, f"{name}.csv")
    q, rss = run_process(qcar_frf(model, [], f0, f1, points, out), repeats)
    freqs, q_vals = peers.read_qcar_csv(out)
    prefix = os.path.join(tmp, name)
    mats, names, n_free = peers.export(model, [], prefix)
    here = os.path.dirname(os.path.abspath(__file__))

    def scipy_run(spec, count, timeout):
        args = [sys.executable, "-c", PEER_SCRIPT, here, prefix, spec, str(f0), str(f1),
                str(points), str(count)]
        try:
            r = subprocess.run(args, capture_output=True, text=True, timeout=timeout,
                               check=True)
        except subprocess.TimeoutExpired:
            return None, None
        return float(r.stdout.split()[-1]), np.load(prefix + "_peer.npy")

    best = None
    for spec in ("COLAMD", "MMD_AT_PLUS_A"):
        t1, v1 = scipy_run(spec, 1, PEER_BUDGET_S)
        if t1 is None:
            note, t, vals = f"> {PEER_BUDGET_S:.0f} s for one freq", PEER_BUDGET_S * points, v1
        elif t1 * points <= PEER_BUDGET_S:
            runs = [scipy_run(spec, points, 2 * PEER_BUDGET_S)
                    for _ in range(max(1, min(3, repeats)))]
            runs = [r for r in runs if r[0] is not None]
            if runs:
                t = statistics.median(r[0] for r in runs)
                note, vals = "", runs[-1][1]
            else:
                note = f"all {points} freq > {2 * PEER_BUDGET_S:.0f} s; {t1:.2f} s x {points}"
                t, vals = t1 * points, v1
        else:
            note, t, vals = f"{t1:.1f} s x {points} freq, extrapolated", t1 * points, v1
        print(f"  scipy splu {spec}: {t:.2f} s {note}", file=sys.stderr)
        if best is None or t < best[0]:
            best = (t, spec, vals, note)
    t, spec, p_vals, note = best
    diff = None
    if p_vals is not None:
        k = len(p_vals)
        diff = float(np.max(np.abs(p_vals - q_vals[:k]) / np.maximum(np.abs(p_vals), 1e-300)))
    label = f"scipy splu ({spec}{', ' + note if note else ''})"
    return dict(case=f"{name} network, {n_free:,} DOF, {points} freq", qcar=q, rss=rss,
                peer=label, peer_s=t, diff=diff, floor=None)


def row_study(machine, tmp, n_values, repeats):
    """A parameter study of the 5-DOF model (frf on the grid, poles, zeros, refined peaks and
    notches per value) against bench/study_peer.py's numpy/scipy loop; the peer's matrices
    are prepared beforehand and not timed."""
    import csv
    import study_peer
    betas = [1.0 + (200.0 - 1.0) * k / (n_values - 1) for k in range(n_values)]
    grid = 0.1 * (1000.0 / 0.1) ** (np.arange(2000) / 1999)
    out = os.path.join(tmp, "study.csv")
    args = [QCAR, "sweep", PAPER, "--param", f"beta=1..200:{n_values}", "--format", "csv",
            "-o", out]
    q, rss = run_process(args, repeats)
    systems = [study_peer.export(b, os.path.join(tmp, "st")) for b in betas]
    p, results = timed(lambda: [study_peer.study_point(s_, grid) for s_ in systems], 1)
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    worst = 0.0
    for row, (poles, _zeros, _extrema) in zip(rows, results):
        p_hz = np.abs(poles) / (2 * np.pi)
        for f in (float(x) for x in row["poles_hz"].split(";") if x):
            worst = max(worst, float(np.min(np.abs(p_hz - f)) / f))
    return dict(case=f"study, {n_values} beta values, 5-DOF", qcar=q, rss=rss,
                peer="numpy/scipy loop", peer_s=p, diff=worst, floor=None)


def row_flat(machine, tmp, n_mass, repeats):
    """Compile only: a flat file of 3 n_mass elements (bench/frontend.py), `qcar matrices
    --format mtx`; time and memory per element (no peer)."""
    import frontend
    model = os.path.join(tmp, "flat.qcar")
    with open(model, "w") as fh:
        fh.write(frontend.flat(n_mass))
    q, rss = run_process([QCAR, "matrices", model, "--format", "mtx", "-o",
                          os.path.join(tmp, "flat")], max(1, repeats // 2))
    n = 3 * n_mass
    return dict(case=f"flat file, {n:,} elements, compile + write "
                     f"({q / n * 1e6:.2f} us, {rss * 1048576 / n:.0f} B per element)",
                qcar=q, rss=rss, peer="-", peer_s=None, diff=None, floor=None)


ROWS = {
    "random": lambda m, tmp, r: row_network(m, tmp, "random", r),
    "grid": lambda m, tmp, r: row_network(m, tmp, "grid", r),
    "tree": lambda m, tmp, r: row_network(m, tmp, "tree", r),
    "chain1e5": lambda m, tmp, r: row_chain(m, tmp, 99_999, r),
    "chain1e6": lambda m, tmp, r: row_chain(m, tmp, 999_999, r),
    "flat1e6": lambda m, tmp, r: row_flat(m, tmp, 333_334, r),
    "5dof": lambda m, tmp, r: row_5dof(m, tmp, r),
    "study500": lambda m, tmp, r: row_study(m, tmp, 500, r),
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
