"""What the curved design trades for converging on curves (the README's "Beyond Remark IV.1"): three
measured tables, on the shipped scenarios with one gain or one initial value changed at a time.

1. The forward channel. e1 is driven to zero through a1_hat = 1/r, which learns only from e1 itself
   (a1_hat_dot = gamma1 e1 ...): a high e1 gain keeps e1 small while a1_hat is wrong (the first straight
   segment of the paper's reference starts with a1_hat = a1/2), a low one lets a1_hat learn (what e1 -> 0
   at constant speed needs, on the circle). Both designs, K1 swept, and the paper's with gamma1 = 50.
2. The heading channel. The curved design's virtual heading alpha = -2 atan(K4 e2) turns towards the
   path at once; the paper's turns in proportion to v_r. K4 swept: the first segment against the circle.
3. Learning b/r. On a curve e -> 0 needs a2_hat -> b/r; the circle from other starts, for longer, and
   with larger adaptation gains (at a 0.1 ms step: the violent start is stiff).
4. The scheduled design, which is the paper's law until the reference turns: its forward gain on
   curves, K1/(1 + K5 sigma), swept (the second straight segment against the circle), and the circle
   started with the turn-rate filter at rest (sigma(0) = w_r^2/(w_r^2 + omega_0^2)) or at 0.

    .venv/bin/python examples/curved_tradeoff.py            # a few seconds; prints Markdown tables
"""

from __future__ import annotations

import dataclasses

import numpy as np

import nhcodegen
from nhcodegen.runtime.simulation.scenario_schema import load_scenario

PAPER = {"paper (Section IV-B)": ("fukao2000", "fukao2000_circle"), "curved": ("curved_fukao2000", "curved_circle")}
TOL = 1e-3


def run(name: str, gains: dict | None = None, initial: dict | None = None, t_end: float | None = None,
        dt: float | None = None):
    sc = load_scenario(name)
    sc = dataclasses.replace(sc, gains={**sc.gains, **(gains or {})}, initial={**sc.initial, **(initial or {})},
                             t_end=t_end or sc.t_end)
    return nhcodegen.simulate(sc, backend="c", dt=dt)


def rms(res, lo: float, hi: float) -> np.ndarray:
    sel = (res.t >= lo) & (res.t <= hi)
    return np.sqrt(np.mean(res.e[sel] ** 2, axis=0))


def below_from(res) -> str:
    """The time from which every error stays below TOL, or '-' if they do not by the end."""
    above = np.flatnonzero(np.abs(res.e).max(axis=1) > TOL)
    if not above.size:
        return "0 s"
    return f"{res.t[above[-1] + 1]:.1f} s" if above[-1] + 1 < res.t.size else "–"


def peak_command(res, seconds: float = 1.0) -> float:
    names = res.scenario.module().OUTPUT_GROUPS["nu_c"]
    sel = res.t <= seconds
    return float(max(np.abs(res.output(n)[sel]).max() for n in names))


def forward_channel() -> list[str]:
    lines = ["| design | K1 | γ1 | e1 RMS on [0, 25] s, paper's reference | \\|e1(60 s)\\| on the circle |",
             "|---|---|---|---|---|"]
    cases = [("paper (Section IV-B)", k1, 5.0) for k1 in (1.0, 2.0, 5.0)] + [("paper (Section IV-B)", 5.0, 50.0)]
    cases += [("curved", k1, 5.0) for k1 in (5.0, 10.0, 33.3)]
    for design, k1, g1 in cases:
        ref, circle = PAPER[design]
        g = {"K1": k1, "gamma1": g1}
        a, c = run(ref, g), run(circle, g)
        lines.append(f"| {design} | {k1:g} | {g1:g} | {rms(a, 0, 25)[0]:.4f} | {abs(c.e[-1, 0]):.1e} |")
    return lines


def heading_channel() -> list[str]:
    lines = ["| design | K4 | e2, e3 RMS on [0, 25] s, paper's reference | peak \\|ν_c\\| in the first second "
             "(paper's reference, circle) [rad/s] | all errors < 1e-3 on the circle from |",
             "|---|---|---|---|---|"]
    for design, k4 in [("paper (Section IV-B)", None), *(("curved", k) for k in (0.5, 1.0, 2.0, 4.0))]:
        ref, circle = PAPER[design]
        g = {} if k4 is None else {"K4": k4}
        a, c = run(ref, g), run(circle, g)
        e = rms(a, 0, 25)
        lines.append(f"| {design} | {'' if k4 is None else f'{k4:g}'} | {e[1]:.4f}, {e[2]:.4f} | "
                     f"{peak_command(a):.1f}, {peak_command(c):.1f} | {below_from(c)} |")
    return lines


def learning() -> list[str]:
    lines = ["| start on the circle (curved) | γ1 = γ2 | \\|e\\| at 60 s | \\|e\\| at 120 s | â2 at 120 s (largest) "
             "(b/r = 5) | peak \\|ν_c\\| in the first second [rad/s] |", "|---|---|---|---|---|---|"]
    for gamma, dt in ((5.0, None), (20.0, 1e-4)):
        for y0 in (0.0, -0.1, -0.3):
            res = run("curved_circle", gains={"gamma1": gamma, "gamma2": gamma}, initial={"y": y0}, t_end=120.0, dt=dt)
            i60 = int(np.searchsorted(res.t, 60.0))
            a2 = res.state("a2_hat")
            lines.append(f"| {abs(y0):g} m off the path | {gamma:g}{'' if dt is None else ' (0.1 ms step)'} | "
                         f"{np.abs(res.e[i60]).max():.1e} | {np.abs(res.e[-1]).max():.1e} | {a2[-1]:.2f} ({a2.max():.2f}) | "
                         f"{peak_command(res):.1f} |")
    return lines


def scheduled() -> list[str]:
    paper = rms(run("fukao2000"), 35.0, 60.0)
    lines = ["| design | K5 | σ(0) on the circle | e1, e2, e3 RMS on [35, 60] s, paper's reference | "
             "all errors < 1e-3 on the circle from | peak \\|ν_c\\| in the first second on the circle [rad/s] |",
             "|---|---|---|---|---|---|",
             "| paper (Section IV-B) |  |  | " + ", ".join(f"{x:.4f}" for x in paper) + " | – | – |"]
    rest = load_scenario("scheduled_circle").initial["sigma"]
    for k5, s0 in ((0.0, rest), (2.0, rest), (3.0, rest), (4.0, rest), (3.0, 0.0)):
        straight = rms(run("scheduled_fukao2000", gains={"K5": k5}), 35.0, 60.0)
        circle = run("scheduled_circle", gains={"K5": k5}, initial={"sigma": s0})
        lines.append(f"| scheduled | {k5:g} | {s0:.3f} | " + ", ".join(f"{x:.4f}" for x in straight)
                     + f" | {below_from(circle)} | {peak_command(circle):.1f} |")
    return lines


def main() -> None:
    for title, table in (("The forward channel", forward_channel), ("The heading channel", heading_channel),
                         ("Learning b/r on the circle", learning), ("The scheduled design", scheduled)):
        print(f"{title}:\n")
        print("\n".join(table()) + "\n")


if __name__ == "__main__":
    main()
