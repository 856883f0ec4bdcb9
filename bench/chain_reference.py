#!/usr/bin/env python3
# Usage: python3 bench/chain_reference.py FREQ_HZ... (needs mpmath). Compare with
#   qcar frf models/tire/quarter_car_chain_tire.qcar --set N=99999 --points 200 --format csv
# Independent reference for T = body / road of models/tire/quarter_car_chain_tire.qcar
# at N = 99999, from the element data (not the assembled matrices), in 40-digit mpmath:
# the chain is solved by transfer of the dynamic compliance from the body end.
import mpmath as mp, sys
mp.mp.dps = 40
N = 99999
ms, mus, ktr, gamma, ks, cs = mp.mpf(454), mp.mpf('45.4'), mp.mpf(176000), mp.mpf('0.1'), mp.mpf(22000), mp.mpf(2200)
def T(f):
    w = 2*mp.pi*mp.mpf(f)
    kseg = N*ktr*(1+1j*gamma)
    mt = mp.mpf('0.04')*mus/(N-1)
    mw = mp.mpf('0.96')*mus
    # body: force from susp on body: (ks + i w cs)(xw - xb) = -w^2 ms xb  -> xb = H xw
    zs = ks + 1j*w*cs
    H = zs/(zs - w*w*ms)
    # dynamic stiffness seen at the wheel looking up: S_w = zs (1 - H)  (force per xw)
    S = zs*(1-H) - w*w*mw   # wheel mass included
    # go down the chain: node j above spring s: force balance: kseg (x_below - x) = S x
    # x = kseg/(kseg + S) x_below ; stiffness seen at node below (with its mass) = kseg*S/(kseg+S) - w^2 mt
    ratio = mp.mpf(1)   # x_wheel / x_current_bottom
    # spring s[N] joins m[N-1] and wheel
    g = kseg/(kseg+S); ratio = g; Sb = kseg*S/(kseg+S)
    for i in range(N-1, 0, -1):
        S2 = Sb - w*w*mt        # node m[i] with its mass
        g = kseg/(kseg+S2)      # x_m[i] / x_below
        ratio *= g
        Sb = kseg*S2/(kseg+S2)
    return H*ratio              # xb / road
for f in sys.argv[1:]:
    print(f, mp.nstr(T(f), 20))
