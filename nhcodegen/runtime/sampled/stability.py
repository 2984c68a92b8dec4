"""A necessary condition of a sampled-data run, checked before it starts: the velocity loop of the
torque law (eq. 13) under a zero-order hold.

The law feeds the velocity error z = nu - nu_c back (B_bar tau = ... - k_d z for the law as derived):
to first order near a state, M_bar z' = -K z with K = -B_bar d(tau)/d(nu), the derivative taken as the
controller sees nu: through nu itself and through the part of its q_dot that follows nu at once (all of
it with ``q_dot = "estimated"`` or the complementary blend, S_hat(q) nu; only the entries that are nu,
NU_INDEX, with differences, whose other entries lag a period and are held here). A torque computed at
t_k reaches the plant D = (j + rho) T later (runtime/sampled/loop.py applies it exactly then; no delay,
or the predictor: D = 0), so over the period [t_k, t_k+1] the plant feels z_(k-j-1) for rho T, then
z_(k-j): z_(k+1) = z_k - a ((1 - rho) z_(k-j) + rho z_(k-j-1)) for each eigenvalue a of T M_bar^-1 K,
stable while every root of s^(j+2) - s^(j+1) + a ((1 - rho) s + rho) lies inside the unit circle. For
real a that is a < 2 without delay, a < 1 one whole period late; with a fixed delay and a rising rate
the bound tends to lambda D < pi / 2, so past that no rate holds. The continuous-time loop is stable
for any k_d; the sampled one is not once T k_d / lambda_min(M_bar) reaches 2, which a light robot (a
small M_bar) meets at ordinary rates. The condition says nothing of the slower kinematic loop: it is
necessary, not sufficient. d(tau)/d(nu) is taken by central differences of the generated tau at the
run's start.

Second, without the delay: the velocity loop together with the controller's own states (q_r and the
estimates, advanced by explicit Euler once a period). Linearized at the start, with q frozen, s = (nu,
x_c) moves by s' = G s (G by central differences of the model plant's nu' under tau(nu, x_c) and of the
update laws), and one period of the hold and the Euler step is s + T G s. A mode mu of G that is stable
(Re mu < 0) stays so only while |1 + T mu| < 1, that is above the rate |mu|^2 / (2 |Re mu|): an
estimate law whose coupling to nu is strong at the start (a large regressor: the curved law's start in
curved_circle, p_hat moving at 2e4 per s) makes a fast, lightly damped oscillation that a 1 kHz hold
turns into a divergence. The start is a transient, not an equilibrium: where that coupling fades within
a few periods a run can survive a rate below the one named (curved_circle needs 46 kHz by this count,
survives its first second at 20 kHz and diverges at 5 kHz)."""

from __future__ import annotations

import math

import numpy as np

MAX_RATE = 1e6  # Hz: the highest rate the advice considers


def _polynomial(a: complex, j: int, rho: float) -> list[complex]:
    """The coefficients of s^(j+2) - s^(j+1) + a ((1 - rho) s + rho), highest power first."""
    c = [complex(1.0), complex(-1.0), *([0j] * (j + 1))]  # s^(j+2) - s^(j+1): j + 3 coefficients
    c[-2] += a * (1.0 - rho)
    c[-1] += a * rho
    return c


def holds(lam: np.ndarray, period: float, delay: float) -> bool:
    """Whether z_(k+1) = z_k - a ((1 - rho) z_(k-j) + rho z_(k-j-1)) is stable for every a = period * lam
    (the module doc), with delay = (j + rho) period. Eigenvalues that are zero to rounding (inputs that
    act on fewer directions than nu has) are left out: the loop does not feed back along them."""
    lam = np.asarray(lam)
    if not np.all(np.isfinite(lam)):
        return False
    big = float(np.max(np.abs(lam))) if lam.size else 0.0
    steps = delay / period
    j = math.floor(steps + 1e-9)
    rho = max(0.0, steps - j) if abs(steps - round(steps)) > 1e-9 else 0.0
    for a in period * lam:
        if abs(a) <= 1e-12 * big * period:
            continue
        if not np.all(np.abs(np.roots(_polynomial(complex(a), j, rho))) < 1.0):
            return False
    return True


def _real_bound(period: float, delay: float) -> float:
    """The largest real a = period * lam the condition admits for this period and delay (bisection)."""
    lo, hi = 0.0, 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if holds(np.array([mid / period]), period, delay):
            lo = mid
        else:
            hi = mid
    return lo


def _rate_that_holds(lam: np.ndarray, rate: float, delay: float) -> float | None:
    """The lowest rate above ``rate`` (2 % steps, then bisected to 0.1 %) at which the condition holds
    with the same delay, None where none does: where the delayed continuous loop z' = -lam z(t - delay)
    is unstable itself (Re lam <= 0, or |lam| delay >= pi / 2 - |arg lam|), which no rate mends, or up to
    MAX_RATE and 400 periods of delay."""
    lam = np.asarray(lam)
    big = float(np.max(np.abs(lam))) if lam.size else 0.0
    for x in lam:
        if abs(x) <= 1e-12 * big:
            continue
        if x.real <= 0 or abs(x) * delay >= math.pi / 2 - abs(math.atan2(x.imag, x.real)):
            return None
    f = rate
    while f < MAX_RATE and delay * f <= 400:
        g = f * 1.02
        if holds(lam, 1.0 / g, delay):
            lo, hi = f, g
            while hi / lo > 1.001:
                mid = math.sqrt(lo * hi)
                lo, hi = (lo, mid) if holds(lam, 1.0 / mid, delay) else (mid, hi)
            return hi
        f = g
    return None


def _q_dot_of(model, ctl, q: np.ndarray, nu: np.ndarray, settings):
    """q_dot(v, theta_hat) as the controller's measurement follows nu = v at once (the module doc): all
    of S_hat(q) v with ``q_dot = "estimated"`` or the complementary blend; with differences only the
    entries that are nu (NU_INDEX), the others held at S_hat(q) nu of the start."""
    instant = settings.q_dot == "estimated" or (settings.q_dot_blend == "complementary" and settings.q_dot_filter > 0)
    idx = list(getattr(model, "NU_INDEX", ()))
    held = np.asarray(ctl.q_dot_hat(q, nu, ctl._parts(ctl.x_c)[2]), dtype=float).ravel()

    def q_dot(v, theta_hat):
        if instant:
            return np.asarray(ctl.q_dot_hat(q, v, theta_hat), dtype=float).ravel()
        out = held.copy()
        if idx:
            out[idx] = v
        return out

    return q_dot


def _jacobian(f, x0: np.ndarray) -> np.ndarray:
    """d f / d x at x0 by central differences (step 1e-6 max(1, |x_k|))."""
    cols = []
    for k in range(x0.size):
        e = np.zeros(x0.size)
        e[k] = 1e-6 * max(1.0, abs(x0[k]))
        cols.append((f(x0 + e) - f(x0 - e)) / (2 * e[k]))
    return np.column_stack(cols) if cols else np.zeros((0, 0))


def velocity_loop(model, ctl, physical: np.ndarray, q, nu, reference, settings) -> dict:
    """The check of the module doc at the state (q, nu) and the controller ``ctl``'s (a DigitalController)
    own state at t = 0, with the true parameters ``physical`` (PHYSICAL_NAMES order) and the controller's
    ``settings`` (ControlSettings: period, delay, compensate, and which part of q_dot follows nu).
    Returns ``{"gain": the largest |a|, "delay_periods": delay / period (0 with the predictor),
    "bound": the largest real a that holds at this rate and delay, "holds": bool (None where M_bar is
    singular or tau not finite there: no verdict), "rate_needed": the lowest rate that would hold with the
    same delay (None where none up to MAX_RATE does; the rate itself where it holds)}``."""
    q, nu = np.asarray(q, dtype=float), np.asarray(nu, dtype=float)
    period = settings.period
    q_r, a_hat, theta_hat, p_hat = ctl._parts(ctl.x_c)
    u_r, u_r_dot = ctl._ref(reference, 0.0)
    D = 0.0 if settings.compensate else max(0.0, float(settings.delay))
    q_dot = _q_dot_of(model, ctl, q, nu, settings)

    def tau(v):
        return np.asarray(model.tau(q, q_dot(v, theta_hat), v, q_r, a_hat, theta_hat, p_hat, u_r, u_r_dot, ctl.design),
                          dtype=float).ravel()

    none = {"gain": None, "delay_periods": D / period, "bound": _real_bound(period, D), "holds": None,
            "rate_needed": None}
    n = nu.size
    J = _jacobian(tau, nu)
    M = np.asarray(model.M_bar(q, physical), dtype=float).reshape(n, n)
    B = np.asarray(model.B_bar(q, physical), dtype=float).reshape(n, -1)
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(M)) and np.all(np.isfinite(B))):
        return none
    try:
        lam = np.linalg.eigvals(np.linalg.solve(M, -B @ J))
    except np.linalg.LinAlgError:
        return none
    ok = holds(lam, period, D)
    rate = 1.0 / period
    return {"gain": period * float(np.max(np.abs(lam))) if lam.size else 0.0, "delay_periods": D / period,
            "bound": none["bound"], "holds": ok, "rate_needed": rate if ok else _rate_that_holds(lam, rate, D)}


def with_estimates(model, ctl, physical: np.ndarray, q, nu, reference, settings) -> dict:
    """The second check of the module doc (explicit Euler of the controller's states, no delay): ``{"holds":
    bool (None: no verdict, G not finite), "rate_needed": the lowest rate at which every stable mode stays
    stable, "mode": [Re, Im] of the mode that needs it (None where no mode does)}``."""
    q, nu = np.asarray(q, dtype=float), np.asarray(nu, dtype=float)
    n_q, n_nu = q.size, nu.size
    u_r, u_r_dot = ctl._ref(reference, 0.0)
    q_dot = _q_dot_of(model, ctl, q, nu, settings)

    def rates(s):
        v, x_c = s[:n_nu], s[n_nu:]
        q_r, a_hat, theta_hat, p_hat = ctl._parts(x_c)
        qd = q_dot(v, theta_hat)
        tau = np.asarray(model.tau(q, qd, v, q_r, a_hat, theta_hat, p_hat, u_r, u_r_dot, ctl.design),
                         dtype=float).ravel()
        nu_dot = np.asarray(model.plant_rhs(np.concatenate([q, v]), tau, physical), dtype=float).ravel()[n_q:]
        return np.concatenate([nu_dot, np.asarray(ctl.rates(x_c, q, qd, v, u_r, u_r_dot), dtype=float).ravel()])

    G = _jacobian(rates, np.concatenate([nu, ctl.x_c]))
    if not np.all(np.isfinite(G)):
        return {"holds": None, "rate_needed": None, "mode": None}
    mu = np.linalg.eigvals(G)
    big = float(np.max(np.abs(mu))) if mu.size else 0.0
    need, mode = 0.0, None
    for x in mu:
        if abs(x) > 1e-9 * big and x.real < 0 and abs(x) ** 2 / (2 * -x.real) > need:
            need, mode = abs(x) ** 2 / (2 * -x.real), [float(x.real), float(x.imag)]
    return {"holds": bool(need < 1.0 / settings.period), "rate_needed": float(need) if mode else None, "mode": mode}


def check_start(model, ctl, physical: np.ndarray, q, nu, reference, settings, where: str) -> dict:
    """Both checks before a sampled run (the second with the Euler integrator only), one warning line for
    the first that fails; returns what metrics.json records as ``control.velocity_loop`` (the first's
    result, the second's under ``with_estimates``)."""
    import warnings

    loop = velocity_loop(model, ctl, physical, q, nu, reference, settings)
    rate = 1.0 / settings.period
    if loop["holds"] is False:
        m = loop["delay_periods"]
        late = f" with the torque {m:.3g} period{'' if m == 1 else 's'} late" if m else ""
        fix = (f"raise control.rate above {loop['rate_needed']:.3g} Hz" if loop["rate_needed"] else
               "no rate mends it with this delay: shorten the delay (or set control.compensate)")
        warnings.warn(f"{where}: at {rate:g} Hz the torque law's velocity loop is unstable under the hold: its "
                      f"gain T M_bar^-1 B_bar dtau/dnu (T k_d / M_bar for the law as derived) reaches {loop['gain']:.3g} "
                      f"at the start, stable below {loop['bound']:.3g}{late}; {fix}, or lower k_d", stacklevel=4)
    if settings.integrator == "euler":
        joint = loop["with_estimates"] = with_estimates(model, ctl, physical, q, nu, reference, settings)
        if joint["holds"] is False and loop["holds"] is not False:
            re, im = joint["mode"]
            warnings.warn(f"{where}: at {rate:g} Hz the held torque and the controller's Euler step cannot follow "
                          f"the start: the velocity loop with the update laws has a mode at {abs(complex(re, im)):.3g} "
                          f"rad/s damped at {-re:.3g}/s, stable under the hold above {joint['rate_needed']:.3g} Hz; raise "
                          f"control.rate, lower the adaptation gains or k_d, or start nearer the reference (the start is "
                          f"a transient: a run may outlive it)", stacklevel=4)
    return loop
