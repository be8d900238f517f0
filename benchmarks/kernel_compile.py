"""Cold compile time of the simulator's kernel: what a first run pays before its first step.

Each measurement is a fresh process with an empty numba cache (``NUMBA_CACHE_DIR`` a new
temporary directory), timing ``Simulator(case)`` in CPU seconds (the machine is shared: CPU time
is what the compile costs, wall time what it waited), then the same in a second process that
loads the kernel from that cache. Two kernels, as :func:`exarl.grid.kernel.entry_points_for`
compiles them: the shipped cases' models (``ieee39_rlgc``) and every registered model (the IEEE
300 zone-1 composite-load case, if ``--reference`` holds RLGC's files).

    python benchmarks/kernel_compile.py [--reference ../shared/reference]

Writes ``benchmarks/results/kernel_compile.md``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
IEEE300 = Path("large") / "rlgc" / "testData" / "IEEE300"

BUILD = """
import os, resource, time, warnings
os.environ.setdefault("OMP_NUM_THREADS", "1")
warnings.simplefilter("ignore")
from exarl.grid.simulator import Simulator
{load}
t = time.process_time()
Simulator(case, batch=1, observe={observe}, controlled=())
print(time.process_time() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)
"""

CASES = {
    "shipped models (ieee39_rlgc)": ("from exarl.grid.case_json import load_case\ncase = load_case('ieee39_rlgc')",
                                     (4, 15, 21)),
    "every registered model (IEEE 300, zone-1 composite loads)": (
        "from exarl.grid.case_psse import load_psse\n"
        "case = load_psse('{folder}/IEEE300Bus_modified_noHVDC_v2.raw', '{folder}/IEEE300_dyn_cmld_zone1.dyr')",
        (3, 5, 12)),
}


def build_seconds(code: str, cache: str) -> tuple[float, float]:
    """(CPU seconds of ``Simulator(case)``, peak RSS GiB) in a fresh process using numba cache ``cache``."""
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, "NUMBA_CACHE_DIR": cache},
                         capture_output=True, text=True, check=True).stdout.split()
    return float(out[-2]), float(out[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=Path,
                    default=Path(__file__).resolve().parents[1] / ".." / "shared" / "reference")
    args = ap.parse_args()
    folder = args.reference / IEEE300
    rows = ["| kernel | cold compile (CPU s) | peak RSS (GiB) | from the cache (CPU s) |", "|---|---:|---:|---:|"]
    for name, (load, observe) in CASES.items():
        if "{folder}" in load and not folder.is_dir():
            print(f"{name}: skipped (no {folder})")
            continue
        code = BUILD.format(load=load.format(folder=folder), observe=observe)
        with tempfile.TemporaryDirectory() as cache:
            cold, rss = build_seconds(code, cache)
            warm, _ = build_seconds(code, cache)
        rows.append(f"| {name} | {cold:.0f} | {rss:.1f} | {warm:.1f} |")
        print(rows[-1], flush=True)
    text = "# Kernel compile time (one process, empty numba cache)\n\n" + "\n".join(rows) + "\n"
    (RESULTS / "kernel_compile.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
