"""The frozen-image truth's environment against Basilisk: J2 orbit of the centre of mass.

Flies the case of plant-sim's `environment` conventions with Basilisk (PyPI `bsk`),
a propagator no one here wrote, and writes its centre-of-mass trajectory as the golden
CSV `plant-sim/src/frozen_image/testdata/basilisk_j2_e0.001.csv`, which the test
`basilisk_j2_orbit_agrees` of `plant-sim/src/frozen_image/validation.rs` flies against.

The case: mu 3.986004418e14 m^3/s^2, R 6378137 m, J2 1.08262668e-3 (EGM96), the
centre of mass at perigee (600 km) on the inertial x axis (the ascending node), speed
sqrt(mu (1 + e) / r_p) along (0, cos i, sin i), e = 0.001, i = 51.6 deg; no drag.
The planet frame is the inertial frame (no SPICE: J2 is zonal, the spin does not enter).

The wheel ships no gravity data: the J2-only field is written here in the JPL format
Basilisk reads (first row R, mu, sigma_mu, degree, order, normalized, ref lon, ref lat;
then degree, order, C, S, fully normalized: C20 = -J2 / sqrt(5)).

Run: python3 -m venv V && V/bin/pip install bsk==2.12.* && V/bin/python j2_orbit.py OUT.csv
"""

import math
import sys

import numpy as np
from Basilisk.simulation import spacecraft, svIntegrators
from Basilisk.utilities import SimulationBaseClass, macros, simIncludeGravBody

MU = 3.986004418e14
R_EQ = 6378137.0
J2 = 1.08262668e-3
ALT = 600e3
ECC = 1e-3
INC_DEG = 51.6
DURATION_S = 3000.0
SAMPLE_S = 60.0


def gravity_file(path):
    c20 = -J2 / math.sqrt(5.0)
    rows = [
        f"{R_EQ!r},{MU!r},0.0,2,2,1,0.0,0.0",
        "0,0,1.0,0.0,0.0,0.0",
        "1,0,0.0,0.0,0.0,0.0",
        "1,1,0.0,0.0,0.0,0.0",
        f"2,0,{c20!r},0.0,0.0,0.0",
        "2,1,0.0,0.0,0.0,0.0",
        "2,2,0.0,0.0,0.0,0.0",
    ]
    with open(path, "w") as f:
        f.write("\n".join(rows) + "\n")


def add_j2_earth(sc, grav_path):
    """The central body of both checks: the Earth of MU and R_EQ, the J2-only field file."""
    factory = simIncludeGravBody.gravBodyFactory()
    earth = factory.createEarth()
    earth.isCentralBody = True
    earth.mu = MU
    earth.radEquator = R_EQ
    earth.useSphericalHarmonicsGravityModel(grav_path, 2)
    factory.addBodiesTo(sc)


def main(out):
    grav_path = out + ".grav.csv"
    gravity_file(grav_path)
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("p")
    step_ns = macros.sec2nano(1.0)
    proc.addTask(sim.CreateNewTask("t", step_ns))
    sc = spacecraft.Spacecraft()
    sc.ModelTag = "com"
    integ = svIntegrators.svIntegratorRKF78(sc)
    integ.relTol = 1e-13
    integ.absTol = 1e-9
    sc.setIntegrator(integ)
    sim.AddModelToTask("t", sc)
    add_j2_earth(sc, grav_path)
    r_p = R_EQ + ALT
    v_p = math.sqrt(MU * (1.0 + ECC) / r_p)
    i = math.radians(INC_DEG)
    sc.hub.r_CN_NInit = [[r_p], [0.0], [0.0]]
    sc.hub.v_CN_NInit = [[0.0], [v_p * math.cos(i)], [v_p * math.sin(i)]]
    rec = sc.scStateOutMsg.recorder(macros.sec2nano(SAMPLE_S))
    sim.AddModelToTask("t", rec)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(DURATION_S))
    sim.ExecuteSimulation()
    t = [int(ns) / 1e9 for ns in rec.times()]
    r = rec.r_BN_N
    v = rec.v_BN_N
    with open(out, "w") as f:
        f.write("t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s\n")
        for k in range(len(t)):
            f.write(",".join(repr(float(x)) for x in [t[k], *r[k], *v[k]]) + "\n")
    print(f"wrote {out}: {len(t)} rows, Basilisk RKF78 rtol 1e-13, J2 only", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1])
