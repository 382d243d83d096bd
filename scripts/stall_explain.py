#!/usr/bin/env python3
"""Why a run stalled: what the optimiser asked of the ground and what the ground gave.

Usage: python3 scripts/stall_explain.py TRACE.mcap [TRACE.mcap ...]

For each trace (a run of `rover launch` that did not get across), the stall is the time from the
last moment the rover's forward progress grew by 2 cm until the end. Over the stall it prints:
the forward position where the rover stopped; the friction the optimiser's torques need
(`rover/torques` `mu`: its median, and the share of ticks above the ground's friction, from the
launch file in the trace's `rover.run` metadata, or `--friction`); the ground's answer from the physics (`sim/truth`:
per wheel in contact, |traction| / normal force, its median over wheels and ticks, and the share
of wheel-ticks at the friction limit, within 5 %); the slip accumulated while stalled (m); and
the share of motor torque at saturation (`rover.torque_max_nm`). A stall where the optimiser asks more than the
ground's friction, and the contacts sit at the friction limit, is the ground's limit: no torque
split climbs it.
"""

import argparse
import json
import statistics
import sys
import tomllib

from mcap.reader import make_reader

PROGRESS_M = 0.02
LIMIT_SHARE = 0.95


def read(path):
    truth, torques, cmds, meta = [], [], [], {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for m in reader.iter_metadata():
            if m.name == "rover.run":
                meta = dict(m.metadata)
        for _s, ch, msg in reader.iter_messages(topics=["sim/truth", "rover/torques", "rover/wheel_cmd"]):
            v = json.loads(msg.data)
            {"sim/truth": truth, "rover/torques": torques, "rover/wheel_cmd": cmds}[ch.topic].append(v)
    return truth, torques, cmds, meta


def explain(path, friction):
    truth, torques, cmds, meta = read(path)
    if not truth:
        return {"trace": path, "error": "no sim/truth"}
    launch = tomllib.loads(meta.get("launch_toml", ""))
    mu_ground = friction if friction is not None else launch["terrain"]["friction"]
    max_torque = launch["rover"]["torque_max_nm"]
    # The stall starts after the last 2 cm of progress.
    best, since = -1e9, 0
    for i, t in enumerate(truth):
        if t["progress_m"] > best + PROGRESS_M:
            best, since = t["progress_m"], i
    window = truth[since:]
    t0 = window[0]["header"]["tick"]
    asked = [q["mu"] for q in torques if q["header"]["tick"] >= t0]
    ratios, at_limit, slip0, slip1 = [], 0, window[0]["contact_slip_total_m"], window[-1]["contact_slip_total_m"]
    for t in window:
        for w in range(6):
            n = t["normal_n"][w]
            if (t["contact_mask"] >> w) & 1 and n > 1.0:
                r = abs(t["traction_n"][w]) / n
                ratios.append(r)
                at_limit += r >= LIMIT_SHARE * mu_ground
    saturated = 0
    applied = [t["applied_torque_nm"] for t in window]
    for a in applied:
        saturated += sum(abs(x) >= 0.99 * max_torque for x in a)
    dt = (window[-1]["time_s"] - window[0]["time_s"]) if len(window) > 1 else 0.0
    return {
        "trace": path,
        "mode": meta.get("controller_mode", "?"),
        "ground_friction": mu_ground,
        "stalled_at_x_m": round(window[0]["position_m"][0], 3),
        "stalled_for_s": round(dt, 1),
        "optimiser_mu_median": round(statistics.median(asked), 3) if asked else None,
        "optimiser_mu_above_ground": round(sum(a > mu_ground for a in asked) / len(asked), 3) if asked else None,
        "ground_ratio_median": round(statistics.median(ratios), 3) if ratios else None,
        "contacts_at_friction_limit": round(at_limit / len(ratios), 3) if ratios else None,
        "slip_while_stalled_m": round(sum(slip1) - sum(slip0), 2),
        "saturated_torque_share": round(saturated / (6 * len(applied)), 3) if applied else None,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("traces", nargs="+")
    ap.add_argument("--friction", type=float, help="the ground's friction (default: the trace's metadata)")
    args = ap.parse_args()
    rows = [explain(p, args.friction) for p in args.traces]
    for r in rows:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
