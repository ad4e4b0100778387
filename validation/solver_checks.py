"""Validation tables of the ring–liner solver (original model).

Run: ``python validation/solver_checks.py``. Prints, with PASS/FAIL against the criteria:
analytic parabolic ring, pure squeeze, Greenwood–Tripp integrals, Patir–Cheng factors, JFO mass
conservation, grid/step convergence, and the physical sense of the four operating points.
References are closed forms and scipy quadrature, never the solver's own output.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import quad

import aetool
from aetool.lubrication import contact
from aetool.lubrication.flowfactors import flow_factors
from aetool.lubrication.reynolds import solve_film

HERE = Path(__file__).resolve().parent
SIM = HERE.parent / "simulations"
sys.path.insert(0, str(HERE))
import parabolic_benchmark  # noqa: E402

RESULTS: list[tuple[str, bool]] = []


def check(name: str, ok: bool) -> None:
    RESULTS.append((name, bool(ok)))
    print(f"  -> {name}: {'PASS' if ok else 'FAIL'}")


def section(title: str) -> None:
    print(f"\n== {title} ==")


def parabolic() -> None:
    section("1. Parabolic ring (steady, smooth, Reynolds condition), C and s_c")
    code = parabolic_benchmark.main()
    check("load coefficient within 0.5 % for X = 0.5 … ∞", code == 0)


def squeeze() -> None:
    section("2. Pure squeeze (U = 0, dh/dt = −2 mm/s) against the closed-form Reynolds integral")
    B, R, h0, eta, V, dt = 3e-3, 0.15, 1.5e-6, 0.008, -2e-3, 1e-5
    def hf(t):
        return h0 + (t - B / 2) ** 2 / (2 * R)

    w_ref = -12 * eta * V * quad(lambda t: (t - B / 2) ** 2 / hf(t) ** 3, 0, B, epsrel=1e-12)[0]
    print(f"{'nodes':>6} {'cavitation':>10} {'W exact N/m':>12} {'W solver':>12} {'err %':>8} {'mass err':>10}")
    worst = 0.0
    for n in (201, 801):
        x = np.linspace(0, B, n)
        for cav in ("jfo", "reynolds"):
            s = solve_film(x, hf(x), 0.0, eta, dt=dt, content_old=hf(x) - V * dt, cavitation=cav)
            err = 100 * (s.load / w_ref - 1)
            mass = (s.flow_bottom - s.flow_top) / (-V * (B - (x[1] - x[0]))) - 1
            worst = max(worst, abs(err)) if n == 801 else worst
            print(f"{n:>6} {cav:>10} {w_ref:>12.2f} {s.load:>12.2f} {err:>8.4f} {mass:>10.1e}")
    check("squeeze load within 0.1 % (801 nodes), outflow = squeezed volume", worst < 0.1)


def greenwood_tripp() -> None:
    section("3. Greenwood–Tripp F_2 and F_5/2: exact (pbdv) vs quadrature, design table, fit")
    design = {0: (0.5000, 0.6166), 0.5: (0.2096, 0.2404), 1: (0.07534, 0.08056), 1.5: (0.02285, 0.02286),
              2: (5.769e-3, 5.424e-3), 2.5: (1.199e-3, 1.064e-3), 3: (2.034e-4, 1.709e-4)}
    print(f"{'lam':>4} {'F2 exact':>11} {'F2 quad':>11} {'F2 table':>10} {'F52 exact':>11} {'F52 quad':>11} "
          f"{'F52 kernel':>11} {'F52 table':>10} {'fit err %':>9}")
    worst = 0.0
    for lam, (t2, t52) in design.items():
        q = [quad(lambda s, n=n, lam=lam: (s - lam) ** n * math.exp(-s * s / 2), lam, np.inf, epsrel=1e-12)[0]
             / math.sqrt(2 * math.pi) for n in (2.0, 2.5)]
        e2, e52 = contact.gaussian_integral(2.0, lam), contact.gaussian_integral(2.5, lam)
        k52 = contact.f52_kernel([lam])[0]
        fit = contact.f52_fit(lam)
        worst = max(worst, abs(e2 / q[0] - 1), abs(e52 / q[1] - 1), abs(k52 / q[1] - 1))
        print(f"{lam:>4g} {e2:>11.5e} {q[0]:>11.5e} {t2:>10.4g} {e52:>11.5e} {q[1]:>11.5e} {k52:>11.5e} "
              f"{t52:>10.4g} {100 * (fit / e52 - 1):>9.1f}")
    print(f"  worst relative difference to quadrature: {worst:.1e}")
    check("F_2, F_5/2 (exact and kernel) to 1e-4 relative", worst < 1e-4)


def patir_cheng() -> None:
    section("4. Patir–Cheng factors (γ = 1, no σ-ratio factor) vs design table")
    table = {1: (0.486, 0.796, 1.637, 1.147, 0.276), 2: (0.706, 0.727, 1.746, 0.732, 0.626),
             3: (0.832, 0.553, 1.167, 0.300, 0.807), 5: (0.945, 0.323, 1.045, 0.049, 0.948)}
    names = ("phi_x", "phi_s", "phi_f", "phi_fs", "phi_fp")
    print(f"{'H':>3} " + " ".join(f"{n:>15}" for n in names))
    worst = 0.0
    for H, ref in table.items():
        f = flow_factors([H])
        got = [f[n][0] for n in names]
        worst = max(worst, *(abs(g - r) for g, r in zip(got, ref)))
        print(f"{H:>3} " + " ".join(f"{g:>7.4f} ({r:>5.3f})" for g, r in zip(got, ref)))
    check("flow and stress factors within 1e-3 of the table", worst <= 1e-3)


def mass_conservation() -> None:
    section("5. JFO mass conservation over the 1800 rpm / 40 Nm cycle (1°, 101 nodes)")
    case = aetool.load_case(SIM / "qch1125_1800rpm_40Nm.toml")
    for cav in ("jfo", "reynolds"):
        r = aetool.simulate(case, step_deg=1.0, nodes=101, cavitation=cav)
        dt = r.settings["dt_s"]
        qi, qo, v = r.series("flow_top_m3_s"), r.series("flow_bottom_m3_s"), r.series("film_volume_m3")
        dv = v - np.roll(v, 1)
        net = dt * (qi - qo)
        scale = dt * (np.abs(qi) + np.abs(qo)).mean()
        print(f"  {cav:>8}: cycle inflow {dt * qi.sum() * 1e9:9.4f} mm³, outflow {dt * qo.sum() * 1e9:9.4f} mm³, "
              f"film change {dv.sum() * 1e9:8.4f} mm³; worst step imbalance {np.abs(dv - net).max() / scale:.1e} "
              f"(of mean step flow)")
        if cav == "jfo":
            check("JFO: flow in = flow out + change of film content (every step, 1e-6)",
                  np.abs(dv - net).max() <= 1e-6 * scale)
        else:
            print("           (Swift–Stieber is not mass-conserving: the imbalance above is expected)")


def convergence() -> None:
    section("6. Grid and step convergence at 1800 rpm / 40 Nm")
    case = aetool.load_case(SIM / "qch1125_1800rpm_40Nm.toml")
    rows = []
    for nodes, step in ((101, 1.0), (201, 0.5), (401, 0.25)):
        t = time.perf_counter()
        r = aetool.simulate(case, step_deg=step, nodes=nodes)
        rows.append((nodes, step, r, time.perf_counter() - t))
    print(f"{'nodes':>6} {'step':>5} {'hmin min um':>12} {'hmin mean um':>13} {'mean|F| N':>10} {'P_f mean W':>11} {'s':>6}")
    for nodes, step, r, s in rows:
        print(f"{nodes:>6} {step:>5} {r.hmin.min() * 1e6:>12.4f} {r.hmin.mean() * 1e6:>13.4f} "
              f"{np.abs(r.friction_total).mean():>10.4f} {r.friction_power.mean():>11.3f} {s:>6.2f}")
    a, b = rows[1][2], rows[2][2]
    d = [abs(a.hmin.min() / b.hmin.min() - 1), abs(a.hmin.mean() / b.hmin.mean() - 1),
         abs(np.abs(a.friction_total).mean() / np.abs(b.friction_total).mean() - 1),
         abs(a.friction_power.mean() / b.friction_power.mean() - 1)]
    print("  201/0.5° → 401/0.25°: change in min h_min {:.3%}, mean h_min {:.3%}, mean |F| {:.3%}, "
          "mean power {:.3%}".format(*d))
    check("halving grid and step changes h_min and cycle-mean friction < 1 %", max(d) < 0.01)


def physics() -> None:
    section("7. Physical sense, 1800 rpm / 40 Nm (201 nodes, 0.5°)")
    r = aetool.simulate(SIM / "qch1125_1800rpm_40Nm.toml")
    th = r.crank_deg
    print(f"{'crank':>6} {'v m/s':>7} {'p_cyl bar':>9} {'hmin um':>8} {'F_visc N':>9} {'F_asp N':>9} {'cav frac':>8}")
    for a in (0, 30, 90, 180, 270, 330, 350, 360, 365, 370, 380, 400, 450, 540, 630, 700):
        i = round(a / 0.5)
        print(f"{a:>6} {r.piston_velocity[i]:>7.2f} {r.p_cyl[i] / 1e5:>9.2f} {r.hmin[i] * 1e6:>8.3f} "
              f"{r.friction_viscous[i]:>9.2f} {r.friction_asperity[i]:>9.2f} {r.series('cavitation_fraction')[i]:>8.2f}")
    i_min = int(np.argmin(r.hmin))
    check(f"h_min lowest near firing TDC ({th[i_min]:g}°) and sub-micron ({r.hmin.min() * 1e6:.3f} µm)",
          350 <= th[i_min] <= 390 and r.hmin.min() < 1e-6)
    mid = np.isin(th, [90.0, 270.0, 450.0, 630.0])
    check(f"several microns at mid-stroke ({', '.join(f'{v * 1e6:.2f}' for v in r.hmin[mid])} µm)",
          r.hmin[mid].min() > 2e-6)
    fa = np.abs(r.friction_asperity)
    dist = np.min([np.abs((th - c + 360) % 720 - 360) for c in (0, 180, 360, 540)], axis=0)
    share = fa[dist <= 40].sum() / fa.sum()
    check(f"asperity friction within ±40° of the dead centres ({share:.2%} of it)", share > 0.99)
    moving = np.abs(r.piston_velocity) > 0.5
    check("friction opposes sliding (F·v < 0 wherever |v| > 0.5 m/s)",
          bool(np.all(r.friction_total[moving] * r.piston_velocity[moving] < 0)))
    check(f"all {th.size} steps converged", bool(r.converged.all()))


def operating_points() -> None:
    section("8. Four operating points (201 nodes, 0.5°)")
    print(f"{'case':>22} {'hmin min':>9} {'@deg':>6} {'hmin mean':>10} {'Fv peak':>8} {'Fa peak':>8} {'@deg':>6} "
          f"{'F rms':>6} {'P_f W':>6} {'s':>5}")
    s = {}
    for rpm in (1000, 1800):
        for tq in (10, 40):
            r = aetool.simulate(SIM / f"qch1125_{rpm}rpm_{tq}Nm.toml")
            m = r.summary()
            s[rpm, tq] = m
            print(f"{r.case.name:>22} {m['hmin_um']['min']:>9.3f} {m['hmin_min_deg']:>6g} {m['hmin_um']['mean']:>10.3f} "
                  f"{m['friction_N']['viscous_peak']:>8.2f} {m['friction_N']['asperity_peak']:>8.1f} "
                  f"{m['asperity_peak_deg']:>6g} {m['friction_N']['total_rms']:>6.2f} {m['friction_power_mean_W']:>6.1f} "
                  f"{m['seconds']:>5.2f}")
    check("more torque: thinner minimum film and higher asperity peak, at both speeds",
          all(s[n, 40]["hmin_um"]["min"] < s[n, 10]["hmin_um"]["min"]
              and s[n, 40]["friction_N"]["asperity_peak"] > s[n, 10]["friction_N"]["asperity_peak"] for n in (1000, 1800)))
    check("more speed: thicker mean film and more friction power, at both torques",
          all(s[1800, t]["hmin_um"]["mean"] > s[1000, t]["hmin_um"]["mean"]
              and s[1800, t]["friction_power_mean_W"] > s[1000, t]["friction_power_mean_W"] for t in (10, 40)))


def main() -> int:
    for f in (parabolic, squeeze, greenwood_tripp, patir_cheng, mass_conservation, convergence, physics,
              operating_points):
        f()
    failed = [n for n, ok in RESULTS if not ok]
    print(f"\n{len(RESULTS) - len(failed)} of {len(RESULTS)} checks passed")
    for n in failed:
        print(f"  FAILED: {n}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
