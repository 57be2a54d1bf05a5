#!/usr/bin/env python3
"""Turns Google Benchmark JSON from bench_batch into the tables of bench/RESULTS.md.

Usage: build/release/bench/bench_batch --benchmark_repetitions=5 --benchmark_format=json \
           > batch.json && bench/summarize.py batch.json

Per benchmark it reports the median and the minimum over repetitions (on a shared machine the
minimum is the run least disturbed by other work), as nanoseconds per item (a joint sample, for
BM_Sample*/BM_Reference*), and the ratio to the reference evaluator on the same data.
"""
import json
import sys


def load(path):
    with open(path) as f:
        data = json.load(f)
    rows = {}
    for b in data["benchmarks"]:
        if b.get("run_type") != "aggregate":
            continue
        name, stat = b["run_name"], b["aggregate_name"]
        rows.setdefault(name, {})[stat] = b
    return data["context"], rows


UNIT = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def seconds(b, key):
    return b[key] * UNIT[b.get("time_unit", "ns")]


def time_key(name):
    # items_per_second is per CPU second, or per wall second for UseRealTime benchmarks.
    return "real_time" if "/real_time" in name else "cpu_time"


def ns_per_item(name, stats, stat):
    """Nanoseconds per item of aggregate `stat`, from its time (a min of rates would be the
    slowest run, so items per iteration come from the median and times from `stat`)."""
    med = stats["median"]
    if not med.get("items_per_second"):
        return float("nan")
    key = time_key(name)
    items_per_iteration = med["items_per_second"] * seconds(med, key)
    return seconds(stats[stat], key) / items_per_iteration * 1e9


def main():
    context, rows = load(sys.argv[1])
    print(f"host: {context.get('host_name')}, {context.get('num_cpus')} CPUs at "
          f"{context.get('mhz_per_cpu')} MHz, load average {context.get('load_avg')}")
    print()
    print("| benchmark | ns/item median | ns/item min | reference ns/item (min) | speed-up (min) | label |")
    print("|---|---:|---:|---:|---:|---|")
    for name, stats in rows.items():
        if "median" not in stats or "min" not in stats:
            continue
        med, mn = ns_per_item(name, stats, "median"), ns_per_item(name, stats, "min")
        ref = ""
        ratio = ""
        for prefix in ("BM_SampleTRSNlerp", "BM_SampleTRSNonUniform", "BM_SampleTRS"):
            if name.startswith(prefix + "/"):
                ref_name = "BM_ReferenceTRS/" + name[len(prefix) + 1:]
                if ref_name in rows and "min" in rows[ref_name]:
                    r = ns_per_item(ref_name, rows[ref_name], "min")
                    ref, ratio = f"{r:.1f}", f"{r / mn:.1f}x"
                break
        if name.startswith("BM_ServerFrame/"):
            ref_name = "BM_ReferenceServerFrame"
            if ref_name in rows and "min" in rows[ref_name]:
                r = ns_per_item(ref_name, rows[ref_name], "min")
                ref, ratio = f"{r:.1f}", f"{r / mn:.1f}x"
        if name.startswith("BM_LocalToModel/"):
            ref_name = "BM_ReferenceLocalToModel/" + name.split("/", 1)[1]
            if ref_name in rows and "min" in rows[ref_name]:
                r = ns_per_item(ref_name, rows[ref_name], "min")
                ref, ratio = f"{r:.1f}", f"{r / mn:.1f}x"
        label = stats["min"].get("label", "")
        print(f"| {name} | {med:.2f} | {mn:.2f} | {ref} | {ratio} | {label} |")
    # Counters worth quoting once.
    print()
    for name, stats in rows.items():
        b = stats.get("median")
        if not b:
            continue
        extra = {k: b[k] for k in ("bytes_per_key", "raw_bytes_per_key", "frames_per_s",
                                   "budget_60hz", "max_slerp_error", "max_nlerp_deg") if k in b}
        if extra and (name.startswith(("BM_ServerFrame", "BM_RotationAccuracy")) or
                      name.endswith("joints:1024/access:0")):
            print(f"- {name}: " + ", ".join(f"{k} {v:.6g}" for k, v in extra.items()))


if __name__ == "__main__":
    main()
