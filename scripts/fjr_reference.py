#!/usr/bin/env python3
"""Python reference of the FJR iSMH closed loop of the paper's simulation 1.

Used by `cargo run --release --example peers` to compare the Rust framework with a
NumPy RK4 loop and SciPy's `solve_ivp` (RK45) on the same closed loop (spec §4, §8):

* plant m = 1.0001, k = 100, J = 0.02, g = 9.81, zero initial state;
* reference q_d = sin 3t; w_m = square wave (amplitude 1, 1 rad/s, MATLAB phase);
  w_u = sin t;
* iSMH gains k_pc = 50, k_dc = 5, k_pf = 10, k_df = 1, beta4 = 5, beta6 = 100,
  Gamma = 0.05, D = (0 0 0 1), nominal derivative model, the ISM integral zeta carried
  as a fifth state component;
* `rk4`: the corrected sign law u1 = -Gamma sgn((DB)^T s), classical RK4 with t = i*h,
  the figures of merit accumulated like ismh/src/metrics.rs (trapezoid over every step
  of x1^2 from a controller evaluation at every step end): rms_x1 = sqrt(ISE/T);
* `rk45`: the smooth law u1 = -Gamma tanh((DB)^T s / width) (so an adaptive step size
  does not collapse), `solve_ivp(method="RK45", rtol, atol)`;
* `rk45 --sliding`: the sign law itself with `--gamma` (e.g. 1.5, above its bound: the
  loop slides from t = 0), as a Python user would integrate it; `solve_ivp` collapses on
  the discontinuity, so the run stops after `--wall-limit` seconds and reports how far
  it got (`t_reached`).

Prints one JSON object: {"rk4": {...}, "rk45": {...}}, with wall-clock
(`time.perf_counter`) and thread CPU (`time.thread_time`) seconds.
"""

import argparse
import json
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

M, K, J, G = 1.0001, 100.0, 0.02, 9.81
K_PC, K_DC, K_PF, K_DF = 50.0, 5.0, 10.0, 1.0
BETA4, BETA6 = 5.0, 100.0
GAMMA = 0.05
VOLTS_PER_NM = 1.0 / (0.119 * 100.0)
TWO_PI = 2.0 * math.pi


def square(t):
    r = t - math.floor(t / TWO_PI) * TWO_PI
    return 1.0 if r < math.pi else -1.0


def sign(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def control(t, y, x4_start, law):
    """Errors (x1..x4), s, and (tau, zeta_dot) at (t, y)."""
    q, q_dot, theta, theta_dot, zeta = y[0], y[1], y[2], y[3], y[4]
    s3, c3 = math.sin(3.0 * t), math.cos(3.0 * t)
    qd, qd1, qd2, qd3, qd4 = s3, 3.0 * c3, -9.0 * s3, -27.0 * c3, 81.0 * s3
    sin_q, cos_q = math.sin(q), math.cos(q)
    q_ddot = (-G * sin_q - K * (q - theta)) / M
    q_dddot = (-G * cos_q * q_dot - K * (q_dot - theta_dot)) / M
    x1 = qd - q
    x2 = qd1 - q_dot
    x2_dot = qd2 - q_ddot
    x2_ddot = qd3 - q_dddot
    theta_d = q + (G * sin_q + M * qd2 + K_PC * x1 + K_DC * x2) / K
    theta_d_dot = q_dot + (G * cos_q * q_dot + M * qd3 + K_PC * x2 + K_DC * x2_dot) / K
    theta_d_ddot = q_ddot + (
        G * (cos_q * q_ddot - sin_q * q_dot * q_dot) + M * qd4 + K_PC * x2_dot + K_DC * x2_ddot
    ) / K
    x3 = theta_d - theta
    x4 = theta_d_dot - theta_dot
    b4 = -1.0 / J
    u0 = -(b4 * (BETA6 * x3 + BETA4 * x4)) * 0.5
    s = (x4 - x4_start) - zeta
    u1 = -GAMMA * law(b4 * s)
    tau = K * (theta - q) + K_DF * x4 + K_PF * x3 + J * theta_d_ddot + u0 + u1
    rate = -(K_PF * x3 + K_DF * x4) / J + b4 * u0
    return (x1, x2, x3, x4), s, u0, tau, rate


def rhs(t, y, x4_start, law):
    _, _, _, tau, rate = control(t, y, x4_start, law)
    q, q_dot, theta, theta_dot = y[0], y[1], y[2], y[3]
    spring = K * (q - theta)
    return np.array(
        [
            q_dot,
            (-G * math.sin(q) - spring) / M + math.sin(t) / M,
            theta_dot,
            spring / J + (tau + square(t)) / J,
            rate,
        ]
    )


def x4_start_of(law):
    return control(0.0, np.zeros(5), 0.0, law)[0][3]


def rk4_loop(horizon, step):
    """RK4 with the sign law; rms_x1 and the other error figures as metrics.rs computes them."""
    law = sign
    x4_start = x4_start_of(law)
    y = np.zeros(5)
    n = max(1, int(round(horizon / step)))
    start, cpu_start = time.perf_counter(), time.thread_time()
    e, _, _, _, _ = control(0.0, y, x4_start, law)
    prev_t, prev_e1 = 0.0, e[0]
    ise1 = 0.0
    iae1 = 0.0
    max1 = abs(prev_e1)
    t = 0.0
    for i in range(n):
        t_new = horizon if i + 1 == n else (i + 1) * step
        h = t_new - t
        half = 0.5 * h
        k1 = rhs(t, y, x4_start, law)
        k2 = rhs(t + half, y + half * k1, x4_start, law)
        k3 = rhs(t + half, y + half * k2, x4_start, law)
        k4 = rhs(t_new, y + h * k3, x4_start, law)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        t = t_new
        e, _, _, _, _ = control(t, y, x4_start, law)
        dt = t - prev_t
        ise1 += (prev_e1 * prev_e1 + e[0] * e[0]) * (0.5 * dt)
        iae1 += (abs(prev_e1) + abs(e[0])) * (0.5 * dt)
        max1 = max(max1, abs(e[0]))
        prev_t, prev_e1 = t, e[0]
    seconds = time.perf_counter() - start
    cpu_seconds = time.thread_time() - cpu_start
    return {
        "horizon": horizon,
        "step": step,
        "steps": n,
        "rhs_evals": 4 * n,
        "seconds": seconds,
        "seconds_per_step": seconds / n,
        "cpu_seconds": cpu_seconds,
        "cpu_seconds_per_step": cpu_seconds / n,
        "rms_x1": math.sqrt(ise1 / t),
        "iae_x1": iae1,
        "max_abs_x1": max1,
        "final_state": [float(v) for v in y],
    }


def set_gamma(gamma):
    global GAMMA
    GAMMA = gamma


class WallLimit(Exception):
    pass


def rk45_sliding(horizon, rtol, atol, wall_limit):
    """solve_ivp RK45 on the sign-law closed loop, stopped after wall_limit seconds."""
    law = sign
    x4_start = x4_start_of(law)
    start, cpu_start = time.perf_counter(), time.thread_time()
    state = {"t": 0.0, "nfev": 0}

    def f(t, y):
        state["nfev"] += 1
        if state["nfev"] % 1000 == 0 and time.perf_counter() - start > wall_limit:
            raise WallLimit()
        state["t"] = max(state["t"], t)
        return rhs(t, y, x4_start, law)

    out = {"horizon": horizon, "rtol": rtol, "atol": atol, "gamma": GAMMA, "law": "sign"}
    try:
        sol = solve_ivp(f, (0.0, horizon), np.zeros(5), method="RK45", rtol=rtol, atol=atol)
        out.update(
            success=bool(sol.success),
            t_reached=float(sol.t[-1]),
            steps_accepted=len(sol.t) - 1,
            steps_rejected=int((sol.nfev - 2) // 6 - (len(sol.t) - 1)),
            final_state=[float(v) for v in sol.y[:, -1]],
        )
    except WallLimit:
        out.update(success=False, t_reached=state["t"], stopped="wall-time limit")
    out.update(
        nfev=state["nfev"],
        seconds=time.perf_counter() - start,
        cpu_seconds=time.thread_time() - cpu_start,
    )
    return out


def rk45(horizon, rtol, atol, width):
    """solve_ivp RK45 on the tanh-law closed loop (augmented state with the ISM integral)."""

    def law(xi):
        return math.tanh(xi / width)

    x4_start = x4_start_of(law)
    start, cpu_start = time.perf_counter(), time.thread_time()
    sol = solve_ivp(
        lambda t, y: rhs(t, y, x4_start, law),
        (0.0, horizon),
        np.zeros(5),
        method="RK45",
        rtol=rtol,
        atol=atol,
    )
    seconds = time.perf_counter() - start
    cpu_seconds = time.thread_time() - cpu_start
    accepted = len(sol.t) - 1
    attempts = (sol.nfev - 2) // 6
    return {
        "horizon": horizon,
        "rtol": rtol,
        "atol": atol,
        "width": width,
        "success": bool(sol.success),
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
        "nfev": int(sol.nfev),
        "steps_accepted": accepted,
        "steps_rejected": int(attempts - accepted),
        "final_state": [float(v) for v in sol.y[:, -1]],
    }


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rk4-horizon", type=float, default=0.5)
    p.add_argument("--step", type=float, default=1e-5)
    p.add_argument("--ivp-horizon", type=float, default=10.0)
    p.add_argument("--rtol", type=float, default=1e-6)
    p.add_argument("--atol", type=float, default=1e-8)
    p.add_argument("--width", type=float, default=0.1)
    p.add_argument("--skip-rk4", action="store_true")
    p.add_argument("--sliding", action="store_true", help="sign law for solve_ivp")
    p.add_argument("--gamma", type=float, default=GAMMA)
    p.add_argument("--wall-limit", type=float, default=120.0)
    a = p.parse_args()
    set_gamma(a.gamma)
    out = {"numpy": np.__version__, "python": ".".join(map(str, __import__("sys").version_info[:3]))}
    import scipy

    out["scipy"] = scipy.__version__
    if not a.skip_rk4:
        out["rk4"] = rk4_loop(a.rk4_horizon, a.step)
    if a.sliding:
        out["rk45"] = rk45_sliding(a.ivp_horizon, a.rtol, a.atol, a.wall_limit)
    else:
        out["rk45"] = rk45(a.ivp_horizon, a.rtol, a.atol, a.width)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
