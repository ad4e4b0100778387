"""Parabolic ring benchmark: solver load coefficient C and rupture point s_c against the analytic
Reynolds-condition solution (closed-form antiderivatives + scipy quadrature) and the table of ``docs/model.md`` (section 15).

Run: ``python validation/parabolic_benchmark.py``
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq

from aetool.lubrication.reynolds import solve_film

C_TABLE = {0.5: 0.07246, 1: 0.5055, 2: 1.4484, 3: 1.9047, 5: 2.2272, 10: 2.3891, 20: 2.4326, math.inf: 2.4473}


def _i2(t: float) -> float:
    return math.copysign(math.pi / 4, t) if math.isinf(t) else t / (2 * (1 + t * t)) + 0.5 * math.atan(t)


def _i3(t: float) -> float:
    if math.isinf(t):
        return math.copysign(3 * math.pi / 16, t)
    return t / (4 * (1 + t * t) ** 2) + 3 * t / (8 * (1 + t * t)) + 3 / 8 * math.atan(t)


def reference(X: float) -> tuple[float, float]:
    """(C, s_c): dp̃/ds = (s² − s_c²)/(1 + s²)³, p̃(−X) = p̃(s_c) = 0, C = 12 ∫ p̃ ds."""

    def ptil(s: float, sc: float) -> float:
        return ((_i2(s) - _i3(s)) - sc * sc * _i3(s)) - ((_i2(-X) - _i3(-X)) - sc * sc * _i3(-X))

    sc = brentq(lambda c: ptil(c, c), 1e-6, (X if math.isfinite(X) else 5.0) - 1e-12, xtol=1e-14)
    c = 12 * quad(lambda s: ptil(s, sc), -X, sc, epsabs=0, epsrel=1e-12, limit=200)[0]
    return c, sc


def solver(X: float, cavitation: str = "jfo", ds: float = 0.005) -> tuple[float, float, int]:
    b, h0, eta, U = 1.5e-3, 1e-6, 0.01, 5.0
    Xs = 200.0 if math.isinf(X) else X
    R = b * b / (2 * h0 * Xs * Xs)
    n = round(2 * Xs / ds) + 1
    x = np.linspace(0.0, 2 * b, n)
    sol = solve_film(x, h0 + (x - b) ** 2 / (2 * R), U, eta, cavitation=cavitation)
    return sol.load * h0 / (eta * U * R), (sol.rupture_x() - b) / math.sqrt(2 * R * h0), n


def table() -> list[dict[str, float]]:
    rows = []
    for X in C_TABLE:
        c_ref, sc_ref = reference(X)
        ds = 0.002 if math.isinf(X) else 0.005
        c_j, sc_j, n = solver(X, "jfo", ds)
        c_r, _, _ = solver(X, "reynolds", ds)
        rows.append(dict(X=X, nodes=n, C_design=C_TABLE[X], C_ref=c_ref, C_jfo=c_j, C_reynolds=c_r,
                         err_pct=100 * (c_j / c_ref - 1), sc_ref=sc_ref, sc_jfo=sc_j))
    return rows


def main() -> int:
    print("Parabolic ring, smooth, steady sliding, ambient edges: W' = C eta U R / h0")
    print(f"{'X':>6} {'nodes':>6} {'C design':>9} {'C exact':>9} {'C JFO':>9} {'C Reyn.':>9} "
          f"{'err %':>7} {'s_c exact':>9} {'s_c JFO':>8}")
    worst = 0.0
    for r in table():
        worst = max(worst, abs(r["err_pct"]), abs(100 * (r["C_reynolds"] / r["C_ref"] - 1)))
        print(f"{r['X']:>6g} {r['nodes']:>6d} {r['C_design']:>9.5f} {r['C_ref']:>9.5f} {r['C_jfo']:>9.5f} "
              f"{r['C_reynolds']:>9.5f} {r['err_pct']:>7.3f} {r['sc_ref']:>9.4f} {r['sc_jfo']:>8.4f}")
    print(f"worst |error| in C: {worst:.3f} % (criterion 0.5 %): {'PASS' if worst < 0.5 else 'FAIL'}")
    return 0 if worst < 0.5 else 1


if __name__ == "__main__":
    raise SystemExit(main())
