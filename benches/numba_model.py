#!/usr/bin/env python3
"""The tail-body model of rig-model (the same equations as benches/gsl_model.c
and benches/scipy_model.py) for scipy.integrate.odeint (LSODA) with the
right-hand side compiled by numba: the fastest SciPy set-up a lab would pick.
Timed by benches/model_vs_scipy.rs beside rig and GSL, on the same parameters
(handed in by rig, so the three integrate one system).

For each trial it finds the loosest rtol (atol = rtol / 1000) whose mean yaw
rate lies within TOLERANCE of the reference rig hands in, then times BATCH
flicks at it, REPEATS times. The first call compiles the right-hand side;
it is not timed. Prints one JSON object.

Usage: numba_model.py P1 ... P11 TOLERANCE REF_FREEFALL REF_FRICTION BATCH REPEATS
"""
import json, math, statistics, sys, time

import numba
import numpy as np
import scipy
from scipy.integrate import odeint


def make_rhs(plateau, knee, no_load, gain, ratio, k, b, l, inertia, friction):
    m11, m22 = inertia + k * b * b, k * l * l
    slope = plateau / (no_load - knee)

    @numba.njit(cache=False)
    def rhs(x, _t):
        wt, wp = x[2], x[3]
        psi = x[0] - x[1]
        s, c = math.sin(psi), math.cos(psi)
        m12 = k * b * l * c
        line = slope * (no_load - ratio * (wp - wt))
        torque = gain * min(max(line, 0.0), plateau)
        f1 = -torque + friction - k * b * l * s * wp * wp
        f2 = torque + k * b * l * s * wt * wt
        det = m11 * m22 - m12 * m12
        out = np.empty(4)
        out[0] = wt
        out[1] = wp
        out[2] = (m22 * f1 - m12 * f2) / det
        out[3] = (m11 * f2 - m12 * f1) / det
        return out

    return rhs


def main():
    p = [float(v) for v in sys.argv[1:12]]
    plateau, knee, no_load, gain, ratio, k, b, l, inertia, arm, stop_max = p
    tolerance = float(sys.argv[12])
    refs = {"free_fall": (0.0, float(sys.argv[13])), "friction_0.1": (0.1, float(sys.argv[14]))}
    batch, repeats = int(sys.argv[15]), int(sys.argv[16])
    x0 = np.array([0.0, -stop_max, 0.0, 0.0])
    times_out = np.array([0.0, 0.150])
    out = {"scipy": scipy.__version__, "numba": numba.__version__, "numpy": np.__version__, "method": "odeint (LSODA)", "trials": {}}
    for name, (mu, rig_ref) in refs.items():
        rhs = make_rhs(plateau, knee, no_load, gain, ratio, k, b, l, inertia, mu * arm)
        rhs(x0, 0.0)  # compile

        def flick(rtol):
            y = odeint(rhs, x0, times_out, rtol=rtol, atol=rtol * 1e-3, mxstep=100000)
            return -y[-1, 0] / 0.150 * 180 / math.pi

        entry = {"reference_deg_s": flick(1e-13)}
        chosen = None
        for rtol in [1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 1e-10, 1e-11, 1e-12]:
            if abs(flick(rtol) - rig_ref) <= tolerance * abs(rig_ref):
                chosen = rtol
                break
        if chosen is None:
            entry["error"] = "no rtol down to 1e-12 met the tolerance"
        else:
            samples = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                for _ in range(batch):
                    value = flick(chosen)
                samples.append((time.perf_counter() - t0) / batch)
            entry.update(rtol=chosen, result_deg_s=value, median_s=statistics.median(samples), min_s=min(samples), max_s=max(samples))
        out["trials"][name] = entry
    print(json.dumps(out))


if __name__ == "__main__":
    main()
