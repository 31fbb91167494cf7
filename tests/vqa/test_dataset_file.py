"""The HDF5 file a generator writes: schema, answers, balance, splits, held-out triples."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from curiosity.lang import Program, Scene, execute, parse_question
from tests.vqa.conftest import SMALL
from vqa.dataset.config import GenerateConfig
from vqa.dataset.format import FORMAT_VERSION, open_dataset
from vqa.vocab import Vocabulary, tokenize


def test_schema_and_attributes(small_dataset: Path) -> None:
    with open_dataset(small_dataset) as f:
        n, k = SMALL.frames, SMALL.questions_per_frame
        assert f["images"].shape == (n, 64, 64, 3) and f["images"].dtype == np.uint8
        assert f["images"].chunks == (1, 64, 64, 3) and f["images"].compression == "gzip"
        assert f["positions"].shape == (n, 5, 3) and f["positions"].dtype == np.float32
        for name in ("episode", "step"):
            assert f[name].shape == (n,) and f[name].dtype == np.int32
        assert f["qa/frame"].shape == (n * k,)
        np.testing.assert_array_equal(f["frame_rows"][()], np.arange(n + 1) * k)
        assert f["questions/tokens"].dtype == np.int32
        assert f.attrs["format_version"] == FORMAT_VERSION
        assert GenerateConfig.from_json(f.attrs["config"]) == SMALL
        assert f.attrs["seed"] == SMALL.seed
        assert json.loads(f.attrs["families"]) == list(SMALL.families)
        prov = json.loads(f.attrs["provenance"])
        assert {"versions", "git_commit", "created_utc"} <= set(prov)
        assert prov["versions"]["mujoco"]
        assert f.attrs["git_commit"]
        assert bool(f.attrs["complete"])


def test_steps_count_up_within_episodes(small_dataset: Path) -> None:
    with h5py.File(small_dataset) as f:
        episode, step = f["episode"][()], f["step"][()]
    starts = np.flatnonzero(np.diff(episode, prepend=-1))
    assert np.all(step[starts] == 0)
    inner = np.setdiff1d(np.arange(episode.size), starts)
    assert np.all(step[inner] == step[inner - 1] + 1)
    assert np.all(np.diff(episode) >= 0)


def test_answers_match_the_question_engine_on_stored_positions(small_dataset: Path) -> None:
    with h5py.File(small_dataset) as f:
        positions = f["positions"][()].astype(np.float64)
        programs = [Program.from_json(p) for p in f["programs"].asstr()[()]]
        q_program = f["questions/program"][()]
        texts = [t.decode() for t in f["questions/text"][()]]
        frame, question = f["qa/frame"][()], f["qa/question"][()]
        answer, answer_next = f["qa/answer"][()], f["qa/answer_next"][()]
        episode = f["episode"][()]
    for row in range(frame.size):
        program = programs[q_program[question[row]]]
        i = frame[row]
        assert execute(program, Scene(positions[i])) == bool(answer[row])
        last = i + 1 == episode.size or episode[i + 1] != episode[i]
        if last:
            assert answer_next[row] == -1
        else:
            assert execute(program, Scene(positions[i + 1])) == bool(answer_next[row])
    for q, text in enumerate(texts):  # each wording parses to the program stored with it
        assert parse_question(text).program.key == programs[q_program[q]].key


def test_tokens_encode_the_text(small_dataset: Path) -> None:
    with h5py.File(small_dataset) as f:
        vocab = Vocabulary.from_json(f.attrs["vocab"])
        texts = [t.decode() for t in f["questions/text"][()]]
        tokens = f["questions/tokens"][()]
    for text, ids in zip(texts, tokens, strict=True):
        assert ids[0] == 1 and vocab.decode(ids) == " ".join(tokenize(text))
        assert np.all(ids[np.flatnonzero(ids == 2)[0] + 1 :] == 0)


def test_balance_per_family(small_dataset: Path) -> None:
    with h5py.File(small_dataset) as f:
        family = f["questions/family"][()][f["qa/question"][()]]
        answer = f["qa/answer"][()]
    for k in range(len(SMALL.families)):
        rows = family == k
        assert rows.sum() == SMALL.frames * SMALL.questions_per_frame // len(SMALL.families)
        assert abs(answer[rows].mean() - 0.5) < 0.05


def test_splits_are_disjoint_by_episode(small_dataset: Path) -> None:
    with h5py.File(small_dataset) as f:
        episode, split = f["episode"][()], f["split"][()]
    for e in np.unique(episode):
        assert np.unique(split[episode == e]).size == 1
    assert set(np.unique(split)) == {0, 1, 2}
    assert (split == 0).sum() > (split == 2).sum()


def test_heldout_triples_never_in_training(small_dataset: Path) -> None:
    with h5py.File(small_dataset) as f:
        heldout = {tuple(t) for t in json.loads(f.attrs["heldout_triples"])}
        programs = [Program.from_json(p) for p in f["programs"].asstr()[()]]
        q_program, q_heldout = f["questions/program"][()], f["questions/heldout"][()]
        row_q = f["qa/question"][()]
        row_split = f["split"][()][f["qa/frame"][()]]
    assert len(heldout) == 20  # a quarter of the 80 triples
    for q in range(q_program.size):
        assert q_heldout[q] == bool(set(programs[q_program[q]].relation_triples()) & heldout)
    assert not q_heldout[row_q[row_split == 0]].any()
    assert q_heldout[row_q[row_split != 0]].any()
