#!/usr/bin/env python3
"""Tabulates the JSON files of scripts/head_to_head.sh as the Markdown tables of docs/RESULTS.md."""
import json
import pathlib
import sys

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "results")


def load(name):
    p = root / f"{name}.json"
    return json.loads(p.read_text()) if p.exists() else None


def outcomes(m):
    """The modes' outcomes when not every mode finished, e.g. ` (time_limit / time_limit / finished)`."""
    got = [m[k].get("outcome", "finished") for k in ("torque", "speed", "speed-sync") if k in m]
    return "" if all(o == "finished" for o in got) else " (" + " / ".join(got) + ")"


def row(label, c):
    m = c["modes"]
    t, s, y = m.get("torque"), m.get("speed"), m.get("speed-sync")
    red = c["slip_reduction_pct"]
    apart = c["final_distance_apart_m"]
    worst_apart = max(apart.values()) if apart else 0.0
    cells = [
        label,
        f"{t['total_slip_m']:.3f}" if t else "-",
        f"{s['total_slip_m']:.3f}" if s else "-",
        f"{y['total_slip_m']:.3f}" if y else "-",
        f"{red.get('vs_speed', float('nan')):+.1f}",
        f"{red.get('vs_speed-sync', float('nan')):+.1f}",
        f"{worst_apart:.3f}",
        "yes" if c["valid"] else "no",
        " / ".join(f"{m[k]['distance_m']:.2f}" for k in ("torque", "speed", "speed-sync") if k in m)
        + outcomes(m),
    ]
    return "| " + " | ".join(cells) + " |"


head = ("| terrain | S torque (m) | S speed (m) | S speed-sync (m) | reduction vs speed (%) "
        "| reduction vs speed-sync (%) | final positions apart (m) | valid (< 0.1 m) | distance t/s/ss (m) |")
sep = "|" + "---|" * 9
for kind, seeds in (("type1", range(1, 11)), ("type2", range(1, 6))):
    print(f"\n### {kind}\n")
    print(head)
    print(sep)
    for s in seeds:
        c = load(f"{kind}-{s}")
        if c:
            print(row(f"{kind} seed {s}", c))
print("\n### friction sweep (type1 seed 1)\n")
print(head.replace("| terrain |", "| friction |"))
print(sep)
for mu in ("0.4", "0.5", "0.6", "0.7", "0.8", "0.9", "1.0"):
    c = load(f"mu-{mu}")
    if c:
        print(row(f"µ = {mu}", c))
