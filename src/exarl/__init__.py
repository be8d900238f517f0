"""exarl: parallel Augmented Random Search for expensive scientific simulations.

>>> import exarl
>>> run = exarl.train({"env": {"id": "Pendulum-v1"}, "train": {"iterations": 2}})  # doctest: +SKIP
>>> act = exarl.load_policy(run.path)                                                # doctest: +SKIP
"""

from exarl._version import __version__
from exarl.api import evaluate_policy, load_policy, train

__all__ = ["train", "load_policy", "evaluate_policy", "__version__"]
