"""The model registry, parametrised over it: every model is declared once, in its own module,
and read back from there by the PSS/E reader, the case loader and the simulator; its
parameters are frozen after reading and its derived values live apart."""

from __future__ import annotations

import ast
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import DYR, RAW33
from test_models import RECORDS, exciter_input

from exarl.grid.case_json import load_case
from exarl.grid.case_psse import load_psse
from exarl.grid.errors import CaseError
from exarl.grid.models import COMPOSITE, KINDS, MODULES, REGISTRY, of_kind
from exarl.grid.models.base import StabilizerInput, Values, build_params
from exarl.grid.psse_dyr import read_dyr
from exarl.grid.scenario import Scenario, operating_point
from exarl.grid.simulator import Simulator

GRID = Path(__file__).resolve().parents[2] / "src" / "exarl" / "grid"
NAMES = sorted(REGISTRY)


def record(name: str, bus: int, ident: str = "1", values=None) -> str:
    """A dyr record of model ``name`` with ``values`` (default: :data:`RECORDS`'s, PSS/E order)."""
    spec = REGISTRY[name]
    if values is None:
        values = [RECORDS[name].get(f, next(q.default for q in spec.params if q.name == f) or 0.0)
                  for f in spec.dyr_fields]
    text = " ".join(repr(float(v)) for v in values)
    if spec.usrlod:
        icons = getattr(spec.module, "ICONS", 0)
        return f"{bus} 'USRLOD' {ident} '{name}' 12 1 {icons} {len(spec.dyr_fields)} 0 0 0 {'0 ' * icons}{text} /\n"
    return f"{bus} '{name}' {ident} {text} /\n"


# -- declared once ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_declarations(name):
    spec = REGISTRY[name]
    m = spec.module
    assert m.__name__ == f"exarl.grid.models.{name.lower()}"          # its own module
    assert m.NAME == name and m.KIND == spec.kind in (*KINDS, COMPOSITE)
    assert spec.states == tuple(getattr(m, "STATES", ())) and len(set(spec.states)) == len(spec.states)
    assert spec.states or spec.kind in ("load", COMPOSITE)          # a static load part may have none
    names = [q.name for q in spec.params]
    assert len(set(names)) == len(names)
    assert spec.dyr_fields == tuple(q.name for q in m.PARAMS if q.source == "dyr")
    if spec.kind != COMPOSITE:
        assert list(of_kind(spec.kind)).index(name) == spec.number    # the dispatch number
    assert spec.usrlod == (name in ("ACMTBLU1", "CMLDBLU2"))
    assert (spec.component_of == "CMLDBLU2") == (name.startswith("CMLD") and name != "CMLDBLU2")


def test_every_model_is_registered_once():
    assert len(set(MODULES)) == len(MODULES) == len(REGISTRY)
    model_files = {p.stem for p in (GRID / "models").glob("*.py")} - {"__init__", "base", "lag", "excitation"}
    assert model_files == {n.lower() for n in REGISTRY}                # every model module is registered


#: Tables keyed by model names that describe another program, not our models.
FOREIGN_TABLES = {"PSSE_BASE_FIXES"}     # validation/andes_reference.py: what ANDES leaves on the machine base


def test_no_model_table_outside_the_models():
    """No other module of the grid package keeps its own table keyed by model names (what
    ``psse.DYR_FIELDS`` and ``psse.MODEL_KIND`` were): they read the registry."""
    found = []
    for path in GRID.rglob("*.py"):
        if path.parent.name == "models":
            continue
        tree = ast.parse(path.read_text())
        foreign = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Assign)
                   and any(isinstance(t, ast.Name) and t.id in FOREIGN_TABLES for t in n.targets)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Dict) and id(node) not in foreign:
                keys = [k.value for k in node.keys if isinstance(k, ast.Constant) and k.value in REGISTRY]
                if len(keys) >= 2:
                    found.append(f"{path.relative_to(GRID)}:{node.lineno} {keys}")
    assert not found, found


# -- read back by the PSS/E reader, the case loader and the simulator -------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_psse_reader_reads_the_declared_fields(name, write):
    spec = REGISTRY[name]
    values = [(i + 1) / 8 for i in range(len(spec.dyr_fields))]
    if spec.component_of:                                             # read only as part of its composite
        with pytest.raises(CaseError, match=f"'{name}' is a part of the {spec.component_of} record"):
            read_dyr(write("one.dyr", record(name, 7, "2", values)))
        return
    [rec] = read_dyr(write("one.dyr", record(name, 7, "2", values)))
    assert (rec.model, rec.bus, rec.id) == (name, 7, "2")
    assert list(rec.params) == list(spec.dyr_fields) and list(rec.params.values()) == values
    with pytest.raises(CaseError, match=f"expected {len(values)} parameters .* \\(missing {spec.dyr_fields[-1]}\\)"):
        read_dyr(write("short.dyr", record(name, 7, "2", values[:-1])))


def _case_with(name: str, write):
    """The synthetic four-bus case with a machine at each generator and ``name`` attached
    where its kind goes (generator at bus 2, exciter / governor on bus 2's GENROU, the A/C
    motor on load 1 of bus 3)."""
    base = [line for line in DYR.splitlines(keepends=True) if "'EXDC1'" not in line]
    dyr = "".join(base[:3]) + "2 'GENROU'  1 6.0 0.05 0.8 0.06 4.0 0.0 1.8 1.7 0.30 0.55 0.25 0.15 0.10 0.40 /\n"
    spec = REGISTRY[name]
    if spec.kind == "generator" and name != "GENROU":
        dyr = "".join(base[:3]) + record(name, 2)
    elif spec.kind in ("exciter", "governor"):
        dyr += record(name, 2)
    elif spec.kind == "stabilizer":                   # its output feeds the generator's exciter
        dyr += record("EXDC1", 2) + record(name, 2)
    elif spec.component_of or spec.kind == COMPOSITE:                   # the composite at bus 3, built in
        dyr += record(spec.component_of or name, 3)
    elif spec.kind == "load":
        dyr += record(name, 3)
    return load_psse(write("four.raw", RAW33), write("four.dyr", dyr), name="four")


@pytest.mark.parametrize("name", NAMES)
def test_simulator_runs_the_model_from_its_declarations(name, write):
    """The case loader attaches the record, the simulator lays its states out as declared
    (``state_rows``), dispatches to its equations and starts it in equilibrium."""
    spec = REGISTRY[name]
    case = _case_with(name, write)
    if spec.kind == COMPOSITE:                                        # no device: its parts are
        assert not case.dyn(name) and case.provenance["composite_loads"][0]["bus"] == 3
        return
    bus = 3 if spec.kind == "load" else 2
    if spec.component_of:
        bus = case.provenance["composite_loads"][0]["load_bus"]
    assert [r.model for r in case.dynamics if r.bus == bus].count(name) == (3 if name == "CMLDMOTOR" else 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = Simulator(case, batch=1, observe=(3, 4), controlled=(3,))
    [block] = [b for b in sim.layout.blocks() if b.spec.name == name]
    assert block.spec is spec and block in sim.layout.kind(spec.kind)
    rows = np.array([sim.state_rows(name, s) for s in spec.states], int).reshape(len(spec.states), block.n)
    assert len(np.unique(rows)) == rows.size
    every = np.concatenate([sim.state_rows(b.spec.name, s) for b in sim.layout.blocks() for s in b.spec.states])
    np.testing.assert_array_equal(np.sort(every), np.arange(sim.n_x))   # the blocks tile x
    sim.advance(0.1)
    assert not sim.diverged[0]
    np.testing.assert_allclose(sim.x[rows.ravel(), 0], sim.x0[rows.ravel(), 0], atol=1e-6)


# -- frozen parameters, derived values apart -----------------------------------------------------


def test_values_are_frozen():
    p = build_params("GENCLS", REGISTRY["GENCLS"].params, [RECORDS["GENCLS"]] * 2, ["a", "b"])
    assert isinstance(p, Values) and p.n == 2
    with pytest.raises(TypeError, match="frozen: 'H' cannot be set"):
        p["H"] = np.ones((2, 1))
    with pytest.raises(ValueError, match="read-only"):
        p["H"][0, 0] = 1.0
    with pytest.raises(TypeError, match="frozen"):
        p.extra = 1
    source = np.array([[1.0], [2.0]])
    v = Values({"x": source})
    source[0, 0] = 9.0                                                 # a copy: the source stays free
    assert v["x"][0, 0] == 1.0


def _init(spec, p):
    """``init`` of a model with a plausible initial point for its kind."""
    m, n = spec.module, p.n
    if spec.kind == "generator":
        return m.init(p, np.full((n, 1), 1.02 * np.exp(0.3j)), np.full((n, 1), 0.8 + 0.3j))
    if spec.kind == "exciter":
        return m.init(p, np.full((n, 1), 1.8), exciter_input(np.full(n, 1.0)))
    if spec.kind == "governor":
        return m.init(p, np.full((n, 1), 0.7), np.full((n, 1), 0.7))
    if spec.kind == "stabilizer":
        return m.init(p, StabilizerInput(np.zeros((n, 1)), np.full((n, 1), 0.7), np.full((n, 1), 1.0)))
    return m.init(p, np.full((n, 1), 2.15 + 0j), np.full((n, 1), 0.98), 100.0, ["m"] * n)


@pytest.mark.parametrize("name", [n for n in NAMES if REGISTRY[n].kind != COMPOSITE])
def test_init_leaves_the_parameters_and_derives_apart(name):
    spec = REGISTRY[name]
    p = build_params(name, spec.params, [RECORDS[name]] * 2, ["a", "b"])
    before = {k: v.copy() for k, v in p.items()}
    start = _init(spec, p)
    assert {k: v.tolist() for k, v in p.items()} == {k: v.tolist() for k, v in before.items()}
    derived = start.derived
    assert isinstance(derived, Values) and derived.n == 2
    assert not set(derived) & set(p), set(derived) & set(p)               # no parameter shadowed
    c = spec.module.pack(p, derived)                                    # every coefficient found
    assert c.shape == (2, len(spec.module.COEFS)) and np.all(np.isfinite(c))


def test_operating_points_share_the_parameters_not_the_derived_values():
    """At 120 % load and generation GAST starts beyond VMAX: that operating point's derived
    limit moves; the parameters and the case's own operating point keep VMAX."""
    sim = Simulator(load_case("ieee39_rlgc"), batch=1)
    [gast] = [b for b in sim.layout.governor if b.spec.name == "GAST"]
    vmax = gast.params["VMAX"].copy()
    with pytest.warns(UserWarning, match="GAST"):
        sim.reset([Scenario(**operating_point("allload", 1.2))])
    k = list(sim.layout.governor).index(gast)
    own, high = sim._default.derived["governor"][k], next(iter(sim._setups.values())).derived["governor"][k]
    np.testing.assert_array_equal(gast.params["VMAX"], vmax)
    np.testing.assert_array_equal(own["vmax"], vmax)
    assert np.all(high["vmax"] > vmax)


# -- the stabiliser's output reaches its generator's exciter ---------------------------------------


def test_stabilizer_output_feeds_the_exciter(write):
    """A speed-input IEEEST on the four-bus case's GENROU: with KS = 0 the run is the run
    without stabiliser, bit for bit; with KS = 20 the exciter (and so the machine) moves
    differently after a fault."""
    base = DYR
    pss = record("IEEEST", 2, values=[1, 0, 0, 0, 0, 0, 0, 0, 0.15, 0.05, 0.15, 0.05, 1.0, 1.0, 20.0, 0.1, -0.1, 0, 0])
    runs = {}
    for label, dyr, over in (("none", base, None), ("ks0", base + pss, {"IEEEST": {"KS": 0.0}}),
                             ("ks20", base + pss, None)):
        case = load_psse(write("four.raw", RAW33), write(f"{label}.dyr", dyr), name="four")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sim = Simulator(case, batch=1, observe=(3, 4), controlled=(3,), overrides=over)
        sim.reset([Scenario(3, 0.1, 0.05)])
        sim.advance(1.0)
        runs[label] = np.concatenate([sim.x[sim.state_rows("EXDC1", s), 0] for s in ("vll", "vr", "efd")])
    np.testing.assert_array_equal(runs["ks0"], runs["none"])
    assert np.abs(runs["ks20"] - runs["none"]).max() > 1e-3


def test_stabilizer_without_an_exciter_is_left_out(write):
    """A stabiliser whose generator has no exciter record (ACTIVSg2000 has such, e.g. bus 5065):
    its output feeds nothing (PSS/E runs it unread); left out, warned, with unsupported="error"."""
    dyr = "".join(line for line in DYR.splitlines(keepends=True) if "'EXDC1'" not in line) + record("IEEEST", 2)
    with pytest.warns(UserWarning, match=r"1 stabiliser records left out.*no exciter record.*four\.dyr:\d+"):
        case = load_psse(write("four.raw", RAW33), write("four.dyr", dyr), name="four")
    assert not [r for r in case.dynamics if r.model == "IEEEST"]


def test_stabilizer_of_a_skipped_exciter_is_left_out(write):
    """With ``unsupported="skip"`` a stabiliser whose exciter record was skipped goes too (warned)."""
    dyr = DYR.replace("'EXDC1'", "'EXNONE'") + record("IEEEST", 2)
    with pytest.warns(UserWarning, match=r"1 stabiliser records left out.*four\.dyr:\d+, 'IEEEST' at bus 2"):
        case = load_psse(write("four.raw", RAW33), write("four.dyr", dyr), name="four", unsupported="skip")
    assert not [r for r in case.dynamics if r.model in ("IEEEST", "EXDC1")]
