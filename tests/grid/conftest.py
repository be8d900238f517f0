"""Shared fixtures for the grid tests: the reference data directory (optional)."""

from __future__ import annotations

from pathlib import Path

import pytest

REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference"
IEEE39 = REFERENCE / "ieee39"
GRIDPACK_RAW = IEEE39 / "hadrec/testData/IEEE39/IEEE39bus_multiloads_xfmr4_smallX_slackmvachange_v33_single.raw"
GRIDPACK_DYR = IEEE39 / "hadrec/testData/IEEE39/IEEE39bus_3AC_exdc1_gridpack.dyr"
RLGC_RAW = IEEE39 / "hadrec/testData/IEEE39_rllib/IEEE39bus_multiloads_xfmr4_smallX_v33.raw"
RLGC_RAW_V30 = IEEE39 / "rlgc/testData/IEEE39/IEEE39bus_multiloads_xfmr4_smallX_v30.raw"
RLGC_DYR = IEEE39 / "rlgc/testData/IEEE39/IEEE39bus_3AC.dyr"
RLGC_DYR_NOMOTOR = IEEE39 / "rlgc/testData/IEEE39/IEEE39bus.dyr"
GRIDPACK_RUNS = REFERENCE / "gridpack-runs"


@pytest.fixture
def reference():
    """The ieee39 reference directory; skips the test when it is absent."""
    if not IEEE39.is_dir():
        pytest.skip("reference data ../shared/reference/ieee39 not present")
    return IEEE39


@pytest.fixture
def write(tmp_path):
    """Write a text file into tmp_path and return its path."""

    def _write(name: str, text: str, encoding: str = "utf-8") -> Path:
        p = tmp_path / name
        p.write_text(text, encoding=encoding)
        return p

    return _write


# A small synthetic PSS/E v33 case: slack 1, PV 2, PQ 3 (345 kV) and 4 (138 kV behind a
# transformer with an off-nominal tap and a phase shift), a fixed shunt at 3.
RAW33 = """\
0,   100.00, 33, 0, 1, 60.00     / PSS(R)E 33 RAW created by hand
SYNTHETIC 4 BUS
FOR TESTS
     1,'ONE         ', 345.0000,3,   1,   1,   1,1.0200,   0.0000,1.1,0.9,1.1,0.9
     2,'TWO         ', 345.0000,2,   1,   1,   1,1.0100,  -2.0000,1.1,0.9,1.1,0.9
     3,'THREE       ', 345.0000,1,   1,   1,   1,1.0000,  -4.0000,1.1,0.9,1.1,0.9
     4,'FOUR        ', 138.0000,1,   1,   1,   1,1.0000,  -6.0000,1.1,0.9,1.1,0.9
0 / END OF BUS DATA, BEGIN LOAD DATA
     3,'1 ',1,   1,   1,   150.000,    50.000,     0.000,     0.000,     0.000,     0.000,   1,1,0
     4,'1 ',1,   1,   1,    80.000,    20.000,     0.000,     0.000,     0.000,     0.000,   1,1,0
     4,'2 ',0,   1,   1,   999.000,   999.000,     0.000,     0.000,     0.000,     0.000,   1,1,0
0 / END OF LOAD DATA, BEGIN FIXED SHUNT DATA
     3,'1 ',1,     0.000,    30.000
0 / END OF FIXED SHUNT DATA, BEGIN GENERATOR DATA
     1,'1 ',   100.000,    20.000,  999.000, -999.000,1.02000,     0,   200.000,   0.00000,   0.25000,   0.00000,   0.00000,   1.00000,1,  100.0,  9999.000, -9999.000,   1,1.0000,0,1,0,1,0,1,0,0
     2,'1 ',   130.000,    10.000,   60.000,  -60.000,1.01000,     0,   150.000,   0.00300,   0.20000,   0.00000,   0.00000,   1.00000,1,  100.0,  9999.000, -9999.000,   1,1.0000,0,1,0,1,0,1,0,0
0 / END OF GENERATOR DATA, BEGIN BRANCH DATA
     1,     2,'1 ',   0.01000,   0.10000,   0.20000,    0.00,    0.00,    0.00,  0.00000,  0.00000,  0.00000,  0.00000,1,1,   0.00,  1,1.0000
     1,     3,'1 ',   0.02000,   0.15000,   0.10000,    0.00,    0.00,    0.00,  0.01000,  0.02000,  0.00000, -0.01000,1,1,   0.00,  1,1.0000
     2,     3,'1 ',   0.01500,   0.12000,   0.10000,    0.00,    0.00,    0.00,  0.00000,  0.00000,  0.00000,  0.00000,1,1,   0.00,  1,1.0000
     2,     3,'2 ',   0.01500,   0.12000,   0.10000,    0.00,    0.00,    0.00,  0.00000,  0.00000,  0.00000,  0.00000,0,1,   0.00,  1,1.0000
0 / END OF BRANCH DATA, BEGIN TRANSFORMER DATA
     3,     4,    0,'1 ',1,2,1,   0.00100,  -0.00500,2,'            ',1,   1,1.0000
   0.00200,   0.08000,  200.00
1.025000,345.000000,3.000000,    0.00,    0.00,    0.00, 0,     0,1.500000,0.510000,1.500000,0.510000, 33,  0, 0.00, 0.00, 0.00
0.990000,138.000000
0 / END OF TRANSFORMER DATA, BEGIN AREA DATA
    1,     1,    0.000,    10.000,'AREA1       '
0 / END OF AREA DATA, BEGIN TWO-TERMINAL DC DATA
0 / END OF TWO-TERMINAL DC DATA, BEGIN VOLTAGE SOURCE DC DATA
0 / END OF VOLTAGE SOURCE DC DATA, BEGIN IMPEDANCE CORRECTION DATA
0 / END OF IMPEDANCE CORRECTION DATA, BEGIN MULTI-TERMINAL DC DATA
0 / END OF MULTI-TERMINAL DC DATA, BEGIN MULTI-SECTION LINE DATA
0 / END OF MULTI-SECTION LINE DATA, BEGIN ZONE DATA
    1,'ZONE_1      '
0 / END OF ZONE DATA, BEGIN INTER-AREA TRANSFER DATA
0 / END OF INTER-AREA TRANSFER DATA, BEGIN OWNER DATA
    1,'OWNER1      '
0 / END OF OWNER DATA, BEGIN FACTS DEVICE DATA
0 / END OF FACTS DEVICE DATA, BEGIN SWITCHED SHUNT DATA
0 / END OF SWITCHED SHUNT DATA, BEGIN GNE DATA
0 / END OF GNE DATA, BEGIN INDUCTION MACHINE DATA
0 / END OF INDUCTION MACHINE DATA
Q
"""

# dyr records for RAW33, with a BOM, comments, multi-line records, a trailing comment
# after '/', comma and blank separators, and an ACMTBLU1 user load model.
DYR = (
    "\ufeff\n"
    "// machine at the slack: classical\n"
    "1 'GENCLS' 1  5.0  0.0/ CONSTANT INTERNAL VOLTAGE\n"
    "2 'GENROU'  1   6.0   0.05   0.8   0.06\n"
    "                4.0   0.0    1.8   1.7   0.30\n"
    "                0.55  0.25   0.15  0.10  0.40 /\n"
    "2, 'EXDC1' ,1,0.0,40.0,0.1,0.0,0.0,1.0,-1.0,0.1,0.5,0.05,0.7,0.0,2.8,0.08,3.7,0.33 /\n"
    "@! an old-style comment line\n"
    "2 'TGOV1'   1   0.05  0.49  1.1  0.0\n"
    "                2.1   7.0   0.0 /\n"
    "3, 'USRLOD', 1, 'ACMTBLU1', 12, 1, 0, 35, 9, 29, 16, 0.033, 0.40, 0.02, 0.05, 0,"
    " 0.98, 0.5, 0.124, 0.114, 0.3, 0.0, 1.0, 6.0, 2.0, 12.0, 3.2, 11.0, 2.5, 0.86, 0.20,"
    " 0.95, 1.0, -3.3, 0.5, 0.4, 0.65, 0.55, 15, 1.0, 2.9, 0.0, 0.5, 0.02, 0.90, 5.0 /\n"
)
