#!/bin/sh
# Draws every figure of docs/tutorial.md with `qcar plot`. Run from the repository root:
#   sh docs/img/make.sh            (uses target/release/qcar; QCAR=... to use another)
set -eu
QCAR="${QCAR:-target/release/qcar}"
P=models/paper
O=docs/img

"$QCAR" plot $P/quarter_car_2dof.qcar -o $O/fig2_quarter_car_2dof.svg \
    --title "Fig. 2: 2-DOF quarter car, body / road"
"$QCAR" plot $P/quarter_car_2dof.qcar $P/quarter_car_4dof.qcar -o $O/fig4_tire_resonances.svg \
    --title "Fig. 4: 2-DOF and 4-DOF (tire internal resonances)"
"$QCAR" plot $P/lever_isolator_sdof.qcar $P/sdof.qcar -o $O/fig6_lever_isolator.svg \
    --title "Fig. 6: lever isolator vs plain SDOF (frequency = r)"
"$QCAR" plot $P/lever_isolator_sdof.qcar $P/sdof.qcar --kind bode -o $O/bode_lever.svg \
    --title "Bode: lever isolator vs plain SDOF"
for c in 8 9 10 11; do
    "$QCAR" plot $P/quarter_car_4dof.qcar $P/antiresonant_5dof.qcar@fig$c \
        -o $O/fig${c}_antiresonant.svg \
        --title "Fig. $c: 4-DOF car vs antiresonant 5-DOF (case fig$c)"
done
"$QCAR" plot $P/antiresonant_5dof.qcar@fig8 $P/quarter_car_4dof.qcar --kind polezero \
    -o $O/polezero_fig8.svg --title "Poles and zeros: 5-DOF fig8 vs 4-DOF"
"$QCAR" plot $P/quarter_car_4dof.qcar $P/antiresonant_5dof.qcar@fig11 \
    --param beta=4,14.754,100 -o $O/study_beta.svg \
    --title "Beyond the paper: beta for a 6.77 dB ride limit (fig11 lever)"
