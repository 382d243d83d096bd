#!/usr/bin/env python3
"""Paired statistics of one mode against every other mode of a campaign, from DIR/runs.csv.

Usage: python3 scripts/paired_against.py DIR MODE [--by-terrain] [--seed N]

`rover campaign` compares every mode with `torque`; this compares MODE (e.g. `traction`) with
every other mode by the same rules (scripts/check_campaign_stats.py): pairs share terrain, seed,
friction and replicate; a pair is valid when both runs finished, both slips are finite, the
other's is positive and the final positions are less than 0.1 m apart. Per other mode it prints
the pairs, the valid pairs, the median of S_MODE / S_other with a 95 % bootstrap interval over
terrains (2000 resamples of the terrains holding valid pairs, seeded), the two-sided Wilcoxon
signed-rank p of S_MODE − S_other, how often MODE slips less, and the runs the other mode
finished that MODE did not ("lost"). First, per mode: its runs by outcome, how many reached
their target forward (final x at least 95 % of `--target TERRAIN=METRES`; a run "finishes" on
path length, which rolling back and forth also adds to), the median S, energy and time of the
finished runs. Standard library only.
"""

import argparse
import csv
import os
import random
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import check_campaign_stats as cs  # noqa: E402

RESAMPLES = 2000


def bootstrap(pairs, seed):
    """95 % interval of the median ratio, resampling terrains (seed, kind) with replacement."""
    by_terrain = {}
    for key, ratio in pairs:
        by_terrain.setdefault(key, []).append(ratio)
    terrains = sorted(by_terrain)
    if len(terrains) < 2:
        return None
    rng = random.Random(seed)
    medians = []
    for _ in range(RESAMPLES):
        sample = [r for t in rng.choices(terrains, k=len(terrains)) for r in by_terrain[t]]
        medians.append(statistics.median(sample))
    medians.sort()
    return medians[int(0.025 * RESAMPLES)], medians[int(0.975 * RESAMPLES) - 1]


def compare(runs, mode, other, seed, only_terrain=None):
    mine, theirs = runs.get(mode, {}), runs.get(other, {})
    keys = sorted(k for k in set(mine) & set(theirs) if only_terrain in (None, k[0]))
    valid, lost = [], 0
    for k in keys:
        a, b = mine[k], theirs[k]
        if b["outcome"] == cs.FINISHED and a["outcome"] != cs.FINISHED:
            lost += 1
        if cs.classify(a, b) == "valid":
            valid.append((a["terrain_key"], a["slip"], b["slip"]))
    ratios = [(t, sa / sb) for t, sa, sb in valid]
    w = cs.wilcoxon([sa - sb for _, sa, sb in valid])
    return {
        "pairs": len(keys),
        "valid": len(valid),
        "median": statistics.median([r for _, r in ratios]) if ratios else None,
        "ci": bootstrap(ratios, seed),
        "p": w[3] if w else None,
        "wins": sum(1 for _, sa, sb in valid if sa < sb),
        "lost": lost,
    }


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def outcomes(rows, targets, only_terrain=None):
    """Per mode: runs by outcome, runs that reached their target x, medians of finished runs."""
    print("| mode | runs | finished | time limit | fell off | aborted | reached the target x "
          "| median S (m) | median energy (J) | median time (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    modes = []
    for r in rows:
        if r["mode"] not in modes:
            modes.append(r["mode"])
    for m in modes:
        rs = [r for r in rows if r["mode"] == m and only_terrain in (None, r["terrain"])]
        if not rs:
            continue
        n = {o: sum(1 for r in rs if r["outcome"] == o)
             for o in ("finished", "time_limit", "fell_off", "aborted")}
        reached = [r for r in rs if r["terrain"] in targets
                   and float(r["final_x_m"]) >= 0.95 * targets[r["terrain"]]]
        with_target = sum(1 for r in rs if r["terrain"] in targets)
        fin = [r for r in rs if r["outcome"] == "finished"]

        def med(key):
            v = [float(r[key]) for r in fin]
            return statistics.median(v) if v else None
        reach = f"{len(reached)} of {with_target}" if with_target else "–"
        print(f"| {m} | {len(rs)} | {n['finished']} | {n['time_limit']} | {n['fell_off']} "
              f"| {n['aborted']} | {reach} | {fmt(med('total_slip_m'), '.3f')} "
              f"| {fmt(med('energy_j'), '.1f')} | {fmt(med('duration_s'), '.1f')} |")


def fmt(x, spec):
    return "–" if x is None else format(x, spec)


def table(runs, mode, seed, only_terrain=None):
    print(f"| against | pairs | valid | median S_{mode}/S_other | 95 % CI | Wilcoxon p "
          f"| {mode} slips less | finished by the other only |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for other in sorted(m for m in runs if m != mode):
        r = compare(runs, mode, other, seed, only_terrain)
        ci = "–" if r["ci"] is None else f"{r['ci'][0]:.3f}–{r['ci'][1]:.3f}"
        print(f"| {other} | {r['pairs']} | {r['valid']} | {fmt(r['median'], '.3f')} | {ci} "
              f"| {fmt(r['p'], '.1e')} | {r['wins']} of {r['valid']} | {r['lost']} |")


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("dir", help="the campaign's output directory (holds runs.csv)")
    parser.add_argument("mode", help="the mode compared with every other, e.g. traction")
    parser.add_argument("--by-terrain", action="store_true", help="a table per terrain too")
    parser.add_argument("--seed", type=int, default=1, help="bootstrap seed (default 1)")
    parser.add_argument("--target", action="append", default=[], metavar="TERRAIN=METRES",
                        help="the forward x a terrain's runs aim for, e.g. type1=2 (repeatable)")
    a = parser.parse_args(argv[1:])
    problems = cs.Mismatches()
    runs = cs.read_runs(os.path.join(a.dir, "runs.csv"), problems)
    if problems.lines:
        print("\n".join(problems.lines), file=sys.stderr)
        return 1
    if a.mode not in runs:
        print(f"no {a.mode} runs in {a.dir}/runs.csv", file=sys.stderr)
        return 1
    targets = {}
    for t in a.target:
        name, _, metres = t.partition("=")
        targets[name] = float(metres)
    rows = read_rows(os.path.join(a.dir, "runs.csv"))
    print("### All terrains\n")
    outcomes(rows, targets)
    print()
    table(runs, a.mode, a.seed)
    if a.by_terrain:
        for t in sorted({k[0] for by in runs.values() for k in by}):
            print(f"\n### {t}\n")
            outcomes(rows, targets, t)
            print()
            table(runs, a.mode, a.seed, t)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
