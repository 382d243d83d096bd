#!/usr/bin/env python3
"""Tunes the PI gains of every controller mode on the tuning terrains.

One procedure for every mode: for each gain family, a grid of (kp, ki) runs the tuning campaign
(campaigns/tuning.toml: terrains whose seeds no test campaign uses) with the family's modes and
a reference mode whose gains the family does not touch, and the gains with the lowest median
total slip S win, among those whose every run finished at a mean speed of at least 90 % of the
set speed on every terrain the reference finishes (a terrain no controller crosses says nothing
about gains). Families (reference in brackets):

  wheel      controller.wheel_kp / wheel_ki            speed, speed-sync [torque]
  kinematic  controller.kinematic_kp / kinematic_ki    speed-kinematic, speed-kinematic-limited
                                                       [torque]
  velocity   controller.kp / ki (the body-speed PID    torque, torque-equal [speed-kinematic]
             whose correction Mc is distributed by
             normal force)
  damping    controller.traction_damping_kp (one gain) traction [speed-kinematic]

Each grid point is a `rover campaign` in OUT/<family>-kp<kp>-ki<ki> (resumable: a re-run skips
what is done). Prints a Markdown table per family and the chosen gains.

  scripts/tune_gains.py [--out runs/tune] [--rover target/release/rover] [--family wheel]
"""

import argparse
import csv
import os
import statistics
import subprocess
import sys

# family: (keys, modes, reference mode, kp grid, ki grid); the wheel gains in N·m per rad/s
# (and per rad), the body-speed gains in N·m per m/s (and per m).
WHEEL_KP = [0.05, 0.1, 0.2, 0.4, 0.8]
WHEEL_KI = [0.25, 0.5, 1.5, 4.5, 13.5]
FAMILIES = {
    "wheel": (
        ("controller.wheel_kp", "controller.wheel_ki"),
        ("speed", "speed-sync"),
        "torque",
        WHEEL_KP,
        WHEEL_KI,
    ),
    "kinematic": (
        ("controller.kinematic_kp", "controller.kinematic_ki"),
        ("speed-kinematic", "speed-kinematic-limited"),
        "torque",
        WHEEL_KP,
        WHEEL_KI,
    ),
    "velocity": (
        ("controller.kp", "controller.ki"),
        ("torque", "torque-equal"),
        "speed-kinematic",
        [1.5, 3.0, 6.0],
        [3.0, 6.0, 12.0, 24.0],
    ),
    # One gain: its ki grid is [None].
    "damping": (
        ("controller.traction_damping_kp",),
        ("traction",),
        "speed-kinematic",
        [0.1, 0.2, 0.4, 0.8, 1.6],
        [None],
    ),
}
# The units of each family's kp and ki, for the table.
UNITS = {
    "wheel": ("N·m·s/rad", "N·m/rad"),
    "kinematic": ("N·m·s/rad", "N·m/rad"),
    "velocity": ("N·m·s/m", "N·m/m"),
    "damping": ("N·m·s/rad", "–"),
}
SPEED_MPS = 0.1
MIN_SPEED_FRACTION = 0.9


def run_point(rover, spec, out, keys, modes, reference, kp, ki):
    d = os.path.join(out, f"{modes[0]}-kp{kp}" + (f"-ki{ki}" if ki is not None else ""))
    cmd = [
        # `rover campaign` compares every mode with torque: it always runs.
        rover, "campaign", spec, "--out", d, "--quiet",
        "--modes", ",".join(dict.fromkeys(("torque", reference) + modes)),
        "--set", f"{keys[0]}={kp}",
    ]
    if ki is not None:
        cmd += ["--set", f"{keys[1]}={ki}"]
    # A campaign whose runs did not all finish still writes runs.csv and exits 0; a launch
    # error exits non-zero.
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(os.path.join(d, "runs.csv"), newline="") as f:
        every = list(csv.DictReader(f))
    passable = {
        (r["terrain"], r["seed"], r["friction"], r["replicate"])
        for r in every
        if r["mode"] == reference and r["outcome"] == "finished"
    }
    rows = [
        r for r in every
        if r["mode"] in modes and (r["terrain"], r["seed"], r["friction"], r["replicate"]) in passable
    ]
    slips = [float(r["total_slip_m"]) for r in rows]
    finished = sum(r["outcome"] == "finished" for r in rows)
    speeds = [
        float(r["distance_m"]) / float(r["duration_s"])
        for r in rows
        if float(r["duration_s"]) > 0
    ]
    slow = sum(v < MIN_SPEED_FRACTION * SPEED_MPS for v in speeds)
    return {
        "kp": kp,
        "ki": ki,
        "runs": len(rows),
        "finished": finished,
        "slow": slow,
        "median_slip": statistics.median(slips) if slips else float("nan"),
        "mean_speed": statistics.fmean(speeds) if speeds else float("nan"),
        "feasible": rows and finished == len(rows) and slow == 0,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="runs/tune")
    ap.add_argument("--rover", default="target/release/rover")
    ap.add_argument("--spec", default="campaigns/tuning.toml")
    ap.add_argument("--family", choices=sorted(FAMILIES), action="append")
    a = ap.parse_args()
    chosen = {}
    for fam in a.family or sorted(FAMILIES):
        keys, modes, reference, kps, kis = FAMILIES[fam]
        results = []
        for kp in kps:
            for ki in kis:
                r = run_point(a.rover, a.spec, a.out, keys, modes, reference, kp, ki)
                results.append(r)
                print(f"{fam} kp={kp} ki={ki}: median S {r['median_slip']:.4f} m, "
                      f"{r['finished']}/{r['runs']} finished, {r['slow']} slow", file=sys.stderr)
        print(f"\n{fam} gains ({', '.join(keys)}) for {', '.join(modes)}:\n")
        kp_unit, ki_unit = UNITS[fam]
        print(f"| kp ({kp_unit}) | ki ({ki_unit}) | median S (m) | finished | mean speed (m/s) | feasible |")
        print("|---:|---:|---:|---:|---:|:---:|")
        for r in results:
            ki = "–" if r["ki"] is None else r["ki"]
            print(f"| {r['kp']} | {ki} | {r['median_slip']:.4f} | {r['finished']}/{r['runs']} "
                  f"| {r['mean_speed']:.4f} | {'yes' if r['feasible'] else 'no'} |")
        feasible = [r for r in results if r["feasible"]]
        if not feasible:
            print(f"\nno feasible gains for {fam}", file=sys.stderr)
            continue
        best = min(feasible, key=lambda r: r["median_slip"])
        chosen[fam] = best
        gains = f"{keys[0]} = {best['kp']}"
        if best["ki"] is not None:
            gains += f", {keys[1]} = {best['ki']}"
        print(f"\nchosen: {gains} (median S {best['median_slip']:.4f} m)")
    return 0 if len(chosen) == len(a.family or FAMILIES) else 1


if __name__ == "__main__":
    sys.exit(main())
