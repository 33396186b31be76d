"""Benchmark of the map pipeline: configurations/s against a plain loop, and peak memory.

In one run: (1) a plain per-configuration loop over the augmented model (the baseline) and
the lean loop (``--lean-baseline``: the rigid 7-joint model with a spring in each joint,
crba, ``scipy.linalg.eigh(K, M)`` and FK twice per configuration, the leanest loop a user
writes; bundled rail arm only), on the same configurations, (2) the map pipeline in this
process and (3) on ``--workers`` workers (threads for railflex's physics) or a Dask cluster,
on the same Sobol sample, with the ratio of (3) to each loop (``ratio_vs_plain_loop``,
``ratio_vs_lean_loop``), and (4) the peak memory of a large map, to show that it stays
bounded.

The evaluator is pluggable: ``--evaluator MODULE:FACTORY`` names a callable that takes a
:class:`railflex.errormap.RobotSource` and returns a chunk evaluator, and ``--baseline
MODULE:FUNC`` a callable ``(spec, positions (N, nv)) -> values`` for the plain loop. By
default both come from ``--method`` (``baselines.py`` beside this script: railflex's physics
with the default compliance, and the plain loop, crba, the method and FK at q and q + dtheta
per configuration); ``--evaluator errormap_standin:RigidStandInEvaluator`` takes the rigid
stand-in of the tests.

    python scripts/bench_map.py --method modal --samples 400000 --large 10000000 --workers 2
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
import tracemalloc
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from railflex.errormap import DEFAULT_CHUNK_SIZE


def _load(target: str) -> Callable[..., Any]:
    """``MODULE:NAME`` of a module on the path (this folder's ``baselines`` and
    ``errormap_standin`` among them)."""
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)


def _rss_mib(who: int = resource.RUSAGE_SELF) -> float:
    """Peak resident set size [MiB] (ru_maxrss is in KiB on Linux, bytes on macOS)."""
    peak = resource.getrusage(who).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


class _DescendantRss(threading.Thread):
    """Polls the RSS [MiB] of every descendant process (Linux /proc), keeping the peak.

    Pool workers are children of the forkserver, not of this process, so RUSAGE_CHILDREN
    does not see them.
    """

    def __init__(self, interval_s: float = 0.1):
        super().__init__(daemon=True)
        self.interval_s = interval_s
        self.peak_mib: dict[int, float] = {}
        self._halt = threading.Event()

    def _descendants(self) -> list[int]:
        parents: dict[int, int] = {}
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    with open(f"/proc/{entry}/stat") as f:
                        parents[int(entry)] = int(f.read().rsplit(")", 1)[1].split()[1])
                except (OSError, IndexError, ValueError):
                    pass
        found, frontier = [], [os.getpid()]
        while frontier:
            pid = frontier.pop()
            children = [c for c, p in parents.items() if p == pid]
            found += children
            frontier += children
        return found

    def run(self) -> None:
        while not self._halt.wait(self.interval_s):
            for pid in self._descendants():
                try:
                    with open(f"/proc/{pid}/status") as f:
                        rss = next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))
                except (OSError, StopIteration, ValueError):
                    continue
                self.peak_mib[pid] = max(self.peak_mib.get(pid, 0.0), rss / 1024)

    def stop(self) -> float:
        self._halt.set()
        self.join()
        return max(self.peak_mib.values(), default=float("nan"))


def _loop_rate(loop: Callable[..., Any], spec: Any, positions: Any) -> tuple[float, float]:
    """(configurations/s, CPU us per configuration) of ``loop(spec, positions)`` (after a
    warm-up on 100 of them)."""
    loop(spec, positions[:100])
    started, cpu = time.perf_counter(), time.process_time()
    loop(spec, positions)
    cpu = time.process_time() - cpu
    return len(positions) / (time.perf_counter() - started), cpu / len(positions) * 1e6


def memory_run(args: argparse.Namespace) -> dict[str, Any]:
    """A large map in this (fresh) process: peak memory of the driver and the workers."""
    import pyarrow as pa

    from railflex.errormap import JointSpace, RobotSource, SobolSampler, run_map

    spec = RobotSource(args.robot, args.rail)
    space = JointSpace.from_robot(spec.load())
    evaluator = _load(args.evaluator)(spec)
    large = SobolSampler(space, args.large, seed=2)
    result: dict[str, Any] = {"large_rows": args.large, "driver_rss_before_mib": _rss_mib()}
    poller = _DescendantRss() if os.path.isdir("/proc") else None
    if poller:
        poller.start()
    if args.tracemalloc:
        tracemalloc.start()
    with tempfile.TemporaryDirectory(prefix="bench_map.") as tmp:
        out = Path(tmp) / "large.parquet"
        summary = run_map(
            large, evaluator, out, chunk_size=args.chunk_size, workers=args.workers, progress=False
        )
        result["large_file_mib"] = out.stat().st_size / 2**20
    if args.tracemalloc:
        result["driver_tracemalloc_peak_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    columns = space.nv + len(evaluator.columns())
    result.update(
        {
            "large_configs_per_s": summary.configs_per_second,
            "large_seconds": summary.seconds,
            "large_in_memory_mib": args.large * columns * 8 / 2**20,
            "driver_peak_rss_mib": _rss_mib(),
            "arrow_pool_peak_mib": pa.default_memory_pool().max_memory() / 2**20,
        }
    )
    if poller:
        result["worker_peak_rss_mib"] = poller.stop()
    return result


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="rail_arm", help="robot name or URDF")
    parser.add_argument(
        "--method",
        choices=("paper", "modal", "static", "move", "move-bounds"),
        default="modal",
        help="physics of the evaluator and of the plain loop (default modal; move: the rail "
        "move baselines.BENCH_MOVE, whose plain loop is baselines.move_loop; move-bounds: its "
        "closed-form bounds only, --move-figures bounds)",
    )
    parser.add_argument("--rail", help="mount on a rail along x, y or z")
    parser.add_argument(
        "--samples",
        type=int,
        default=200_000,
        help="configurations of the throughput runs (default 200000)",
    )
    parser.add_argument(
        "--baseline-samples",
        type=int,
        default=50_000,
        help="configurations of the plain loop (default 50000)",
    )
    parser.add_argument(
        "--large",
        type=int,
        default=10_000_000,
        help="configurations of the memory run; 0 skips it (default 10000000)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="pool size (default: the CPU count)",
    )
    parser.add_argument("--dask", metavar="ADDRESS", help="also run on this Dask scheduler")
    parser.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE)
    parser.add_argument("--evaluator", metavar="MODULE:FACTORY", help="default: from --method")
    parser.add_argument("--baseline", metavar="MODULE:FUNC", help="default: from --method")
    parser.add_argument(
        "--lean-baseline",
        metavar="MODULE:FUNC",
        help="the second baseline, on the same configurations: the leanest loop a user writes "
        "(rigid 7-joint model, crba, scipy eigh(K, M), FK twice; bundled rail arm only); "
        "'none' skips it (default baselines:lean_baseline; none for --method move, whose "
        "plain loop is already the lean one)",
    )
    parser.add_argument(
        "--tracemalloc",
        action="store_true",
        help="also trace Python allocations of the memory run (slower)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--memory-run", action="store_true", help=argparse.SUPPRESS)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    plug = args.method.replace("-", "_")
    args.evaluator = args.evaluator or f"baselines:{plug}_evaluator"
    args.baseline = args.baseline or f"baselines:{plug}_baseline"
    if args.lean_baseline is None:
        moving = args.method.startswith("move")
        args.lean_baseline = "none" if moving else "baselines:lean_baseline"
    if args.memory_run:
        print(json.dumps(memory_run(args)))
        return 0
    from railflex.errormap import JointSpace, RobotSource, SobolSampler, run_map

    spec = RobotSource(args.robot, args.rail)
    space = JointSpace.from_robot(spec.load())
    evaluator = _load(args.evaluator)(spec)
    baseline = _load(args.baseline)
    results: dict[str, Any] = {
        "robot": args.robot,
        "nv": space.nv,
        "workers": args.workers,
        "chunk_size": args.chunk_size,
        "evaluator": args.evaluator,
        "load_average_1_5_15_min": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }

    positions = SobolSampler(space, args.baseline_samples, seed=1).chunk(0, args.baseline_samples)
    # CPU time (all threads of this process) besides the wall clock: the machine is shared,
    # and a busy spell slows the 2-worker pipeline more than a 1-core loop.
    rate, cpu = _loop_rate(baseline, spec, positions)
    results["plain_loop_configs_per_s"] = rate
    results["plain_loop_cpu_us_per_config"] = cpu
    lean = _load(args.lean_baseline) if args.lean_baseline != "none" else None
    if lean is not None:
        try:
            rate, cpu = _loop_rate(lean, spec, positions)
            results["lean_loop_configs_per_s"] = rate
            results["lean_loop_cpu_us_per_config"] = cpu
        except ValueError as exc:  # the lean loop is defined for the bundled 7-joint arm
            print(f"lean loop skipped: {exc}", file=sys.stderr)

    sampler = SobolSampler(space, args.samples, seed=1)
    with tempfile.TemporaryDirectory(prefix="bench_map.") as tmp:
        runs = [
            ("pipeline_1_process", {"workers": 1}),
            (f"pipeline_{args.workers}_workers", {"workers": args.workers}),
        ]
        if args.dask:
            runs.append(("pipeline_dask", {"dask": args.dask}))
        for name, options in runs:
            cpu = time.process_time()
            summary = run_map(
                sampler,
                evaluator,
                Path(tmp) / f"{name}.parquet",
                chunk_size=args.chunk_size,
                progress=False,
                **options,
            )
            results[f"{name}_configs_per_s"] = summary.configs_per_second
            results[f"{name}_seconds"] = summary.seconds
            in_process = options.get("workers") == 1 or getattr(evaluator, "thread_safe", False)
            if in_process and "dask" not in options:  # not a pool's or a cluster's CPU
                cpu_us = (time.process_time() - cpu) / len(sampler) * 1e6
                results[f"{name}_cpu_us_per_config"] = cpu_us

    if args.large:  # in a fresh process, so that its peak RSS is the large map's alone
        argv = [
            sys.executable,
            __file__,
            "--memory-run",
            "--robot",
            args.robot,
            "--large",
            str(args.large),
            "--workers",
            str(args.workers),
            "--chunk-size",
            str(args.chunk_size),
            "--evaluator",
            args.evaluator,
        ]
        argv += ["--rail", args.rail] if args.rail else []
        argv += ["--tracemalloc"] if args.tracemalloc else []
        child = subprocess.run(argv, capture_output=True, text=True, check=True)
        results.update(json.loads(child.stdout.strip().splitlines()[-1]))

    if hasattr(os, "getloadavg"):  # the machine is shared: its load at the end, too
        results["load_average_after_1_5_15_min"] = list(os.getloadavg())
    pipeline = results[f"pipeline_{args.workers}_workers_configs_per_s"]
    results["ratio_vs_plain_loop"] = pipeline / results["plain_loop_configs_per_s"]
    if "lean_loop_configs_per_s" in results:
        results["ratio_vs_lean_loop"] = pipeline / results["lean_loop_configs_per_s"]
    if args.json:
        print(json.dumps(results))
        return 0
    width = max(map(len, results))
    for key, value in results.items():
        shown = f"{value:,.1f}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {shown}")
    print(f"pipeline on {args.workers} workers / plain loop: {results['ratio_vs_plain_loop']:.2f}x")
    if "ratio_vs_lean_loop" in results:
        print(
            f"pipeline on {args.workers} workers / lean loop: {results['ratio_vs_lean_loop']:.2f}x"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
