"""exarl's simulator against GridPACK's reference runs of the canonical IEEE 39-bus case.

Runs the shipped ``ieee39_gridpack`` case -- the one the RL environment runs, with GridPACK's
machine bases in it (MBASE of generators 30, 31 raised to 1.2 |S| of their power-flow output,
as GridPACK's GENSAL ``load()`` does; see exarl.grid.validation.gridpack_reference) -- without
its motors for the ``nomotor_*`` runs. Prints, for every run in the reference directory, the
bus-voltage RMS and max difference outside 50 ms after each switching event and the max
rotor-speed difference (targets 0.005 / 0.02 / 1e-3 pu); for the motor runs it prints them up
to clearing and after it, where the two differ by design (GridPACK's thermal trip at V ~ 0,
see exarl.grid.models.acmtblu1). ``--raw-bases`` runs the case with the raw MBASE instead
(for comparison only). Writes benchmarks/results/gridpack_compare{,_rawbases}.{md,png}.

    python benchmarks/gridpack_compare.py [--ref ../shared/reference/gridpack-runs] [--raw-bases]
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

from exarl.grid.scenario import Scenario
from exarl.grid.validation.gridpack_reference import DEFAULT_DIR, align, differences, gridpack_case, read_run, simulate

RESULTS = Path(__file__).parent / "results"
RUNS = [
    ("nomotor_hadrecgen_fixed/a_bus4_dur0.08.csv.gz", False, Scenario(4, 1.0, 0.08), (1.0, 1.08)),
    ("nomotor_hadrecgen_fixed/d_nofault.csv.gz", False, Scenario(), ()),
    ("motor_fixed/a_bus4_dur0.08.csv.gz", True, Scenario(4, 1.0, 0.08), (1.0, 1.08)),
    ("motor_fixed/e_bus4_dur0.08_shed504-507-518_20pct_t1.18_1.28.csv.gz", True, Scenario(4, 1.0, 0.08),
     (1.0, 1.08, 1.18, 1.28)),
    ("motor_fixed/d_nofault.csv.gz", True, Scenario(), ()),
]


def raw_bases(case):
    """``case`` with the raw MBASE of the machines GridPACK's rule raised (comparison only)."""
    case = copy.deepcopy(case)
    for b in case.provenance.get("machine_bases", {}).get("changed", []):
        case.generators.mbase[case.generator_index(b["bus"], b["id"])] = b["raw_mbase"]
    return case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ref", type=Path, default=DEFAULT_DIR)
    ap.add_argument("--raw-bases", action="store_true", help="raw MBASE instead of GridPACK's")
    args = ap.parse_args()
    suffix = "_rawbases" if args.raw_bases else ""
    RESULTS.mkdir(exist_ok=True)
    lines = ["| run | window | V RMS diff (pu) | V max diff (pu) | max speed diff (pu) |", "|---|---|---|---|---|"]
    aligned = {}
    for name, motors, scenario, events in RUNS:
        head, data = read_run(args.ref / name)
        case = gridpack_case(motors=motors)
        if args.raw_bases:
            case = raw_bases(case)
        trace = simulate(case, scenario, shed_times=(1.18, 1.28) if "shed" in name else ())
        a = align(trace, head, data)
        aligned[name] = a
        windows = [("whole run", slice(None))] if not motors else [
            ("to clearing (t <= 1.08 s)", a.t <= 1.08 + 1e-9), ("after clearing", a.t > 1.08 + 1e-9)]
        if motors and not events:
            windows = [("whole run", slice(None))]
        for label, sel in windows:
            sub = type(a)(a.t[sel], a.buses, a.v_ours[sel], a.v_ref[sel], a.speed_ours[sel], a.speed_ref[sel],
                          a.generators)
            d = differences(sub, events)
            lines.append(f"| {name} | {label} | {d['v_rms']:.4f} | {d['v_max']:.4f} | {d['speed_max']:.2e} |")
    table = "\n".join(lines) + "\n"
    (RESULTS / f"gridpack_compare{suffix}.md").write_text(table)
    print(table)
    plot(aligned, RESULTS / f"gridpack_compare{suffix}.png")


def plot(aligned: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4), dpi=110)
    panels = [("nomotor_hadrecgen_fixed/a_bus4_dur0.08.csv.gz", "no motors, bus-4 fault 0.08 s"),
              ("motor_fixed/a_bus4_dur0.08.csv.gz", "motors, bus-4 fault 0.08 s"),
              ("motor_fixed/e_bus4_dur0.08_shed504-507-518_20pct_t1.18_1.28.csv.gz", "motors, + 2 x 20 % shed")]
    for ax, (name, title) in zip(axes, panels):
        a = aligned[name]
        for j, bus in enumerate(b for b in (4, 504, 507, 518) if b in a.buses):
            i = a.buses.index(bus)
            ax.plot(a.t, a.v_ref[:, i], color=f"C{j}", lw=2.2, alpha=0.45, label=f"GridPACK V{bus}")
            ax.plot(a.t, a.v_ours[:, i], color=f"C{j}", lw=1.0, ls="--", label=f"exarl V{bus}")
        ax.set_title(title)
        ax.set_xlabel("time (s)")
        ax.set_ylim(0.0, 1.1)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("|V| (pu)")
    axes[0].legend(fontsize=7, ncol=2, loc="lower right")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


if __name__ == "__main__":
    main()
