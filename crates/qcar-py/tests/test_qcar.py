"""The Python module against the `qcar` command (its JSON) and against closed forms.

Run from the repository's root after `pip install ./crates/qcar-py` (or `maturin develop`)
and `cargo build -p qcar-cli`: `python -m pytest crates/qcar-py/tests`. The CLI binary is
`$QCAR_BIN`, else `$CARGO_TARGET_DIR/debug/qcar`, else `target/debug/qcar`.
"""

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import qcar

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "models" / "paper" / "antiresonant_5dof.qcar"
RTOL = 1e-12


def cli_binary():
    if os.environ.get("QCAR_BIN"):
        return os.environ["QCAR_BIN"]
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return str(target / "debug" / "qcar")


def cli(*args, check=True):
    env = dict(os.environ, NO_COLOR="1")
    run = subprocess.run(
        [cli_binary(), *map(str, args)], capture_output=True, text=True, env=env
    )
    if check:
        assert run.returncode == 0, run.stderr
    return run


def cli_json(*args):
    return json.loads(cli(*args).stdout)


def close(a, b, rtol=RTOL):
    """Elementwise |a - b| <= rtol |b| (exact where b is 0)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, (a.shape, b.shape)
    bad = np.abs(a - b) > rtol * np.abs(b)
    assert not bad.any(), (a[bad], b[bad])


@pytest.fixture(scope="module")
def paper():
    return qcar.load(str(PAPER))


def test_names(paper):
    assert paper.name == "antiresonant_5dof"
    assert paper.case is None
    assert paper.outputs == ["T"]
    assert paper.inputs == ["road"]
    assert paper.n_free == 5
    assert paper.coordinates[-1] == "road"
    assert paper.params["ms"] == 454.0
    f = paper.sweep_hz
    assert len(f) == 2000 and f[0] == pytest.approx(0.1) and f[-1] == pytest.approx(1000)


def test_frf_agrees_with_the_cli(paper):
    doc = cli_json("frf", PAPER, "--format", "json")
    f = np.array(doc["frequency_hz"])
    h = paper.frf(f)
    assert h.dtype == np.complex128 and h.shape == (len(f), 1, 1)
    (r,) = doc["responses"]
    close(h[:, 0, 0], np.array(r["re"]) + 1j * np.array(r["im"]))
    # The default grid is the model's sweep.
    close(paper.frf(), h)


def test_poles_agree_with_the_cli(paper):
    doc = cli_json("poles", PAPER, "--format", "json")
    want = np.array([p["re"] + 1j * p["im"] for p in doc["poles"]])
    close(paper.poles(), want)


def test_zeros_agree_with_the_cli(paper):
    doc = cli_json("zeros", PAPER, "--output", "T", "--format", "json")
    want = np.array([z["re"] + 1j * z["im"] for z in doc["zeros"]])
    close(paper.zeros("T"), want)
    close(paper.zeros(), want)
    close(paper.zeros("T", "road"), want)


def test_modes_agree_with_the_cli(paper):
    doc = cli_json("modes", PAPER, "--format", "json")
    got = paper.modes()
    close(got["frequency_hz"], [m["frequency_hz"] for m in doc["modes"]])
    close(got["modal_mass"], [m["modal_mass"] for m in doc["modes"]])
    coords = got["coordinates"]
    for k, mode in enumerate(doc["modes"]):
        close(got["shape"][:, k], [mode["shape"][c] for c in coords])
        close(got["participation"][k], [mode["participation"]["road"]])


def test_matrices_agree_with_the_cli(paper):
    doc = cli_json("matrices", PAPER, "--format", "json")
    got = paper.matrices()
    assert got["coordinates"] == [c["name"] for c in doc["coordinates"]]
    assert got["kinds"] == [c["kind"] for c in doc["coordinates"]]
    assert got["n_free"] == doc["n_free"]
    close(got["M"].toarray(), doc["M"])
    close(got["C"].toarray(), doc["C"])
    k = got["K"].toarray()
    assert k.dtype == np.complex128
    close(k.real, doc["K_re"])
    close(k.imag, doc["K_im"])
    assert got["inputs"] == [i["name"] for i in doc["inputs"]]
    close(got["B"], np.array([i["column"] for i in doc["inputs"]]).T)


def test_the_frf_solves_the_assembled_matrices(paper):
    # Independently of the engine: Z(w) = K + i w C - w^2 M partitioned into free and
    # prescribed coordinates, Z_ff x = -Z_fp (a unit road displacement), T = x_body.
    mats = paper.matrices()
    n = mats["n_free"]
    m, c, k = (mats[x].toarray() for x in ("M", "C", "K"))
    body = mats["coordinates"].index("body")
    f = np.array([0.3, 1.0, 7.5, 40.0, 121.0, 300.0])
    h = paper.frf(f)[:, 0, 0]
    for fk, hk in zip(f, h):
        w = 2 * math.pi * fk
        z = k + 1j * w * c - w * w * m
        x = np.linalg.solve(z[:n, :n], -z[:n, n:] @ mats["B"][n:, 0])
        assert abs(hk - x[body]) <= 1e-9 * abs(x[body])


def test_one_mass_against_the_closed_form(tmp_path):
    # Base-excited mass on a spring and a damper: T = (k + i w c) / (k - w^2 m + i w c),
    # poles l = -zeta wn +- i wn sqrt(1 - zeta^2), one zero at s = -k / c.
    src = tmp_path / "one.qcar"
    src.write_text(
        "input base\nmass load = 2 kg\nspring s (base, load) k = 800 N/m\n"
        "damper d (base, load) c = 8 N*s/m\noutput T = load\n"
    )
    mdl = qcar.load(str(src))
    m, k, c = 2.0, 800.0, 8.0
    f = np.linspace(0.1, 10.0, 7)
    w = 2 * np.pi * f
    close(mdl.frf(f)[:, 0, 0], (k + 1j * w * c) / (k - w * w * m + 1j * w * c))
    wn, zeta = math.sqrt(k / m), c / (2 * math.sqrt(k * m))
    close(mdl.poles(), [complex(-zeta * wn, wn * math.sqrt(1 - zeta**2))])
    close(mdl.zeros(), [complex(-k / c, 0.0)])
    close(mdl.modes()["frequency_hz"], [wn / (2 * math.pi)])
    # The only peak of |T| is where d|T|^2/dw = 0: w^2 = (sqrt(1 + 8 zeta^2) - 1) wn^2 / (4 zeta^2).
    (peak,) = mdl.peaks()["peaks"]
    w_peak = wn * math.sqrt((math.sqrt(1 + 8 * zeta**2) - 1) / (4 * zeta**2))
    assert peak["frequency_hz"] == pytest.approx(w_peak / (2 * math.pi), rel=1e-9)


def test_cases_and_overrides(paper):
    by_case = qcar.load(str(PAPER), case="fig11")
    by_ref = qcar.load(f"{PAPER}@fig11")
    assert by_case.case == by_ref.case == "fig11"
    close(by_case.poles(), by_ref.poles())
    set_by_hand = qcar.load(str(PAPER), set={"alpha": 2.3, "mis": "0.05 kg", "beta": "4"})
    close(set_by_hand.poles(), by_case.poles())
    close(paper.with_params(alpha=2.3, mis="0.05 kg", beta=4).poles(), by_case.poles())
    assert set_by_hand.params["mis"] == 0.05


def test_study_agrees_with_the_cli_sweep():
    values = ["0.1 kg", "0.5 kg", "2 kg"]
    doc = cli_json("sweep", PAPER, "--param", "mis=0.1kg,0.5kg,2kg", "--format", "json")
    rows = qcar.study(str(PAPER), "mis", values)
    assert len(rows) == len(doc["rows"]) == 3
    for got, want in zip(rows, doc["rows"]):
        assert got["value"] == want["value"]
        for key in ("peaks", "notches"):
            assert len(got[key]) == len(want[key])
            for g, w in zip(got[key], want[key]):
                close(g["frequency_hz"], w["frequency_hz"])
                close(g["magnitude"], w["magnitude"])
                assert g["singular"] == w["singular"]
        poles = got["poles"]
        hz = np.abs(poles) / (2 * np.pi)
        order = np.argsort(hz, kind="stable")
        close(hz[order], [p["natural_frequency_hz"] for p in want["poles"]])
        close((-poles.real / np.abs(poles))[order], [p["zeta"] for p in want["poles"]])
        zeros = got["zeros"]
        oscillatory = np.sort(zeros.imag[zeros.imag > 1e-9 * np.abs(zeros)] / (2 * np.pi))
        close(oscillatory, want["zeros_hz"])


def test_peaks_agree_with_the_study(paper):
    (row,) = qcar.study(str(PAPER), "mis", ["0.5 kg"])
    got = paper.peaks("T")
    assert (got["output"], got["input"]) == ("T", "road")
    for key in ("peaks", "notches"):
        close([e["frequency_hz"] for e in got[key]], [e["frequency_hz"] for e in row[key]])


def test_compare_agrees_with_the_cli():
    doc = cli_json("compare", f"{PAPER}@fig8", f"{PAPER}@fig11", "--format", "json")
    got = qcar.compare(qcar.load(f"{PAPER}@fig8"), qcar.load(f"{PAPER}@fig11"))
    for key in ("better", "factor_bands"):
        assert len(got[key]) == len(doc[key])
        for g, w in zip(got[key], doc[key]):
            close(g, w)
    for key in ("max_ratio", "min_ratio"):
        close(got[key]["frequency_hz"], doc[key]["frequency_hz"])
        if doc[key]["ratio"] is None:
            assert got[key]["ratio"] in (0.0, math.inf)
        else:
            close(got[key]["ratio"], doc[key]["ratio"])


def test_a_typo_raises_the_rendered_diagnostic(tmp_path):
    src = tmp_path / "typo.qcar"
    src.write_text(
        "input road\nmass body = 10 kg\nsprng s (road, body) k = 1 kN/m\noutput T = body\n"
    )
    with pytest.raises(qcar.QcarError) as raised:
        qcar.load(str(src))
    message = str(raised.value)
    assert f"{src}:3:1" in message
    assert "unknown statement `sprng`" in message
    assert "did you mean `spring`?" in message
    assert "sprng s (road, body) k = 1 kN/m" in message
    # Exactly what the command prints (without colour).
    run = cli("check", src, check=False)
    assert run.returncode == 2
    assert message == run.stderr.rstrip("\n")


def test_bad_calls_raise_qcar_errors(paper):
    with pytest.raises(qcar.QcarError, match=r"set mis=3 kg/s: `mis` is in kg"):
        qcar.load(str(PAPER), set={"mis": "3 kg/s"})
    with pytest.raises(qcar.QcarError, match="unknown case `fig99`"):
        qcar.load(str(PAPER), case="fig99")
    with pytest.raises(qcar.QcarError, match="cannot read"):
        qcar.load(str(PAPER) + ".missing")
    with pytest.raises(qcar.QcarError, match="unknown output `X`"):
        paper.zeros("X")
    with pytest.raises(qcar.QcarError, match="not a frequency"):
        paper.frf([1.0, float("nan")])
    assert issubclass(qcar.QcarError, Exception)


def test_the_example_prints_what_it_says():
    example = ROOT / "examples" / "python" / "quarter_car.py"
    run = subprocess.run(
        [os.sys.executable, str(example)], capture_output=True, text=True, check=True
    )
    pasted = {line[2:].rstrip() for line in example.read_text().splitlines() if line.startswith("# ")}
    for line in run.stdout.splitlines():
        assert line.rstrip() in pasted, line


def test_the_readme_session_is_real(monkeypatch):
    import doctest

    text = (ROOT / "README.md").read_text()
    section = text.split("## Use from Python", 1)[1]
    block = section.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(ROOT)
    test = doctest.DocTestParser().get_doctest(block, {}, "README", "README.md", 0)
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    assert runner.failures == 0 and runner.tries >= 5


def test_tune_places_the_antiresonance_where_the_closed_form_says(paper):
    # wz = sqrt(kis / (mis alpha (alpha - 1))), kis = (1 + beta) k0: the lever mass that
    # puts the zero at 100 Hz.
    target_hz = 100.0
    p = paper.params
    kis = (1 + p["beta"]) * p["k0"]
    want = kis / ((2 * math.pi * target_hz) ** 2 * p["alpha"] * (p["alpha"] - 1))
    got = qcar.tune(paper, "mis", target_hz, output="T")
    assert got["value"] == pytest.approx(want, rel=1e-8)
    assert got["achieved_hz"] == pytest.approx(target_hz, rel=1e-9)
    tuned = paper.with_params(mis=f"{got['value']!r} kg")
    zeros = tuned.zeros("T")
    assert np.min(np.abs(np.abs(zeros) / (2 * np.pi) - target_hz)) <= 1e-8 * target_hz
    with pytest.raises(qcar.QcarError, match="unknown param `nope`"):
        qcar.tune(paper, "nope", target_hz)
