#!/usr/bin/env python3
"""Summarises Google Benchmark JSON files as a Markdown table (for docs/performance.md).

Usage: bench_report.py FILE.json [FILE.json ...]
Prints one row per benchmark (median aggregate where repetitions were run):
name, real time, items/s and every user counter.
"""
import json
import sys

from doc_paths import rel


def fmt(v):
    if isinstance(v, float):
        if abs(v) >= 1e6:
            return f"{v:.3e}"
        return f"{v:.4g}"
    return str(v)


def main(paths):
    for path in paths:
        with open(path) as f:
            data = json.load(f)
        ctx = data.get("context", {})
        print(f"\n### {rel(path)}\n")
        print(f"host: {ctx.get('host_name', '?')}, {ctx.get('num_cpus', '?')} CPUs @ "
              f"{ctx.get('mhz_per_cpu', '?')} MHz, build {ctx.get('library_build_type', '?')}, "
              f"{ctx.get('date', '')}\n")
        rows = [b for b in data.get("benchmarks", [])
                if b.get("run_type") != "aggregate" or b.get("aggregate_name") == "median"]
        skip = {"name", "run_name", "run_type", "repetitions", "repetition_index", "threads",
                "iterations", "real_time", "cpu_time", "time_unit", "family_index",
                "per_family_instance_index", "aggregate_name", "aggregate_unit", "label",
                "error_occurred", "error_message"}
        counters = []
        for b in rows:
            for k in b:
                if k not in skip and k not in counters:
                    counters.append(k)
        print("| benchmark | real time | " + " | ".join(counters) + " |")
        print("|---|---|" + "---|" * len(counters))
        for b in rows:
            cells = [b["name"], f"{b['real_time']:.4g} {b.get('time_unit', 'ns')}"]
            cells += [fmt(b[k]) if k in b else "" for k in counters]
            print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    main(sys.argv[1:])
