#!/usr/bin/env python3
"""Carries issue 15's figures across to this machine by ratio.

bench/clips/carry.py OLD.json NEW.json [OLD2.json NEW2.json …]: Google Benchmark JSON of
bench_clips built from the issue's code (OLD) and from this tree (NEW), run interleaved on one
machine with --benchmark_repetitions=N (the "min" aggregate is used; with several pairs, the
minimum over them). For each of the issue's clips, access and target it prints ns per joint
sample, old and new, their ratio, and the new figure on the issue's scale: the issue's Inbetween
figure (the old code, AVX-512, joints as ozz counts them) × new / old-avx512 of this run, beside
ozz-animation's figures from the issue's table and the ratio to "ozz opt". With --compact first,
one row per clip instead: playback / random / 1,000 instances per target.
"""
import json
import sys

# Issue 15's table: Inbetween (old code, AVX-512) and ozz opt, ns per joint: playback, random,
# 1,000 instances.
ISSUE = {
    "Fox/Survey": ((6.1, 11.6, 6.2), (6.2, 25.5, 7.3)),
    "Fox/Walk": ((6.4, 10.0, 6.4), (9.2, 21.9, 10.5)),
    "Fox/Run": ((7.2, 11.9, 7.3), (8.8, 24.9, 10.4)),
    "CesiumMan/0": ((5.3, 6.2, 4.9), (10.5, 35.5, 12.0)),
    "RiggedFigure/0": ((4.7, 4.6, 4.3), (3.9, 5.8, 4.6)),
    "cmu_02_01/take": ((6.2, 11.2, 6.4), (21.1, 124.0, 23.5)),
}
ACCESS = ("playback", "random", "instances")


# Poses per iteration of the "instances" access (bench_clips.cpp: kCrowd).
CROWD = 1000
TO_NS = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}


def load(paths):
    """ns per joint sample: the fastest repetition of each run (the "min" aggregate's CPU time per
    iteration over the joints sampled per iteration), then the fastest run. (The "min" aggregate's
    items_per_second is the minimum rate, the slowest repetition: not what "minimum" means here.)"""
    best = {}
    for path in paths:
        with open(path) as f:
            for b in json.load(f)["benchmarks"]:
                if b.get("aggregate_name") != "min" or "joints" not in b:
                    continue
                name = b["run_name"]
                poses = CROWD if name.endswith("/instances") else 1
                ns = b["cpu_time"] * TO_NS[b["time_unit"]] / (b["joints"] * poses)
                best[name] = min(best.get(name, ns), ns)
    return best


def compact(old, new):
    """One row per clip: the issue's figures and the carried ones, playback / random / instances."""
    targets = ("avx512", "avx2", "sse4", "avx512-q16", "avx2-q16", "avx512-kept", "avx2-kept")
    print("| clip | issue: Inbetween (old) | ozz opt | " +
          " | ".join(f"new {t}" for t in targets) + " |")
    print("|---|---|---|" + "---|" * len(targets))
    for clip, (ours, ozz) in ISSUE.items():
        cells = []
        for target in targets:
            figures = []
            for a, access in enumerate(ACCESS):
                base = old.get(f"BM_Clip/{clip}/avx512/{access}")
                n = new.get(f"BM_Clip/{clip}/{target}/{access}")
                figures.append("—" if n is None or base is None else f"{ours[a] * n / base:.2f}")
            cells.append(" / ".join(figures))
        print(f"| {clip} | {' / '.join(map(str, ours))} | {' / '.join(map(str, ozz))} | " +
              " | ".join(cells) + " |")


def main():
    args = sys.argv[1:]
    as_rows = bool(args) and args[0] == "--compact"
    if as_rows:
        args = args[1:]
    old, new = load(args[0::2]), load(args[1::2])
    if as_rows:
        compact(old, new)
        return
    targets = sorted({n.split("/")[3] for n in new if n.count("/") >= 4} - {"reference"},
                     key=lambda t: (t.split("-")[0] != "avx512", t))
    print("| clip | access | target | old ns/joint | new ns/joint | new/old-avx512 | "
          "issue scale | ozz opt | vs ozz opt |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for clip, (ours, ozz) in ISSUE.items():
        for a, access in enumerate(ACCESS):
            base = old.get(f"BM_Clip/{clip}/avx512/{access}")
            for target in targets:
                n = new.get(f"BM_Clip/{clip}/{target}/{access}")
                o = old.get(f"BM_Clip/{clip}/{target}/{access}")
                if n is None or base is None:
                    continue
                scaled = ours[a] * n / base
                print(f"| {clip} | {access} | {target} | {o:.2f} | {n:.2f} | {n / base:.3f} | "
                      f"**{scaled:.2f}** | {ozz[a]} | {ozz[a] / scaled:.2f}× |"
                      if o is not None else
                      f"| {clip} | {access} | {target} | — | {n:.2f} | {n / base:.3f} | "
                      f"**{scaled:.2f}** | {ozz[a]} | {ozz[a] / scaled:.2f}× |")


if __name__ == "__main__":
    main()
