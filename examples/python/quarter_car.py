

# %% [markdown]
# # The 2-DOF quarter car from Python
#
# Notebook-style (`# %%` cells: run it in VS Code, Jupyter with jupytext, or as a
# script). Install the module first: `pip install ./crates/qcar-py` from the repository's
# root. Frequencies are Hz (`freqs_hz`, `frequency_hz`), poles and zeros rad/s.
# The output of each cell, as printed by `python examples/python/quarter_car.py`, is
# pasted below it.

# %%
from pathlib import Path

import numpy as np

import qcar

MODEL = Path(__file__).resolve().parents[2] / "models" / "paper" / "quarter_car_2dof.qcar"
car = qcar.load(str(MODEL))
print(car)
print("outputs", car.outputs, "inputs", car.inputs)
# <qcar.Model quarter_car_2dof: 2 free coordinates, outputs ["T"], inputs ["road"]>
# outputs ['T'] inputs ['road']

# %% The transmissibility |T| = |x_body / y_road| at a few frequencies (Hz).
freqs_hz = np.array([0.5, 1.0, 2.0, 9.5, 50.0])
T = car.frf(freqs_hz)  # complex, shaped (frequency, output, input)
for f, t in zip(freqs_hz, T[:, 0, 0]):
    print(f"{f:6.1f} Hz  |T| = {abs(t):.6f}  phase = {np.degrees(np.angle(t)):8.3f} deg")
#    0.5 Hz  |T| = 1.267056  phase =   -4.221 deg
#    1.0 Hz  |T| = 2.094480  phase =  -49.539 deg
#    2.0 Hz  |T| = 0.602412  phase = -113.432 deg
#    9.5 Hz  |T| = 0.107264  phase = -174.030 deg
#   50.0 Hz  |T| = 0.000625  phase =   98.213 deg

# %% Poles (rad/s): the damped natural frequencies 1.02 Hz and 9.50 Hz of the paper.
for p in car.poles():
    zeta = -p.real / abs(p)
    print(f"s = {p:.4f} rad/s   {p.imag / (2 * np.pi):.3f} Hz damped, zeta = {zeta:.3f}")
# s = -1.9866+6.4123j rad/s   1.021 Hz damped, zeta = 0.296
# s = -24.6654+59.6678j rad/s   9.496 Hz damped, zeta = 0.382

# %% Zeros of T / road (rad/s): the suspension's k/c corner, no antiresonance.
print(car.zeros("T", "road"))
# [-10.+0.j]

# %% Undamped modes (Hz) and the refined resonance peak of |T|.
modes = car.modes()
print("modes (Hz):", np.round(modes["frequency_hz"], 4))
peak = car.peaks("T")["peaks"][0]
print(f"peak |T| = {peak['magnitude']:.4f} ({peak['db']:.2f} dB) at {peak['frequency_hz']:.4f} Hz")
# modes (Hz): [ 1.0439 10.5171]
# peak |T| = 2.0945 (6.42 dB) at 1.0019 Hz

# %% A small study: the suspension stiffness. Per value, the poles and the peaks.
for row in qcar.study(str(MODEL), "ks", ["15 kN/m", "22 kN/m", "30 kN/m"]):
    body = row["poles"][0]
    print(
        f"ks = {row['value'] / 1e3:4.0f} kN/m: body pole {abs(body) / (2 * np.pi):.3f} Hz, "
        f"peak |T| = {row['peaks'][0]['magnitude']:.3f} at {row['peaks'][0]['frequency_hz']:.3f} Hz"
    )
# ks =   15 kN/m: body pole 0.901 Hz, peak |T| = 1.765 at 0.818 Hz
# ks =   22 kN/m: body pole 1.068 Hz, peak |T| = 2.095 at 1.002 Hz
# ks =   30 kN/m: body pole 1.219 Hz, peak |T| = 2.480 at 1.167 Hz

# %% Softer and stiffer: where is the soft car better (|T_soft| < |T_stiff|)?
soft = car.with_params(ks="15 kN/m")
stiff = car.with_params(ks="30 kN/m")
bands = qcar.compare(soft, stiff)["better"]
print("soft is better on", [(round(lo, 3), round(hi, 3)) for lo, hi in bands], "Hz")
# soft is better on [(0.848, 4.955), (9.909, 1000.0)] Hz

# %% The assembled matrices (scipy.sparse, over every coordinate, free ones first).
m = car.matrices()
print(m["coordinates"], "n_free =", m["n_free"])
print(m["K"].toarray().real)
# ['wheel', 'body', 'road'] n_free = 2
# [[ 198000.  -22000. -176000.]
#  [ -22000.   22000.       0.]
#  [-176000.       0.  176000.]]

# %% Errors carry the rendered diagnostic, as the `qcar` command prints it.
import tempfile

typo = Path(tempfile.mkdtemp()) / "typo.qcar"
typo.write_text("input road\nmass body = 454 kg\nsprng s (road, body) k = 22 kN/m\n")
try:
    qcar.load(str(typo))
except qcar.QcarError as e:
    print(str(e).replace(str(typo.parent), "/tmp"))
try:
    car.with_params(ks="22 kg")
except qcar.QcarError as e:
    print(e)
# Error: unknown statement `sprng`
#    ╭─[ /tmp/typo.qcar:3:1 ]
#    │
#  3 │ sprng s (road, body) k = 22 kN/m
#    │ ──┬──
#    │   ╰──── unknown statement `sprng`
#    │
#    │ Help: did you mean `spring`?
# ───╯
# error: set ks=22 kg: `ks` is in N/m (a stiffness), but this value is in kg (give the value in N/m)
