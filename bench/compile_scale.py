#!/usr/bin/env python3
"""Compile time and peak memory per element (issue 16, "a compiler that keeps up"): the
chain of bench/frontend.py (a mass, a spring and a damper per link, 3N elements) written
with `for` loops and flat, and the chain-tire quarter car (`--set N=...`, 2N elements),
through `qcar matrices --format mtx` (parse, elaborate, lower, assemble, write the files).
Whole processes under GNU time: wall, CPU (user + sys) and peak RSS, median of REPEATS.

    cargo build --release && python3 bench/compile_scale.py [ELEMENTS ...]

With QCAR_BEFORE=/path/to/an/older/qcar the two binaries run in alternation (A, B, A, B)
on the same files, and the table has both. Needs only the standard library.
"""
import os
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from frontend import flat, looped  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
QCAR = os.environ.get("QCAR", os.path.join(ROOT, "target", "release", "qcar"))
BEFORE = os.environ.get("QCAR_BEFORE")
REPEATS = int(os.environ.get("QCAR_BENCH_REPEATS", "3"))
TIRE = os.path.join(ROOT, "models", "tire", "quarter_car_chain_tire.qcar")


def run(args):
    r = subprocess.run(
        ["/usr/bin/time", "-f", "%e %U %S %M"] + args,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(args)}\n{r.stderr}")
    wall, user, sys_, kb = r.stderr.strip().splitlines()[-1].split()
    return float(wall), float(user) + float(sys_), int(kb) * 1024


def main():
    sizes = [int(float(a)) for a in sys.argv[1:]] or [100_000, 1_000_000]
    tmp = tempfile.mkdtemp(prefix="qcar-compile-")
    out = os.path.join(tmp, "m")
    bins = [("after", QCAR)] + ([("before", BEFORE)] if BEFORE else [])
    print(f"{os.cpu_count()} cores; median of {REPEATS}; {', '.join(f'{k}: {b}' for k, b in bins)}")
    print(f"{'model':<6} {'elements':>10} {'binary':<7} {'wall s':>7} {'cpu s':>7} {'MB':>7} "
          f"{'wall us/el':>10} {'cpu us/el':>9} {'B/el':>6}")
    for elements in sizes:
        n = max(1, elements // 3)
        cases = []
        for kind, text in (("loop", looped(n)), ("flat", flat(n))):
            path = os.path.join(tmp, f"{kind}{n}.qcar")
            with open(path, "w") as f:
                f.write(text)
            cases.append((kind, 3 * n, [path]))
        cases.append(("tire", 2 * (elements // 2), [TIRE, "--set", f"N={elements // 2}"]))
        for kind, count, model in cases:
            samples = {name: [] for name, _ in bins}
            for _ in range(REPEATS):
                for name, binary in bins:
                    samples[name].append(run([binary, "matrices", *model, "--format", "mtx", "-o", out]))
            for name, _ in bins:
                wall = statistics.median(s[0] for s in samples[name])
                cpu = statistics.median(s[1] for s in samples[name])
                mem = statistics.median(s[2] for s in samples[name])
                print(f"{kind:<6} {count:>10} {name:<7} {wall:>7.2f} {cpu:>7.2f} {mem / 1e6:>7.0f} "
                      f"{wall / count * 1e6:>10.2f} {cpu / count * 1e6:>9.2f} {mem / count:>6.0f}")


if __name__ == "__main__":
    main()
