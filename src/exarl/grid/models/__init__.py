"""Dynamic models: one module per model, and :data:`REGISTRY`, the one place that lists them.

Each module declares its PSS/E record name, its kind, its parameter table (whose ``dyr``
entries are the record's fields in PSS/E order), its states and its equations
(:mod:`exarl.grid.models.base` says what a module holds). Everything else reads the
registry: the PSS/E reader (:mod:`exarl.grid.psse_raw` / :mod:`~exarl.grid.psse_dyr`) the field names and the ``USRLOD``
flag, the case loaders the kind a record attaches to, the simulator the module, and the
kernel (:mod:`exarl.grid.kernel`) the dispatch functions below, generated from it.

Adding a model is one new module and its test: write ``models/<name>.py`` (see an existing
one of its kind, e.g. :mod:`~exarl.grid.models.tgov1`; blocks are in :mod:`~exarl.grid.models.lag`,
what exciters share in :mod:`~exarl.grid.models.excitation`) and add it to :data:`MODULES`;
``tests/grid/test_registry.py`` then checks its declarations, reads a dyr record of it back
and runs it in the simulator, and ``tests/grid/test_models.py`` holds its known answers.

The dispatch functions take a model's number within its kind (:attr:`ModelSpec.number`, its
position among the kind's models in :data:`MODULES`) and call that model's equation, for
one device in one scenario:

* generator: ``generator_source(k, c, x) -> (E'', exp(j delta))``,
  ``generator_field_current(k, c, x, rot, v) -> LadIfd`` (machine base),
  ``generator_derivatives(k, c, x, rot, v, efd, pm, dx) -> Te``; every generator model is a
  Norton source ``I = (E'' - V) y`` (``admittance``), which gives the kernel the terminal current;
* exciter: ``exciter_efd(k, c, x, u)``, ``exciter_derivatives(k, c, x, u, dx)``, ``u`` the
  tuple ``(Vt, It, LadIfd, Vs)`` of :data:`~exarl.grid.models.base.ExciterInput` (the efd of a
  static exciter is algebraic in them); It and LadIfd are computed only for the models that
  declare ``TERMINAL_CURRENT = True`` / ``FIELD_CURRENT = True``
  (``exciter_reads_terminal_current(k)``, ``exciter_reads_field_current(k)``; 0 for the others);
* governor: ``governor_pm(k, c, x, omega, pe)``, ``governor_derivatives(k, c, x, omega, pe, dx)``
  (speed deviation, electrical power on the machine base; Pe computed only for the models that
  declare ``ELECTRICAL_POWER = True``, ``governor_reads_electrical_power(k)``, else 0);
* stabilizer: ``stabilizer_output(k, c, x, u)``, ``stabilizer_derivatives(k, c, x, u, dx)``,
  ``u`` the tuple ``(omega, Pe, |Vt|)`` of :data:`~exarl.grid.models.base.StabilizerInput`; its
  output is the ``Vs`` of the generator's exciter;
* load (dynamic): ``load_voltage_terms(k, c, v, d)``, ``load_weights(k, c, d, fonline)``,
  ``load_admittance(k, c, w, v, x, vt)``, ``load_source(k, c, x, w)`` (the Norton source
  current of a load with an internal voltage, which declares ``NORTON = True``:
  ``load_has_source(k)``; 0 for the others), ``load_frequency(k, c, x)`` (its measured
  frequency), ``load_derivatives(k, c, x, d, vc, fbus, dx, vt)`` (``vc`` the complex terminal
  voltage), ``load_update_discrete(k, c, x, d, v, dt)``.

>>> spec = REGISTRY["TGOV1"]
>>> spec.kind, spec.number, spec.dyr_fields
('governor', 2, ('R', 'T1', 'VMAX', 'VMIN', 'T2', 'T3', 'Dt'))
>>> " ".join(sorted(of_kind("exciter")))
'ESAC1A ESAC6A ESDC1A ESDC2A ESST3A EXAC1 EXAC2 EXDC1 EXPIC1 EXST1 IEEET1 IEEEX1 SCRX'
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType, ModuleType

from exarl.grid.models import (
    acmtblu1,
    cmldblu2,
    cmldelec,
    cmldmotor,
    cmldstatic,
    esac1a,
    esac6a,
    esdc1a,
    esdc2a,
    esst3a,
    exac1,
    exac2,
    exdc1,
    expic1,
    exst1,
    gast,
    gencls,
    genrou,
    gensal,
    ggov1,
    hygov,
    ieeeg1,
    ieeest,
    ieeet1,
    ieeex1,
    ieesgo,
    scrx,
    st2cut,
    tgov1,
    wsieg1,
)
from exarl.grid.models.base import KINDS, Param
from exarl.grid.models.base import jit_inline as jit

__all__ = ["KINDS", "COMPOSITE", "MODULES", "DISPATCHED", "SHIPPED", "dispatchers", "ModelSpec", "REGISTRY", "of_kind",
           "GENERATORS", "EXCITERS", "GOVERNORS", "STABILIZERS", "LOADS", "generator_source", "generator_field_current",
           "generator_derivatives", "exciter_efd", "exciter_derivatives", "exciter_reads_field_current",
           "exciter_reads_terminal_current", "governor_reads_electrical_power", "governor_pm", "governor_derivatives",
           "stabilizer_output", "stabilizer_derivatives", "load_voltage_terms", "load_weights", "load_admittance",
           "load_source", "load_frequency", "load_derivatives", "load_update_discrete", "load_has_source", "FLAGS"]

#: Every model, each kind's in dispatch order (a model's number is its position among its kind's).
MODULES: tuple[ModuleType, ...] = (gencls, gensal, genrou, exdc1, ieeet1, ieeex1, exst1, esst3a, esdc2a, esdc1a,
                                   exac1, esac1a, exac2, esac6a, scrx, expic1, wsieg1, ieeeg1, tgov1, gast, ieesgo,
                                   hygov, ggov1, ieeest, st2cut, acmtblu1, cmldmotor, cmldelec, cmldstatic, cmldblu2)
#: The kind of a record that is no device but builds several (:mod:`~exarl.grid.models.cmldblu2`):
#: it declares its fields and ``parts``; :mod:`exarl.grid.composite_load` expands it.
COMPOSITE = "composite"

#: The equations each kind's models define, with their arguments (after the model number).
EQUATIONS: dict[str, dict[str, str]] = {
    "generator": {"source": "c, x", "field_current": "c, x, rot, v", "derivatives": "c, x, rot, v, efd, pm, dx"},
    "exciter": {"efd": "c, x, u", "derivatives": "c, x, u, dx"},
    "governor": {"pm": "c, x, omega, pe", "derivatives": "c, x, omega, pe, dx"},
    "stabilizer": {"output": "c, x, u", "derivatives": "c, x, u, dx"},
    "load": {"voltage_terms": "c, v, d", "weights": "c, d, fonline", "admittance": "c, w, v, x, vt",
             "source": "c, x, w", "frequency": "c, x", "derivatives": "c, x, d, vc, fbus, dx, vt",
             "update_discrete": "c, x, d, v, dt"},
}
#: The set-up functions each kind's models define (numpy, over the devices).
SETUP: dict[str, tuple[str, ...]] = {
    "generator": ("init", "pack", "admittance"),
    "exciter": ("init", "pack"),
    "governor": ("init", "pack"),
    "stabilizer": ("init", "pack"),
    "load": ("init", "pack"),
}


@dataclass(frozen=True)
class ModelSpec:
    """One registered model, as its module declares it."""

    name: str
    """PSS/E model name (``NAME``), e.g. ``"GENROU"``."""
    kind: str
    """What it attaches to (``KIND``): one of :data:`KINDS`, or :data:`COMPOSITE`."""
    number: int
    """Its number within its kind, what the dispatch functions take."""
    module: ModuleType
    """The module: parameter table, ``init``/``pack`` and the equations."""
    dyr_fields: tuple[str, ...]
    """The parameters of a dyr record after ``(bus, 'NAME', id)``, in PSS/E order."""
    params: tuple[Param, ...]
    """The parameter table (``PARAMS``): the dyr fields and the values from elsewhere."""
    states: tuple[str, ...]
    """Names of its continuous states (``STATES``), in block order."""
    usrlod: bool
    """Written in a dyr file as a PSS/E ``USRLOD`` user model (``USRLOD``)."""
    component_of: str | None = None
    """The composite record whose part it is (``COMPONENT_OF``; no dyr record names it alone)."""

    @classmethod
    def of(cls, module: ModuleType, number: int) -> ModelSpec:
        """The spec of ``module``; :class:`TypeError` naming what it lacks."""
        kind = getattr(module, "KIND", None)
        if kind not in (*KINDS, COMPOSITE):
            raise TypeError(f"model module {module.__name__}: KIND must be one of {KINDS} or {COMPOSITE!r}, "
                            f"got {kind!r}")
        needed = (("NAME", "PARAMS", "parts") if kind == COMPOSITE
                  else ("NAME", "STATES", "PARAMS", "COEFS", *SETUP[kind], *EQUATIONS[kind]))
        missing = [a for a in needed if not hasattr(module, a)]
        if missing:
            raise TypeError(f"model module {module.__name__} ({kind}) lacks {', '.join(missing)}")
        params = tuple(module.PARAMS)
        return cls(name=module.NAME, kind=kind, number=number, module=module,
                   dyr_fields=tuple(q.name for q in params if q.source == "dyr"), params=params,
                   states=tuple(getattr(module, "STATES", ())), usrlod=bool(getattr(module, "USRLOD", False)),
                   component_of=getattr(module, "COMPONENT_OF", None))


def _registry(modules) -> Mapping[str, ModelSpec]:
    count = dict.fromkeys((*KINDS, COMPOSITE), 0)
    specs = {}
    for m in modules:
        kind = getattr(m, "KIND", None)
        spec = ModelSpec.of(m, count.get(kind, 0))
        if spec.name in specs:
            raise TypeError(f"model {spec.name} is registered twice ({specs[spec.name].module.__name__}, "
                            f"{m.__name__})")
        specs[spec.name] = spec
        count[kind] += 1
    return MappingProxyType(specs)


#: Model name -> :class:`ModelSpec`, for every model of :data:`MODULES`.
REGISTRY: Mapping[str, ModelSpec] = _registry(MODULES)


def of_kind(kind: str) -> dict[str, ModelSpec]:
    """The models of one kind, name -> spec, in dispatch order."""
    if kind not in KINDS:
        raise KeyError(f"no model kind {kind!r}; kinds are {', '.join(KINDS)}")
    return {name: s for name, s in REGISTRY.items() if s.kind == kind}


#: Name -> module of each kind's models (views of :data:`REGISTRY`).
GENERATORS: dict[str, ModuleType] = {n: s.module for n, s in of_kind("generator").items()}
EXCITERS: dict[str, ModuleType] = {n: s.module for n, s in of_kind("exciter").items()}
GOVERNORS: dict[str, ModuleType] = {n: s.module for n, s in of_kind("governor").items()}
STABILIZERS: dict[str, ModuleType] = {n: s.module for n, s in of_kind("stabilizer").items()}
LOADS: dict[str, ModuleType] = {n: s.module for n, s in of_kind("load").items()}


def _dispatch(kind: str, equation: str, names=None):
    """``<kind>_<equation>(k, ...)``: the equation of the kind's model number ``k``, an
    if-chain over the kind's models (those of ``names`` only, if given: :func:`dispatchers`)
    compiled inline into the kernel (:func:`jit_inline`),
    so the kernel calls a model's equation directly. Models that share the function (IEEET1
    and EXDC1) share a branch; the last branch takes every remaining number. A kind without
    models returns 0.0 (the kernel never calls it: it has no devices).

    Generated as source text because numba compiles calls to functions known at compile
    time only: a tuple of functions indexed at run time does not compile to direct calls.
    """
    args = EQUATIONS[kind][equation]
    branches: dict[int, list[int]] = {}              # id(function) -> model numbers
    functions = {}
    for spec in of_kind(kind).values():
        if names is not None and spec.name not in names:
            continue
        fn = getattr(spec.module, equation)
        branches.setdefault(id(fn), []).append(spec.number)
        functions[id(fn)] = fn
    name = f"{kind}_{equation}"
    lines = [f"def {name}(k, {args}):"]
    for i, numbers in enumerate(branches.values()):
        call = f"return f{i}({args})"
        if i == len(branches) - 1:
            lines.append(f"    {call}")
        else:
            lines += [f"    if {' or '.join(f'k == {n}' for n in numbers)}:", f"        {call}"]
    namespace = {f"f{i}": functions[key] for i, key in enumerate(branches)}
    if not branches:
        lines.append("    return 0.0")
    exec(compile("\n".join(lines), f"<exarl.grid.models dispatch {name}>", "exec"), namespace)
    fn = namespace[name]
    fn.__doc__ = f"{kind} model number ``k``'s ``{equation}({args})``."
    fn.__module__ = __name__
    return jit(fn)


def _flag(kind: str, attr: str, names=None):
    """``<kind>_<...>(k) -> bool``: the module attribute ``attr`` (default False) of the
    kind's model number ``k`` (among the models ``names``, if given), an if-chain of constants
    compiled inline into the kernel: False throughout when no model of ``names`` declares it."""
    on = [s.number for s in of_kind(kind).values()
          if getattr(s.module, attr, False) and (names is None or s.name in names)]
    name = f"{kind}_{attr.lower()}"
    body = f"    return {' or '.join(f'k == {n}' for n in on)}" if on else "    return False"
    namespace: dict = {}
    exec(compile(f"def {name}(k):\n{body}", f"<exarl.grid.models flag {name}>", "exec"), namespace)
    fn = namespace[name]
    fn.__doc__ = f"Does {kind} model number ``k`` declare ``{attr} = True``?"
    fn.__module__ = __name__
    return jit(fn)


#: Every dispatch function's name, ``<kind>_<equation>``, with its kind and equation.
DISPATCHED: dict[str, tuple[str, str]] = {f"{kind}_{eq}": (kind, eq) for kind in KINDS for eq in EQUATIONS[kind]}
#: Every flag function's name with its kind and the module attribute it reads.
FLAGS: dict[str, tuple[str, str]] = {"exciter_reads_field_current": ("exciter", "FIELD_CURRENT"),
                                     "exciter_reads_terminal_current": ("exciter", "TERMINAL_CURRENT"),
                                     "governor_reads_electrical_power": ("governor", "ELECTRICAL_POWER"),
                                     "load_has_source": ("load", "NORTON")}


def dispatchers(names) -> dict:
    """Name (:data:`DISPATCHED`, :data:`FLAGS`) -> dispatch or flag function over the models
    ``names`` only: a kernel compiled with these carries no other model's equations, and
    branches on a flag no model of ``names`` sets compile away (every model inlined into one
    kernel slows every case that runs it: :func:`exarl.grid.kernel.entry_points`)."""
    names = frozenset(names)
    return {**{name: _dispatch(kind, eq, names) for name, (kind, eq) in DISPATCHED.items()},
            **{name: _flag(kind, attr, names) for name, (kind, attr) in FLAGS.items()}}


#: The models of the cases exarl ships (``exarl.grid.cases``): the kernel compiled for these
#: alone runs them (:func:`exarl.grid.kernel.entry_points_for`).
SHIPPED = frozenset({"GENCLS", "GENSAL", "GENROU", "EXDC1", "IEEET1", "WSIEG1", "IEEEG1", "TGOV1", "GAST", "IEESGO",
                     "ACMTBLU1"})

generator_source = _dispatch("generator", "source")
generator_field_current = _dispatch("generator", "field_current")
generator_derivatives = _dispatch("generator", "derivatives")
exciter_efd = _dispatch("exciter", "efd")
exciter_reads_field_current = _flag("exciter", "FIELD_CURRENT")
exciter_reads_terminal_current = _flag("exciter", "TERMINAL_CURRENT")
governor_reads_electrical_power = _flag("governor", "ELECTRICAL_POWER")
load_has_source = _flag("load", "NORTON")
exciter_derivatives = _dispatch("exciter", "derivatives")
governor_pm = _dispatch("governor", "pm")
governor_derivatives = _dispatch("governor", "derivatives")
stabilizer_output = _dispatch("stabilizer", "output")
stabilizer_derivatives = _dispatch("stabilizer", "derivatives")
load_voltage_terms = _dispatch("load", "voltage_terms")
load_weights = _dispatch("load", "weights")
load_admittance = _dispatch("load", "admittance")
load_source = _dispatch("load", "source")
load_frequency = _dispatch("load", "frequency")
load_derivatives = _dispatch("load", "derivatives")
load_update_discrete = _dispatch("load", "update_discrete")
