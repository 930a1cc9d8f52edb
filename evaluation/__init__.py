"""Monte Carlo evaluation of joint policies, sPoA/ePoA (paper Sec. IV.B, V.C-V.D), figures and reports.

Modules: ``hoeffding`` (episode counts), ``montecarlo`` (Algorithm 1 in the batched simulator),
``store`` (evaluation folders on disk), ``policies`` (what ``--policy`` names), ``poa`` (sPoA,
ePoA, dPoA, confidence intervals), ``behaviour`` (Sec. V.C metrics), ``plots`` (figures),
and the commands ``evaluate``, ``spoa``, ``report``.
"""
