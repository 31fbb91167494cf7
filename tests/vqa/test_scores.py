"""The report's metric families on hand-written rows (no model, no file)."""

from __future__ import annotations

import numpy as np

from vqa.evaluation.scores import (
    Rows,
    accuracy_scores,
    boundary_scores,
    confusion_scores,
    flip_scores,
    majority_answers,
)


def _rows() -> Rows:
    has_next = np.array([True, True, False, True])
    return Rows(
        families=["one_hop", "two_hop"],
        family=np.array(["one_hop", "one_hop", "two_hop", "two_hop"]),
        hops=np.array([1, 1, 2, 2]),
        relation_set=np.array(["left", "front", "left+behind", "left+behind"]),
        colour_pair=np.array(["red-blue", "red-blue", "red-cyan", "red-cyan"]),
        heldout=np.zeros(4, bool),
        answer=np.array([1, 0, 1, 0]),
        pred=np.array([1, 1, 1, 0]),
        majority=np.array([1, 1, 0, 0]),
        has_next=has_next,
        answer_next=np.array([0, 0, 0]),  # a true flip on the first row only
        pred_next=np.array([0, 1, 1]),  # predicted flips on the first and last
        geometry={
            "near": np.array([True, False, False, False]),
            "near_distance": np.array([True, False, False, False]),
            "near_angle": np.zeros(4, bool),
            "margin": np.array([0.001, 0.03, 0.2, 0.2]),
        },
        near_next=np.array([False, False, False]),
    )


def test_accuracy_confusion_and_flips_of_hand_written_rows() -> None:
    rows = _rows()
    acc = accuracy_scores(rows)
    assert acc["overall"] == {"acc": 0.75, "n": 4} and acc["majority_baseline"] == 0.5
    assert acc["per_family"]["one_hop"] == {"acc": 0.5, "n": 2, "majority_acc": 0.5}
    assert list(acc["per_colour_pair"]) == ["one_hop"] and "heldout" not in acc
    assert confusion_scores(rows)["overall"] == {"tp": 2, "fp": 1, "fn": 0, "tn": 1}
    flips = flip_scores(rows)
    assert flips["overall"]["tp"] == 1 and flips["overall"]["fp"] == 1
    assert flips["false_flips_per_transition"] == round(1 / 3, 5)
    assert flips["errors_near_any"] == 0.0 and flips["transitions_near_any"] == round(1 / 3, 5)
    assert set(boundary_scores(rows)["per_family"]) == {"one_hop", "two_hop"}


def test_the_majority_answer_comes_from_the_train_split() -> None:
    split = np.array([0, 0, 1])
    frame_rows = np.array([0, 2, 3, 5])
    row_answer = np.array([0, 0, 1, 1, 1])
    majority = majority_answers(split, frame_rows, np.zeros(5, int), row_answer, np.array([0]), 2)
    assert majority == {0: 0, 1: 1}  # family 1 has no rows: yes
