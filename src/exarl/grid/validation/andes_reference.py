"""Reference trajectories from ANDES (Cui, Li, Tomsovic, IEEE TPWRS 2021) for validation.

:func:`run_andes` loads a PSS/E raw + dyr case in ANDES 2.x, adds a three-phase bus
fault (ANDES ``Fault``: shunt ``rf + j xf`` to ground from ``tf`` to ``tc``), runs the
time-domain simulation (implicit trapezoid, fixed step ``dt``) and returns numpy arrays.
Results are cached as ``.npz`` under the user cache directory
(``$EXARL_CACHE_DIR`` or ``$XDG_CACHE_HOME/exarl/andes`` or ``~/.cache/exarl/andes``),
keyed by the arguments, the input files' contents and the ANDES version.

ANDES is an optional dependency (``pip install exarl[validate]``); only
:func:`run_andes` imports it.

Notes
-----
* ANDES loads PSS/E loads as constant power in the power flow and converts them to
  constant impedance for the time domain (its ``PQ`` defaults ``p2z``/``q2z``), which
  matches our static-load convention.
* ``fixt=1, shrinkt=0`` makes the step really fixed: ANDES does not shrink it when
  Newton fails; a failed step raises :class:`RuntimeError` instead of silently
  giving a different time grid. Fault start/clear instants are added to the grid by
  ANDES, so ``t`` holds both the pre- and the post-switching solution at each event.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

__all__ = ["run_andes", "cache_dir"]

_MACHINES = ("GENROU", "GENCLS")


def cache_dir() -> Path:
    """Directory of cached ANDES runs (created on demand)."""
    env = os.environ.get("EXARL_CACHE_DIR")
    if env:
        return Path(env) / "andes"
    base = os.environ.get("XDG_CACHE_HOME") or (Path.home() / ".cache")
    return Path(base) / "exarl" / "andes"


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def run_andes(case_raw: str | os.PathLike, dyr: str | os.PathLike | None, fault_bus: int | None,
              fault_start: float = 1.0, duration: float = 0.08, t_end: float = 8.0,
              dt: float = 0.005, *, xf: float = 1e-4, rf: float = 0.0,
              use_cache: bool = True, cache: str | os.PathLike | None = None) -> dict:
    """Run an ANDES time-domain simulation with a self-clearing three-phase bus fault.

    Parameters
    ----------
    case_raw, dyr : path-like
        PSS/E raw (v33) and dyr files ANDES can load (e.g. the RLGC 39-bus case
        without motors).
    fault_bus : int or None
        Faulted bus number; ``None`` or ``duration == 0`` gives a run without fault.
    fault_start, duration : float
        Fault applied at ``fault_start`` s and cleared ``duration`` s later.
    t_end, dt : float
        Simulated time and fixed integration step (s).
    xf, rf : float
        Fault reactance and resistance (pu on the system base).
    use_cache : bool
        Read/write the ``.npz`` cache.
    cache : path-like, optional
        Cache directory (default :func:`cache_dir`).

    Returns
    -------
    dict of numpy arrays
        ``t`` (n_t,) s; ``bus`` (n_bus,) bus numbers; ``V`` (n_t, n_bus) pu and
        ``angle`` (n_t, n_bus) rad bus voltages; ``gen_bus`` (n_gen,) bus numbers of
        the machines; ``delta`` (n_t, n_gen) rotor angles (rad) and ``omega``
        (n_t, n_gen) speeds (pu); ``v_pf``/``angle_pf`` (n_bus,) power-flow solution;
        ``wall_time`` () s of the ANDES run (of the original run if cached).

    Raises
    ------
    RuntimeError
        ANDES power flow or time-domain simulation failed.
    """
    raw_p = Path(case_raw).resolve()
    dyr_p = Path(dyr).resolve() if dyr is not None else None
    faulted = fault_bus is not None and duration > 0
    key_data = {
        "raw": _file_digest(raw_p), "dyr": _file_digest(dyr_p) if dyr_p else None,
        "fault_bus": int(fault_bus) if faulted else None,
        "fault_start": float(fault_start) if faulted else None,
        "duration": float(duration) if faulted else None,
        "t_end": float(t_end), "dt": float(dt), "xf": float(xf), "rf": float(rf),
    }
    import andes  # optional dependency

    key_data["andes"] = andes.__version__
    key = hashlib.sha256(json.dumps(key_data, sort_keys=True).encode()).hexdigest()[:20]
    cdir = Path(cache) if cache is not None else cache_dir()
    cfile = cdir / f"{raw_p.stem}_{key}.npz"
    if use_cache and cfile.exists():
        with np.load(cfile) as z:
            return {k: z[k] for k in z.files}

    import time

    andes.config_logger(stream_level=40)
    t0 = time.perf_counter()
    ss = andes.load(str(raw_p), addfile=str(dyr_p) if dyr_p else None, setup=False,
                    no_output=True, default_config=True)
    if faulted:
        ss.add("Fault", {"bus": int(fault_bus), "tf": float(fault_start),
                         "tc": float(fault_start + duration), "xf": float(xf), "rf": float(rf)})
    ss.setup()
    ss.PFlow.config.tol = 1e-10
    ss.PFlow.run()
    if not ss.PFlow.converged:
        raise RuntimeError(f"ANDES power flow of {raw_p.name} did not converge")
    v_pf = np.array(ss.Bus.v.v, dtype=float)
    a_pf = np.array(ss.Bus.a.v, dtype=float)
    tds = ss.TDS
    tds.config.tf = float(t_end)
    tds.config.tstep = float(dt)
    tds.config.fixt = 1
    tds.config.shrinkt = 0
    tds.config.no_tqdm = 1
    tds.config.criteria = 0  # do not stop on angle separation: report what happens
    tds.run()
    if tds.busted or not np.isclose(ss.dae.t, t_end):
        raise RuntimeError(f"ANDES time-domain simulation of {raw_p.name} stopped at "
                           f"t = {float(ss.dae.t):.4f} s (fault at bus {fault_bus})")
    wall = time.perf_counter() - t0
    ts = ss.dae.ts
    t = np.asarray(ts.t, dtype=float)
    V = np.asarray(ts.y[:, ss.Bus.v.a], dtype=float)
    ang = np.asarray(ts.y[:, ss.Bus.a.a], dtype=float)
    gen_bus, delta, omega = [], [], []
    for name in _MACHINES:
        mdl = getattr(ss, name)
        if mdl.n == 0:
            continue
        gen_bus.extend(int(b) for b in mdl.bus.v)
        delta.append(ts.x[:, mdl.delta.a])
        omega.append(ts.x[:, mdl.omega.a])
    order = np.argsort(gen_bus, kind="stable")
    out = {
        "t": t,
        "bus": np.asarray(ss.Bus.idx.v, dtype=np.int64),
        "V": V,
        "angle": ang,
        "gen_bus": np.asarray(gen_bus, dtype=np.int64)[order],
        "delta": np.hstack(delta)[:, order] if delta else np.zeros((len(t), 0)),
        "omega": np.hstack(omega)[:, order] if omega else np.zeros((len(t), 0)),
        "v_pf": v_pf,
        "angle_pf": a_pf,
        "wall_time": np.asarray(wall),
    }
    if use_cache:
        cdir.mkdir(parents=True, exist_ok=True)
        tmp = cfile.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **out)
        os.replace(tmp, cfile)
    return out
