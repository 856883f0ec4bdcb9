#!/usr/bin/env python3
"""A flat .qcar file (no loops, no components): a chain of N masses on N hysteretic
springs from `road`, 2N elements in all. For the compile-time rows of bench/README.md:

    python3 bench/flat.py 50000 > /tmp/flat100k.qcar    # 100,000 elements, 3.8 MB
    target/release/qcar frf /tmp/flat100k.qcar --format csv -o /tmp/flat.csv
"""
import sys

n = int(sys.argv[1]) if len(sys.argv) > 1 else 50_000
out = [
    "model flat \"a flat chain of masses and springs\"",
    "param k = 10 kN/m",
    "param m = 1 kg",
    "param gamma = 0.05",
    "input road",
]
out += [f"mass m{i} = 0.5 * m" for i in range(n)]
prev = "road"
for i in range(n):
    out.append(f"spring s{i} ({prev}, m{i}) k = 2 * k, loss = gamma")
    prev = f"m{i}"
out.append(f"output T = m{n - 1}")
out.append("sweep 1 Hz .. 100 Hz, 50 points, log")
sys.stdout.write("\n".join(out) + "\n")
