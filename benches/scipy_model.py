#!/usr/bin/env python3
"""The tail-body model of rig-model (eq. 7 as derived, the piecewise-linear
motor of Fig. 5, Coulomb sliding friction of eq. 11) written again for
scipy.integrate.solve_ivp, to time rig against the SciPy a lab would use.

Reads the same fixture files as rig (fixtures/robots/taylroach.toml and its
motor), integrates the 150 ms free-fall flick and a 150 ms flick sliding on
mu = 0.1, and prints JSON: for each trial, its high-accuracy result, and the
loosest rtol (with atol scaled to match) whose result is within the given
relative tolerance of the reference rig hands in, with its median wall time.

Usage: scipy_model.py ROBOT.toml TOLERANCE REF_FREEFALL_DEG REF_FRICTION_DEG
"""
import json, math, statistics, sys, time, tomllib
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

G = 9.80665
RPM = 2 * math.pi / 60


def load(robot_path):
    robot = tomllib.loads(Path(robot_path).read_text())
    motor = tomllib.loads((Path(robot_path).parent / robot["motor"]).read_text())
    b, t, d, c = robot["body"], robot["tail"], robot["drivetrain"], motor["curve"]
    p = dict(
        body_mass=b["mass_g"] * 1e-3, inertia=b["yaw_inertia_g_cm2"] * 1e-7,
        b=b["length_cm"] * 0.5e-2, a=b["width_cm"] * 0.5e-2,
        l=t["length_cm"] * 1e-2, end=t["end_mass_g"] * 1e-3, spar=t["spar_mass_g"] * 1e-3,
        stop_max=t["range_deg"][1] * math.pi / 180,
        gain=d["gear_ratio"] * d["efficiency"], ratio=d["gear_ratio"],
        plateau=c["plateau_torque_mNm"] * 1e-3, knee=c["knee_speed_rpm"] * RPM, no_load=c["no_load_speed_rpm"] * RPM,
    )
    p["m_t"] = p["end"] + p["spar"] / 3
    p["m_b"] = p["body_mass"] + p["spar"] * 2 / 3
    total = p["body_mass"] + p["end"] + p["spar"]
    p["k"] = p["m_b"] * p["m_t"] / total
    p["friction_arm"] = total * G * math.hypot(p["b"], p["a"])
    return p


def rhs_factory(p, mu):
    k, b, l, ib = p["k"], p["b"], p["l"], p["inertia"]
    m11, m22 = ib + k * b * b, k * l * l
    slope = p["plateau"] / (p["no_load"] - p["knee"])
    friction = mu * p["friction_arm"]

    def rhs(_t, x):
        theta, phi, wt, wp = x
        psi = theta - phi
        s, cpsi = math.sin(psi), math.cos(psi)
        m12 = k * b * l * cpsi
        # Full positive effort: speed along the drive is the gear ratio times
        # the tail's rate relative to the body.
        speed = p["ratio"] * (wp - wt)
        torque = p["gain"] * min(max(slope * (p["no_load"] - speed), 0.0), p["plateau"])
        # Sliding negatively throughout (the reaction turns the body that
        # way from the first instant), so friction acts positively.
        f1 = -torque + (friction if mu > 0 else 0.0) - k * b * l * s * wp * wp
        f2 = torque + k * b * l * s * wt * wt
        det = m11 * m22 - m12 * m12
        return [wt, wp, (m22 * f1 - m12 * f2) / det, (m11 * f2 - m12 * f1) / det]

    return rhs


def flick(p, mu, rtol):
    x0 = [0.0, -p["stop_max"], 0.0, 0.0]  # body at 0, tail at its upper stop (psi = +stop)
    sol = solve_ivp(rhs_factory(p, mu), (0.0, 0.150), x0, method="DOP853", rtol=rtol, atol=rtol * 1e-3)
    return -sol.y[0, -1] / 0.150 * 180 / math.pi  # mean yaw rate in the turn's direction, deg/s


def timed(p, mu, rtol, repeats=15):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        value = flick(p, mu, rtol)
        times.append(time.perf_counter() - t0)
    return value, statistics.median(times), min(times), max(times)


def main():
    robot, tolerance = sys.argv[1], float(sys.argv[2])
    refs = {"free_fall": (0.0, float(sys.argv[3])), "friction_0.1": (0.1, float(sys.argv[4]))}
    p = load(robot)
    out = {"scipy": __import__("scipy").__version__, "numpy": np.__version__, "method": "DOP853", "tolerance": tolerance}
    for name, (mu, rig_ref) in refs.items():
        own_ref = flick(p, mu, 1e-13)
        chosen = None
        for rtol in [1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 1e-9, 1e-10]:
            if abs(flick(p, mu, rtol) - rig_ref) <= tolerance * abs(rig_ref):
                chosen = rtol
                break
        entry = {"reference_deg_s": own_ref, "rig_reference_deg_s": rig_ref}
        if chosen is None:
            entry["error"] = "no rtol down to 1e-10 met the tolerance"
        else:
            value, median, lo, hi = timed(p, mu, chosen)
            entry.update(rtol=chosen, result_deg_s=value, median_s=median, min_s=lo, max_s=hi)
        out[name] = entry
    print(json.dumps(out))


if __name__ == "__main__":
    main()
