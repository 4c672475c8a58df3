"""The frozen-image truth's environment against Basilisk: drag (with J2) on the centre of mass.

Flies the case of plant-sim's `environment` conventions with Basilisk (PyPI `bsk` 2.12),
a propagator no one here wrote, and writes the centre-of-mass trajectory as the golden
CSVs `plant-sim/src/frozen_image/testdata/basilisk_drag_e{ECC}.csv`, which the test
`basilisk_drag_orbit_agrees` of `plant-sim/src/frozen_image/validation.rs` flies against.

The case: mu 3.986004418e14 m^3/s^2, R 6378137 m, J2 1.08262668e-3 (EGM96), the centre
of mass at perigee (600 km) on the inertial x axis (the ascending node), speed
sqrt(mu (1 + e) / r_p) along (0, cos i, sin i), i = 51.6 deg; e = 0 and e = 0.01.
Drag: the formation's two identical spheres (100 kg, radius 0.3 m, Cd 2.2, A = pi 0.3^2)
fly as one body of 200 kg with Cd 2.2 and area 2 A (the sum of their forces on the sum
of their masses: plant-sim's centre of mass takes the mass-weighted mean of the two
accelerations, which for identical craft a few metres apart differs from this by
(|rho| / H)^2, below 1e-8 of the drag); exponential density
rho_ref exp(-(|r| - R - h_ref) / H) with rho_ref = DENSITY at h_ref = 600 km, H = 70 km,
spherical altitude (Basilisk's exponentialAtmosphere: baseDensity rho_ref exp(h_ref / H)
at altitude 0); velocity relative to an atmosphere turning at 7.2921159e-5 rad/s about
the inertial z axis (Basilisk's zeroWindModel with that planet rate: v_air = omega x r).

What Basilisk does not do as plant-sim's conventions say: it holds the density and the
air velocity over each task step (dragDynamicEffector: "conditions are held
piecewise-constant over an integration step"), where plant-sim evaluates them
continuously. The error is first order in the task step; this script writes Basilisk at
STEP_S, flies it at 2 STEP_S too and prints the difference (the error at STEP_S is about
that much again), and also flies the case with scipy's DOP853 (rtol 1e-12) in Cartesian
inertial coordinates written from the conventions above (a second formulation, drag
evaluated continuously), printing Basilisk's distance from it, the drag effect (the same
case without drag) and the atmosphere's turning (the same case with a still atmosphere).
Measured (2026-12-24): step doubling 1.8e-5 m (e = 0) and 6.0e-5 m (e = 0.01); Basilisk
against DOP853 1.1e-5 m and 6.7e-5 m; drag effect 15.0 m and 11.4 m; still air 1.3 m
and 1.0 m.

The wheel ships no gravity data: the J2-only field is written here as j2_orbit.py does.

Run: python3 -m venv V && V/bin/pip install bsk==2.12.* scipy && \
     V/bin/python drag_orbit.py OUT_DIR   (writes OUT_DIR/basilisk_drag_e0.csv, ..._e0.01.csv)
"""

import math
import os
import sys

import numpy as np
from Basilisk.architecture import messaging
from Basilisk.simulation import (
    dragDynamicEffector,
    exponentialAtmosphere,
    spacecraft,
    svIntegrators,
    zeroWindModel,
)
from Basilisk.utilities import SimulationBaseClass, macros
from scipy.integrate import solve_ivp

# The same J2-only field file as the J2 check (this directory is on sys.path when a
# script here runs).
from j2_orbit import add_j2_earth, gravity_file

MU = 3.986004418e14
R_EQ = 6378137.0
J2 = 1.08262668e-3
ALT = 600e3
INC_DEG = 51.6
OMEGA_E = 7.2921159e-5
DENSITY = 1e-11  # kg/m^3 at ALT: large, so that drag moves the orbit far beyond the tolerance
SCALE_H = 70e3
CD = 2.2
AREA = 2.0 * math.pi * 0.3**2  # both spheres
MASS = 200.0  # both craft
DURATION_S = 3000.0
SAMPLE_S = 60.0
STEP_S = 0.025
CASES = [0.0, 0.01]


def initial(ecc):
    r_p = R_EQ + ALT
    v_p = math.sqrt(MU * (1.0 + ecc) / r_p)
    i = math.radians(INC_DEG)
    return np.array([r_p, 0.0, 0.0]), np.array([0.0, v_p * math.cos(i), v_p * math.sin(i)])


def basilisk(ecc, grav_path, step_s):
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("p")
    proc.addTask(sim.CreateNewTask("t", macros.sec2nano(step_s)))
    sc = spacecraft.Spacecraft()
    sc.ModelTag = "com"
    sc.hub.mHub = MASS
    sc.hub.IHubPntBc_B = [[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]]
    integ = svIntegrators.svIntegratorRKF78(sc)
    integ.relTol = 1e-13
    integ.absTol = 1e-9
    sc.setIntegrator(integ)
    add_j2_earth(sc, grav_path)

    # The planet at the origin with its frame the inertial one (no SPICE).
    planet = messaging.SpicePlanetStateMsgPayload()
    planet.PositionVector = [0.0, 0.0, 0.0]
    planet.J20002Pfix = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    planet_msg = messaging.SpicePlanetStateMsg().write(planet)

    atmo = exponentialAtmosphere.ExponentialAtmosphere()
    atmo.ModelTag = "atmo"
    atmo.planetRadius = R_EQ
    atmo.scaleHeight = SCALE_H
    atmo.baseDensity = DENSITY * math.exp(ALT / SCALE_H)
    atmo.planetPosInMsg.subscribeTo(planet_msg)
    atmo.addSpacecraftToModel(sc.scStateOutMsg)

    wind = zeroWindModel.ZeroWindModel()
    wind.ModelTag = "wind"
    wind.setPlanetOmega_N([0.0, 0.0, OMEGA_E])
    wind.planetPosInMsg.subscribeTo(planet_msg)
    wind.addSpacecraftToModel(sc.scStateOutMsg)

    drag = dragDynamicEffector.DragDynamicEffector()
    drag.ModelTag = "drag"
    drag.coreParams.projectedArea = AREA
    drag.coreParams.dragCoeff = CD
    drag.coreParams.comOffset = [0.0, 0.0, 0.0]
    drag.atmoDensInMsg.subscribeTo(atmo.envOutMsgs[0])
    drag.windVelInMsg.subscribeTo(wind.envOutMsgs[0])
    sc.addDynamicEffector(drag)

    # Higher priority runs first: the atmosphere and the air velocity from the state at the
    # step's start, the drag effector reads them, then the spacecraft integrates the step.
    sim.AddModelToTask("t", atmo, 30)
    sim.AddModelToTask("t", wind, 30)
    sim.AddModelToTask("t", drag, 20)
    sim.AddModelToTask("t", sc, 10)

    r0, v0 = initial(ecc)
    sc.hub.r_CN_NInit = [[x] for x in r0]
    sc.hub.v_CN_NInit = [[x] for x in v0]
    rec = sc.scStateOutMsg.recorder(macros.sec2nano(SAMPLE_S))
    dens = atmo.envOutMsgs[0].recorder(macros.sec2nano(SAMPLE_S))
    sim.AddModelToTask("t", rec)
    sim.AddModelToTask("t", dens)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(DURATION_S))
    sim.ExecuteSimulation()
    t = np.array([int(ns) / 1e9 for ns in rec.times()])
    return t, np.array(rec.r_BN_N), np.array(rec.v_BN_N), np.array(dens.neutralDensity)


def second_formulation(ecc, t_eval, density=DENSITY, omega_e=OMEGA_E):
    """Point mass, central + J2 + drag in inertial Cartesian coordinates, DOP853."""
    k = 0.5 * CD * AREA / MASS

    def rhs(_t, s):
        r, v = s[:3], s[3:]
        rn = math.sqrt(r @ r)
        a = -MU / rn**3 * r
        zz = 5.0 * r[2] ** 2 / rn**2
        f = -1.5 * J2 * MU * R_EQ**2 / rn**5
        a = a + f * np.array([r[0] * (1.0 - zz), r[1] * (1.0 - zz), r[2] * (3.0 - zz)])
        if density > 0.0:
            v_rel = v - np.cross([0.0, 0.0, omega_e], r)
            rho = density * math.exp(-(rn - R_EQ - ALT) / SCALE_H)
            a = a - k * rho * math.sqrt(v_rel @ v_rel) * v_rel
        return np.concatenate([v, a])

    r0, v0 = initial(ecc)
    sol = solve_ivp(
        rhs, (0.0, t_eval[-1]), np.concatenate([r0, v0]), method="DOP853",
        t_eval=t_eval, rtol=1e-12, atol=1e-9,
    )
    return sol.y[:3].T, sol.y[3:].T


def max_dist(a, b):
    return float(np.max(np.linalg.norm(a - b, axis=1)))


def main(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    grav_path = os.path.join(out_dir, "j2only.grav.csv")
    gravity_file(grav_path)
    for ecc in CASES:
        t, r, v, rho = basilisk(ecc, grav_path, STEP_S)
        _, r_coarse, _, _ = basilisk(ecc, grav_path, 2.0 * STEP_S)
        r_ref, v_ref = second_formulation(ecc, t)
        r_nodrag, _ = second_formulation(ecc, t, density=0.0)
        r_still, _ = second_formulation(ecc, t, omega_e=0.0)
        name = f"basilisk_drag_e{ecc:g}.csv"
        with open(os.path.join(out_dir, name), "w") as f:
            f.write("t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s\n")
            for k in range(len(t)):
                f.write(",".join(repr(float(x)) for x in [t[k], *r[k], *v[k]]) + "\n")
        print(
            f"e = {ecc:g}: wrote {name}, {len(t)} rows (Basilisk RKF78 rtol 1e-13, task step {STEP_S} s);"
            f" density {rho.min():.3e} .. {rho.max():.3e} kg/m^3\n"
            f"  Basilisk task step {2.0 * STEP_S} s vs {STEP_S} s: {max_dist(r_coarse, r):.3e} m\n"
            f"  Basilisk vs DOP853 second formulation: {max_dist(r, r_ref):.3e} m,"
            f" {max_dist(v, v_ref):.3e} m/s\n"
            f"  drag effect (DOP853 without drag): {max_dist(r_ref, r_nodrag):.3e} m;"
            f" a still atmosphere instead: {max_dist(r_ref, r_still):.3e} m",
            file=sys.stderr,
        )


if __name__ == "__main__":
    main(sys.argv[1])
