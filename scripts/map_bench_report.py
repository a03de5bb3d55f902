#!/usr/bin/env python3
"""Turns map_bench JSON outputs (Google Benchmark --benchmark_out) into the
markdown tables of docs/perf/map.md.

usage: scripts/map_bench_report.py run1.json [run2.json ...]

Several runs: each figure is reported as the median over runs, with the
min..max range of the runs next to it (the machine is shared).
"""
import json
import statistics
import sys

from doc_paths import rel


def load(paths):
    runs = []
    for p in paths:
        with open(p) as f:
            data = json.load(f)
        by_name = {}
        for b in data.get("benchmarks", []):
            if b.get("run_type", "iteration") != "iteration":
                continue
            name = b["name"].split("/iterations:")[0].replace("/manual_time", "")
            by_name[name] = b
        runs.append(by_name)
    return runs


def fig(runs, name, key):
    vals = [r[name][key] for r in runs if name in r and key in r[name]]
    if not vals:
        return None, None, None
    return statistics.median(vals), min(vals), max(vals)


def fmt(v, lo=None, hi=None, digits=1):
    if v is None:
        return "n/a"
    s = f"{v:.{digits}f}"
    if lo is not None and hi is not None and len({round(lo, digits), round(hi, digits)}) > 1:
        s += f" ({lo:.{digits}f}..{hi:.{digits}f})"
    return s


IMPLS = ("stock_default", "stock_best", "local_grid")
TARGET = 4.0  # the map work's target: 4x faster than stock (docs/performance.md, summary)


def ratio(runs, a, b, key):
    x, _, _ = fig(runs, a, key)
    y, _, _ = fig(runs, b, key)
    return x / y if x and y else None


def main(paths):
    runs = load(paths)
    print(f"Runs: {len(runs)} ({', '.join(rel(p) for p in paths)}); median (min..max over runs).\n")
    print("### Scan integration per VLP-16 revolution (thread CPU ms)\n")
    print("Every implementation on the same rays, the same number of passes; local_grid")
    print("includes its periodic and final write-back to M_G.\n")
    print("| world | res m | implementation | p50 | p99 | max | mean | mismatch % vs stock_default | touched voxels |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for world in ("tunnel", "geb079"):
        for res in ("0.1", "0.2"):
            for impl in IMPLS:
                n = f"BM_Integrate/{impl}/{res}/{world}"
                cols = [world, res, impl] + [fmt(*fig(runs, n, k)) for k in ("p50_ms", "p99_ms", "max_ms", "mean_ms")]
                cols.append(fmt(*fig(runs, n, "mismatch_pct"), digits=3))
                cols.append(fmt(fig(runs, n, "touched_voxels")[0], digits=0))
                print("| " + " | ".join(cols) + " |")
    print(f"\n### Speed-up of the local grid (stock mean / local grid mean; target {TARGET:g}x)\n")
    print("The target is judged against the faster of the two stock modes in each row.\n")
    print("| world | res m | vs stock_default | vs stock_best | vs stock_best (p50) | faster stock mode | "
          f"vs the faster mode | {TARGET:g}x target | stock_best's updateInnerOccupancy (mean ms) | "
          "local grid mismatch % vs stock_best |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for world in ("tunnel", "geb079"):
        for res in ("0.1", "0.2"):
            g = f"BM_Integrate/local_grid/{res}/{world}"
            d = f"BM_Integrate/stock_default/{res}/{world}"
            b = f"BM_Integrate/stock_best/{res}/{world}"
            rd, rb, rp = ratio(runs, d, g, "mean_ms"), ratio(runs, b, g, "mean_ms"), ratio(runs, b, g, "p50_ms")
            if rd is None or rb is None:
                faster, worst, verdict = "n/a", None, "n/a"
            else:
                faster, worst = ("stock_best", rb) if rb < rd else ("stock_default", rd)
                verdict = "met" if worst >= TARGET else "**missed**"
            print("| " + " | ".join([world, res] + [f"{r:.1f}x" if r else "n/a" for r in (rd, rb, rp)] +
                                     [faster, f"{worst:.1f}x" if worst else "n/a", verdict,
                                      fmt(*fig(runs, b, "inner_occupancy_mean_ms")),
                                      fmt(*fig(runs, g, "mismatch_best_pct"), digits=3)]) + " |")
    print("\n### Frontier update per scan (thread CPU ms, 0.2 m, tunnel scans)\n")
    print("| M_G | tree nodes before / after | frontiers before / after | p50 | p99 | max | mean | changed voxels per scan | us per changed voxel |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for size in ("small", "large"):
        n = f"BM_FrontierUpdate/{size}/0.2/tunnel"
        nodes = f"{fmt(fig(runs, n, 'prefill_tree_nodes')[0], digits=0)} / {fmt(fig(runs, n, 'tree_nodes')[0], digits=0)}"
        fronts = f"{fmt(fig(runs, n, 'prefill_frontiers')[0], digits=0)} / {fmt(fig(runs, n, 'frontiers')[0], digits=0)}"
        print("| " + " | ".join([size, nodes, fronts] +
                                 [fmt(*fig(runs, n, k), digits=2) for k in ("p50_ms", "p99_ms", "max_ms", "mean_ms")] +
                                 [fmt(*fig(runs, n, "changed_per_scan"), digits=0),
                                  fmt(*fig(runs, n, "us_per_changed"), digits=3)]) + " |")
    print("\n### Frontier update inside the integration runs (thread CPU ms)\n")
    print("| world | res m | p50 | p99 | max | mean |")
    print("| --- | --- | --- | --- | --- | --- |")
    for world in ("tunnel", "geb079"):
        for res in ("0.1", "0.2"):
            g = f"BM_Integrate/local_grid/{res}/{world}"
            print("| " + " | ".join([world, res] + [fmt(*fig(runs, g, "frontier_" + k), digits=2)
                                                   for k in ("p50_ms", "p99_ms", "max_ms", "mean_ms")]) + " |")
    print("\n### Queries (CPU time per call, us)\n")
    print("| query | res m | us per call | voxels |")
    print("| --- | --- | --- | --- |")
    for res in ("0.2", "0.1"):
        for q, counter in (("BM_Gain/r2m", "sphere_voxels"), ("BM_SegmentFree/2m_r0.4", None)):
            n = f"{q}/{res}/tunnel"
            vals = [r[n]["cpu_time"] for r in runs if n in r]
            if not vals:
                continue
            unit = runs[0][n].get("time_unit", "us")
            scale = {"ns": 1e-3, "us": 1.0, "ms": 1e3}.get(unit, 1.0)
            vox = fmt(fig(runs, n, counter)[0], digits=0) if counter else ""
            print(f"| {q} | {res} | {fmt(statistics.median(vals) * scale, min(vals) * scale, max(vals) * scale)} | {vox} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print(__doc__)
        sys.exit(2)
    main(sys.argv[1:])
