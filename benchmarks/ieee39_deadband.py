"""Would a deadband on the trained policies' actions close the unseen "reward >= no action" gap?

Each trained run of ``--runs`` (``ieee39_robust-s*`` as ``benchmarks/ieee39_application.py``
leaves them) is played on a scenario set under the paper's Eq. 1 with each bus's action set to 0
wherever it sheds less than ``tau`` of that bus's load in a step, for each ``tau`` of ``--taus``;
per seed and ``tau``: cases scoring at least no action, cases meeting the envelope, total reward.

    python benchmarks/ieee39_deadband.py [--runs benchmarks/results/tmp-ieee39] [--set unseen]
        [--taus 0 0.01 0.02 0.04]
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from exarl.api import LoadedPolicy
from exarl.shedding import baselines as bl
from exarl.shedding import evaluation
from exarl.shedding.scenarios import SETS


class Deadband(bl.PolicyController):
    """The policy with actions of magnitude below ``tau`` (a fraction of the load) set to 0."""

    def __init__(self, policy, tau: float):
        super().__init__(policy, f"policy, deadband {tau:g}")
        self.tau = tau

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        a = super().act(t, obs)
        return np.where(np.abs(a) < self.tau, 0.0, a)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=Path(__file__).parent / "results" / "tmp-ieee39")
    ap.add_argument("--set", default="unseen", choices=sorted(SETS))
    ap.add_argument("--taus", type=float, nargs="+", default=[0.0, 0.01, 0.02, 0.04])
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    cases = SETS[args.set]
    runs = sorted(args.runs.glob("ieee39_robust-s*"), key=lambda r: int(r.name.rsplit("-s", 1)[1]))
    if not runs:
        ap.error(f"--runs {args.runs}: no ieee39_robust-s* run directories")
    none = None
    for run in runs:
        policy = LoadedPolicy(run)
        kwargs = evaluation.reported_kwargs(policy.meta["env"]["kwargs"])
        if none is None:
            none = {(r.case, r.operating_point): r.reward for r in evaluation.run(bl.NoAction(), cases, kwargs)}
        cells = []
        for tau in args.taus:
            rs = evaluation.run(Deadband(policy, tau), cases, kwargs)
            ok = sum(r.reward >= none[r.case, r.operating_point] - 1e-9 for r in rs)
            cells.append(f"{tau:g}: {ok} / {sum(r.meets_envelope for r in rs)} / {sum(r.reward for r in rs):.0f}")
        print(f"{run.name} (>= no action / envelope / total of {len(cases)}) | " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main()
