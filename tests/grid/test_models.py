"""Per-model tests: equilibrium at initialisation and hand-computed responses of single
blocks (the declarations and the registry: ``test_registry.py``). The equations are the
compiled per-device functions the simulator's kernel runs (:mod:`exarl.grid.kernel`);
the helpers below apply them device by device."""

from __future__ import annotations

import numpy as np
import pytest

import exarl.grid.models as models
from exarl.grid.errors import CaseError
from exarl.grid.models import EXCITERS, GENERATORS, GOVERNORS, REGISTRY, STABILIZERS, acmtblu1
from exarl.grid.models.base import ExciterInput, StabilizerInput, build_params, quadratic_saturation, saturation
from exarl.grid.network import lu_factor, lu_solve

ALL = [(s.kind, name, s.module) for name, s in REGISTRY.items() if s.kind in models.KINDS]

# representative records (values from the 39-bus dyr files)
RECORDS = {
    "GENCLS": {"H": 5.0, "D": 2.0, "ra": 0.0, "xs": 0.2},
    "GENSAL": dict(Td10=7.0, Td20=0.03, Tq20=0.035, H=3.0, D=1.0, Xd=1.2, Xq=0.8, Xd1=0.22, Xd2=0.2, Xl=0.16,
                   S10=0.05, S12=0.3),
    "GENROU": dict(Td10=3.797, Td20=0.033, Tq10=0.438, Tq20=0.07, H=5.8, D=0.0, Xd=2.134, Xq=2.049, Xd1=0.319,
                   Xq1=0.478, Xd2=0.224, Xl=0.185, S10=0.0943, S12=0.4881),
    "EXDC1": dict(TR=0.0, KA=40.0, TA=0.1, TB=0.0, TC=0.0, VRMAX=1.0, VRMIN=-1.0, KE=0.1, TE=0.5, KF=0.05, TF1=0.7,
                  Switch=0, E1=2.8, SE1=0.08, E2=3.7, SE2=0.33),
    "IEEEX1": dict(TR=0.0, KA=50.0, TA=0.06, TB=0.0, TC=0.0, VRMAX=1.0, VRMIN=-1.0, KE=-0.02, TE=0.5, KF=0.08,
                   TF1=1.0, Switch=0, E1=2.0, SE1=0.0016, E2=3.0, SE2=1.73),
    "IEEET1": dict(TR=0.0, KA=5.0, TA=0.06, VRMAX=5.2, VRMIN=-4.16, KE=1.0, TE=0.83, KF=0.04, TF=1.0, Switch=0,
                   E1=2.8, SE1=0.041, E2=3.8, SE2=0.368),
    "WSIEG1": dict(K=25.0, T1=0.0, T2=0.0, T3=0.1, UO=1.0, UC=-10.0, PMAX=1.01, PMIN=0.0, T4=0.3, K1=1.0),
    "IEEEG1": dict(K=20.0, T1=0.0, T2=0.0, T3=0.1, UO=0.1, UC=-0.5, PMAX=10.0, PMIN=0.4, T4=0.32, K1=0.27, T5=10.0,
                   T6=0.13, K5=0.25, T7=0.12, K7=0.48),
    "TGOV1": dict(R=0.05, T1=0.49, VMAX=27.0, VMIN=0.4, T2=2.1, T3=7.0, Dt=0.0),
    "GAST": dict(R=0.05, T1=0.4, T2=0.1, T3=3.0, AT=0.9, KT=2.0, VMAX=0.9, VMIN=0.31, Dt=0.0),
    "IEESGO": dict(T1=0.0, T2=0.0, T3=0.02, T4=0.673, T5=3.0, T6=0.45, K1=14.3, K2=0.7, K3=1.0, PMAX=10.0, PMIN=0.5),
    # WECC 179 (wecc_full.dyr) records; EXST1 with KC and finite limits so that they act
    "EXST1": dict(TR=0.02, VIMAX=0.2, VIMIN=-0.2, TC=0.0, TB=0.02, KA=50.0, TA=0.02, VRMAX=6.0, VRMIN=-5.0, KC=0.05,
                  KF=0.01, TF=1.0),
    "ESST3A": dict(TR=0.02, VIMAX=0.3, VIMIN=-0.2, KM=8.0, TC=1.0, TB=5.0, KA=20.0, TA=0.0, VRMAX=99.0, VRMIN=-99.0,
                   KG=1.0, KP=3.67, KI=0.435, VBMAX=6.48, KC=0.01, XL=0.0098, VGMAX=4.86, THETAP=3.33, TM=0.4,
                   VMMAX=99.0, VMMIN=0.0),
    "ESDC2A": dict(TR=0.02, KA=50.0, TA=0.05, TB=0.02, TC=0.0, VRMAX=0.0, VRMIN=-3.0, KE=0.0, TE=0.512, KF=0.07,
                   TF1=1.3, Switch=0.0, E1=3.9825, SE1=0.5, E2=5.31, SE2=1.049),
    "IEEEST": dict(MODE=3, BUSR=0, A1=0.0, A2=0.0, A3=0.0, A4=0.0, A5=0.0, A6=0.0, T1=0.0, T2=0.0, T3=0.0, T4=0.75,
                   T5=1.0, T6=4.2, KS=-2.0, LSMAX=0.1, LSMIN=-0.1, VCU=0.0, VCL=0.0),
    "ST2CUT": dict(MODE=1, BUSR=0, MODE2=0, BUSR2=0, K1=5.5, K2=0.0, T1=0.03, T2=0.0, T3=10.0, T4=10.0, T5=0.4,
                   T6=0.04, T7=0.0, T8=0.0, T9=0.0, T10=0.0, LSMAX=0.05, LSMIN=-0.05, VCU=0.0, VCL=0.0),
    # ACTIVSg2000 (ACTIVSg2000_dyn_cmld_zone3_v1.dyr) records
    "ESDC1A": dict(TR=0.06, KA=40.0, TA=0.05, TB=0.0, TC=0.0, VRMAX=10.0, VRMIN=-10.0, KE=0.0, TE=0.9, KF=0.0378,
                   TF1=1.0, Switch=0.0, E1=2.3636, SE1=0.127, E2=3.1515, SE2=0.381),
    "EXAC1": dict(TR=0.0, TB=0.0, TC=0.0, KA=400.0, TA=0.05, VRMAX=5.2477, VRMIN=-5.2477, TE=1.1, KF=0.035, TF=1.0,
                  KC=0.2469, KD=0.5, KE=1.0, E1=2.7077, SE1=0.0366, E2=3.6102, SE2=0.1831),
    "ESAC1A": dict(TR=0.0, TB=0.0, TC=0.0, KA=325.988, TA=0.1, VAMAX=15.2173, VAMIN=-15.2173, TE=0.9361, KF=0.0243,
                   TF=1.0, KC=0.2, KD=1.0, KE=1.0, E1=4.181, SE1=0.0615, E2=5.5747, SE2=0.5533, VRMAX=9.0, VRMIN=-9.0),
    "EXAC2": dict(TR=0.0, TB=1.0, TC=1.0, KA=1000.0, TA=0.05, VAMAX=100.0, VAMIN=-100.0, KB=1.0, VRMAX=27.2628,
                  VRMIN=-27.2628, TE=1.3, KL=4.0, KH=0.0, KF=0.49, TF=1.0, KC=0.1, KD=1.6, KE=1.0, VLR=14.0, E1=3.6225,
                  SE1=0.0004, E2=4.83, SE2=0.0106),
    "ESAC6A": dict(TR=0.05, KA=447.905, TA=23.7312, TK=3.0, TB=0.2092, TC=0.9, VAMAX=9.08, VAMIN=-9.08, VRMAX=9.08,
                   VRMIN=-9.08, TE=0.5, VFELIM=0.0, KH=0.0, VHMAX=1.0, TH=1.0, TJ=0.25, KC=0.225, KD=0.0, KE=1.0,
                   E1=5.678, SE1=0.0277, E2=7.5707, SE2=0.1846),
    "EXPIC1": dict(TR=0.0, KA=3.0, TA1=1.0, VR1=1.0, VR2=-0.87, TA2=0.0, TA3=0.0, TA4=0.0, VRMAX=1.0, VRMIN=-0.87,
                   KF=0.0, TF1=1.0, TF2=0.0, EFDMAX=7.4304, EFDMIN=0.0, KE=0.0, TE=0.0, E1=1.0, SE1=0.0, E2=1.2,
                   SE2=0.0, KP=6.4388, KI=0.0, KC=0.08),
    "SCRX": dict(TATB=0.1, TB=10.01, K=100.0, TE=0.0, EMIN=-4.0, EMAX=5.0, CSWITCH=0.0, RCRFD=0.0),
    "HYGOV": dict(R=0.05, r=0.626858, Tr=5.91909, Tf=0.05, Tg=0.5, VELM=0.167, GMAX=1.0, GMIN=0.0, TW=1.2091,
                  At=1.2, Dturb=0.5, qNL=0.0791),
    "GGOV1": dict(Rselect=1, Flag=1, R=0.04, Tpelec=1.0, maxerr=0.05, minerr=-0.05, Kpgov=21.071, Kigov=0.0553,
                  Kdgov=0.0, Tdgov=1.0, Vmax=1.0, Vmin=0.15, Tact=0.2767, Kturb=1.5, Wfnl=0.2, Tb=0.5, Tc=0.0,
                  Teng=0.0, Tfload=3.0, Kpload=2.0, Kiload=1.0, Ldref=1.0, Dm=0.0, Ropen=1.0, Rclose=-1.0, Kimw=0.0,
                  Aset=0.01, Ka=10.0, Ta=0.1, Trate=107.28, db=0.0, Tsa=4.0, Tsb=5.0, Rup=99.0, Rdown=-99.0,
                  MBASE=107.28),
    "ACMTBLU1": dict(Tstall=0.033, Trestart=0.4, Tv=0.02, Tf=0.05, CompLF=0.0, CompPF=0.98, Vstall=0.5, Rstall=0.124,
                     Xstall=0.114, LFadj=0.3, Kp1=0.0, Np1=1.0, Kq1=6.0, Nq1=2.0, Kp2=12.0, Np2=3.2, Kq2=11.0,
                     Nq2=2.5, Vbrk=0.86, Frst=0.2, Vrst=0.95, CmpKpf=1.0, CmpKqf=-3.3, Vc1off=0.5, Vc2off=0.4,
                     Vc1on=0.65, Vc2on=0.55, Tth=15.0, Th1t=1.0, Th2t=2.9, Fuvr=0.0, UVtr1=0.5, Ttr1=0.02, UVtr2=0.9,
                     Ttr2=5.0),
    # the composite load's parts and record (values of RLGC's IEEE 300 zone-1 file)
    "CMLDMOTOR": dict(Mtyp=3, LFm=0.75, Ra=0.04, Ls=1.8, Lp=0.12, Lpp=0.104, Tpo=0.095, Tppo=0.0021, H=0.1, etrq=0.0,
                      Vtr1=0.7, Ttr1=0.1, Ftr1=0.2, Vrc1=1.0, Trc1=99999.0, Vtr2=0.5, Ttr2=0.02, Ftr2=0.7, Vrc2=0.7,
                      Trc2=0.1),
    "CMLDELEC": dict(PFel=1.0, Vd1=0.7, Vd2=0.5, Frcel=1.0),
    "CMLDSTATIC": dict(PFs=-0.997, P1e=2.0, P1c=0.481, P2e=1.0, P2c=0.519, Pfrq=0.0, Q1e=2.0, Q1c=-0.5, Q2e=1.0,
                       Q2c=1.5, Qfrq=-1.0),
    "CMLDBLU2": dict(MVA=-1.25, Rfdr=0.04, Xfdr=0.04, Fb=0.75, Xxf=0.08, FmA=0.107, FmB=0.166, FmC=0.031, FmD=0.444,
                     Fel=0.088, PFs=-0.997, P1e=2.0, P1c=0.481, P2e=1.0, P2c=0.519, Q1e=2.0, Q1c=-0.5, Q2e=1.0,
                     Q2c=1.5, Qfrq=-1.0, HB=0.5, etrqB=2.0, HC=0.1, etrqC=2.0),
}


def params(name, n=1, **over):
    m = next(m for _, nm, m in ALL if nm == name)
    rec = {**RECORDS[name], **over}
    return build_params(name, m.PARAMS, [rec] * n, [f"dev{i}" for i in range(n)])


def rows(x, i):
    """Device ``i``'s states (ns,) from an ``init`` result (ns, n, 1)."""
    return np.ascontiguousarray(x[:, i, 0])


def generator(m, p, d, x, v, efd, pm):
    """``(dx (ns, n), E (n,))``: derivatives and source of every device (derived values ``d``)."""
    c = m.pack(p, d)
    dx, e = np.zeros(x.shape[:2]), np.zeros(x.shape[1], complex)
    for i in range(x.shape[1]):
        e[i], rot = m.source(c[i], rows(x, i))
        m.derivatives(c[i], rows(x, i), rot, complex(v[i, 0]), np.nan if efd is None else float(efd[i, 0]),
                      float(pm[i, 0]), dx[:, i])
    return dx, e


def exciter_input(vt, it=0.8 - 0.3j, ifd=1.8, vs=0.0, n=None):
    """:data:`ExciterInput` of (n, 1) arrays (scalars broadcast; ``n`` from ``vt``)."""
    vt = np.asarray(vt, complex).reshape(-1, 1)
    n = n or vt.shape[0]

    def col(a, dtype):
        return np.broadcast_to(np.asarray(a, dtype).reshape(-1, 1), (n, 1)).copy()

    return ExciterInput(col(vt, complex), col(it, complex), col(ifd, float), col(vs, float))


def _row(u, i):
    """Device ``i``'s input tuple of an (n, 1)-array input named tuple."""
    return tuple(a[i, 0].item() for a in u)


def control(m, p, d, x, u, pe=None):
    """``(dx (ns, n), output (n,))`` of exciters (``u``: :data:`ExciterInput` of (n, 1)
    arrays, or |V| (n, 1) with the other inputs of :func:`exciter_input`; output Efd),
    governors (``u`` = speed deviation (n, 1), ``pe`` electrical power (n, 1), default 0.7;
    output Pm) or stabilisers (``u``: StabilizerInput of (n, 1) arrays; output Vs); derived
    values ``d``."""
    c = m.pack(p, d)
    dx, out = np.zeros(x.shape[:2]), np.zeros(x.shape[1])
    if m.KIND == "exciter" and not isinstance(u, tuple):
        u = exciter_input(u)
    for i in range(x.shape[1]):
        xi = rows(x, i)
        if m.KIND == "governor":
            w, e = float(u[i, 0]), 0.7 if pe is None else float(pe[i, 0])
            m.derivatives(c[i], xi, w, e, dx[:, i])
            out[i] = m.pm(c[i], xi, w, e)
        else:
            ui = _row(u, i)
            m.derivatives(c[i], xi, ui, dx[:, i])
            out[i] = m.efd(c[i], xi, ui) if m.KIND == "exciter" else m.output(c[i], xi, ui)
    return dx, out


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_model_has_a_record(name):
    assert name in RECORDS


def test_build_params_reports_all_problems():
    from exarl.grid.models import gensal
    bad = {**RECORDS["GENSAL"], "H": -1.0}
    del bad["Xd"]
    with pytest.raises(CaseError) as e:
        build_params("GENSAL", gensal.PARAMS, [bad, RECORDS["GENSAL"]], ["bus 30", "bus 31"])
    msg = str(e.value)
    assert "bus 30: Xd missing" in msg and "bus 30: H=-1" in msg and "bus 31" not in msg


def test_quadratic_saturation_points():
    a, b = (float(v[0]) for v in quadratic_saturation(np.array([0.08]), np.array([0.33]), 2.8, 3.7))
    assert saturation(2.8, a, b) == pytest.approx(0.08)
    assert saturation(3.7, a, b) == pytest.approx(0.33)
    assert saturation(0.5, a, b) == 0.0


# --- generators -----------------------------------------------------------------------

V0 = np.array([[1.02 * np.exp(0.3j)], [0.98 * np.exp(-0.1j)]])
S0 = np.array([[0.8 + 0.3j], [0.5 - 0.1j]])


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_generator_equilibrium_and_power(name):
    m = GENERATORS[name]
    p = params(name, n=2)
    x, efd, pm, d = m.init(p, V0, S0)
    dx, e = generator(m, p, d, x, V0, efd, pm)
    assert np.abs(dx).max() < 1e-12
    i = (e[:, None] - V0) * m.admittance(p)
    np.testing.assert_allclose(V0 * np.conj(i), S0, atol=1e-12)   # Norton source delivers S0


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_generator_swing_step(name):
    """A mechanical power step dP at t = 0+: d omega/dt = dP / (2H) (Te unchanged)."""
    m = GENERATORS[name]
    p = params(name, n=2)
    x, efd, pm, d = m.init(p, V0, S0)
    dx, _ = generator(m, p, d, x, V0, efd, pm + 0.1)
    np.testing.assert_allclose(dx[1], 0.1 / (2 * p["H"][:, 0]), rtol=1e-12)
    assert np.abs(dx[2:]).max() < 1e-12 if len(m.STATES) > 2 else True


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_generator_terminal_and_field_current(name):
    """At the steady state the Norton source gives the terminal current conj(S/V) (what the
    kernel takes as It) and LadIfd = Efd (0 without a field winding); away from it, LadIfd is
    the bracket of d eqp/dt: T'do d eqp/dt = Efd - LadIfd."""
    m = GENERATORS[name]
    p = params(name, n=2)
    x, efd, pm, d = m.init(p, V0, S0)
    c = m.pack(p, d)
    rng = np.random.default_rng(5)
    for i in range(2):
        xi = rows(x, i)
        e, rot = m.source(c[i], xi)
        it = (e - V0[i, 0]) * m.admittance(p)[i, 0]
        ifd = m.field_current(c[i], xi, rot, complex(V0[i, 0]))
        assert it == pytest.approx(np.conj(S0[i, 0] / V0[i, 0]), abs=1e-12)
        assert ifd == (0.0 if efd is None else pytest.approx(efd[i, 0], abs=1e-12))
        if efd is None:
            continue
        xi = xi * rng.uniform(0.9, 1.1, xi.shape)                          # off the steady state
        _, rot = m.source(c[i], xi)
        dx = np.zeros_like(xi)
        m.derivatives(c[i], xi, rot, complex(V0[i, 0]), 2.0, 0.5, dx)
        ifd = m.field_current(c[i], xi, rot, complex(V0[i, 0]))
        assert dx[2] == pytest.approx((2.0 - ifd) / p["Td10"][i, 0], rel=1e-13)


def test_gensal_field_step():
    """Efd step of 0.1 pu: d E'q/dt = 0.1 / T'do."""
    m = GENERATORS["GENSAL"]
    p = params("GENSAL", n=2)
    x, efd, pm, d = m.init(p, V0, S0)
    dx, _ = generator(m, p, d, x, V0, efd + 0.1, pm)
    np.testing.assert_allclose(dx[2], 0.1 / 7.0, rtol=1e-12)


# --- exciters and governors -------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(EXCITERS))
def test_exciter_equilibrium(name):
    """Every exciter starts at rest with Efd = Efd0, at any terminal phasor and stabiliser output."""
    m = EXCITERS[name]
    p = params(name, n=2)
    efd0 = np.array([[1.8], [2.2]])
    u0 = exciter_input(np.array([1.0 * np.exp(0.3j), 1.02 * np.exp(-0.2j)]), [0.8 - 0.3j, 0.6 + 0.1j], efd0[:, 0],
                       [0.0, 0.01])
    x, d = m.init(p, efd0, u0)
    dx, efd = control(m, p, d, x, u0)
    assert np.abs(dx).max() < 1e-10            # rounding of the states times KA/TA (up to 3300 /s)
    np.testing.assert_allclose(efd, efd0[:, 0], rtol=1e-12)


DC_EXCITERS = sorted(n for n, m in EXCITERS.items() if m.derivatives is EXCITERS["EXDC1"].derivatives)


@pytest.mark.parametrize("name", DC_EXCITERS)
def test_dc_exciter_voltage_step(name):
    """Terminal voltage drops by 0.01 pu (TR = TB = 0): regulator rate KA * 0.01 / TA, Efd still."""
    m = EXCITERS[name]
    p = params(name, n=2, TR=0.0, **({"TB": 0.0, "TC": 0.0} if "TB" in RECORDS[name] else {}))
    efd0 = np.array([[1.8], [2.2]])
    vt0 = np.array([[1.0], [1.02]])
    x, d = m.init(p, efd0, exciter_input(vt0))
    dx, _ = control(m, p, d, x, vt0 - 0.01)
    np.testing.assert_allclose(dx[2], (p["KA"] * 0.01 / p["TA"])[:, 0], rtol=1e-12)
    assert np.abs(dx[3]).max() < 1e-12


def test_esdc2a_regulator_limits_follow_the_terminal_voltage():
    """VRMIN |Vt| holds the regulator at half |Vt| but not at full |Vt|; VRMAX = 0 is no upper limit."""
    m = EXCITERS["ESDC2A"]
    p = params("ESDC2A", TR=0.0, TB=0.0)
    x, d = m.init(p, np.array([[1.8]]), exciter_input(1.0))
    x[2] = -3.0 * 0.5                                          # VRMIN |Vt| at |Vt| = 0.5
    vref = d["Vref"][0, 0]
    dx, _ = control(m, p, d, x, exciter_input(1.0, vs=-1.0))   # error -1 at |Vt| = 1: VR falls
    assert dx[2, 0] == pytest.approx((50.0 * (vref - 1.0 - 1.0) + 1.5) / 0.05, rel=1e-12)
    dx, _ = control(m, p, d, x, exciter_input(0.5, vs=-1.0))   # at |Vt| = 0.5 it is the limit: held
    assert dx[2, 0] == 0.0
    x[2] = 20.0                                                 # VRMAX = 0 (no limit): VR rises above 0
    dx, _ = control(m, p, d, x, exciter_input(0.5))
    assert dx[2, 0] == pytest.approx((50.0 * (vref - 0.5) - 20.0) / 0.05, rel=1e-12) and dx[2, 0] > 0


def test_exst1_voltage_step_and_rectifier_ceiling():
    m = EXCITERS["EXST1"]
    p = params("EXST1", TR=0.0)
    efd0, ifd = 1.8, 1.8
    x, d = m.init(p, np.array([[efd0]]), exciter_input(1.0, ifd=ifd))
    # |Vt| drops 0.01: the error rises 0.01, the lead-lag's state (TC = 0: its output) at 0.01 / TB
    dx, efd = control(m, p, d, x, exciter_input(0.99, ifd=ifd))
    assert dx[1, 0] == pytest.approx(0.01 / 0.02, rel=1e-12)
    assert abs(dx[2, 0]) < 1e-12 and efd[0] == efd0
    # the ceiling |Vt| VRMAX - KC LadIfd clamps the output, not the (windup) regulator state
    x[2] = 10.0
    for vt in (1.0, 0.5):
        dx, efd = control(m, p, d, x, exciter_input(vt, ifd=ifd))
        assert efd[0] == pytest.approx(vt * 6.0 - 0.05 * ifd, rel=1e-12)
        assert dx[2, 0] == pytest.approx((50.0 * x[1, 0, 0] - 10.0) / 0.02, rel=1e-12)
    x[2] = -10.0
    assert control(m, p, d, x, exciter_input(0.8, ifd=ifd))[1][0] == pytest.approx(0.8 * -5.0)


def test_exst1_initial_efd_beyond_the_ceiling_moves_vrmax():
    m = EXCITERS["EXST1"]
    p = params("EXST1")
    with pytest.warns(UserWarning, match=r"EXST1 \['g1'\]: initial Efd outside VRMAX; VRMAX moved to it"):
        x, d = m.init(p, np.array([[7.0]]), exciter_input(1.0, ifd=7.0), ["g1"])
    assert d["vrmax"][0, 0] == pytest.approx(7.0 + 0.05 * 7.0) and p["VRMAX"][0, 0] == 6.0
    dx, efd = control(m, p, d, x, exciter_input(1.0, ifd=7.0))
    assert np.abs(dx).max() < 1e-12 and efd[0] == pytest.approx(7.0)


def test_esst3a_compound_source_by_hand():
    """Efd = VB VM with VE = |KP e^(j THETAP) Vt + j (KI + KP e^(j THETAP) XL) It|, VB = VE FEX(KC Ifd / VE),
    algebraic in Vt, It and Ifd; VB is clamped at VBMAX."""
    m = EXCITERS["ESST3A"]
    p = params("ESST3A")
    vt, it, ifd = 1.02 * np.exp(0.1j), 0.8 - 0.3j, 1.8
    x, d = m.init(p, np.array([[ifd]]), exciter_input(vt, it, ifd))
    kp = 3.67 * np.exp(1j * np.radians(3.33))
    for it1 in (it, 0.5 + 0.2j):
        ve = abs(kp * vt + 1j * (0.435 + kp * 0.0098) * it1)
        vb = ve * (1.0 - 0.577 * 0.01 * ifd / ve)
        _, efd = control(m, p, d, x, exciter_input(vt, it1, ifd))
        assert efd[0] == pytest.approx(min(vb, 6.48) * x[3, 0, 0], rel=1e-12)
    _, efd = control(m, p, d, x, exciter_input(vt, -8.0j, ifd))    # VE FEX > VBMAX
    assert efd[0] == pytest.approx(6.48 * x[3, 0, 0], rel=1e-12)


def test_esst3a_voltage_step_through_the_inner_loop():
    """|Vt| drops 0.01 (TR = 0): VA rises 0.01 TC/TB, VR (TA = 0) KA times that, and the inner
    loop's state at KM dVR / TM (KG = 0: the feedback KG VB VM would move with VE(Vt) too);
    at VMMIN it is held (non-windup)."""
    m = EXCITERS["ESST3A"]
    p = params("ESST3A", TR=0.0, KG=0.0)
    x, d = m.init(p, np.array([[1.8]]), exciter_input(1.0, ifd=1.8))
    dx, _ = control(m, p, d, x, exciter_input(0.99, ifd=1.8))
    assert dx[1, 0] == pytest.approx(0.01 / 5.0, rel=1e-9)
    assert dx[3, 0] == pytest.approx(8.0 * 20.0 * 0.01 * 1.0 / 5.0 / 0.4, rel=1e-9)
    x[3] = 0.0                                                   # at VMMIN, pushed down: held
    assert control(m, p, d, x, exciter_input(1.2, ifd=1.8))[0][3, 0] == 0.0


def test_exdc1_regulator_limit_holds():
    m = EXCITERS["EXDC1"]
    p = params("EXDC1")
    x, d = m.init(p, np.array([[1.8]]), exciter_input(1.0))
    x[2] = p["VRMAX"]
    dx, _ = control(m, p, d, x, np.array([[0.5]]))    # wants to rise further: held
    assert dx[2, 0] == 0.0


def test_ieeex1_is_exdc1_with_fixed_limits():
    """The same record gives the same derivatives, at the regulator limit too."""
    rec = RECORDS["IEEEX1"]
    pe, px = params("EXDC1", **rec), params("IEEEX1")
    for vr in (0.2, 1.0):
        dxs = []
        for name, p in (("EXDC1", pe), ("IEEEX1", px)):
            x, d = EXCITERS[name].init(p, np.array([[1.5]]), exciter_input(1.0))
            x[2] = vr
            dxs.append(control(EXCITERS[name], p, d, x, np.array([[0.8]]))[0])
        np.testing.assert_array_equal(dxs[0], dxs[1])


@pytest.mark.parametrize("name", sorted(GOVERNORS))
def test_governor_equilibrium(name):
    m = GOVERNORS[name]
    p = params(name, n=2)
    pm0 = np.array([[0.7], [0.85]])
    x, d = m.init(p, pm0, pm0)
    dx, pm = control(m, p, d, x, np.zeros((2, 1)), pm0)
    assert np.abs(dx).max() < 1e-12
    np.testing.assert_allclose(pm, pm0[:, 0], rtol=1e-12)


def test_governor_speed_steps_by_hand():
    w = np.array([[0.001]])
    # WSIEG1: d gv/dt = -K w / T3
    m, p = GOVERNORS["WSIEG1"], params("WSIEG1")
    x, d = m.init(p, np.array([[0.8]]), np.array([[0.8]]))
    dx, _ = control(m, p, d, x, w)
    assert dx[1, 0] == pytest.approx(-25.0 * 0.001 / 0.1)
    # TGOV1: d x1/dt = -(w / R) / T1
    m, p = GOVERNORS["TGOV1"], params("TGOV1")
    x, d = m.init(p, np.array([[0.8]]), np.array([[0.8]]))
    dx, _ = control(m, p, d, x, w)
    assert dx[0, 0] == pytest.approx(-(0.001 / 0.05) / 0.49)
    # GAST: d x1/dt = -(w / R) / T1 (below the temperature limit)
    m, p = GOVERNORS["GAST"], params("GAST")
    x, d = m.init(p, np.array([[0.8]]), np.array([[0.8]]))
    dx, _ = control(m, p, d, x, w)
    assert dx[0, 0] == pytest.approx(-(0.001 / 0.05) / 0.4)


@pytest.mark.parametrize("kc_ifd", [0.5, 2.0, 5.0])
def test_exac1_initial_exciter_voltage_on_each_rectifier_piece(kc_ifd):
    """VE FEX(KC Ifd / VE) = Efd0 for IN on FEX's first, second and third piece."""
    from exarl.grid.models.excitation import exciter_voltage
    from exarl.grid.models.lag import rectifier
    ve = exciter_voltage(np.array([[2.0]]), np.array([[kc_ifd]]))[0, 0]
    assert ve * rectifier(kc_ifd / ve) == pytest.approx(2.0, rel=1e-12)
    assert [0.5, 2.0, 5.0].index(kc_ifd) == int(kc_ifd / ve > 0.433) + int(kc_ifd / ve > 0.75)


@pytest.mark.parametrize("name", ["EXAC1", "ESAC1A"])
def test_ac_exciter_field_current_acts_at_once(name):
    """Efd = VE FEX(KC LadIfd / VE) is algebraic in LadIfd (IN < 0.433: Efd = VE - 0.577 KC LadIfd);
    VFE = (KE + Se) VE + KD LadIfd drives the exciter integrator: d VE/dt = -KD dIfd / TE."""
    m = EXCITERS[name]
    p = params(name)
    x, d = m.init(p, np.array([[1.8]]), exciter_input(1.0, ifd=1.8))
    dx, efd = control(m, p, d, x, exciter_input(1.0, ifd=2.0))
    kc, kd, te = p["KC"][0, 0], p["KD"][0, 0], p["TE"][0, 0]
    assert efd[0] == pytest.approx(x[3, 0, 0] - 0.577 * kc * 2.0, rel=1e-12)
    assert dx[3, 0] == pytest.approx(-kd * 0.2 / te, rel=1e-9)


def test_esac1a_regulator_lag_and_output_limits():
    """VAMAX holds the lag (non-windup); VRMAX clamps what drives the exciter."""
    m = EXCITERS["ESAC1A"]
    p = params("ESAC1A")
    x, d = m.init(p, np.array([[1.8]]), exciter_input(1.0, ifd=1.8))
    x[2] = 15.2173                                                   # at VAMAX, pushed up: held
    dx, _ = control(m, p, d, x, exciter_input(0.9, ifd=1.8))
    assert dx[2, 0] == 0.0
    vfe = (1.0 + saturation(x[3, 0, 0], d["satA"][0, 0], d["satB"][0, 0])) * x[3, 0, 0] + 1.0 * 1.8
    assert dx[3, 0] == pytest.approx((9.0 - vfe) / 0.9361, rel=1e-12)   # VR clamped at VRMAX = 9


def test_hygov_speed_step_and_water_column_by_hand():
    m = GOVERNORS["HYGOV"]
    p = params("HYGOV")
    x, d = m.init(p, np.array([[0.7]]), np.array([[0.7]]))
    q0 = 0.7 / 1.2 + 0.0791
    assert x[:, 0, 0] == pytest.approx([0.0, q0, q0, q0])
    # speed step: de/dt = -dw / Tf, the gate command at (de/dt) / r, or -VELM when that is faster
    dx, _ = control(m, p, d, x, np.array([[0.001]]))
    assert dx[0, 0] == pytest.approx(-0.001 / 0.05) and dx[1, 0] == pytest.approx(-0.001 / 0.05 / 0.626858)
    assert control(m, p, d, x, np.array([[0.01]]))[0][1, 0] == pytest.approx(-0.167)
    # the gate 1 % closed at the same flow: head (q/g)^2 up, power up at once (non-minimum phase)
    x[2] = 0.99 * q0
    dx, pm = control(m, p, d, x, np.zeros((1, 1)))
    h = (1 / 0.99) ** 2
    assert pm[0] == pytest.approx(1.2 * h * (q0 - 0.0791), rel=1e-12)
    assert dx[3, 0] == pytest.approx((1.0 - h) / 1.2091, rel=1e-12)


# --- stabilisers ------------------------------------------------------------------------------

def stabilizer_input(omega=0.0, pe=0.7, vt=1.0, n=1):
    return StabilizerInput(*(np.full((n, 1), float(v)) for v in (omega, pe, vt)))


@pytest.mark.parametrize("name", sorted(STABILIZERS))
def test_stabilizer_equilibrium(name):
    m = STABILIZERS[name]
    p = params(name, n=2)
    u0 = StabilizerInput(np.array([[0.0], [0.001]]), np.array([[0.7], [0.9]]), np.array([[1.0], [1.03]]))
    x, d = m.init(p, u0)
    dx, vs = control(m, p, d, x, u0)
    assert np.abs(dx).max() < 1e-12 and np.abs(vs).max() < 1e-12


def test_ieeest_power_step_through_the_washout():
    """Pe steps 0.01 (ICS 3): with T4 = 0 the output jumps KS T5/T6 0.01 (washout); with the
    record's lag T4 = 0.75 it stays 0 and the lag's state moves at 0.01 / T4; limits and cut-off hold."""
    m = STABILIZERS["IEEEST"]
    p = params("IEEEST", T4=0.0)
    x, d = m.init(p, stabilizer_input())
    dx, vs = control(m, p, d, x, stabilizer_input(pe=0.71))
    assert vs[0] == pytest.approx(-2.0 * 1.0 / 4.2 * 0.01, rel=1e-12)
    assert dx[6, 0] == pytest.approx(-2.0 * 0.01 / 4.2, rel=1e-12)
    assert control(m, p, d, x, stabilizer_input(pe=1.7))[1][0] == -0.1           # LSMIN
    p = params("IEEEST")
    x, d = m.init(p, stabilizer_input())
    dx, vs = control(m, p, d, x, stabilizer_input(pe=0.71))
    assert vs[0] == 0.0 and dx[5, 0] == pytest.approx(0.01 / 0.75, rel=1e-12)
    x[6] += 0.02                                                                   # a washout output of 0.02 / 4.2
    p = params("IEEEST", VCU=1.1)
    assert control(m, p, m.init(p, stabilizer_input())[1], x, stabilizer_input(vt=1.05))[1][0] != 0.0
    assert control(m, p, m.init(p, stabilizer_input())[1], x, stabilizer_input(vt=1.15))[1][0] == 0.0


def test_ieeest_second_order_filter_starts_with_its_curvature():
    """F1 = 1/(1 + A1 s + A2 s^2): a speed step du gives z'' = du / A2 at once, z' = 0."""
    m = STABILIZERS["IEEEST"]
    p = params("IEEEST", MODE=1, A1=0.1, A2=0.01, KS=20.0)
    x, d = m.init(p, stabilizer_input())
    dx, _ = control(m, p, d, x, stabilizer_input(omega=0.001))
    assert dx[0, 0] == 0.0 and dx[1, 0] == pytest.approx(0.001 / 0.01, rel=1e-12)


def test_ieeest_filter_numerator_on_the_first_block():
    """A3 = A4 = 0 (the ACTIVSg2000 records): F = (1 + A5 s + A6 s^2)/(1 + A1 s + A2 s^2); a step du
    gives the output A6/A2 du at once (T1..T4 = 0, washout T5 = T6 passes it)."""
    m = STABILIZERS["IEEEST"]
    p = params("IEEEST", MODE=1, A1=1.013, A2=0.013, A5=1.013, A6=0.113, T4=0.0, T5=1.65, T6=1.65, KS=3.0)
    x, d = m.init(p, stabilizer_input())
    dx, vs = control(m, p, d, x, stabilizer_input(omega=1e-4))
    assert vs[0] == pytest.approx(3.0 * 0.113 / 0.013 * 1e-4, rel=1e-12)
    assert dx[1, 0] == pytest.approx(1e-4 / 0.013, rel=1e-12)
    assert m.check(p) == []
    assert [msg for _, msg in m.check(params("IEEEST", A2=0.0, A6=0.1))] == [
        "filter numerator A5/A6 of higher order than its denominators (A1/A2, A3/A4)"]


def test_st2cut_speed_step():
    """A speed step dw with T1 = 0: Vs = K1 T3/T4 T5/T6 dw at once (the record: 55 dw); a second
    input (MODE2 = 3, electrical power) adds K2 T3/T4 T5/T6 dPe."""
    m = STABILIZERS["ST2CUT"]
    p = params("ST2CUT", T1=0.0)
    x, d = m.init(p, stabilizer_input())
    assert control(m, p, d, x, stabilizer_input(omega=5e-4))[1][0] == pytest.approx(5.5 * 10 / 10 * 0.4 / 0.04 * 5e-4)
    p = params("ST2CUT", T1=0.0, MODE2=3, K2=0.2)
    x, d = m.init(p, stabilizer_input())
    vs = control(m, p, d, x, stabilizer_input(omega=5e-4, pe=0.71))[1][0]
    assert vs == pytest.approx((5.5 * 5e-4 + 0.2 * 0.01) * 0.4 / 0.04)
    assert control(m, p, d, x, stabilizer_input(omega=0.01))[1][0] == 0.05       # LSMAX


@pytest.mark.parametrize("name", sorted(STABILIZERS))
def test_stabilizer_rejects_unmodelled_inputs(name):
    m = STABILIZERS[name]
    with pytest.raises(CaseError, match=r"g7: MODE=2"):
        m.init(params(name, MODE=2), stabilizer_input(), ["g7"])


def test_wsieg1_rejects_deadbands():
    m = GOVERNORS["WSIEG1"]
    p = params("WSIEG1", DB1=0.036)
    with pytest.raises(CaseError, match="DB1"):
        m.init(p, np.array([[0.8]]))


# --- A/C motor ------------------------------------------------------------------------------

def motor(v0=0.98):
    """Coefficients (n_c,), states (4,) and discrete variables of one motor at ``v0``."""
    p = params("ACMTBLU1")
    x, disc, derived, _ = acmtblu1.init(p, np.full((1, 1), 2.15 + 0j), np.full((1, 1), v0), 100.0, ["m"])
    return acmtblu1.pack(p, derived)[0], rows(x, 0), disc[0].copy()


def motor_admittance(c, d, v, fm=1.0):
    x = np.array([v, fm, 0.0, 0.0])
    return acmtblu1.admittance(c, acmtblu1.weights(c, d, 1.0), v, x, acmtblu1.voltage_terms(c, v, d))


def step_discrete(c, x, d, v, n=1):
    for _ in range(n):
        acmtblu1.update_discrete(c, x, d, v, 0.005)


D = acmtblu1.DISC


def test_motor_initial_consumption_and_base():
    p = params("ACMTBLU1")
    derived = acmtblu1.init(p, np.full((1, 1), 2.15 + 0j), np.full((1, 1), 0.98), 100.0, ["m"]).derived
    assert derived["MVA"][0, 0] == pytest.approx(215.0)    # CompLF 0 -> 1: MVA = MW
    assert derived["load_factor"][0, 0] == 1.0 and p["CompLF"][0, 0] == 0.0
    c, x, d = motor()
    s = np.conj(motor_admittance(c, d, 0.98)) * 0.98 ** 2 * 100.0
    assert s.real == pytest.approx(215.0)
    assert s.imag == pytest.approx(215.0 * np.tan(np.arccos(0.98)))
    dx = np.zeros(4)
    acmtblu1.derivatives(c, x, d, 0.98, 1.0, dx, acmtblu1.voltage_terms(c, 0.98, d))
    assert np.abs(dx).max() < 1e-12


def test_motor_running_curve_below_vbrk():
    c, x, d = motor()
    v = 0.7
    pq = np.conj(acmtblu1.running_admittance(c, acmtblu1.voltage_terms(c, v, d), 1.0)) * v * v
    p0 = 1.0 - 0.0
    q0 = np.tan(np.arccos(0.98)) - 6.0 * (0.98 - 0.86) ** 2
    assert pq.real == pytest.approx(p0 + 12.0 * (0.86 - v) ** 3.2)
    assert pq.imag == pytest.approx(q0 + 11.0 * (0.86 - v) ** 2.5)


def test_motor_stalls_after_tstall_and_draws_stall_impedance():
    c, x, d = motor()
    steps = 0
    while d[D.runA] > 0.5:
        step_discrete(c, x, d, 0.45)
        steps += 1
    assert steps == 7                     # timer 0.035 > Tstall = 0.033
    assert d[D.runB] == 0.0
    assert motor_admittance(c, d, 0.45, x[1]) == pytest.approx(2.15 / (0.124 + 0.114j))


def test_motor_restart_only_part_b_and_thermal_trip():
    c, x, d = motor()
    d[D.runA] = d[D.runB] = 0.0
    step_discrete(c, x, d, 0.97, n=81)    # 0.405 s > Trestart = 0.4
    assert d[D.runB] == 1.0 and d[D.runA] == 0.0
    # thermal: theta half-way between Th1t and Th2t trips half of part A
    x[2] = 0.5 * (1.0 + 2.9)
    step_discrete(c, x, d, 0.97)
    assert d[D.fthA] == pytest.approx(0.5)
    x[2] = 1.5                              # cooling does not reconnect
    step_discrete(c, x, d, 0.97)
    assert d[D.fthA] == pytest.approx(0.5)


def test_motor_thermal_input_is_bounded_at_zero_voltage():
    """Stalled or running, the unit current tends to 0 with V (no GridPACK blow-up)."""
    c, x, d = motor()
    dx = np.zeros(4)
    acmtblu1.derivatives(c, x, d, 1e-11, 1.0, dx, acmtblu1.voltage_terms(c, 1e-11, d))
    assert dx[2] == pytest.approx(-x[2] / 15.0)


def test_motor_contactor_linear_drop_and_reconnect():
    c, x, d = motor()
    for vm, kcon in ((0.45, 0.5),           # between Vc2off = 0.4 and Vc1off = 0.5
                     (0.48, 0.5),           # rising inside the off band: no reconnection
                     (0.6, 0.75),           # 0.55..0.65: half of what dropped reconnects
                     (0.7, 1.0)):
        x[0] = vm
        step_discrete(c, x, d, vm)
        assert d[D.kcon] == pytest.approx(kcon)


def test_factored_solve_matches_lapack():
    """The network's LU with partial pivoting: LAPACK's solution, also where the first pivot is
    0; a singular matrix is said to be one."""
    rng = np.random.default_rng(0)
    n = 20
    a = rng.normal(size=(n, n))
    a[0, 0] = 0.0
    b = rng.normal(size=n)
    lu, piv, x = a.copy(), np.zeros(n, np.int64), b.copy()
    assert lu_factor(lu, piv)
    lu_solve(lu, piv, x)
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-10, atol=1e-12)
    a[:, 3] = 0.0
    assert not lu_factor(a.copy(), piv)


@pytest.mark.parametrize("fam,name,m", ALL, ids=[a[1] for a in ALL])
def test_dispatch_reaches_the_model(fam, name, m):
    """The kind's dispatch functions call ``name``'s equations for its number."""
    k = REGISTRY[name].number
    rng = np.random.default_rng(3)
    c = rng.uniform(0.5, 2.0, len(m.COEFS))
    x = rng.uniform(0.5, 1.5, len(m.STATES))
    dx, dx_ref = np.zeros_like(x), np.zeros_like(x)
    if fam == "generator":
        e, rot = m.source(c, x)
        assert models.generator_source(k, c, x) == (e, rot)
        models.generator_derivatives(k, c, x, rot, 1.0 + 0.1j, 1.5, 0.8, dx)
        m.derivatives(c, x, rot, 1.0 + 0.1j, 1.5, 0.8, dx_ref)
        assert models.generator_field_current(k, c, x, rot, 1.0 + 0.1j) == m.field_current(c, x, rot, 1.0 + 0.1j)
    elif fam == "exciter":
        u = (0.97 + 0.05j, 0.8 - 0.3j, 1.7, 0.01)
        assert models.exciter_efd(k, c, x, u) == m.efd(c, x, u)
        models.exciter_derivatives(k, c, x, u, dx)
        m.derivatives(c, x, u, dx_ref)
    elif fam == "governor":
        assert models.governor_pm(k, c, x, 0.01, 0.7) == m.pm(c, x, 0.01, 0.7)
        models.governor_derivatives(k, c, x, 0.01, 0.7, dx)
        m.derivatives(c, x, 0.01, 0.7, dx_ref)
    elif fam == "stabilizer":
        u = (0.01, 0.7, 0.98)
        assert models.stabilizer_output(k, c, x, u) == m.output(c, x, u)
        models.stabilizer_derivatives(k, c, x, u, dx)
        m.derivatives(c, x, u, dx_ref)
    else:
        d = np.ones(len(m.DISCRETE))
        vt = m.voltage_terms(c, 0.9, d)
        assert models.load_voltage_terms(k, c, 0.9, d) == vt
        models.load_derivatives(k, c, x, d, 0.9, 1.0, dx, vt)
        m.derivatives(c, x, d, 0.9, 1.0, dx_ref, vt)
    np.testing.assert_array_equal(dx, dx_ref)
