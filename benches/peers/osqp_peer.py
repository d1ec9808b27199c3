#!/usr/bin/env python3
"""OSQP on the velocity-matching sequences that `qp-peers` writes.

Reads the problem file (format in benches/src/bin/qp-peers.rs), solves every tick's six axis
problems with OSQP in the same sparse state-space form Clarabel gets (variables v_0..v_{T-1},
p_1..p_T; dynamics as equality rows), warm-started from the previous tick's solution and duals
shifted one step, at eps 1e-4 and 1e-6, and prints one JSON object:
{sequence: {eps: {median_us, p99_us, max_us, iters_median, iters_max, max_dv}}}. Times are
OSQP's own solve_time (setup excluded), summed over the six axes of a tick.

Usage: python osqp_peer.py PROBLEM_FILE
"""
import json
import math
import struct
import sys

import numpy as np
import osqp
import scipy.sparse as sp


def read_problems(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"SCQP1\0\0\0":
        raise SystemExit(f"{path}: not a qp-peers problem file")
    off = 8

    def take(fmt):
        nonlocal off
        vals = struct.unpack_from(fmt, data, off)
        off += struct.calcsize(fmt)
        return vals

    (n_seq,) = take("<I")
    seqs = []
    for _ in range(n_seq):
        (name_len,) = take("<I")
        name = data[off:off + name_len].decode()
        off += name_len
        (n_ticks,) = take("<I")
        ticks = []
        for _ in range(n_ticks):
            axes = []
            for _ in range(6):
                (t,) = take("<I")
                head = take("<10d")
                arrays = np.frombuffer(data, dtype="<f8", count=3 * t, offset=off).reshape(3, t)
                off += 24 * t
                axes.append((t, head, arrays[0], arrays[1], arrays[2]))
            ticks.append(axes)
        seqs.append((name, ticks))
    return seqs


def build(t, head, vo, po):
    alpha, beta, gamma, dt, pmin, pmax, vmax, amax, p0, v0 = head
    n = 2 * t
    P = sp.diags(np.r_[np.full(t, alpha), np.full(t, beta - gamma)], format="csc")
    q = np.r_[-alpha * vo, -beta * po]
    eye = sp.eye(t, format="csc")
    shift = sp.diags([np.ones(t - 1)], [-1], shape=(t, t), format="csc")
    # Dynamics: p_{k+1} - p_k - dt v_k = 0 (p_0 = p0 on the right).
    dyn = sp.hstack([-dt * eye, eye - shift])
    rate = sp.hstack([eye - shift, sp.csc_matrix((t, t))])
    vel = sp.hstack([eye, sp.csc_matrix((t, t))])
    pos = sp.hstack([sp.csc_matrix((t, t)), eye])
    A = sp.vstack([dyn, rate, vel, pos], format="csc")
    b_dyn = np.zeros(t)
    b_dyn[0] = p0
    da = dt * amax
    l_rate = np.full(t, -da)
    u_rate = np.full(t, da)
    l_rate[0] += v0
    u_rate[0] += v0
    l = np.r_[b_dyn, l_rate, np.full(t, -vmax), np.full(t, pmin)]
    u = np.r_[b_dyn, u_rate, np.full(t, vmax), np.full(t, pmax)]
    return P, q, A, l, u, n


def shift_blocks(vec, t_old, t_new, blocks):
    """Drop the first entry of each block of length t_old, keep t_new entries of each."""
    steps = t_old - t_new
    out = []
    for b in range(blocks):
        block = vec[b * t_old:(b + 1) * t_old]
        out.append(block[steps:steps + t_new])
    return np.concatenate(out)


def nearest_rank(sorted_vals, p):
    rank = max(1, min(len(sorted_vals), math.ceil(p * len(sorted_vals))))
    return sorted_vals[rank - 1]


def summary(tick_us, iters, max_dv):
    tick_us = sorted(tick_us)
    iters = sorted(iters)
    return {
        "median_us": nearest_rank(tick_us, 0.5),
        "p99_us": nearest_rank(tick_us, 0.99),
        "max_us": tick_us[-1],
        "iters_median": nearest_rank(iters, 0.5),
        "iters_max": iters[-1],
        "max_dv": max_dv,
    }


def run(ticks, eps):
    prev = [None] * 6
    tick_us, iters, max_dv = [], [], 0.0
    for axes in ticks:
        total = 0.0
        for i, (t, head, vo, po, ref) in enumerate(axes):
            P, q, A, l, u, n = build(t, head, vo, po)
            solver = osqp.OSQP()
            solver.setup(P, q, A, l, u, eps_abs=eps, eps_rel=eps, warm_starting=True,
                         verbose=False, max_iter=10000)
            if prev[i] is not None:
                x_old, y_old, t_old = prev[i]
                if t_old >= t:
                    solver.warm_start(x=shift_blocks(x_old, t_old, t, 2),
                                      y=shift_blocks(y_old, t_old, t, 4))
            res = solver.solve()
            total += res.info.solve_time
            iters.append(res.info.iter)
            if res.x is not None and np.all(np.isfinite(res.x[:t])):
                max_dv = max(max_dv, float(np.max(np.abs(res.x[:t] - ref))))
                prev[i] = (res.x, res.y, t)
            else:
                max_dv = math.inf
                prev[i] = None
        tick_us.append(total * 1e6)
    return summary(tick_us, iters, max_dv)


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    out = {}
    for name, ticks in read_problems(sys.argv[1]):
        out[name] = {label: run(ticks, eps) for label, eps in (("1e-4", 1e-4), ("1e-6", 1e-6))}
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
