#!/usr/bin/env python3
"""The front end on big files: the same chain network written flat (one statement per line,
what other tools generate) and with `for` loops, at several sizes; whole `qcar` processes,
wall time and peak memory (median of REPEATS runs), and the flat/loop ratios.

    cargo build --release && python3 bench/frontend.py [N ...]

N is the number of masses; each mass has a spring and a damper to the previous one, so a
model has 3N elements (N = 100,000: 300,000 lines and about 10 MB when flat). Two commands
per file: `qcar matrices --format mtx` (parse, elaborate, lower, assemble, write) and
`qcar frf --points 4` (the same plus a four-frequency sweep). Needs only the standard
library and GNU time (`/usr/bin/time`).
"""
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
QCAR = os.environ.get("QCAR", os.path.join(ROOT, "target", "release", "qcar"))
REPEATS = int(os.environ.get("QCAR_BENCH_REPEATS", "3"))

HEADER = """param k = 10 kN/m
param c = 50 N*s/m
param m = 1 kg
input road
"""


def flat(n):
    out = ['model flat "a chain written one element per line"', HEADER]
    prev = "road"
    for i in range(1, n + 1):
        out.append(f"mass m{i} = 0.5 * m")
        out.append(f"spring s{i} ({prev}, m{i}) k = 2 * k")
        out.append(f"damper d{i} ({prev}, m{i}) c = c")
        prev = f"m{i}"
    out.append(f"output T = m{n}")
    out.append("sweep 1 Hz .. 100 Hz, 50 points, log")
    return "\n".join(out) + "\n"


def looped(n):
    return f"""model looped "the same chain written with for loops"
param n = {n}
{HEADER}
for i in 1 .. n {{
  mass m[i] = 0.5 * m
}}
spring s[1] (road, m[1]) k = 2 * k
damper d[1] (road, m[1]) c = c
for i in 2 .. n {{
  spring s[i] (m[i - 1], m[i]) k = 2 * k
  damper d[i] (m[i - 1], m[i]) c = c
}}
output T = m[n]
sweep 1 Hz .. 100 Hz, 50 points, log
"""


def measure(args):
    times, mems = [], []
    for _ in range(REPEATS):
        r = subprocess.run(
            ["/usr/bin/time", "-f", "%e %M"] + args,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        last = r.stderr.strip().splitlines()[-1]
        if r.returncode != 0:
            sys.exit(f"failed: {' '.join(args)}\n{r.stderr}")
        t, kb = last.split()
        times.append(float(t))
        mems.append(int(kb) / 1024)
    return statistics.median(times), statistics.median(mems)


def main():
    sizes = [int(float(a)) for a in sys.argv[1:]] or [10_000, 100_000, 333_334]
    tmp = tempfile.mkdtemp(prefix="qcar-frontend-")
    print(f"qcar: {QCAR}; {os.cpu_count()} cores; median of {REPEATS}")
    print(
        f"{'elements':>9} {'command':<9} {'loop s':>7} {'loop MB':>8} "
        f"{'flat s':>7} {'flat MB':>8} {'time x':>7} {'mem x':>6} {'flat us/elem':>12}"
    )
    for n in sizes:
        files = {}
        for kind, text in (("loop", looped(n)), ("flat", flat(n))):
            path = os.path.join(tmp, f"{kind}{n}.qcar")
            with open(path, "w") as f:
                f.write(text)
            files[kind] = path
        for command in ("matrices", "frf"):
            row = {}
            for kind, path in files.items():
                if command == "matrices":
                    args = [QCAR, "matrices", path, "--format", "mtx", "-o", os.path.join(tmp, "m")]
                else:
                    args = [QCAR, "frf", path, "--points", "4", "--format", "csv",
                            "-o", os.path.join(tmp, "out.csv")]
                row[kind] = measure(args)
            (lt, lm), (ft, fm) = row["loop"], row["flat"]
            print(
                f"{3 * n:>9} {command:<9} {lt:>7.2f} {lm:>8.0f} {ft:>7.2f} {fm:>8.0f} "
                f"{ft / lt:>7.2f} {fm / lm:>6.2f} {ft / (3 * n) * 1e6:>12.2f}"
            )


if __name__ == "__main__":
    main()
