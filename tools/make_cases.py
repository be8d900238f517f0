#!/usr/bin/env python
"""Generate exarl's built-in IEEE 39-bus case files from the published PSS/E data.

Reads the reference raw + dyr files (``../shared/reference/ieee39`` by default, see its
README for provenance and licences) and writes our own JSON case format into
``src/exarl/grid/cases/``. The reference files themselves are never copied.

    python tools/make_cases.py [--reference DIR] [--out DIR]

Cases
-----
ieee39_gridpack
    Canonical case of the paper (GridPACK / HADREC): hadrec
    ``IEEE39bus_multiloads_xfmr4_smallX_slackmvachange_v33_single.raw`` +
    ``IEEE39bus_3AC_exdc1_gridpack.dyr``: GENSAL + EXDC1 + WSIEG1 at 30-38, GENCLS
    at 39, ACMTBLU1 at 504/507/518 with 43 % of the single aggregate bus load (the
    share is a constant in HADREC's GridPACK code, absent from the dyr; we write it
    into ``loads.motor_fraction``). The dyr lists GENSAL at bus 30 three times
    (identical); one is kept.
ieee39_rlgc
    RLGC/InterPSS variant: hadrec ``IEEE39_rllib/IEEE39bus_multiloads_xfmr4_smallX_v33.raw``
    (three loads per load bus) + rlgc ``IEEE39bus_3AC.dyr`` (GENROU, IEEET1,
    GAST/IEESGO/IEEEG1/TGOV1, ACMTBLU1 on load id 2 = the whole of that load).
ieee39_rlgc_nomotor
    Same raw + rlgc ``IEEE39bus.dyr`` (no motors); the case ANDES 2.0 also loads.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from exarl.grid.case import load_psse  # noqa: E402
from exarl.grid.psse import DynRecord  # noqa: E402

HADREC = "hadrec/testData"
RLGC = "rlgc/testData/IEEE39"
CASES = {
    "ieee39_gridpack": dict(
        raw=f"{HADREC}/IEEE39/IEEE39bus_multiloads_xfmr4_smallX_slackmvachange_v33_single.raw",
        dyr=f"{HADREC}/IEEE39/IEEE39bus_3AC_exdc1_gridpack.dyr",
        motor_share=0.43,
        description="IEEE 39-bus FIDVR case, GridPACK/HADREC variant (paper's canonical "
                    "case): 43 buses, GENSAL+EXDC1+WSIEG1, GENCLS at 39, ACMTBLU1 = 43 % "
                    "of the load at 504, 507, 518",
        repo="pnnl/HADREC @ 9341cdb601a8158ca9607d08ed42d5acdda6ffef (BSD-3-Clause)",
    ),
    "ieee39_rlgc": dict(
        raw=f"{HADREC}/IEEE39_rllib/IEEE39bus_multiloads_xfmr4_smallX_v33.raw",
        dyr=f"{RLGC}/IEEE39bus_3AC.dyr",
        motor_share=None,
        description="IEEE 39-bus FIDVR case, RLGC/InterPSS variant: GENROU+IEEET1, "
                    "GAST/IEESGO/IEEEG1/TGOV1, GENCLS at 39, ACMTBLU1 on load 2 at 504, "
                    "507, 518",
        repo="raw: pnnl/HADREC @ 9341cdb6 (BSD-3-Clause); dyr: RLGC-Project/RLGC @ "
             "6471d67e (Battelle BSD-style)",
    ),
    "ieee39_rlgc_nomotor": dict(
        raw=f"{HADREC}/IEEE39_rllib/IEEE39bus_multiloads_xfmr4_smallX_v33.raw",
        dyr=f"{RLGC}/IEEE39bus.dyr",
        motor_share=None,
        description="IEEE 39-bus case, RLGC variant without motor loads (loads in ANDES)",
        repo="raw: pnnl/HADREC @ 9341cdb6 (BSD-3-Clause); dyr: RLGC-Project/RLGC @ "
             "6471d67e (Battelle BSD-style)",
    ),
}


def make(name: str, reference: Path, out: Path) -> Path:
    spec = CASES[name]
    raw, dyr = reference / spec["raw"], reference / spec["dyr"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        case = load_psse(raw, dyr, name=name, motor_share=spec["motor_share"])
    notes = [str(w.message).replace(str(reference) + "/", "") for w in caught]
    # sources relative to the reference tree, not this machine's paths
    case.dynamics = [DynRecord(r.model, r.bus, r.id, r.params,
                               r.source.replace(str(reference) + "/", ""))
                     for r in case.dynamics]
    case.description = spec["description"]
    case.provenance = {
        "raw": spec["raw"], "dyr": spec["dyr"], "raw_version": case.provenance["raw_version"],
        "repository": spec["repo"],
        "generated_by": "tools/make_cases.py",
        "motor_share": spec["motor_share"] if spec["motor_share"] is not None else
        "1.0 (whole load carrying the ACMTBLU1 record)",
        "conversion_notes": notes,
    }
    path = out / f"{name}.json"
    case.save(path)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reference", type=Path, default=ROOT.parent / "shared/reference/ieee39")
    ap.add_argument("--out", type=Path, default=ROOT / "src/exarl/grid/cases")
    ap.add_argument("names", nargs="*", default=list(CASES))
    args = ap.parse_args(argv)
    if not args.reference.is_dir():
        ap.error(f"reference directory {args.reference} not found")
    for name in args.names:
        if name not in CASES:
            ap.error(f"unknown case {name!r}; choose from {', '.join(CASES)}")
        print(f"wrote {make(name, args.reference, args.out)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
