"""The SB3 callbacks of a training run, one job each, composed in a ``CallbackList`` by
:func:`curiosity.training.run.train` in this order:

1. :class:`CollectionThreads` (batched vec env only): few torch threads while the rollout is
   collected, every core for the updates;
2. :class:`PeriodicCheckpoint`: a checkpoint before every ``checkpoint_every``-th rollout (and
   before the first, so a run stopped at any time can resume);
3. :class:`IntrinsicReward`: at the end of each rollout (SB3 has then filled the buffer and
   computed GAE) the intrinsic reward of every transition is assembled: the ICM/RND error of
   (s, a, s') with the module as it was during the rollout, plus ``bonus`` x answer flips (Ask
   & Explore); ``s'`` of the last step of an episode is its terminal observation. It is
   normalised (``IntrinsicNormalizer``), scaled by ``int_coef`` and added to the buffer's
   rewards (extrinsic, unnormalised);
4. :class:`RecomputeReturns` (when rewards were added, or GAE is non-episodic): returns and
   advantages are recomputed from the new rewards: episodic by default, or with every done
   ignored (``episodic=False``, the authors' code; SB3's bootstrap of truncated episodes is then
   taken back out of the rewards, since the return runs on into the next episode). With
   ``--gae two-stream`` :class:`TwoStreamReturns` takes its place: the intrinsic reward was kept
   out of the buffer, the advantages become episodic A_ext (SB3's value head) + continuing A_int
   (a separate critic, :class:`~curiosity.training.critic.IntrinsicCritic`), and that critic is
   trained on the intrinsic returns;
5. :class:`TrainModule` (ICM/RND): the module is trained on the rollout for ``n_epochs`` x
   minibatches, after its rewards were computed;
6. :class:`RolloutMetrics`: one row per rollout to ``metrics.csv`` and TensorBoard; it holds
   the run's rollout, episode and wall-time counters that a checkpoint saves;
7. :class:`ProgressBar`: the progress bar over timesteps.

The order is part of the results: the module's rewards use the module before its update, the
returns use the new rewards, and the metrics see them all.
"""

from curiosity.training.callbacks.metrics import RolloutMetrics
from curiosity.training.callbacks.module import TrainModule
from curiosity.training.callbacks.progress import PeriodicCheckpoint, ProgressBar
from curiosity.training.callbacks.returns import (
    RecomputeReturns,
    continuing_gae,
    recompute_returns,
    two_stream_returns,
)
from curiosity.training.callbacks.rewards import IntrinsicReward
from curiosity.training.callbacks.threads import CollectionThreads
from curiosity.training.callbacks.two_stream import TwoStreamReturns

__all__ = [
    "CollectionThreads",
    "IntrinsicReward",
    "PeriodicCheckpoint",
    "ProgressBar",
    "RecomputeReturns",
    "RolloutMetrics",
    "TrainModule",
    "TwoStreamReturns",
    "continuing_gae",
    "recompute_returns",
    "two_stream_returns",
]
