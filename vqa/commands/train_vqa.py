"""``ane train-vqa``: train the CNN+LSTM VQA model on a dataset file from ``ane generate``.

Trains on the file's train split and keeps the checkpoint with the best validation accuracy;
stops after --epochs, after --patience evaluations without improvement, or after --time-limit.
The run folder (--out) gets best.pt, last.pt, config.json, metrics.csv, tb/ (TensorBoard) and
metadata.json. --resume continues a stopped run exactly (options not given are taken from the
run's config.json; only --epochs, --time-limit, --patience, --threads, --workers and --device
may change).
"""

from __future__ import annotations

import argparse

from curiosity.commands.args import check_device, positive_float, positive_int


def _dims(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected sizes like 1024 or 1024,512, got {text!r}"
        ) from None


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``ane train-vqa``."""
    from vqa.commands.generate import parse_families

    p = subparsers.add_parser(
        "train-vqa", help="train the CNN+LSTM VQA model on a dataset file",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    p.add_argument("--data", help="the dataset file (.h5)")
    p.add_argument("--out", required=True, help="the run folder, e.g. data/checkpoints/NAME")
    p.add_argument("--families", type=parse_families, help="train on these families only (1,2,3)")
    p.add_argument("--epochs", type=positive_int, help="most epochs (default 30)")
    p.add_argument(
        "--time-limit",
        type=positive_float,
        metavar="MINUTES",
        help="stop (evaluate, save) after this many minutes",
    )
    p.add_argument(
        "--batch-frames", type=positive_int, help="frames per batch, all their rows (default 64)"
    )
    p.add_argument("--lr", type=float, help="Adam learning rate (default 5e-4)")
    p.add_argument("--weight-decay", type=float, help="Adam weight decay (default 0)")
    p.add_argument(
        "--patience",
        type=int,
        help="evaluations without improvement before stopping (default 5; 0 never)",
    )
    p.add_argument(
        "--eval-every",
        type=int,
        metavar="STEPS",
        help="validate every this many steps (default 0: once per epoch)",
    )
    p.add_argument("--val-frames", type=positive_int, help="validate on this many frames only")
    p.add_argument(
        "--amp",
        choices=("none", "bf16"),
        help="bf16 autocast for the training forward pass (default none)",
    )
    p.add_argument("--seed", type=int, help="the one seed (default 0)")
    p.add_argument("--threads", type=positive_int, help="torch threads (default: all cores)")
    p.add_argument("--workers", type=int, help="DataLoader worker processes (default 1)")
    p.add_argument(
        "--preload",
        action="store_true",
        default=None,
        help="read the training and validation frames into memory first",
    )
    p.add_argument("--device", help="cpu (default) or cuda")
    p.add_argument(
        "--recipe",
        choices=("baseline", "keypoints", "positions"),
        help="a named set of defaults: baseline (the clevr-iep CNN+LSTM, default) or "
        "keypoints (coordinates, keypoint head, product fusion, auxiliary position "
        "loss: the recipe of docs/vqa_model.md) or positions (keypoints with an "
        "MLP position head whose detached output the classifier also sees); explicit "
        "options override it",
    )
    p.add_argument(
        "--aux-positions",
        type=float,
        metavar="WEIGHT",
        help="auxiliary loss weight: predict the objects' table x, y from the image "
        "features (default 0: answers alone)",
    )
    p.add_argument(
        "--aux-hidden",
        type=_dims,
        metavar="SIZES",
        help="hidden sizes of the position head, e.g. 256,256 (default: linear)",
    )
    p.add_argument(
        "--position-features",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the classifier also sees the predicted positions (needs --aux-positions)",
    )
    p.add_argument(
        "--position-detach",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="with --position-features: only the auxiliary loss trains the position "
        "head (the answer loss does not reach it)",
    )
    model = p.add_argument_group("model (defaults: the clevr-iep CNN+LSTM baseline)")
    model.add_argument(
        "--coords",
        action="store_true",
        default=None,
        help="append x/y coordinate channels to the image",
    )
    model.add_argument(
        "--fusion",
        choices=("concat", "film", "product"),
        help="concat (default), film (the question modulates conv blocks) or "
        "product (Hadamard product of question and image projections)",
    )
    model.add_argument(
        "--image-head",
        choices=("flatten", "keypoints"),
        help="flatten (default: the flattened feature map) or keypoints "
        "(spatial soft-argmax of heat maps)",
    )
    model.add_argument(
        "--keypoints", type=positive_int, help="with --image-head keypoints: heat maps (default 16)"
    )
    model.add_argument(
        "--film-layers",
        type=positive_int,
        help="with --fusion film: modulated conv blocks (default 1)",
    )
    model.add_argument("--cnn-layers", type=positive_int, help="conv blocks (default 4)")
    model.add_argument("--cnn-channels", type=positive_int, help="conv channels (default 128)")
    model.add_argument("--cnn-proj-dim", type=int, help="1x1 projection channels (default 512)")
    model.add_argument("--wordvec-dim", type=positive_int, help="word embedding size (default 300)")
    model.add_argument("--rnn-dim", type=positive_int, help="LSTM size (default 256)")
    model.add_argument(
        "--rnn-forget-bias",
        type=float,
        help="initial LSTM forget-gate bias (default 0: PyTorch's init)",
    )
    model.add_argument(
        "--question-pool",
        choices=("last", "max"),
        help="question feature: the LSTM output at the last token (default) or "
        "the max over all its outputs",
    )
    model.add_argument("--fc-dims", type=_dims, help="classifier hidden sizes (default 1024)")
    model.add_argument(
        "--dropout", type=float, dest="classifier_dropout", help="classifier dropout (default 0)"
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--force", action="store_true", help="replace an existing run in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


CONFIG_OPTIONS = ("data", "out", "families", "epochs", "batch_frames", "lr", "weight_decay",
                  "patience", "eval_every", "val_frames", "amp", "seed", "threads", "workers",
                  "preload",
                  "device", "coords", "fusion", "film_layers", "cnn_layers", "cnn_channels",
                  "cnn_proj_dim", "image_head", "keypoints", "aux_positions", "aux_hidden",
                  "position_features", "position_detach", "wordvec_dim",
                  "rnn_dim", "rnn_forget_bias", "question_pool", "fc_dims",
                  "classifier_dropout")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Train and print the summary."""
    import json
    import logging
    from pathlib import Path

    from curiosity.errors import CommandError
    from vqa.train import RECIPES, TrainConfig, train

    check_device(args.device)
    given = {k: getattr(args, k) for k in CONFIG_OPTIONS if getattr(args, k) is not None}
    if args.time_limit is not None:
        given["time_limit_s"] = args.time_limit * 60.0
    if args.resume and args.force:
        raise CommandError("--resume and --force exclude each other")
    if args.resume:
        if args.recipe is not None:
            raise CommandError("--recipe applies to a new run, not to --resume")
        stored_path = Path(args.out) / "config.json"
        if not stored_path.exists():
            raise CommandError(f"cannot resume: {stored_path} does not exist")
        stored = json.loads(stored_path.read_text())
        stored.pop("time_limit_s", None)
        config = TrainConfig.from_dict({**stored, **given})
    else:
        if "data" not in given:
            raise CommandError("--data is required (except with --resume)")
        config = TrainConfig.from_dict({**RECIPES[args.recipe or "baseline"], **given})
    summary = train(config, resume=args.resume, force=args.force,
                    show_progress=not args.no_progress)  # fmt: skip
    logging.getLogger("ane.train-vqa").info(
        "%s: best validation accuracy %.4f (epoch %d, step %d); stopped by %s after %d steps, "
        "%.0f s of training (%.0f rows/s, %.1f frames/s)",
        summary["run"], summary["best_val_acc"], summary["best_epoch"], summary["best_step"],
        summary["stop_reason"], summary["steps"], summary["train_time_s"],
        summary["train_rows_per_s"], summary["train_frames_per_s"],
    )  # fmt: skip
    return 0
