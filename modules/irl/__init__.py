"""Modular inverse reinforcement learning (Rothkopf & Ballard 2013; per-module discounts as
in Zhang, Zhang, Hayhoe & Ballard 2018): recover each module's reward weight and discount
from observed walking, under the paper's softmax arbitration over summed Q (Eq. 9).

Pure numpy / scipy: ``model`` (each module's own MDP counted from sampled transitions),
``dp`` (Q for unit reward at any discount and its derivative), ``likelihood`` (Eq. 9
log-likelihood and gradient), ``fit`` (maximum likelihood, bootstrap intervals). The
transitions are sampled from the MuJoCo-free walkway world by
``tools.experiments.irl_world``; the runner and files: ``tools.experiments.irl``.
"""
