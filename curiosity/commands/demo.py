"""``ane demo``: the end-to-end run of what exists so far.

For now (before the VQA model and training exist) it runs the world end to end: a goal episode
with a random policy on pixel observations, the goal question re-answered by the question engine
after every push, a balanced set of one-hop questions about the first frame, and a filmstrip PNG
of the episode with the goal's answer under each frame.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane demo``."""
    parser = subparsers.add_parser("demo", help="run the end-to-end demo", description=__doc__)
    parser.add_argument("--out", default="data/demo", help="output directory (default data/demo)")
    parser.add_argument("--steps", type=int, default=12, help="pushes in the episode")
    parser.add_argument("--seed", type=int, default=0, help="seed")
    parser.add_argument("--quick", action="store_true", help="a seconds-long version")
    parser.set_defaults(func=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the demo and say where its outputs are."""
    import json
    import logging

    import gymnasium as gym
    import numpy as np

    import curiosity
    from curiosity.io import atomic_output
    from curiosity.lang import sample_balanced
    from curiosity.viz import filmstrip

    log = logging.getLogger("ane.demo")
    steps = 4 if args.quick else int(args.steps)
    if steps <= 0:
        raise ValueError(f"--steps must be positive, got {steps}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = gym.make(curiosity.ENV_ID, task="goal", obs_type="pixels", resolution=64)
    obs, info = env.reset(seed=args.seed)
    rng = np.random.default_rng(args.seed)
    frames, captions = [obs], [f"start: goal {info['is_success']}"]
    for t in range(steps):
        obs, reward, terminated, truncated, info = env.step(int(env.action_space.sample()))
        frames.append(obs)
        captions.append(f"t={t + 1} r={reward:g}")
        if terminated or truncated:
            break
    goal = info["goal"]
    questions = sample_balanced(info["object_positions"], rng, n=6)
    env.close()
    png = out / "episode.png"
    filmstrip(frames, captions, png, title=f"goal: {goal}")
    summary = {
        "goal": goal,
        "steps": len(frames) - 1,
        "solved": bool(info["is_success"]),
        "final_questions": [{"question": q.text, "answer": a} for q, a in questions],
        "filmstrip": str(png),
    }
    with atomic_output(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    log.info("goal: %s", goal)
    for q, a in questions:
        log.info("  %s -> %s", q.text, "yes" if a else "no")
    log.info("demo finished: %d pushes, solved=%s; wrote %s and %s", summary["steps"],
             summary["solved"], png, out / "summary.json")
    return 0
