#!/bin/sh
# Re-runs every number in docs/safe-mode-design.md (about 10 min on one shared core).
set -e
cd "$(dirname "$0")"
[ -x venv/bin/python ] || { python3 -m venv venv && venv/bin/pip install -q numpy scipy matplotlib numba; }
PY="nice -n 10 venv/bin/python"
$PY check_design.py            # roots, K (Eq. 14), eigenvalues (Table 3)
$PY check_repro.py             # the measured far-SafeHold loss with today's SafeHold; RK4 vs DOP853
$PY facts.py                   # e-folding, energy levels, the saddle, safe dipoles
$PY must_show.py | tee must_show.txt          # the four must-show cases + near, old vs new (must_show.png)
$PY adapt.py | tee adapt.txt                  # constants follow FormationParams
$PY grace.py                   # Eq. 10 on the open-loop prediction: drift vs time under dispersion
$PY inward.py                  # inward-speed limit
$PY envelope.py 1.5 3000 > envelope_k1.5.txt  # grids rho x u1, theta1 x rate, theta2 x rate
$PY envelope.py 2.0 3000 > envelope_k2.0.txt
$PY mc.py campaign 400 3 ladder | tee mc_campaign.txt
$PY mc.py stress 400 2 ladder | tee mc_stress_ladder.txt
$PY mc.py stress 400 2 | tee mc_stress_fixed.txt
