#!/usr/bin/env python3
"""The 60-digit reference corpus for poles, zeros, modes and the frequency response.

Run by hand (the output is committed; CI does not run this):

    pip install mpmath sympy          # numpy/scipy are not needed
    QCAR=/path/to/qcar python3 tests/reference/make_corpus.py

It writes random small networks (1..7 free coordinates) as `.qcar` files in
`tests/data/eigen/`, and next to each one a JSON of reference answers, read by
`tests/eigen_reference.rs`. Seeded and deterministic. Two families: net_000..149 (any
element anywhere) and net_150..209 (mostly massless nodes that get their inertia only
through inerters, levers and `mass ... at` on forms, and carry dampers: issue 12's first
bullet); then copies of every fifth with all coefficients times 1e-150..1e150
(`_x1e...`) and of every tenth scaled in time (`_tNN`: masses t^2, dampers t).

    make_corpus.py                 # everything, from scratch (about 25 minutes)
    make_corpus.py --keep          # only the models whose files are missing
    make_corpus.py --recheck-frf   # only the cross-check against `qcar frf`

The reference is computed independently of qcar: the script assembles M, C, K itself from
its own element list with the language's one rule (each element adds
`coefficient * d d^T`, `d = p - q`, to M, C or K, a spring's `k` times `1 + i loss`), in
exact rational arithmetic (every number in the files is a decimal). The determinants
`det P(s)`, `P = s^2 M_ff + s C_ff + K_ff`, of the bordered pencils and of
`Re K_ff - lambda M_ff` are computed exactly as polynomials (sympy's DomainMatrix over
QQ[s] or QQ<I>[s]); zeros are the roots of `det B / gcd(det B, det P)`, so cancellation is
exact, multiplicities come from square-free decomposition, and roots at 0 are counted
exactly. Only then do the roots go to mpmath (polyroots at 80 digits, Newton-polished),
and the FRF is a dense 60-digit solve. qcar itself is used only to check that each file
compiles and, as a cross-check of its compiler, that its assembled matrices (`qcar
matrices`) and its frf agree with this script's.

A model is kept only if (a) qcar compiles it, (b) its pencil is regular (det P not
identically zero), and (c) its roots are well conditioned: with every element coefficient
perturbed by a relative 1e-12, no root (pole, zero, mode) moves by more than 1e-7
relative (so double-precision input rounding alone moves no root by more than ~1e-11) and
no root count changes (a coincidental cancellation).

Reporting conventions (qcar's, see issue 12):
- poles, lossless model: roots with Im >= 0 (|Im| <= 1e-30 |s| counts as real).
- poles, model with loss: Im >= 0 kept; Im < 0 kept iff the root's equivalent SDOF
  quadratic (x the null vector of P(s); m = x^H M x, c = x^H C x, k = x^H Re K x) is
  overdamped, c^2 >= 4 m k. The margin (c^2 - 4mk)/(c^2 + 4mk) is recorded for such roots.
- zeros: the same, except that a lossy model keeps an Im < 0 zero iff
  |Im s| <= max_loss |s|; margin (max_loss |s| - |Im s|) / |s|.
- roots kept with Im >= 0 have margin 1. The Rust test skips roots with |margin| < 1e-6.
"""

import json
import os
import random
import subprocess
import sys
from decimal import Decimal, getcontext
from fractions import Fraction as Fr

import mpmath as mp
from sympy import QQ, QQ_I, symbols
from sympy.polys.matrices import DomainMatrix

getcontext().prec = 400
REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
OUT = os.path.join(REPO, "tests", "data", "eigen")
QCAR = os.environ.get("QCAR", "/work/main/target/release/qcar")
N_BASE = 150
N_MASSLESS = 60
SEED = 20261215

S = symbols("s")
RING_R = QQ[S]
RING_C = QQ_I[S]


# ---------------------------------------------------------------- numbers and text

def dec_text(x: Fr) -> str:
    """The exact decimal text of a Fraction whose denominator is 2^a 5^b."""
    if x == 0:
        return "0"
    d = Decimal(x.numerator) / Decimal(x.denominator)
    assert Fr(d) == x, x
    d = d.normalize()
    sign, digits, exp = d.as_tuple()
    mant = "".join(map(str, digits))
    e10 = exp + len(mant) - 1  # x = m.antissa * 10^e10
    s = "-" if sign else ""
    if -4 <= e10 <= 7:
        return s + format(abs(d), "f")
    m = mant[0] + ("." + mant[1:] if len(mant) > 1 else "")
    return f"{s}{m}e{e10}"


def rnd_dec(rng, lo, hi, sig=4, log=True):
    """A random decimal with `sig` significant digits, log-uniform (or uniform) in [lo, hi]."""
    import math

    x = math.exp(rng.uniform(math.log(lo), math.log(hi))) if log else rng.uniform(lo, hi)
    return Fr(f"{x:.{sig - 1}e}")


def to_mpf(x: Fr):
    return mp.mpf(x.numerator) / x.denominator


# ---------------------------------------------------------------- the network

class Net:
    """A network: coordinates, elements, inputs, outputs, with exact coefficients."""

    def __init__(self, name):
        self.name = name
        self.free = []  # names; masses and nodes
        self.coord_mass = {}  # name -> (mass Fraction, unit) for `mass NAME = V`
        self.inputs = []  # displacement inputs
        self.forces = []  # (name, form dict, text)
        self.elements = []  # dicts: name kind coef loss d text-pieces unit
        self.outputs = []  # (name, kind, payload, text)
        self.decl_order = []  # lines of declarations as (kind, name)
        self.description = ""

    def coords(self):
        return self.free + self.inputs

    def max_loss(self):
        return max([e["loss"] for e in self.elements if e["kind"] == "spring"] + [Fr(0)])


def form_text(terms):
    """terms: list of (coef text or None, name), written as a sum."""
    return " + ".join(n if c is None else f"{c}*{n}" for c, n in terms)


def random_form(rng, names, allow_simple=True):
    """A random linear form over `names`: (dict name -> Fraction, text)."""
    i = rng.choice(names)
    others = [n for n in names if n != i]
    r = rng.random()
    if r < 0.55 or not others:
        return {i: Fr(1)}, i
    j = rng.choice(others)
    a = rnd_dec(rng, 0.3, 3.0, sig=rng.choice([3, 4]))
    if rng.random() < 0.5:
        a = -a
    at = dec_text(a)
    if r < 0.8:
        # a*xi - (a - 1)*xj, the lever-point form
        return {i: a, j: 1 - a}, f"{at}*{i} - ({at} - 1)*{j}"
    return {i: a, j: Fr(1)}, f"{at}*{i} + {j}"


def sub(p, q):
    d = dict(p)
    for k, v in q.items():
        d[k] = d.get(k, Fr(0)) - v
    return {k: v for k, v in d.items() if v != 0}


def scale_form(p, a):
    return {k: a * v for k, v in p.items() if a * v != 0}


def generate(seed, name, massless=False):
    """A random network. `massless`: the family of issue 12's first bullet, most
    coordinates massless nodes that get their inertia only through inerters, levers and
    `mass ... at` on forms, and that carry dampers."""
    rng = random.Random(seed)
    net = Net(name)
    n_free = rng.randint(2, 7) if massless else rng.randint(1, 7)
    p_mass = rng.choice([0.2, 0.35, 0.5]) if massless else rng.choice([0.35, 0.6, 0.85])
    for i in range(n_free):
        nm = f"x{i}"
        net.free.append(nm)
        if rng.random() < p_mass:
            net.coord_mass[nm] = (rnd_dec(rng, 0.05, 20.0), rng.choice(["", "", " kg", " g"]))
    n_disp = rng.choice([0, 1, 1, 1, 2])
    n_force = rng.choice([0, 0, 1]) if n_disp else 1
    net.inputs = [f"u{i}" for i in range(n_disp)]
    lossy = rng.random() < 0.34
    floating = rng.random() < 0.1
    everything = net.free + net.inputs

    def new_el(kind, nm, coef, d, terms, loss=Fr(0), unit=""):
        if not d or not any(k in net.free for k in d):
            return False
        net.elements.append(dict(name=nm, kind=kind, coef=coef, loss=loss, d=d, terms=terms,
                                 unit=unit))
        return True

    def coef_for(kind):
        if kind == "spring":
            return rnd_dec(rng, 30.0, 1e4), rng.choice(["", "", " N/m", " kN/m"])
        if kind == "damper":
            return rnd_dec(rng, 0.3, 100.0), rng.choice(["", " N*s/m"])
        return rnd_dec(rng, 0.02, 5.0), rng.choice(["", " kg"])

    def terminals(allow_ground=True):
        """(d, terminal text) for a two-terminal element."""
        p, pt = random_form(rng, everything)
        r = rng.random()
        if allow_ground and r < 0.2:
            t = rng.choice(["g2", "g1", "g0"])
            if t == "g2":
                return p, f"({pt}, ground)"
            if t == "g0":
                return scale_form(p, Fr(-1)), f"(ground, {pt})"
            return p, f"({pt})"
        q, qt = random_form(rng, everything)
        return sub(p, q), f"({pt}, {qt})"

    count = 0
    # A backbone: every free coordinate gets a spring (or, rarely, a damper or an inerter)
    # to an earlier coordinate, an input or ground, so the network hangs together.
    for i, x in enumerate(net.free):
        targets = net.free[:i] + ([] if floating else net.inputs + ["ground"])
        if not targets:
            targets = net.free[:i] or ["ground"]
        if floating and i == 0:
            continue
        t = rng.choice(targets)
        kind = rng.choices(["spring", "damper", "inerter"], [0.8, 0.1, 0.1])[0]
        c, u = coef_for(kind)
        loss = rnd_dec(rng, 0.02, 0.3, sig=2) if kind == "spring" and lossy and rng.random() < 0.8 else Fr(0)
        if t == "ground":
            d, tt = {x: Fr(1)}, rng.choice([f"({x}, ground)", f"({x})"])
        else:
            if rng.random() < 0.5:
                d, tt = {x: Fr(1), t: Fr(-1)}, f"({x}, {t})"
            else:
                d, tt = {t: Fr(1), x: Fr(-1)}, f"({t}, {x})"
        if new_el(kind, f"k{count}" if kind == "spring" else f"e{count}", c, d, tt, loss, u):
            count += 1
    if massless:
        # every node: an inertial element on a form through it, and most often a damper
        for x in [x for x in net.free if x not in net.coord_mass]:
            others = [n for n in everything if n != x]
            if not others:
                continue
            for kind in ["inerter", "massat", "lever"][rng.randint(0, 2):][:1] + (
                    ["damper"] if rng.random() < 0.75 else []):
                y = rng.choice(others)
                a = rnd_dec(rng, 0.3, 3.0, sig=4) * rng.choice([1, -1])
                at = dec_text(a)
                c, u = coef_for(kind)
                nm = f"e{count}"
                if kind == "lever":
                    ratio = rnd_dec(rng, 1.1, 6.0, sig=3, log=False)
                    base, load = (x, y) if rng.random() < 0.5 else (y, x)
                    ok = new_el("lever", nm, c, {load: ratio, base: 1 - ratio}, f"({base}, {load})", unit=u)
                    if ok:
                        net.elements[-1]["ratio"] = ratio
                else:
                    if rng.random() < 0.5:
                        f, ft = {x: a, y: 1 - a}, f"{at}*{x} - ({at} - 1)*{y}"
                    else:
                        f, ft = {x: a, y: Fr(1)}, f"{at}*{x} + {y}"
                    if kind == "massat":
                        ok = new_el("massat", nm, c, f, ft, unit=u)
                    else:
                        q, qt = random_form(rng, everything) if rng.random() < 0.75 else ({}, "ground")
                        if qt == "ground":
                            d, tt = f, f"({ft}, ground)"
                        else:
                            d, tt = sub(f, q), f"({ft}, {qt})"
                        ok = new_el(kind, nm, c, d, tt, unit=u)
                if ok:
                    count += 1
    n_extra = rng.randint(2, n_free + 5)
    for _ in range(n_extra):
        kind = rng.choices(["spring", "damper", "inerter", "lever", "massat"],
                           [0.25, 0.25, 0.2, 0.15, 0.15] if massless else [0.3, 0.2, 0.2, 0.15, 0.15])[0]
        nm = f"e{count}"
        c, u = coef_for(kind)
        if kind == "lever":
            base, bt = (rng.choice(everything + ["ground"]),) * 2
            load = rng.choice([n for n in everything if n != base])
            ratio = rnd_dec(rng, 1.1, 6.0, sig=3, log=False)
            d = {load: ratio}
            if base != "ground":
                d[base] = 1 - ratio
            d = {k: v for k, v in d.items() if v != 0}
            ok = new_el("lever", nm, c, d, f"({bt}, {load})", unit=u)
            if ok:
                net.elements[-1]["ratio"] = ratio
        elif kind == "massat":
            d, ft = random_form(rng, everything)
            ok = new_el("massat", nm, c, d, ft, unit=u)
        else:
            if floating and kind == "spring":
                # springs only between coordinates, so that the network floats
                p, pt = random_form(rng, net.free)
                q, qt = random_form(rng, net.free)
                d, tt = sub(p, q), f"({pt}, {qt})"
                if len(net.free) < 2:
                    continue
            else:
                d, tt = terminals()
            loss = rnd_dec(rng, 0.02, 0.3, sig=2) if kind == "spring" and lossy and rng.random() < 0.6 else Fr(0)
            ok = new_el(kind, nm, c, d, tt, loss, u)
        if ok:
            count += 1
    for nm in net.free:
        if nm in net.coord_mass:
            m, u = net.coord_mass[nm]
            net.elements.append(dict(name=nm, kind="mass", coef=m, loss=Fr(0), d={nm: Fr(1)},
                                     terms=None, unit=u))
    for i in range(n_force):
        f, ft = random_form(rng, net.free)
        net.forces.append((f"f{i}", f, ft))
    # outputs
    n_out = rng.randint(1, 3)
    for o in range(n_out):
        kind = rng.choice(["disp", "vel", "acc", "force"])
        if kind == "force":
            el = rng.choice(net.elements)
            net.outputs.append((f"y{o}", "force", el["name"], f"force({el['name']})"))
        else:
            f, ft = random_form(rng, everything)
            txt = ft if kind == "disp" else f"{kind}({ft})"
            net.outputs.append((f"y{o}", kind, f, txt))
    # declaration order: a shuffle of coordinates and inputs
    decl = [("free", x) for x in net.free] + [("input", u) for u in net.inputs]
    rng.shuffle(decl)
    net.decl_order = decl
    net.description = (f"random network {seed}: {n_free} free, {len(net.inputs)} inputs, "
                       f"{len(net.forces)} forces{', with loss' if lossy else ''}"
                       f"{', floating' if floating else ''}"
                       f"{', mostly massless nodes' if massless else ''}")
    return net


def scaled(net, name, fm, fc, fk, why):
    """A copy with masses/inertances times fm, dampers times fc, springs times fk."""
    import copy

    n = copy.deepcopy(net)
    n.name = name
    n.description = f"{net.name} {why}"
    for e in n.elements:
        e["coef"] *= {"spring": fk, "damper": fc}.get(e["kind"], fm)
    for x in list(n.coord_mass):
        m, u = n.coord_mass[x]
        n.coord_mass[x] = (m * fm, u)
    return n


def unit_value(v, unit):
    """The number to write before `unit` for the SI value v."""
    return {" g": v * 1000, " kN/m": v / 1000}.get(unit, v)


def write_qcar(net):
    lines = [f"# {net.description}", "# generated by tests/reference/make_corpus.py: do not edit",
             f'model {net.name} "{net.description}"', ""]
    for kind, x in net.decl_order:
        if kind == "input":
            lines.append(f"input {x}")
        elif x in net.coord_mass:
            m, u = net.coord_mass[x]
            lines.append(f"mass {x} = {dec_text(unit_value(m, u))}{u}")
        else:
            lines.append(f"node {x}")
    for f, _, ft in net.forces:
        lines.append(f"force {f} at {ft}")
    lines.append("")
    for e in net.elements:
        k, c, u = e["kind"], e["coef"], e["unit"]
        v = dec_text(unit_value(c, u)) + u
        if k == "mass":
            continue
        if k == "spring":
            line = f"spring {e['name']} {e['terms']} k = {v}"
            if e["loss"]:
                line += f", loss = {dec_text(e['loss'])}"
        elif k == "damper":
            line = f"damper {e['name']} {e['terms']} c = {v}"
        elif k == "inerter":
            line = f"inerter {e['name']} {e['terms']} b = {v}"
        elif k == "lever":
            line = f"lever {e['name']} {e['terms']} ratio = {dec_text(e['ratio'])}, mass = {v}"
        else:
            line = f"mass {e['name']} = {v} at {e['terms']}"
        lines.append(line)
    lines.append("")
    for o, _, _, txt in net.outputs:
        lines.append(f"output {o} = {txt}")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- exact algebra

class Exact:
    """Exact matrices of a network, and its exact determinant polynomials."""

    def __init__(self, net, perturb=None):
        self.net = net
        self.names = net.coords()
        self.nf = len(net.free)
        self.idx = {n: i for i, n in enumerate(self.names)}
        n = len(self.names)
        z = Fr(0)
        self.M = [[z] * n for _ in range(n)]
        self.C = [[z] * n for _ in range(n)]
        self.Kr = [[z] * n for _ in range(n)]
        self.Ki = [[z] * n for _ in range(n)]
        self.lossy = any(e["loss"] for e in net.elements)
        self.elements = {}
        for e in net.elements:
            coef, loss = e["coef"], e["loss"]
            if perturb is not None:
                coef = coef * (1 + perturb())
                loss = loss * (1 + perturb())
            d = [Fr(0)] * n
            for k, v in e["d"].items():
                d[self.idx[k]] = v
            self.elements[e["name"]] = (e["kind"], coef, loss, d)
            tgt = {"spring": self.Kr, "damper": self.C}.get(e["kind"], self.M)
            for i in range(n):
                if d[i] == 0:
                    continue
                for j in range(n):
                    if d[j] != 0:
                        tgt[i][j] += coef * d[i] * d[j]
                        if e["kind"] == "spring" and loss:
                            self.Ki[i][j] += coef * loss * d[i] * d[j]
        self.R = RING_C if self.lossy else RING_R
        self.dom = QQ_I if self.lossy else QQ

    # elements of the ring
    def c(self, re, im=Fr(0)):
        if self.lossy:
            return QQ_I(QQ(re.numerator, re.denominator), QQ(im.numerator, im.denominator))
        assert im == 0
        return QQ(re.numerator, re.denominator)

    def poly(self, coeffs):
        """coeffs highest first, as (re, im) or Fraction."""
        r = self.R.ring
        return r.from_list([self.c(*c) if isinstance(c, tuple) else self.c(c) for c in coeffs])

    def z(self, i, j):
        return self.poly([self.M[i][j], self.C[i][j], (self.Kr[i][j], self.Ki[i][j])])

    def det(self, rows):
        n = len(rows)
        return DomainMatrix(rows, (n, n), self.R).det()

    def det_p(self):
        f = range(self.nf)
        return self.det([[self.z(i, j) for j in f] for i in f])

    def output_row(self, out):
        """The output's row over all coordinates, as ring elements."""
        _, kind, payload, _ = out
        n = len(self.names)
        if kind == "force":
            ek, coef, loss, d = self.elements[payload]
            if ek == "spring":
                fac = [(coef, coef * loss)]
            elif ek == "damper":
                fac = [coef, Fr(0)]
            else:
                fac = [coef, Fr(0), Fr(0)]
            return [self.poly([(a[0] * x, a[1] * x) if isinstance(a, tuple) else a * x
                               for a in fac]) for x in d]
        form = [Fr(0)] * n
        for k, v in payload.items():
            form[self.idx[k]] = v
        tail = {"disp": [], "vel": [Fr(0)], "acc": [Fr(0), Fr(0)]}[kind]
        return [self.poly([x] + tail) if x != 0 else self.R.zero for x in form]

    def inputs(self):
        """(name, column over free coordinates, output coordinate index or None)."""
        res = []
        for u in self.net.inputs:
            j = self.idx[u]
            res.append((u, [self.z(i, j) for i in range(self.nf)], j))
        for fname, f, _ in self.net.forces:
            col = [Fr(0)] * self.nf
            for k, v in f.items():
                col[self.idx[k]] = -v
            res.append((fname, [self.poly([x]) if x != 0 else self.R.zero for x in col], None))
        return res

    def det_b(self, out, inp):
        _, col, j = inp
        row = self.output_row(out)
        f = range(self.nf)
        rows = [[self.z(i, k) for k in f] + [col[i]] for i in f]
        rows.append([row[k] for k in f] + [row[j] if j is not None else self.R.zero])
        return self.det(rows)

    def det_modes(self):
        """det(Re K_ff - lambda M_ff) over QQ[lambda]."""
        r = RING_R.ring
        f = range(self.nf)
        q = lambda x: QQ(x.numerator, x.denominator)  # noqa: E731
        rows = [[r.from_list([q(-self.M[i][j]), q(self.Kr[i][j])]) for j in f] for i in f]
        return DomainMatrix(rows, (self.nf, self.nf), RING_R).det()


def to_mpc(c):
    if hasattr(c, "x"):
        return mp.mpc(mp.mpf(c.x.numerator) / c.x.denominator, mp.mpf(c.y.numerator) / c.y.denominator)
    return mp.mpf(c.numerator) / c.denominator


def coeff_list(p):
    """Coefficients of a univariate PolyElement, lowest degree first."""
    deg = p.degree()
    out = [0] * (deg + 1)
    for (k,), c in p.terms():
        out[k] = c
    return out


def roots_exact(p):
    """All finite roots of the exact polynomial p, with multiplicity, as mpc (dps set)."""
    if p == 0:
        raise ValueError("identically zero")
    deg = p.degree()
    if deg <= 0:
        return []
    x = p.ring.gens[0]
    cl = coeff_list(p)
    m0 = next(k for k, c in enumerate(cl) if c != 0)
    roots = [mp.mpc(0)] * m0
    p0 = p.exquo(x**m0) if m0 else p
    if p0.degree() <= 0:
        return roots
    # square-free decomposition: g_0 = p0, g_{j+1} = gcd(g_j, g_j')
    chain = [p0]
    while chain[-1].degree() > 0:
        g = chain[-1]
        chain.append(g.gcd(g.diff(x)))
    q = p0.exquo(chain[1]) if chain[1].degree() > 0 else p0
    simple = poly_roots(q)
    chain_c = [[to_mpc(c) for c in coeff_list(g)] for g in chain[:-1]]
    for r in simple:
        mult = 0
        for cs in chain_c:
            val = mp.polyval(cs[::-1], r)
            size = sum(abs(c) * abs(r) ** k for k, c in enumerate(cs))
            if abs(val) <= mp.mpf(10) ** (-50) * size:
                mult += 1
        assert mult >= 1, (r, mult)
        roots += [r] * mult
    assert len(roots) == deg, (len(roots), deg)
    return roots


def poly_roots(q):
    """Roots of a square-free polynomial with exact coefficients, in a scaled variable."""
    cl = [to_mpc(c) for c in coeff_list(q)]
    deg = len(cl) - 1
    gamma = (abs(cl[0]) / abs(cl[-1])) ** (mp.mpf(1) / deg) if cl[0] != 0 else mp.mpf(1)
    scaled = [c * gamma**k for k, c in enumerate(cl)]
    top = scaled[-1]
    scaled = [c / top for c in scaled]
    for steps in (200, 2000):
        try:
            mu = mp.polyroots(scaled[::-1], maxsteps=steps, extraprec=800)
            break
        except mp.NoConvergence:
            continue
    else:
        raise RuntimeError("polyroots did not converge")
    if deg == 1:
        mu = [mu] if not isinstance(mu, list) else mu
    out = []
    dcl = [k * c for k, c in enumerate(scaled)][1:]
    for r in mu:
        r = mp.mpc(r)
        for _ in range(8):
            f = mp.polyval(scaled[::-1], r)
            fp = mp.polyval(dcl[::-1], r)
            if fp == 0:
                break
            step = f / fp
            r -= step
            if abs(step) <= mp.mpf(10) ** (-(mp.mp.dps - 5)) * max(abs(r), 1):
                break
        out.append(r * gamma)
    return out


# ---------------------------------------------------------------- numeric pieces

def mat_num(ex, s, which="P"):
    nf = ex.nf
    A = mp.matrix(nf, nf)
    for i in range(nf):
        for j in range(nf):
            A[i, j] = (s * s * to_mpf(ex.M[i][j]) + s * to_mpf(ex.C[i][j])
                       + mp.mpc(to_mpf(ex.Kr[i][j]), to_mpf(ex.Ki[i][j])))
    return A


def pole_margin(ex, s):
    """(c^2 - 4mk)/(c^2 + 4mk) of the root's equivalent SDOF quadratic."""
    A = mat_num(ex, s)
    _, sv, V = mp.svd_c(A)
    nf = ex.nf
    x = [mp.conj(V[nf - 1, j]) for j in range(nf)]
    res = mp.norm(A * mp.matrix(x))
    size = sum(abs(s) ** 2 * abs(to_mpf(ex.M[i][j])) + abs(s) * abs(to_mpf(ex.C[i][j]))
               + abs(to_mpf(ex.Kr[i][j])) + abs(to_mpf(ex.Ki[i][j])) for i in range(nf) for j in range(nf))
    assert res <= mp.mpf(10) ** -20 * size, (res, size)

    def quad(Mx):
        return mp.re(sum(mp.conj(x[i]) * to_mpf(Mx[i][j]) * x[j] for i in range(nf) for j in range(nf)))

    m, c, k = quad(ex.M), quad(ex.C), quad(ex.Kr)
    den = c * c + 4 * m * k
    if den == 0:
        return mp.mpf(1)
    return (c * c - 4 * m * k) / den


def is_real(r):
    return abs(r.imag) <= mp.mpf(10) ** -30 * abs(r)


def select(ex, roots, kind):
    """The reported ('physical') roots, each with its margin."""
    out = []
    ml = to_mpf(ex.net.max_loss())
    for r in roots:
        if r.imag >= 0 or is_real(r):
            out.append((r, mp.mpf(1)))
        elif not ex.lossy:
            continue
        elif kind == "pole":
            mg = pole_margin(ex, r)
            if mg >= 0:
                out.append((r, mg))
            elif mg > -1e-6:
                out.append((r, mg))  # ambiguous: recorded so that the test may skip it
        else:
            mg = (ml * abs(r) - abs(r.imag)) / abs(r)
            if mg >= 0 or mg > -1e-6:
                out.append((r, mg))
    return out


def frf_value(ex, out, inp_name, s):
    """T(s) of one channel by a dense solve."""
    nf = ex.nf
    A = mat_num(ex, s)
    n = len(ex.names)
    y = [mp.mpc(0)] * (n - nf)
    if inp_name in ex.net.inputs:
        j = ex.idx[inp_name]
        b = mp.matrix([-(s * s * to_mpf(ex.M[i][j]) + s * to_mpf(ex.C[i][j])
                         + mp.mpc(to_mpf(ex.Kr[i][j]), to_mpf(ex.Ki[i][j]))) for i in range(nf)])
        y[j - nf] = mp.mpc(1)
    else:
        f = next(f for nm, f, _ in ex.net.forces if nm == inp_name)
        b = mp.matrix([to_mpf(f.get(ex.names[i], Fr(0))) for i in range(nf)])
    xf = mp.lu_solve(A, b)
    x = [xf[i] for i in range(nf)] + y
    _, kind, payload, _ = out
    if kind == "force":
        ek, coef, loss, d = ex.elements[payload]
        dx = sum(to_mpf(d[i]) * x[i] for i in range(n))
        c = to_mpf(coef)
        imp = {"spring": c * mp.mpc(1, to_mpf(loss)), "damper": s * c}.get(ek, s * s * c)
        return imp * dx
    v = sum(to_mpf(payload.get(ex.names[i], Fr(0))) * x[i] for i in range(n))
    return v * {"disp": 1, "vel": s, "acc": s * s}[kind]


def nstr(x):
    return mp.nstr(x, 30, min_fixed=-mp.inf, max_fixed=mp.inf) if x != 0 else "0"


def nsci(x):
    if x == 0:
        return "0"
    return mp.nstr(x, 30, strip_zeros=False, min_fixed=1, max_fixed=0)


# ---------------------------------------------------------------- the reference of one model

class Reject(Exception):
    pass


def all_roots(ex):
    """Every root set of the model, unselected: poles, zeros per channel, mode lambdas."""
    dp = ex.det_p()
    if dp == 0:
        raise Reject("singular pencil: det P is identically zero")
    res = {"poles": roots_exact(dp), "zeros": {}, "modes": []}
    for out in ex.net.outputs:
        for inp in ex.inputs():
            key = f"{out[0]}/{inp[0]}"
            db = ex.det_b(out, inp)
            if db == 0:
                res["zeros"][key] = None
                continue
            g = db.gcd(dp)
            tz = db.exquo(g) if g.degree() > 0 else db
            res["zeros"][key] = roots_exact(tz)
    dm = ex.det_modes()
    if dm == 0:
        raise Reject("det(Re K - lambda M) identically zero")
    lam = roots_exact(dm)
    for l in lam:
        assert abs(l.imag) <= mp.mpf(10) ** -40 * max(abs(l), 1), l
        res["modes"].append(l.real)
    return res


def match_err(a, b, scale):
    """Largest relative distance of a greedy nearest matching of two root lists."""
    if len(a) != len(b):
        return mp.inf
    b = list(b)
    worst = mp.mpf(0)
    for r in sorted(a, key=lambda z: abs(z)):
        k = min(range(len(b)), key=lambda i: abs(b[i] - r))
        e = abs(b[k] - r) / max(abs(r), mp.mpf(10) ** -6 * scale)
        worst = max(worst, e)
        b.pop(k)
    return worst


def check_conditioning(net, base):
    rng = random.Random(sum(map(ord, net.name)))  # str hash() is salted per process

    def perturb():
        return Fr(rng.randint(-1000, 1000), 1000) * Fr(1, 10**12)

    pert = all_roots(Exact(net, perturb))
    scale = max([abs(r) for r in base["poles"]] + [mp.mpf(1e-300)])
    worst = match_err(base["poles"], pert["poles"], scale)
    for k, z in base["zeros"].items():
        pz = pert["zeros"][k]
        if (z is None) != (pz is None):
            raise Reject(f"{k}: identically zero only without perturbation")
        if z is not None:
            sc = max([abs(r) for r in z] + [scale])
            worst = max(worst, match_err(z, pz, sc))
    worst = max(worst, match_err([mp.mpc(x) for x in base["modes"]],
                                 [mp.mpc(x) for x in pert["modes"]],
                                 max([abs(x) for x in base["modes"]] + [mp.mpf(1e-300)])))
    if worst > 1e-7:
        raise Reject(f"ill-conditioned: a relative 1e-12 perturbation moves a root by {mp.nstr(worst, 3)}")
    return worst


def pick_frequencies(ex, roots, rng):
    """Five frequencies (Hz) where every channel's response is well conditioned."""
    mags = [abs(r) for r in roots["poles"] if r != 0]
    for z in roots["zeros"].values():
        if z:
            mags += [abs(r) for r in z if r != 0]
    lo, hi = (min(mags), max(mags)) if mags else (mp.mpf(1), mp.mpf(1))
    lo, hi = lo / 10 / (2 * mp.pi), hi * 3 / (2 * mp.pi)
    chans = [(o, inp[0]) for o in ex.net.outputs for inp in ex.inputs()
             if roots["zeros"][f"{o[0]}/{inp[0]}"] is not None]
    picked = []
    tries = 0
    while len(picked) < 5 and tries < 200:
        tries += 1
        f = mp.exp(mp.mpf(rng.uniform(float(mp.log(lo)), float(mp.log(hi)))))
        f = Fr(mp.nstr(f, 5))
        fm = to_mpf(f)
        if fm <= 0:
            continue
        ok = True
        vals = []
        for o, i in chans:
            s = mp.mpc(0, 2 * mp.pi * fm)
            t0 = frf_value(ex, o, i, s)
            t1 = frf_value(ex, o, i, s * (1 + mp.mpf(10) ** -8))
            if t0 == 0 or abs(t1 - t0) / abs(t0) > 1e-5:  # |d ln T / d ln w| <= 1e3
                ok = False
                break
            vals.append((f"{o[0]}/{i}", t0))
        if ok:
            picked.append((f, vals))
    return picked


def reference(net):
    ex = Exact(net)
    roots = all_roots(ex)
    worst = check_conditioning(net, roots)
    poles = select(ex, roots["poles"], "pole")
    res = {
        "model": net.name + ".qcar",
        "description": net.description,
        "n_free": ex.nf,
        "lossy": ex.lossy,
        "max_loss": dec_text(net.max_loss()),
        "conditioning": mp.nstr(worst / 1e-12, 3),
        "poles": [[nstr(r.real), nstr(r.imag), nstr(m)] for r, m in sorted(poles, key=lambda t: abs(t[0]))],
        "zeros": {},
        "modes_hz": [nstr(mp.sqrt(max(l, 0)) / (2 * mp.pi)) for l in sorted(roots["modes"])],
        "frf": [],
    }
    for key, z in roots["zeros"].items():
        if z is None:
            res["zeros"][key] = {"identically_zero": True, "roots": []}
        else:
            sel = select(ex, z, "zero")
            res["zeros"][key] = {"identically_zero": False,
                                 "roots": [[nstr(r.real), nstr(r.imag), nstr(m)]
                                           for r, m in sorted(sel, key=lambda t: abs(t[0]))]}
    rng = random.Random(len(net.name) * 7919 + sum(map(ord, net.name)))
    for f, vals in pick_frequencies(ex, roots, rng):
        for ch, t in vals:
            res["frf"].append({"f_hz": dec_text(f), "channel": ch, "re": nstr(t.real), "im": nstr(t.imag)})
    # self-check: T(s) = det B / det P at one frequency
    if res["frf"]:
        e = res["frf"][0]
        o = next(o for o in net.outputs if o[0] == e["channel"].split("/")[0])
        inp = next(i for i in ex.inputs() if i[0] == e["channel"].split("/")[1])
        s = mp.mpc(0, 2 * mp.pi * mp.mpf(e["f_hz"]))
        db = [to_mpc(c) for c in coeff_list(ex.det_b(o, inp))]
        dp = [to_mpc(c) for c in coeff_list(ex.det_p())]
        t = mp.polyval(db[::-1], s) / mp.polyval(dp[::-1], s)
        t0 = mp.mpc(mp.mpf(e["re"]), mp.mpf(e["im"]))
        assert abs(t - t0) <= mp.mpf(10) ** -25 * abs(t0), (t, t0)
    return res, ex


# ---------------------------------------------------------------- qcar cross-checks

def qcar_compiles(path):
    r = subprocess.run([QCAR, "check", path, "--diagnostic-format", "short"], capture_output=True, text=True)
    return r.returncode == 0, r.stderr


def cross_check_matrices(path, ex):
    """qcar's assembled matrices against this script's (a compiler check)."""
    r = subprocess.run([QCAR, "matrices", path], capture_output=True, text=True)
    if r.returncode != 0:
        return [f"qcar matrices failed: {r.stderr}"]
    j = json.loads(r.stdout)
    names = [c["name"] for c in j["coordinates"]]
    perm = [ex.idx[n] for n in names]
    problems = []
    if j["n_free"] != ex.nf:
        problems.append(f"n_free {j['n_free']} vs {ex.nf}")
    for key, mine in (("M", ex.M), ("C", ex.C), ("K_re", ex.Kr), ("K_im", ex.Ki)):
        big = max([abs(float(x)) for row in mine for x in row] + [1e-300])
        for a, ia in enumerate(perm):
            for b, ib in enumerate(perm):
                q, m = j[key][a][b], float(mine[ia][ib])
                if abs(q - m) > 1e-12 * big:
                    problems.append(f"{key}[{names[a]},{names[b]}] qcar {q!r} vs {m!r}")
    return problems


def cross_check_frf(path, res):
    """qcar's frf (today's code) against the reference at the recorded frequencies."""
    worst = 0.0
    for f in sorted({e["f_hz"] for e in res["frf"]}):
        r = subprocess.run([QCAR, "frf", path, "--from", f, "--to", f, "--points", "1",
                            "--format", "json"], capture_output=True, text=True)
        if r.returncode != 0:
            return f"qcar frf failed at {f}: {r.stderr[:200]}"
        j = json.loads(r.stdout)
        nan = float("nan")
        got = {f"{x['output']}/{x['input']}": complex(nan if x["re"][0] is None else x["re"][0],
                                                     nan if x["im"][0] is None else x["im"][0])
               for x in j["responses"]}
        for e in res["frf"]:
            if e["f_hz"] != f:
                continue
            ref = complex(float(e["re"]), float(e["im"]))
            err = abs(got[e["channel"]] - ref) / abs(ref)
            worst = max(worst, err) if err == err else float("inf")
    return worst


# ---------------------------------------------------------------- main

def build(net, log):
    path = os.path.join(OUT, net.name + ".qcar")
    text = write_qcar(net)
    with open(path, "w") as f:
        f.write(text)
    ok, err = qcar_compiles(path)
    if not ok:
        os.remove(path)
        raise Reject("qcar does not compile it: " + err.strip().splitlines()[0] if err.strip() else "")
    try:
        res, ex = reference(net)
    except Reject:
        os.remove(path)
        raise
    probs = cross_check_matrices(path, ex)
    if probs:
        log.append(f"COMPILER MISMATCH {net.name}: " + "; ".join(probs[:5]))
    fr = cross_check_frf(path, res)
    res["qcar_frf_today_max_rel_err"] = fr if isinstance(fr, str) else float(f"{fr:.3g}")
    if isinstance(fr, str) or fr > 1e-6:
        log.append(f"FRF disagreement {net.name}: {fr}")
    with open(os.path.join(OUT, net.name + ".json"), "w") as f:
        json.dump(res, f, indent=1)
        f.write("\n")
    return res


def recheck_frf():
    """Only the frf cross-check, on the files already written."""
    for fn in sorted(os.listdir(OUT)):
        if fn.startswith("net_") and fn.endswith(".json"):
            with open(os.path.join(OUT, fn)) as f:
                res = json.load(f)
            fr = cross_check_frf(os.path.join(OUT, res["model"]), res)
            if isinstance(fr, str) or fr > 1e-6:
                print(f"FRF disagreement {res['model']}: {fr}")


def main():
    mp.mp.dps = 80
    if sys.argv[1:] == ["--recheck-frf"]:
        recheck_frf()
        return
    os.makedirs(OUT, exist_ok=True)
    # --keep: build only the models whose files are missing (the rest are as a full run
    # writes them: the script is deterministic); otherwise a few names, for debugging
    keep = sys.argv[1:2] == ["--keep"]
    keep_below = N_BASE if keep else 0
    only = [] if keep else sys.argv[1:]
    for fn in os.listdir(OUT):
        if fn.startswith("net_") and not only and not keep:
            os.remove(os.path.join(OUT, fn))
    log = []
    rejected = {}

    def draw(count, seed, prefix_from, massless):
        nets = []
        while len(nets) < count:
            name = f"net_{prefix_from + len(nets):03d}"
            seed += 1
            net = generate(seed, name, massless)
            existing = os.path.join(OUT, name + ".json")
            if keep and os.path.exists(existing):
                with open(existing) as f:
                    if json.load(f)["description"] == net.description:
                        nets.append(net)
                        continue
            if keep and prefix_from + len(nets) < keep_below:
                continue  # rejected in the run that wrote the kept files
            if only and name not in only:
                nets.append(net)
                continue
            try:
                build(net, log)
            except Reject as e:
                why = str(e).split(":")[0]
                rejected[why] = rejected.get(why, 0) + 1
                continue
            nets.append(net)
            print(name, net.description, flush=True)
        return nets

    plain = draw(N_BASE, SEED, 0, False)
    heavy = draw(N_MASSLESS, SEED + 100000, N_BASE, True)
    # coefficient-scaled variants: poles, zeros and modes unchanged
    exps = [-150, -100, -50, 50, 100, 150]
    variants = []
    bases = plain + heavy
    for k, i in enumerate(list(range(0, N_BASE, 5)) + list(range(N_BASE, len(bases), 5))):
        p = exps[k % len(exps)]
        f = Fr(10) ** p
        tag = f"p{p}" if p > 0 else f"m{-p}"
        variants.append(scaled(bases[i], f"{bases[i].name}_x1e{tag}", f, f, f,
                               f"with every coefficient times 1e{p}"))
    # time-scaled variants: masses t^2, dampers t, springs 1; roots divided by t
    trng = random.Random(SEED + 1)
    for k, i in enumerate(list(range(2, N_BASE, 10)) + list(range(N_BASE + 2, len(bases), 10))):
        e = trng.randint(-6, 6)
        t = Fr(trng.randint(10, 99), 10) * Fr(10) ** e
        variants.append(scaled(bases[i], f"{bases[i].name}_t{k:02d}", t * t, t, Fr(1),
                               f"time-scaled by t = {dec_text(t)} (masses t^2, dampers t)"))
    for v in variants:
        if only and v.name not in only:
            continue
        if keep and os.path.exists(os.path.join(OUT, v.name + ".json")):
            continue
        try:
            build(v, log)
            print(v.name, v.description, flush=True)
        except Reject as e:
            log.append(f"variant {v.name} rejected: {e}")
    print("rejected while drawing:", rejected)
    print("\n".join(log) if log else "cross-checks: qcar's matrices and frf agree on every model")
    with open(os.path.join(REPO, "tests", "reference", "crosscheck.log"), "a" if keep else "w") as f:
        f.write(f"rejected while drawing: {rejected}\n")
        f.write("\n".join(log) + "\n" if log else "qcar's matrices and frf agree on every model\n")


if __name__ == "__main__":
    main()
