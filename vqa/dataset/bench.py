"""Benchmark of dataset generation (``ane bench --suite dataset``): frames/s and QA rows/s with
1 and 2 workers, bytes per frame, peak memory, and the ratio to the bare render rate."""

from __future__ import annotations

import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any


def _tree_rss(pid: int) -> int:
    """Resident bytes of a process and its descendants (Linux /proc)."""
    total, stack = 0, [pid]
    while stack:
        p = stack.pop()
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) * 1024
            for task in Path(f"/proc/{p}/task").iterdir():
                stack.extend(int(c) for c in (task / "children").read_text().split())
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
    return total


class _PeakMemory:
    def __init__(self) -> None:
        self.peak = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.peak = max(self.peak, _tree_rss(os.getpid()))
            time.sleep(0.1)

    def __enter__(self) -> _PeakMemory:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def run(quick: bool = False, frames: int | None = None, seed: int = 0, **_: Any) -> dict[str, Any]:
    """Generate one-hop datasets with 1 and 2 workers and report the rates.

    Args:
        quick: A short run (rougher figures).
        frames: Frames per run (default 4000, quick 400).
        seed: Dataset seed.
    """
    from curiosity.bench import BenchConfig, measure_floors
    from vqa.dataset.config import GenerateConfig
    from vqa.dataset.generate import generate

    n = frames or (400 if quick else 4000)
    floor_ms = measure_floors(BenchConfig(steps=50 if quick else 300))["pixel_floor_ms"]
    out: dict[str, Any] = {
        "frames": n,
        "questions_per_frame": 10,
        "families": ["one_hop"],
        "pixel_floor_ms": round(floor_ms, 3),
        "bare_render_rate_fps": round(1000 / floor_ms, 1),
    }
    config = GenerateConfig(frames=n, questions_per_frame=10, seed=seed)
    with tempfile.TemporaryDirectory(prefix="ane-bench-") as folder:
        for workers in (1, 2):
            path = Path(folder) / f"w{workers}.h5"
            stats: dict[str, float] = {}
            with _PeakMemory() as memory:
                start = time.perf_counter()
                generate(config, path, workers=workers, show_progress=False, stats=stats)
                elapsed = time.perf_counter() - start
            fps = n / elapsed
            steady = stats.get("steady_frames_per_s", fps)
            out[f"workers_{workers}"] = {
                "seconds": round(elapsed, 2),
                "startup_s": round(stats.get("startup_s", 0.0), 2),
                "merge_s": round(stats.get("merge_s", 0.0), 2),
                "frames_per_s": round(fps, 1),
                "steady_frames_per_s": round(steady, 1),
                "qa_rows_per_s": round(fps * config.questions_per_frame, 1),
                "steady_ms_per_frame_per_worker": round(1000 * workers / steady, 3),
                "steady_vs_bare_render_per_worker": round(1000 * workers / steady / floor_ms, 3),
                "bytes_per_frame": round(path.stat().st_size / n, 1),
                "peak_rss_mb": round(memory.peak / 2**20, 1),
            }
    w2 = out["workers_2"]
    out["projected_100k_frames_min_2_workers"] = round(
        (w2["startup_s"] + w2["merge_s"] * 100_000 / n + 100_000 / w2["steady_frames_per_s"]) / 60,
        2,
    )
    return out
