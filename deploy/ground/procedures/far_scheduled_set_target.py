#!/usr/bin/env python3
"""At the far equilibrium, a set_target 0.7003 m time-tagged ahead_s (30 s) ahead:
accepted into the on-board schedule, not flown before its time, completed at it, and
then rho held within 0.1 mm of the new target for hold_s (60 s).

Needs a pair flying the far equilibrium in real time with [ground] tc_udp and tm_udp
pointed at this Yamcs (e.g. deploy/scenarios/ground-far-realtime.toml) for ahead_s +
hold_s + about 60 s (the reference's ramp and the settling): 150 s or more with the
defaults. `--set ahead_s=10 --set hold_s=20` shortens both.
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from fluxpin_ops import Procedure, StepFailed  # noqa: E402

TARGET_M = 0.7003
HOLD_M = 1e-4
PARAMS = {"ahead_s": 30.0, "hold_s": 60.0}


def run(p):
    ahead_s, hold_s = p.param("ahead_s"), p.param("hold_s")
    p.watch(["t_run_s", "mode", "rho_m", "rho_ref_m"])

    def far():
        ref = p.value("rho_ref_m")
        mode = p.value("mode")
        if mode != "regulate" or abs(ref - 0.7) > 0.01:
            raise StepFailed(f"mode {mode}, rho_ref {ref:.7g} m: not regulating the far equilibrium")
        return f"mode {mode}, rho_ref {ref:.7g} m"

    p.step("the pair regulates the far equilibrium", far)
    ref0 = p.value("rho_ref_m")
    at = {}

    def schedule():
        at["t"] = p.fsw_time_s() + ahead_s
        c = p.send_and_await_acceptance(
            "set_target", {"rho_m": TARGET_M, "rate_m_s": 0.0, "exec_time_s": at["t"]}
        )
        at["cmd"] = c
        return f"exec_time_s {at['t']:.3f}: {c.attributes.get('Verifier_Accepted_Status')}"

    p.step(f"set_target {TARGET_M} m scheduled {ahead_s:g} s ahead is accepted", schedule)
    p.step(
        "the reference holds until the command's time",
        lambda: p.hold_parameter(
            "rho_ref_m", lambda v: v == ref0, max(0.0, at["t"] - p.fsw_time_s() - 2.0), "unchanged"
        ),
    )
    p.step(
        "the command completes at its time",
        lambda: p.await_completion(at["cmd"], "set_target", ahead_s + 15.0),
    )

    def executed_on_time():
        # The first fsw_state whose reference moved is the cycle the command ran at.
        p.await_parameter("rho_ref_m", lambda v: v != ref0, 10.0, "moved")
        rows = p.packets_with("t_run_s", "rho_ref_m")
        i = next(k for k, r in enumerate(rows) if r["rho_ref_m"] != ref0)
        t, before = rows[i]["t_run_s"], rows[i - 1]["t_run_s"] if i else float("-inf")
        if not (before < at["t"] <= t):
            raise StepFailed(
                f"the reference moved at fsw time {t:.3f} s (cycle before {before:.3f} s), time tag {at['t']:.3f} s"
            )
        return f"moved at the cycle of fsw time {t:.3f} s, the first at or after {at['t']:.3f} s"

    p.step("it was flown at the first cycle at or after its time", executed_on_time)
    p.step(
        f"rho_ref reaches {TARGET_M} m",
        lambda: p.await_parameter("rho_ref_m", lambda v: abs(v - TARGET_M) < 1e-12, 60.0, f"= {TARGET_M}"),
    )
    near = lambda v: abs(v - TARGET_M) < HOLD_M  # noqa: E731
    # Settled first (half the band), so that the hold does not start on the approach.
    p.step(
        f"rho settles within {HOLD_M * 0.5e3:g} mm of the target",
        lambda: p.await_parameter(
            "rho_m", lambda v: abs(v - TARGET_M) < 0.5 * HOLD_M, 90.0, f"within {HOLD_M * 0.5e3:g} mm"
        ),
    )
    p.step(
        f"rho stays within {HOLD_M * 1e3:g} mm for {hold_s:g} s",
        lambda: p.hold_parameter("rho_m", near, hold_s, f"within {HOLD_M * 1e3:g} mm of {TARGET_M}"),
    )


Procedure.main(__doc__, run, PARAMS)
