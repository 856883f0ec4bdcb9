#!/usr/bin/env python3
"""Reference numbers for tests/eigen_issue12.rs, computed independently of qcar.

    python3 tests/reference/issue12_refs.py            # needs mpmath, sympy, numpy, scipy

Each network is written out here as an element list and goes through the exact
assembly and root finding of make_corpus.py (exact rational determinants, mpmath roots at
80 digits). The chain-tire modes come from scipy's dense symmetric eigensolver on this
script's own assembly, cross-checked against `qcar matrices`. The printed numbers are
pasted into the Rust test.
"""

import json
import os
import subprocess
import sys
from fractions import Fraction as Fr

import mpmath as mp

sys.path.insert(0, os.path.dirname(__file__))
import make_corpus as mc  # noqa: E402

REPO = mc.REPO


def net(free, masses, inputs, elements, outputs=()):
    """free: names; masses: {name: value}; elements: (name, kind, coef, d, loss)."""
    n = mc.Net("ref")
    n.free = list(free)
    n.inputs = list(inputs)
    for name, kind, coef, d, *loss in elements:
        n.elements.append(dict(name=name, kind=kind, coef=Fr(coef), loss=Fr(loss[0]) if loss else Fr(0),
                               d={k: Fr(v) for k, v in d.items()}, terms=None, unit=""))
    for x, m in masses.items():
        n.coord_mass[x] = (Fr(m), "")
        n.elements.append(dict(name=x, kind="mass", coef=Fr(m), loss=Fr(0), d={x: Fr(1)}, terms=None, unit=""))
    n.outputs = list(outputs)
    return n


def show_poles(title, n):
    ex = mc.Exact(n)
    roots = mc.roots_exact(ex.det_p())
    print(f"== {title}: {len(roots)} finite roots of det P")
    kept = mc.select(ex, roots, "pole")
    for r, _ in sorted(kept, key=lambda t: abs(t[0])):
        print(f"  c64::new({mp.nstr(r.real, 17)}, {mp.nstr(r.imag, 17)}),  // f_n {mp.nstr(abs(r) / (2 * mp.pi), 8)} Hz")
    return kept


def main():
    mp.mp.dps = 80
    # 1. the 6-coordinate example of issue 12
    a, b = Fr("-1.892"), Fr("-1.76")
    six = net(
        ["x0", "x1", "x2", "x3", "x4", "x5"],
        {"x0": "0.2831", "x2": "0.9606", "x4": "1.1552"},
        ["u0"],
        [
            ("k0", "spring", "3174.939", {"x0": 1}),
            ("k1", "spring", "828.845", {"x1": 1, "x0": -1}),
            ("k2", "spring", "1545.52", {"x2": 1, "x1": -1}),
            ("k3", "spring", "330.726", {"x3": 1}),
            ("k4", "spring", "959.122", {"x4": 1}),
            ("k5", "spring", "8733.234", {"x5": 1, "x2": -1}),
            ("e6", "spring", "4362.61", {"x0": 1}),
            ("e7", "damper", "37.23", {"x4": 1, "x3": -a, "x0": a - 1}),
            ("e8", "damper", "0.781", {"x3": 1, "u0": -1}),
            ("e9", "inerter", "2.539", {"x2": Fr("1.856"), "x4": 1 - b, "x0": b - 1}),
            ("e10", "massat", "0.2252", {"x2": Fr("1.676"), "x3": 1}),
            ("e11", "inerter", "3.472", {"u0": Fr("0.788"), "x0": 1, "x2": -1}),
        ],
    )
    show_poles("issue 12 six-coordinate example", six)

    # 2. passive, ill-conditioned networks (stiffness ratios ~1e7, masses 1e-4..1e4)
    p7 = net(
        ["m0", "m1", "m2", "m3", "m4"],
        {"m0": "3828", "m1": "0.1441", "m2": "0.0002434", "m3": "371.7", "m4": "0.0005663"},
        ["u"],
        [
            ("k0", "spring", "4.595e4", {"m0": 1, "u": -1}),
            ("k1", "spring", "52.19", {"m0": 1, "m1": -1}),
            ("c1", "damper", "0.1233", {"m0": 1, "m1": -1}),
            ("k2", "spring", "84.2", {"m1": 1, "m2": -1}),
            ("k3", "spring", "2.971", {"m2": 1, "m3": -1}),
            ("k4", "spring", "3.798e7", {"m3": 1, "m4": -1}),
            ("s0", "spring", "4.138e4", {"m4": 1, "m0": -1}),
            ("s1", "spring", "6.457e7", {"m3": 1, "m0": -1}),
            ("cc", "damper", "1", {"m0": 1}),
        ],
    )
    show_poles("passive_a", p7)
    p48 = net(
        ["m0", "m1", "m2", "m3", "m4"],
        {"m0": "0.001135", "m1": "49.25", "m2": "0.02618", "m3": "3211", "m4": "0.003481"},
        ["u"],
        [
            ("k0", "spring", "1.247e6", {"m0": 1, "u": -1}),
            ("c0", "damper", "67.68", {"m0": 1, "u": -1}),
            ("k1", "spring", "9.747e6", {"m0": 1, "m1": -1}),
            ("c1", "damper", "1.764", {"m0": 1, "m1": -1}),
            ("k2", "spring", "55.51", {"m1": 1, "m2": -1}),
            ("k3", "spring", "6.346e6", {"m2": 1, "m3": -1}),
            ("c3", "damper", "0.01218", {"m2": 1, "m3": -1}),
            ("k4", "spring", "3.86", {"m3": 1, "m4": -1}),
            ("c4", "damper", "0.3122", {"m3": 1, "m4": -1}),
            ("s0", "spring", "2.837", {"m1": 1, "m4": -1}),
            ("s1", "spring", "3.099e7", {"m4": 1, "m2": -1}),
            ("cc", "damper", "1", {"m0": 1}),
        ],
    )
    show_poles("passive_b", p48)

    # 3. two damped oscillators coupled by eps: the zero of x1/u is the root of
    # m2 s^2 + c2 s + (k2 + eps) (x2's own impedance), next to x2's pole.
    print("== coupled oscillators: zeros of x1/u (closed form, and the exact pencil)")
    for eps in ["1e-2", "1e-3", "1e-4", "1e-5"]:
        o = net(
            ["x1", "x2"],
            {"x1": "1", "x2": "1"},
            ["u"],
            [
                ("k1", "spring", "100", {"x1": 1, "u": -1}),
                ("c1", "damper", "0.5", {"x1": 1, "u": -1}),
                ("k2", "spring", "300", {"x2": 1}),
                ("c2", "damper", "0.01", {"x2": 1}),
                ("ke", "spring", eps, {"x1": 1, "x2": -1}),
            ],
            [("y", "disp", {"x1": Fr(1)}, "x1")],
        )
        ex = mc.Exact(o)
        dp = ex.det_p()
        db = ex.det_b(o.outputs[0], ex.inputs()[0])
        z = mc.roots_exact(db.exquo(db.gcd(dp)))
        p = mc.roots_exact(dp)
        for r in [r for r in z if r.imag >= 0]:
            near = min(p, key=lambda q: abs(r - q))
            closed = (-mp.mpf("0.01") + mp.sqrt(mp.mpf("0.01") ** 2 - 4 * (300 + mp.mpf(eps)))) / 2
            print(f"  eps {eps}: zero c64::new({mp.nstr(r.real, 17)}, {mp.nstr(r.imag, 17)}) "
                  f"(|z - pole| / |z| = {mp.nstr(abs(r - near) / abs(r), 3)}; closed form differs by "
                  f"{mp.nstr(abs(r - closed) / abs(r), 3) if r.imag else '-'})")

    # 4. the chain-tire quarter car at N = 999: lowest modes by scipy's eigh
    import numpy as np
    from scipy.linalg import eigh

    N = 999
    mus, ms, ktr, ks = 45.4, 454.0, 176e3, 22e3
    n = (N - 1) + 2  # tread masses, wheel, body
    M = np.zeros((n, n))
    K = np.zeros((n, n))
    mt = 0.04 * mus / (N - 1)
    for i in range(N - 1):
        M[i, i] = mt
    W, B = N - 1, N
    M[W, W], M[B, B] = 0.96 * mus, ms

    def spring(i, j, k):
        for a, sa in ((i, 1), (j, -1)):
            for b_, sb in ((i, 1), (j, -1)):
                if a is not None and b_ is not None:
                    K[a, b_] += k * sa * sb

    kseg = N * ktr
    spring(0, None, kseg)  # road to the first tread mass
    for i in range(1, N - 1):
        spring(i - 1, i, kseg)
    spring(N - 2, W, kseg)
    spring(W, B, ks)
    w2 = eigh(K, M, eigvals_only=True, subset_by_index=[0, 4])
    f = np.sqrt(w2) / (2 * np.pi)
    print(f"== chain tire N = {N}: lowest modes {[float(x) for x in f]} Hz (own assembly, scipy eigh)")
    # K - lambda M is tridiagonal in the chain's order (road side first): the number of
    # negative pivots of its LDL^T is the number of eigenvalues below lambda (Sylvester), so
    # bisection at 40 digits gives the eigenvalues to full accuracy, where a dense eigh in
    # double precision has an error of ~eps * |K| / |M| / lambda ~ 1e-6 on the lowest one.
    diag = [mp.mpf(K[i, i]) for i in range(n)]
    off = [mp.mpf(K[i, i + 1]) for i in range(n - 1)]
    mass = [mp.mpf(M[i, i]) for i in range(n)]
    with mp.workdps(40):
        # exact coefficients (the float assembly above rounds N * ktr and m_total / (N - 1))
        kseg_x, mt_x = mp.mpf(N) * 176000, mp.mpf("0.04") * mp.mpf("45.4") / (N - 1)
        diag = [2 * kseg_x] * (N - 1) + [kseg_x + 22000, mp.mpf(22000)]
        off = [-kseg_x] * (N - 1) + [mp.mpf(-22000)]
        mass = [mt_x] * (N - 1) + [mp.mpf("0.96") * mp.mpf("45.4"), mp.mpf(454)]

        def below(lam):
            count, d = 0, None
            for i in range(n):
                a = diag[i] - lam * mass[i]
                if i:
                    a -= off[i - 1] ** 2 / d
                d = a
                count += d < 0
            return count

        exact = []
        for j in range(3):
            lo, hi = mp.mpf(0), mp.mpf(w2[j]) * 1.01 + 1
            while below(hi) <= j:
                hi *= 2
            for _ in range(140):
                mid = (lo + hi) / 2
                if below(mid) <= j:
                    lo = mid
                else:
                    hi = mid
            exact.append(mp.sqrt(lo) / (2 * mp.pi))
        print(f"   Sturm bisection at 40 digits: {[mp.nstr(x, 17) for x in exact]} Hz")
    q = os.environ.get("QCAR", mc.QCAR)
    r = subprocess.run([q, "matrices", "models/tire/quarter_car_chain_tire.qcar", "--set", f"N={N}"],
                       cwd=REPO, capture_output=True, text=True)
    if r.returncode == 0:
        j = json.loads(r.stdout)
        nf = j["n_free"]
        Mq = np.array(j["M"])[:nf, :nf]
        Kq = np.array(j["K_re"])[:nf, :nf]
        fq = np.sqrt(eigh(Kq, Mq, eigvals_only=True, subset_by_index=[0, 4])) / (2 * np.pi)
        print(f"   scipy eigh on qcar's matrices: {[float(x) for x in fq]} Hz")
        Mq_all, Kq_all = np.array(j["M"]), np.array(j["K_re"])
        names = [c["name"] for c in j["coordinates"]]
        print(f"   qcar's coordinates: {names[:3]} ... {names[-3:]}")


if __name__ == "__main__":
    main()
