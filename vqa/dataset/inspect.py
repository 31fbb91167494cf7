"""Summaries and previews of a dataset file (``ane inspect``)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from vqa.dataset.format import open_dataset, read_json_attr


def summarize(path: str | Path) -> dict[str, Any]:
    """Counts per split and family, answer balance, flip rates, size, config.

    Raises:
        DatasetError: The file is missing, foreign, incomplete or corrupt.
    """
    with open_dataset(path) as f:
        families = read_json_attr(f, "families")
        split_names = read_json_attr(f, "split_names")
        frame_split = f["split"][()]
        qa_frame = f["qa/frame"][()]
        qa_question = f["qa/question"][()]
        answer = f["qa/answer"][()].astype(bool)
        answer_next = f["qa/answer_next"][()]
        q_family = f["questions/family"][()]
        q_heldout = f["questions/heldout"][()]
        row_family = q_family[qa_question]
        row_split = frame_split[qa_frame]
        has_next = answer_next >= 0
        flips = has_next & (answer_next.astype(bool) != answer)
        out: dict[str, Any] = {
            "file": str(path),
            "bytes": os.path.getsize(path),
            "bytes_per_frame": round(os.path.getsize(path) / max(1, f["images"].shape[0]), 1),
            "frames": int(f["images"].shape[0]),
            "episodes": int(np.unique(f["episode"][()]).size),
            "rows": int(answer.size),
            "distinct_questions": int(q_family.size),
            "distinct_programs": int(f["programs"].shape[0]),
            "resolution": int(f["images"].shape[1]),
            "splits": {},
            "families": {},
            "config": read_json_attr(f, "config"),
            "seed": int(f.attrs["seed"]),
            "heldout_triples": read_json_attr(f, "heldout_triples"),
            "git_commit": str(f.attrs["git_commit"]),
            "package_version": str(f.attrs["package_version"]),
        }
        for s, name in enumerate(split_names):
            rows = row_split == s
            out["splits"][name] = {
                "frames": int((frame_split == s).sum()),
                "episodes": int(np.unique(f["episode"][()][frame_split == s]).size),
                "rows": int(rows.sum()),
                "heldout_rows": int((rows & q_heldout[qa_question]).sum()),
            }
        for k, name in enumerate(families):
            rows = row_family == k
            n = int(rows.sum())
            with_next = rows & has_next
            out["families"][name] = {
                "rows": n,
                "true_fraction": round(float(answer[rows].mean()), 4) if n else None,
                "flip_rate": round(float(flips[with_next].mean()), 4) if with_next.any() else None,
            }
    return out


def format_summary(summary: dict[str, Any]) -> str:
    """A readable multi-line version of :func:`summarize`'s result."""
    lines = [
        f"{summary['file']}: {summary['frames']} frames ({summary['resolution']}x"
        f"{summary['resolution']}), {summary['episodes']} episodes, {summary['rows']} QA rows, "
        f"{summary['distinct_questions']} distinct questions / {summary['distinct_programs']} "
        f"programs, {summary['bytes'] / 1e6:.1f} MB ({summary['bytes_per_frame']:.0f} B/frame)",
        "split   frames  episodes     rows  heldout-rows",
    ]
    for name, s in summary["splits"].items():
        lines.append(
            f"{name:<6} {s['frames']:>7} {s['episodes']:>9} {s['rows']:>8} {s['heldout_rows']:>13}"
        )
    lines.append("family      rows  true-fraction  flip-rate")
    for name, s in summary["families"].items():
        tf = "-" if s["true_fraction"] is None else f"{s['true_fraction']:.3f}"
        fr = "-" if s["flip_rate"] is None else f"{s['flip_rate']:.3f}"
        lines.append(f"{name:<10} {s['rows']:>6} {tf:>14} {fr:>10}")
    lines.append(
        f"seed {summary['seed']}, commit {summary['git_commit']}, "
        f"version {summary['package_version']}"
    )
    lines.append("config " + json.dumps(summary["config"], sort_keys=True))
    return "\n".join(lines)


def preview(path: str | Path, out: str | Path, *, count: int = 12, seed: int = 0) -> Path:
    """A PNG grid of ``count`` random frames, each with one of its questions and the answer."""
    from curiosity.viz import filmstrip

    with open_dataset(path) as f:
        n = f["images"].shape[0]
        rng = np.random.default_rng(seed)
        picks = np.sort(rng.choice(n, size=min(count, n), replace=False))
        frame_rows = f["frame_rows"][()]
        texts = f["questions/text"]
        frames, captions = [], []
        for i in picks:
            a, b = int(frame_rows[i]), int(frame_rows[i + 1])
            frames.append(f["images"][int(i)])
            if b > a:
                row = a + int(rng.integers(b - a))
                q = int(f["qa/question"][row])
                text = texts[q].decode("utf-8")
                answer = "yes" if f["qa/answer"][row] else "no"
                captions.append(f"#{i}: {text} -> {answer}")
            else:
                captions.append(f"#{i}")
    return filmstrip(frames, captions, out, title=str(path), columns=4)
