"""The kinematic Lyapunov check (nhcodegen/control/lyapunov.py): every shipped controller passes (the
exact proofs where claimed), a broken law is caught with one line naming the controller and a point,
and the normal form behind the exact proofs is sound."""

import dataclasses
import json
from pathlib import Path

import pytest
import sympy as sp

from nhcodegen.control import lyapunov
from nhcodegen.control.lyapunov import _identity, check_lyapunov
from nhcodegen.errors import ControllerError, NhcodegenError
from nhcodegen.model.description import load_controllers
from nhcodegen.pipeline import run

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def diffdrive_parts(results):
    robot, controllers, source = load_controllers(ROOT / "derive" / "diffdrive.py")
    return robot, results["diffdrive"].derivation, {c.name: c for c in controllers}, source


def test_every_shipped_controller_passes_and_reports(results):
    checked = {n: json.loads(r.files["derivation.json"])["controller"]["lyapunov_check"]
               for n, r in results.items() if r.design is not None}
    assert {"diffdrive", "diffdrive_curved", "unicycle", "diffdrive_incline"} <= set(checked)
    for name, rep in checked.items():
        assert float(rep["max_V1_dot"]) <= 0, name
        assert rep["points"] >= 2000
        assert "Kinematic Lyapunov check" in results[name].files["derivation.md"]
    # proved exactly: the curved design and the unicycle everywhere; the paper's and the scheduled one
    # where (47) is inactive
    for name in ("diffdrive_curved", "unicycle"):
        assert checked[name]["W_nonnegative"] and all(r["exact"] for r in checked[name]["regions"]), name
        assert checked[name]["summary"].startswith("proved exactly (V1_dot = -W, W >= 0)")
    for name in ("diffdrive", "diffdrive_scheduled"):
        rep = checked[name]
        assert [(r["where"], r["exact"], r["method"]) for r in rep["regions"]] == [
            ("a2_hat > delta", True, "normal form"), ("a2_hat <= delta", False, "")], name
        assert rep["W_nonnegative"], name
    paper = checked["diffdrive"]
    assert all(r["points"] >= 200 for r in paper["regions"])  # the projection region is sampled too
    assert paper["domains"]["a2_hat"][0] == pytest.approx((2 - 2**0.5) / 2 * 0.5)  # from eq. (51)


def _broken(K, **changes):
    return dataclasses.replace(K, **changes)


def test_a_sign_flipped_in_the_papers_a1_law_is_caught(diffdrive_parts):
    _, D, ks, _ = diffdrive_parts
    K = ks["fukao"]
    bad = _broken(K, T=sp.Matrix([-K.T[0], K.T[1]]))
    with pytest.raises(ControllerError) as exc:
        check_lyapunov(D, bad)
    msg = str(exc.value)
    assert msg.startswith("diffdrive: controller 'fukao': V1_dot = ") and "> 0" in msg and "a1_hat=" in msg
    assert "\n" not in msg


def test_a_sign_flipped_in_the_curved_a2_law_is_caught_in_the_pipeline(diffdrive_parts):
    robot, D, ks, source = diffdrive_parts
    K = ks["curved"]
    bad = _broken(K, T=sp.Matrix([K.T[0], -K.T[1]]))
    with pytest.raises(ControllerError, match=r"^diffdrive: controller 'curved': V1_dot = \S+ > 0 .* at .*v_r="):
        run(robot, bad, source, module="diffdrive_curved", derivation=D)


def test_the_curved_design_needs_forward_references(diffdrive_parts):
    """Its W >= 0 needs v_r >= 0 (it ``requires`` it): without that, v_r is sampled down to -1 and the
    check finds a point with V1_dot > 0."""
    _, D, ks, _ = diffdrive_parts
    assert ks["curved"].requires == {"v_r": "nonnegative"}
    rep = check_lyapunov(D, ks["curved"])
    assert rep.domains["v_r"] == (0.0, 1.0) and rep.requires == {"v_r": "nonnegative"}
    with pytest.raises(ControllerError, match="controller 'curved': V1_dot"):
        check_lyapunov(D, _broken(ks["curved"], requires={}))


@pytest.mark.parametrize("field", ["requires", "converges_if"])
def test_reference_conditions_name_reference_inputs_and_known_rules(diffdrive_parts, field):
    _, _, ks, _ = diffdrive_parts
    with pytest.raises(NhcodegenError, match=f"{field} given for 'K1', which is not among v_r, v_r_dot, w_r, w_r_dot"):
        _broken(ks["curved"], **{field: {sp.Symbol("K1"): "positive"}})
    with pytest.raises(NhcodegenError, match=f"{field} of 'v_r' must be one of positive, nonnegative, nonzero, zero"):
        _broken(ks["curved"], **{field: {sp.Symbol("v_r"): "forward"}})
    bad = rf"{field} of 'v_r': \(low, high\) must be finite with low < high, got \(1.0, 0.0\)"
    with pytest.raises(NhcodegenError, match=bad):
        _broken(ks["curved"], **{field: {sp.Symbol("v_r"): (1.0, 0.0)}})
    with pytest.raises(NhcodegenError, match=rf"{field} of 'v_r': \(low, high\) must be finite"):
        _broken(ks["curved"], **{field: {sp.Symbol("v_r"): (0.0, float("nan"))}})
    with pytest.raises(NhcodegenError, match=rf"{field} must be a dict \{{name: rule\}}, got \[v_r\]"):
        _broken(ks["curved"], **{field: [sp.Symbol("v_r")]})


def test_reference_conditions_are_written_into_derivation_md():
    text = (ROOT / "generated" / "diffdrive_curved" / "derivation.md").read_text()
    assert "the claim holds while v_r is nonnegative (`requires`)" in text
    assert "eventually, v_r is positive (`converges_if`)" in text
    assert "eventually, w_r is zero and v_r is positive" in (ROOT / "generated" / "diffdrive" / "derivation.md").read_text()


def test_a_wrong_declared_W_is_disproved_at_a_point(diffdrive_parts):
    """Issue 22: a W that the check disproves (V1_dot + W != 0 at a sampled point, no projection) is an
    error naming the point, no longer a pass with "not proved"."""
    _, D, ks, _ = diffdrive_parts
    K = ks["curved"]
    with pytest.raises(ControllerError, match=r"controller 'curved': the declared dissipation W is disproved: "
                                              r"V1_dot \+ W = \S+ != 0 at K1="):
        check_lyapunov(D, _broken(K, dissipation=2 * K.dissipation))


def test_unicycle_with_a_flipped_heading_gain_is_caught(results):
    K = results["unicycle"].design.controller
    bad = _broken(K, nu_c=sp.Matrix([K.nu_c[0], K.nu_c[1].subs(sp.Symbol("K3"), -sp.Symbol("K3"))]))
    with pytest.raises(ControllerError, match=r"^unicycle: controller 'kanayama': V1_dot"):
        check_lyapunov(results["unicycle"].derivation, bad)


def test_deterministic(diffdrive_parts):
    _, D, ks, _ = diffdrive_parts
    assert check_lyapunov(D, ks["curved"]).to_dict() == check_lyapunov(D, ks["curved"]).to_dict()


def test_admissible_must_name_an_entry(diffdrive_parts):
    _, D, ks, _ = diffdrive_parts
    with pytest.raises(ControllerError, match="admissible names 'K1'"):
        check_lyapunov(D, _broken(ks["curved"], admissible={sp.Symbol("K1"): (0.0, 1.0)}))


def _is_zero(expr) -> bool:
    return _identity(expr) is not None


def test_normal_form_is_sound():
    x, y, t = sp.symbols("x y t")
    assert _identity(sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1) == "normal form"
    assert _is_zero(2 * sp.sin(x / 2) * sp.cos(x / 2) - sp.sin(x))
    a = 2 * sp.atan(y)
    assert _is_zero(sp.sin(x / 2 - a) - sp.sin(x / 2) * sp.cos(a) + sp.cos(x / 2) * sp.sin(a))
    assert _is_zero(t * (y - 1 / t) - t * y + 1)
    assert not _is_zero(sp.sin(x) - x)
    assert not _is_zero(sp.sin(x) ** 2)
    assert not _is_zero(sp.cos(x / 2) ** 2 - sp.cos(x))  # the half-angle formula differs by (1 + cos x)/2
    # incomplete, not unsound: an identity that needs the algebraic value of sin(2 atan y) is not proved
    assert not _is_zero(sp.sin(a) - 2 * y / (1 + y**2))


def test_the_angles_are_written_in_a_basis_of_their_lattice():
    """x/2 + atan(y), x and 2 atan(y) span one lattice with basis {x/2 + atan(y), x}: a tan of the half
    angle cancels against the full angle's sin (the scheduled design's identity, in small)."""
    x, y = sp.symbols("x y")
    h = x / 2 + sp.atan(y)
    assert _identity(sp.sin(2 * h) * sp.sin(h) / sp.cos(h) - 2 * sp.sin(h) ** 2) == "normal form"
    assert _identity(sp.sin(x + 2 * sp.atan(y)) - 2 * sp.sin(h) * sp.cos(h)) == "normal form"
    assert not _is_zero(sp.sin(x + 2 * sp.atan(y)) - 2 * sp.sin(h))


def test_large_identities_fall_back_to_the_randomized_test(monkeypatch):
    """Above NORMAL_FORM_OPS the identity is tested in exact rational arithmetic at random points: it
    accepts what the normal form proves and rejects what fails, including a term of size 1e-30."""
    x, y, t = sp.symbols("x y t")
    monkeypatch.setattr(lyapunov, "NORMAL_FORM_OPS", 0)
    assert _identity(sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1) == "randomized"
    assert _identity(t * (y - 1 / t) - t * y + 1) == "randomized"
    assert _identity((sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1) + sp.Rational(1, 10**30) * y) is None
    assert _identity(sp.cos(x / 2) ** 2 - sp.cos(x)) is None


def test_the_scheduled_law_without_its_filter_term_is_caught(diffdrive_parts):
    """The scheduled law cancels the reference filter's rate (alpha_sigma sigma_dot in w_f); a law that
    leaves it out (k_sigma = 0 in nu_c and T, while sigma still moves) is caught, and so is a flipped
    a2_hat law."""
    _, D, ks, _ = diffdrive_parts
    K = ks["scheduled"]
    assert check_lyapunov(D, K).max_V1_dot <= 0
    k_sigma = sp.Symbol("k_sigma")
    no_filter = _broken(K, nu_c=K.nu_c.subs(k_sigma, 0), T=K.T.subs(k_sigma, 0))
    with pytest.raises(ControllerError, match=r"^diffdrive: controller 'scheduled': V1_dot = \S+ > 0 .*sigma="):
        check_lyapunov(D, no_filter)
    with pytest.raises(ControllerError, match="controller 'scheduled': V1_dot"):
        check_lyapunov(D, _broken(K, T=sp.Matrix([K.T[0], -K.T[1]])))
