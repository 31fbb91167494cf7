"""Benchmark of the VQA model (``ane bench --suite vqa``): answerer latency on one thread and
training throughput.

Latency: :class:`~vqa.answerer.VQAAnswerer` answering n = 1..8 cached one-hop questions on B = 1
and B = 8 new frames, one torch thread, fp32 and bf16, median of repeated calls (weights do not
change the cost, so an untrained model of each architecture is measured). Training: rows/s and
frames/s of the training step (64 frames x 10 one-hop questions, Adam) with every core.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

KEYPOINTS: dict[str, Any] = {
    "coords": True,
    "image_head": "keypoints",
    "cnn_layers": 2,
    "cnn_channels": 32,
    "keypoints": 16,
    "fusion": "product",
    "wordvec_dim": 64,
    "rnn_dim": 64,
    "fc_dims": [256, 256],
    "position_outputs": 10,
}
"""The model of ``ane train-vqa --recipe keypoints`` (tests check it matches the recipe)."""

POSITIONS: dict[str, Any] = {
    **KEYPOINTS,
    "position_hidden": [256, 256],
    "position_features": True,
    "position_detach": True,
}
"""The model of ``ane train-vqa --recipe positions`` (tests check it matches the recipe)."""

RELATIONAL: dict[str, Any] = {**POSITIONS, "fusion": "relational", "fc_dims": [64, 64]}
"""The model of ``ane train-vqa --recipe relational`` (tests check it matches the recipe)."""


def _refined(glimpse: int, base: dict[str, Any] = POSITIONS) -> dict[str, Any]:
    from curiosity.env.render import object_plane_homography

    camera = [float(c) for c in object_plane_homography().ravel()]
    return {**base, "position_refine": glimpse, "position_camera": camera}


ARCHITECTURES: dict[str, dict[str, Any]] = {
    "default": {},
    "coords": {"coords": True},
    "film": {"fusion": "film"},
    "small (64 ch, proj 128)": {"cnn_channels": 64, "cnn_proj_dim": 128},
    "keypoints recipe": KEYPOINTS,
    "positions recipe": POSITIONS,
    "relational recipe": RELATIONAL,
    "refined recipe (positions + glimpse refiner 15)": _refined(15),
    "grounded recipe (relational + glimpse refiner 15)": _refined(15, RELATIONAL),
}
"""Architectures measured (CnnLstm keyword arguments)."""

TARGET_MS = 2.0


def _median_ms(fn: Any, repeats: int) -> float:
    for _ in range(max(3, repeats // 10)):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def latency(
    model_kwargs: dict[str, Any],
    *,
    repeats: int = 100,
    dtype: str = "float32",
    batches: tuple[int, ...] = (1, 8),
    seed: int = 0,
    executor: str = "model",
    checkpoint: str | None = None,
) -> dict[str, Any]:
    """Milliseconds per call and per frame of ``answer`` for n = 1..8 questions (one thread);
    ``executor="positions"`` times :class:`~vqa.answerer.PositionAnswerer` instead; with a
    ``checkpoint`` its trained model is timed instead of a fresh ``model_kwargs`` one."""
    import numpy as np
    import torch

    from curiosity.lang import SceneBatch, enumerate_questions
    from vqa.answerer import PositionAnswerer, VQAAnswerer
    from vqa.model import CnnLstm
    from vqa.vocab import language_vocabulary

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(seed)
        answerer: Any
        if checkpoint is not None:
            answerer = VQAAnswerer.from_checkpoint(checkpoint, dtype=dtype)
        else:
            vocab = language_vocabulary()
            answerer = VQAAnswerer(CnnLstm(len(vocab), **model_kwargs).eval(), vocab, dtype=dtype)
        if executor == "positions":
            answerer = PositionAnswerer(answerer)
        questions = enumerate_questions("one_hop")[:8]
        rng = np.random.default_rng(seed)
        out: dict[str, Any] = {}
        for b in batches:
            frames = rng.integers(0, 256, (b, 64, 64, 3), dtype=np.uint8)
            for n in (1, 2, 4, 8):
                answerer.answer(questions[:n], SceneBatch(frames=frames))  # fill the cache
                ms = _median_ms(
                    lambda n=n, frames=frames: answerer.answer(
                        questions[:n], SceneBatch(frames=frames)
                    ),
                    repeats,
                )
                out[f"B{b}_n{n}_ms"] = round(ms, 3)
                out[f"B{b}_n{n}_ms_per_frame"] = round(ms / b, 3)
        return out
    finally:
        torch.set_num_threads(threads)


def training_throughput(
    model_kwargs: dict[str, Any], *, steps: int = 8, amp: str = "none", seed: int = 0
) -> dict[str, float]:
    """Rows/s and frames/s of the training step, every core, 64 frames x 10 questions."""
    import numpy as np
    import torch
    import torch.nn.functional as F

    from curiosity.lang import enumerate_questions
    from vqa.model import CnnLstm
    from vqa.vocab import language_vocabulary

    torch.manual_seed(seed)
    vocab = language_vocabulary()
    model = CnnLstm(len(vocab), **model_kwargs)
    optimizer = torch.optim.Adam(model.parameters(), lr=5e-4, fused=True)
    questions = enumerate_questions("one_hop")
    rng = np.random.default_rng(seed)
    texts = [questions[i].text for i in rng.integers(0, len(questions), 640)]
    tokens = torch.from_numpy(vocab.encode_many(texts).astype(np.int64))
    images = torch.from_numpy(rng.integers(0, 256, (64, 3, 64, 64), dtype=np.uint8))
    row_image = torch.arange(64).repeat_interleave(10)
    answers = torch.from_numpy(rng.integers(0, 2, 640))

    def step() -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=amp == "bf16"):
            logits = model(images, tokens, row_image)
        loss = F.cross_entropy(logits.float(), answers)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    step()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    seconds = (time.perf_counter() - start) / steps
    return {
        "s_per_step": round(seconds, 3),
        "rows_per_s": round(640 / seconds, 1),
        "frames_per_s": round(64 / seconds, 1),
    }


def run(
    quick: bool = False, frames: int | None = None, seed: int = 0, vqa: str | None = None
) -> dict[str, Any]:
    """Latency of every architecture (fp32 and bf16) and training throughput of the default
    and the recipes.

    Args:
        quick: Fewer repeats and steps (rougher figures).
        frames: Unused (the suite makes its own inputs).
        seed: Seed of weights and inputs.
        vqa: A checkpoint (``best.pt`` or its run folder) whose trained model is timed too,
            with the network's answers and, if it has a position head, the executor's.

    Raises:
        CheckpointError: ``vqa`` is not a readable checkpoint (before anything is timed).
    """
    import torch

    from curiosity.provenance import usable_cpus

    repeats = 20 if quick else 200
    out: dict[str, Any] = {
        "cpu_cores": usable_cpus(),
        "target_ms_per_frame": TARGET_MS,
        "latency_1_thread": {},
        "training": {},
    }
    for key, kwargs, dtype, executor, checkpoint in latency_jobs(vqa):
        figures = latency(
            kwargs,
            repeats=repeats,
            dtype=dtype,
            seed=seed,
            executor=executor,
            checkpoint=checkpoint,
        )
        figures["meets_target_B1_n8"] = figures["B1_n8_ms"] <= TARGET_MS
        figures["meets_target_B8_n8_per_frame"] = figures["B8_n8_ms_per_frame"] <= TARGET_MS
        out["latency_1_thread"][key] = figures
    torch.set_num_threads(usable_cpus())
    out["training"] = _training(steps=2 if quick else 8, seed=seed)
    out["training"]["threads"] = torch.get_num_threads()
    return out


LatencyJob = tuple[str, dict[str, Any], str, str, str | None]
"""One latency measurement: its key, model arguments, dtype, executor and checkpoint (None: a
fresh model of those arguments)."""


def latency_jobs(vqa: str | None = None) -> list[LatencyJob]:
    """What :func:`run` times: every architecture in fp32 and bf16, the positions recipe's
    executor and, with a checkpoint ``vqa``, its model (and executor, if it has a position
    head).

    Raises:
        CheckpointError: ``vqa`` is not a readable checkpoint.
    """
    jobs: list[LatencyJob] = [
        (f"{name} {dtype}", kwargs, dtype, "model", None)
        for name, kwargs in ARCHITECTURES.items()
        for dtype in ("float32", "bfloat16")
    ]
    jobs.append(("positions recipe, executor float32", POSITIONS, "float32", "positions", None))
    if vqa is not None:
        from vqa.training.checkpoint import load_checkpoint

        data = load_checkpoint(vqa)  # a bad path fails here, in one line
        jobs.append((f"checkpoint {vqa} float32", {}, "float32", "model", vqa))
        if data["model_kwargs"].get("position_outputs"):
            jobs.append((f"checkpoint {vqa}, executor float32", {}, "float32", "positions", vqa))
    return jobs


def _training(steps: int, seed: int) -> dict[str, Any]:
    """Training throughput of the default and the recipes, without and with bf16 autocast (a
    CPU without bf16 support is noted, not fatal)."""
    out: dict[str, Any] = {}
    for amp in ("none", "bf16"):
        for name, kwargs in (
            ("default", {}),
            ("keypoints recipe", KEYPOINTS),
            ("positions recipe", POSITIONS),
            ("relational recipe", RELATIONAL),
        ):
            figures: dict[str, Any]
            try:
                figures = training_throughput(kwargs, steps=steps, amp=amp, seed=seed)
            except RuntimeError as error:  # e.g. oneDNN's bf16 LSTM on a CPU without bf16
                if amp == "none":
                    raise
                figures = {"unsupported": str(error).splitlines()[0][:200]}
            out[f"{name} amp={amp}"] = figures
    return out
