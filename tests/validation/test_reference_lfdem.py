"""activesusp against the reference code (LF_DEM master 00fa7cc0 with a constant torque), case
by case, on the fixed configurations of ``tests/data/reference_lfdem`` (README there: every
convention as an equation, with file:line in the reference).

1. With the matching settings -- the study's contact model, ``damping = "relaxation_time"``
   with LF_DEM's ``t_n``, ``stiffness_scaling = "mean_radius"``, fixed k_n, k_t -- every case
   is reproduced to round-off (<= 1e-9 relative to the largest reference velocity), contact
   cases included, and ``pairs_stretch`` with its initial tangential stretch.
2. activesusp's own continuous model (the default ``damping = "lubrication"``) agrees to
   round-off wherever no pair overlaps (the ``lub_*`` files and ``pairs``), and on the contact
   files differs by the amounts the README measured and explains by conventions (i)-(iii):
   the test holds it to that documented disagreement, so a change of either model shows.
3. The one place where the reference's model is not self-consistent (README (i)): a 1:1.4
   pair's spin jumps when it touches (the strain torques switch to the a_i, a_j split while the
   velocity blocks keep the Y^B/Y^C couplings); activesusp's default is continuous there.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from activesusp import ActiveTorque, SimpleShear, Simulation, State, StokesDrag
from activesusp.box import Box
from activesusp.interactions import FrictionalContact, Lubrication, NormalContact

HERE = os.path.join(os.path.dirname(__file__), "..", "data", "reference_lfdem")
FILES = sorted(f[:-4] for f in os.listdir(HERE) if f.endswith(".npz"))

#: README "Agreement with activesusp today" (activesusp ce6fa1bc): max |dU|, max |dOmega_z| of
#: the default model on the files with overlapping pairs (two significant digits).
DOCUMENTED = {
    "contact_mono_tn0": (6.0e-3, 3.7e-3),
    "contact_mono_tn1e-3": (13.8, 3.05),
    "contact_mono_friction_t+20": (14.3, 3.24),
    "contact_bidi_tn0": (0.24, 0.079),
    "contact_bidi_tn1e-3": (17.7, 4.09),
    "pairs_stretch": (1.00, 0.83),
}
ROUND_OFF = 1e-9


def _scene(z, study: bool):
    inter = [StokesDrag(), Lubrication(delta=float(z["delta"]), xi_max=float(z["xi_max"]))]
    kw = dict(kn=float(z["kn"]), stiffness="fixed")
    if study:
        kw.update(damping="relaxation_time", relaxation_time=float(z["contact_relaxation_time"]),
                  stiffness_scaling="mean_radius")
    if int(z["friction"]):
        inter.append(FrictionalContact(kt=float(z["kt"]), mu=float(z["mu"]), **kw))
    else:
        inter.append(NormalContact(**kw))
    return inter


def disturbance(z, pos, radius, box, torque, study, stretch=None):
    """activesusp's (U - U_inf (N, 2), Omega_z - Omega_inf (N,)) for one stored configuration."""
    inter = _scene(z, study)
    if torque != 0.0:
        inter.append(ActiveTorque(torque=float(torque)))
    st = State(pos=pos, radius=radius, box=Box.rectangle(float(box[0]), float(box[1])))
    sim = Simulation(st, SimpleShear(rate=float(z["rate"])), inter, solver="direct")
    if stretch is not None:  # the one pair (0, 1): key 0 * N + 1 (README, pairs_stretch)
        sim.state.extra["frictional_contact.keys"] = np.array([1], dtype=np.int64)
        sim.state.extra["frictional_contact.stretch"] = np.asarray(stretch, float).reshape(1, 2)
    _, d = sim.instantaneous()
    return np.stack([d[0::3], d[1::3]], axis=1), d[2::3]


def compare(name, study):
    """(max_i |U_AS - U_LF|_2, max |dOmega_z|, max |U_LF|_2, max |Omega_LF|) over a file."""
    z = np.load(os.path.join(HERE, name + ".npz"))
    cases = range(z["pos"].shape[0]) if z["pos"].ndim == 3 else [None]
    du = dw = 0.0
    for k in cases:
        sel = (lambda key: z[key][k]) if k is not None else (lambda key: z[key])
        st = sel("stretch") if "stretch" in z.files else None
        u, w = disturbance(z, sel("pos"), sel("radius"), sel("box"), float(sel("torque")), study, st)
        du = max(du, float(np.linalg.norm(u - sel("U"), axis=-1).max()))
        dw = max(dw, float(np.abs(w - sel("Omega_z")).max()))
    return du, dw, float(np.linalg.norm(z["U"], axis=-1).max()), float(np.abs(z["Omega_z"]).max())


def test_every_file_is_covered():
    assert len(FILES) == 12
    assert set(DOCUMENTED) == {f for f in FILES if not (f.startswith("lub_") or f == "pairs")}


@pytest.mark.parametrize("name", FILES)
def test_study_model_reproduces_the_reference(name):
    du, dw, u_max, w_max = compare(name, study=True)
    assert du <= ROUND_OFF * u_max, (du, u_max)
    assert dw <= ROUND_OFF * w_max, (dw, w_max)


@pytest.mark.parametrize("name", FILES)
def test_default_model_holds_its_documented_agreement(name):
    du, dw, u_max, w_max = compare(name, study=False)
    if name in DOCUMENTED:
        ref_u, ref_w = DOCUMENTED[name]
        # the table's two or three significant digits
        assert du == pytest.approx(ref_u, rel=0.02)
        assert dw == pytest.approx(ref_w, rel=0.02)
    else:  # no pair overlaps: the two models are the same and agree with the reference
        assert du <= ROUND_OFF * u_max and dw <= ROUND_OFF * w_max


def _pair_spin(xi, study, angle=30.0, lam=1.4, delta=1e-3):
    """Omega_z - Omega_inf of the two spheres of a 1:lam pair at reduced gap xi, line of
    centres at ``angle`` to the flow, passive, in simple shear (N = 2, box 40 x 40)."""
    a = np.array([1.0, lam])
    r = (1.0 + 0.5 * xi) * (a[0] + a[1])
    th = np.radians(angle)
    pos = np.array([[20.0, 20.0], [20.0 + r * np.cos(th), 20.0 + r * np.sin(th)]])
    kw = dict(kn=1e4, kt=5e3, mu=1.0, stiffness="fixed")
    if study:
        kw.update(damping="relaxation_time", relaxation_time=0.0, stiffness_scaling="mean_radius")
    inter = [StokesDrag(), Lubrication(delta=delta, xi_max=0.5), FrictionalContact(**kw)]
    st = State(pos=pos, radius=a, box=Box.rectangle(40.0, 40.0))
    _, d = Simulation(st, SimpleShear(rate=1.0), inter, solver="direct").instantaneous()
    return d[2::3]


def test_study_model_spin_jumps_at_contact_of_unequal_spheres():
    """README (i): Omega of a 1:1.4 pair at 30 degrees jumps between xi = +1e-9 and -1e-9 in the
    reference's model (its earlier differential test saw 3.2e-2 for the small sphere), while
    activesusp's default is continuous (the overlap springs are O(k_n |h|) = O(1e-5) there)."""
    jump_study = np.abs(_pair_spin(-1e-9, True) - _pair_spin(1e-9, True))
    jump_default = np.abs(_pair_spin(-1e-9, False) - _pair_spin(1e-9, False))
    assert jump_study[0] == pytest.approx(3.2e-2, rel=0.05)
    assert jump_default.max() < 1e-4
    # for equal spheres the reference's strain term is continuous at contact: h = 0 there
    assert np.abs(_pair_spin(-1e-9, True, lam=1.0) - _pair_spin(1e-9, True, lam=1.0)).max() < 1e-4
