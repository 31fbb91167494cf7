"""The relational answer head: a learned parser and a learned pair-relation module on the
position head's predicted positions (``fusion="relational"``).

In this world every colour names one object, so a one-, two- or three-hop question is the AND
of up to three pair relations "object b is R of object a" (:func:`curiosity.lang.program.
relation_triples`). The head mirrors that structure, and can learn both halves from the
answers alone (the auxiliary losses below supervise them where that is too slow):

* **relations**: a small MLP on the displacement ``p_b - p_a`` of every ordered pair of the
  predicted table positions (and its length) gives the probability of each of the 4 relations
  (``left``, ``right``, ``front``, ``behind``); a pair of an object with itself never relates;
* **parser**: a Linear on the question encoding gives, for each of up to :data:`HOPS` hops,
  a softmax over the anchor object, over the target object and over the relation, and a gate
  (the probability that the hop is used);
* **answer**: hop h holds with ``s_h = sum_{a,b,r} anchor_h(a) target_h(b) relation_h(r)
  P(r; a, b)``, and ``P(yes) = prod_h (gate_h s_h + 1 - gate_h)``. The two logits are
  ``(log P(no), log P(yes))``, so the usual cross-entropy is the binary log-loss.

This is the structure of a neural module network (the execution engine of clevr-iep's
program-executor model) with the layout fixed by the language. The relation module learns from
the answers alone. The parser can too in principle, but from scratch, beside a position head that
is still learning, the two stay at chance (measured: validation accuracy 0.52 after 1 000 steps
of the recipe), so training may supervise the parse, as clevr-iep trains its program generator on
the generator's programs: ``ane train-vqa --aux-parse W`` adds ``W x`` :meth:`RelationalHead.
parse_loss` against :func:`parse_targets` of each question's program. Learned from the answers
alone, the relation module places the distance limit loosely (measured: 9 of 10 of its false
"holds" on true positions are pairs farther apart than the limit), so training may also
supervise it: ``--aux-relations W`` adds ``W x`` :meth:`RelationalHead.relation_loss`, the rule's
labels of every ordered pair of the frame's true positions. At inference the model
answers from pixels and the question alone. The model needs the position head with
``position_features`` (it reads the positions the readout appends); ``fc_dims`` are the
relation MLP's hidden sizes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import Tensor, nn

from curiosity.lang.program import relation_triples
from curiosity.lang.relations import RELATIONS as RELATION_NAMES
from curiosity.lang.relations import relation_index, relation_tensor
from curiosity.world import OBJECT_COLORS

HOPS = 3
"""Most hops a question may have (the language's families go up to three)."""
RELATIONS = len(RELATION_NAMES)
"""Relations of the language (4: ``curiosity.lang.relations.RELATIONS``, in that order)."""
DISPLACEMENT_SCALE = 4.0
"""Table metres -> the relation MLP's input scale (the arena is about 1.2 m wide)."""
_EPS = 1e-6


def parse_targets(program: str) -> NDArray[np.int64]:
    """The parse a question's program implies: ``(HOPS, 3)`` rows of (anchor object, relation,
    target object) indices, one per relate step in program order, ``-1`` for unused hops.

    Args:
        program: The program's JSON (a dataset's ``/programs``).

    Raises:
        ValueError: The program relates more than :data:`HOPS` times.
    """
    out = np.full((HOPS, 3), -1, dtype=np.int64)
    triples = relation_triples(program)
    if len(triples) > HOPS:
        raise ValueError(f"a program with {len(triples)} relations; the head parses <= {HOPS}")
    for h, (anchor, relation, target) in enumerate(triples):
        out[h] = (
            OBJECT_COLORS.index(anchor),
            relation_index(relation),
            OBJECT_COLORS.index(target),
        )
    return out


class RelationalHead(nn.Module):
    """Parser + pair relations -> ``(log P(no), log P(yes))`` logits.

    Args:
        q_dim: Size of the question encoding.
        objects: Objects whose ``(x, y)`` the positions hold (the position head's outputs / 2).
        hidden: Hidden sizes of the pair-relation MLP.
    """

    def __init__(self, q_dim: int, objects: int, hidden: Sequence[int]) -> None:
        super().__init__()
        self.objects = int(objects)
        self.slot = 2 * self.objects + RELATIONS + 1  # anchor, target, relation, gate
        dims = [3, *(int(d) for d in hidden)]
        layers: list[nn.Module] = []
        for a, b in zip(dims, dims[1:], strict=False):
            layers += [nn.Linear(a, b), nn.ReLU()]
        self.relation = nn.Sequential(*layers, nn.Linear(dims[-1], RELATIONS))
        self.parser = nn.Linear(q_dim, HOPS * self.slot)

    def parse_loss(self, q: Tensor, targets: Tensor) -> Tensor:
        """Cross-entropy of the parser against ``(R, HOPS, 3)`` :func:`parse_targets`: of the
        anchor, relation and target of each used hop, and of every hop's gate."""
        z = self.parser(q.float()).view(q.shape[0], HOPS, self.slot)
        n, used = self.objects, targets[..., 0] >= 0
        gate = F.binary_cross_entropy_with_logits(z[..., -1], used.float())
        if not bool(used.any()):
            return gate
        z, t = z[used], targets[used]
        return gate + (
            F.cross_entropy(z[:, :n], t[:, 0])
            + F.cross_entropy(z[:, 2 * n : 2 * n + RELATIONS], t[:, 1])
            + F.cross_entropy(z[:, n : 2 * n], t[:, 2])
        )

    def relation_loss(self, positions: Tensor) -> Tensor:
        """Binary cross-entropy of the pair-relation module on ``(B, 2 * objects)`` true
        positions against the world's rule (:func:`curiosity.lang.relations.relation_tensor`),
        over every ordered pair of distinct objects and every relation."""
        truth = relation_tensor(positions.detach().float().cpu().view(-1, self.objects, 2).numpy())
        target = torch.from_numpy(truth.transpose(0, 2, 3, 1).astype(np.float32)).to(positions)
        off = ~torch.eye(self.objects, dtype=torch.bool, device=positions.device)
        logits = self._relation_logits(positions)
        return F.binary_cross_entropy_with_logits(logits[:, off], target[:, off])

    def question_half(self, q: Tensor) -> Tensor:
        """The parsed program of each question: ``(R, HOPS, slot)`` probabilities (anchor,
        target and relation softmaxes, then the gate), what inference caches per question."""
        z = self.parser(q).view(q.shape[0], HOPS, self.slot)
        n = self.objects
        return torch.cat(
            [
                z[..., :n].softmax(-1),
                z[..., n : 2 * n].softmax(-1),
                z[..., 2 * n : 2 * n + RELATIONS].softmax(-1),
                torch.sigmoid(z[..., -1:]),
            ],
            dim=-1,
        )

    def image_half(self, positions: Tensor) -> Tensor:
        """``(B, 2 * objects)`` positions -> ``(B, objects, objects, RELATIONS)``: the
        probability that b (axis 2) is R of a (axis 1)."""
        probs = torch.sigmoid(self._relation_logits(positions))
        eye = torch.eye(self.objects, dtype=torch.bool, device=positions.device)
        return probs.masked_fill(eye[None, :, :, None], 0.0)

    def _relation_logits(self, positions: Tensor) -> Tensor:
        """``(B, 2 * objects)`` -> ``(B, objects, objects, RELATIONS)`` logits of the relation
        MLP (b on axis 2 relative to a on axis 1; the diagonal is not masked)."""
        p = positions.float().view(positions.shape[0], self.objects, 2)
        d = p[:, None, :, :] - p[:, :, None, :]
        x = torch.cat([d, d.norm(dim=-1, keepdim=True)], dim=-1) * DISPLACEMENT_SCALE
        return self.relation(x)

    def _logits(self, log_yes: Tensor) -> Tensor:
        log_no = torch.log1p(-log_yes.exp().clamp(max=1 - _EPS))
        return torch.stack([log_no, log_yes], dim=-1)

    def _answer(self, program: Tensor, holds: Tensor) -> Tensor:
        gate = program[..., -1]
        return (gate * holds + 1 - gate).clamp(_EPS, 1.0).log().sum(-1)

    def _split(self, program: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        n = self.objects
        return program[..., :n], program[..., n : 2 * n], program[..., 2 * n : 2 * n + RELATIONS]

    def forward(self, q: Tensor, positions: Tensor, row_image: Tensor) -> Tensor:
        """Logits ``(R, 2)`` of row r = question ``q[r]`` on frame ``positions[row_image[r]]``
        (in float32, also under autocast: the answer is a product of probabilities)."""
        with torch.autocast(q.device.type, enabled=False):
            program = self.question_half(q.float())
            relations = self.image_half(positions)[row_image]
            anchor, target, relation = self._split(program)
            holds = torch.einsum("rha,rhb,rhk,rabk->rh", anchor, target, relation, relations)
            return self._logits(self._answer(program, holds))

    def grid(self, program: Tensor, relations: Tensor) -> Tensor:
        """Logits ``(B, Q, 2)`` of every question (``question_half``) on every frame
        (``image_half``)."""
        anchor, target, relation = self._split(program.to(relations.dtype))
        holds = torch.einsum("qha,qhb,qhk,zabk->zqh", anchor, target, relation, relations)
        return self._logits(self._answer(program[None].to(relations.dtype), holds))
