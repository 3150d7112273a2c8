"""The PUMA 600 whose D(q) at the configuration of thesis Sect. 3.11 is the printed matrix (docs/robots.md).

An offline derivation, not a benchmark: it writes ``workloads/robots/puma600_printed_d.toml`` and prints
its residual, how far each link moved from Appendix II, and the bounds any consistent set must meet.

    .venv/bin/python bench/printed_d.py [--write]

D(q) is linear in the links' inertial parameters: per link, in DH frame i, the mass m, the first moment
h = m s and the inertia about the frame's origin (10 numbers), ``D(q) = sum_i J_i^T M_i(pi_i) J_i`` with J_i
link i's body Jacobian in DH frame i.  A link is physically consistent (a positive mass distribution: m > 0,
inertia positive definite and each principal moment at most the sum of the other two) exactly when its
4x4 pseudo-inertia ``[[Sigma, h], [h^T, m]]`` (Sigma = tr(I)/2 - I, the second moments) is positive definite
(Wensing, Kim and Slotine 2017).  The fit: among all sets whose pseudo-inertias are positive definite,
the one closest to Appendix II in the log-det (Bregman) divergence of the pseudo-inertias,
``sum_i tr(J0_i^-1 J_i) - log det(J0_i^-1 J_i) - 4``, whose D at the printed q is the printed matrix to
its printed digits.  That problem is convex (a convex objective on the positive-definite cone under linear
equalities), so the set found is the unique, global closest one in that measure; Newton's method on a
barrier with a penalty on the residual (weighted by the printed digits) solves it.  Bounds that hold for\nevery consistent set, whatever the measure of closeness, are linear objectives on the same convex set.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from archsim.dynamics.frames import rx
from archsim.dynamics.robot import ROBOT_DIR, build_model, load_robot
from archsim.experiments.claims import printed_d

#: Thesis Sect. 3.11: the configuration (deg) and "a typical D-matrix of PUMA-600" printed there, as printed
#: (strings: the printed digits set each entry's rounding tolerance), from workloads/experiments/thesis.toml.
PRINTED_Q_DEG, PRINTED_D = printed_d()
OUT = ROBOT_DIR / "puma600-printed-d.toml"


def printed() -> tuple[np.ndarray, np.ndarray]:
    """The printed matrix and each entry's tolerance: half a unit of its last printed digit; a printed "0"
    gets the finest tolerance in the matrix (5e-5), so a zero is reproduced as a zero."""
    d = np.array([[float(x) for x in row] for row in PRINTED_D])
    tol = np.array([[0.5 * 10.0 ** -len(x.split(".")[1]) if "." in x else 0.5e-4 for x in row] for row in PRINTED_D])
    return d, tol


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _inertia(p) -> np.ndarray:
    """The 3x3 inertia about the frame origin from a link's parameters (m, hx, hy, hz, xx, xy, yy, xz, yz, zz)."""
    return np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])


def spatial(p) -> np.ndarray:
    """The 6x6 spatial inertia (Pinocchio's [v; w] order) of one link's 10 parameters."""
    m, h = p[0], np.asarray(p[1:4])
    out = np.zeros((6, 6))
    out[:3, :3] = m * np.eye(3)
    out[:3, 3:] = -_skew(h)
    out[3:, :3] = _skew(h)
    out[3:, 3:] = _inertia(p)
    return out


def pseudo(p) -> np.ndarray:
    """The 4x4 pseudo-inertia of one link's parameters (positive definite = physically consistent)."""
    inertia = _inertia(p)
    out = np.zeros((4, 4))
    out[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    out[:3, 3] = out[3, :3] = p[1:4]
    out[3, 3] = p[0]
    return out


def jacobians(spec, q) -> list[np.ndarray]:
    """Link i's body Jacobian (6 x n) in DH frame i at q."""
    model = build_model(spec)
    data = model.createData()
    pin.computeJointJacobians(model, data, np.asarray(q, dtype=float))
    out = []
    for i in range(spec.n):
        frame = pin.SE3(rx(spec.dh.alpha_rad[i]), np.array([spec.dh.a_m[i], 0.0, spec.dh.d_m[i]]))
        out.append(frame.inverse().toActionMatrix() @ pin.getJointJacobian(model, data, i + 1, pin.LOCAL))
    return out


def mass_matrix(jac, pi) -> np.ndarray:
    return sum(j.T @ spatial(pi[10 * i:10 * i + 10]) @ j for i, j in enumerate(jac))


def regressor(jac) -> np.ndarray:
    """(n(n+1)/2) x 10n: D's upper triangle (row-major) as a linear map of the parameters."""
    n = len(jac)
    upper = np.triu_indices(n)
    return np.column_stack([mass_matrix(jac, e)[upper] for e in np.eye(10 * n)])


def parameters(spec) -> np.ndarray:
    """Appendix II (the spec's DH table) as the 10n parameters."""
    out = []
    for i in range(spec.n):
        m, s = spec.mass_kg[i], spec.dh.com_m[i]
        about_origin = spec.dh.inertia_tensor(i) + m * (s @ s * np.eye(3) - np.outer(s, s))
        out += [m, *(m * s), *about_origin[[0, 0, 1, 0, 1, 2], [0, 1, 1, 2, 2, 2]]]
    return np.array(out)


def link_properties(p) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, CoM and the inertia about the CoM (DH frame i) of one link's parameters."""
    m = p[0]
    s = np.asarray(p[1:4]) / m
    return m, s, _inertia(p) - m * (s @ s * np.eye(3) - np.outer(s, s))


def _barrier(pi, basis, ref_inv=None):
    """sum_i -log det J_i (+ tr(J0_i^-1 J_i) with ``ref_inv``), its gradient and Hessian; inf off the cone."""
    n = len(pi) // 10
    f, g, hess = 0.0, np.zeros(len(pi)), np.zeros((len(pi), len(pi)))
    for i in range(n):
        jm = pseudo(pi[10 * i:10 * i + 10])
        if np.linalg.eigvalsh(jm)[0] <= 0:
            return np.inf, g, hess
        inv = np.linalg.inv(jm)
        f -= np.log(np.linalg.det(jm))
        grad = -inv if ref_inv is None else ref_inv[i] - inv
        if ref_inv is not None:
            f += np.trace(ref_inv[i] @ jm) - 4.0 + np.log(np.linalg.det(np.linalg.inv(ref_inv[i])))
        ie = [inv @ b for b in basis]
        sl = slice(10 * i, 10 * i + 10)
        g[sl] = [np.sum(grad * b) for b in basis]
        hess[sl, sl] = [[np.sum(x * y.T) for y in ie] for x in ie]
    return f, g, hess


def _newton(x, value):
    """Damped Newton on a convex ``value(x) -> (f, g, H)`` (inf outside its domain) from a point inside."""
    for _ in range(200):
        f, g, h = value(x)
        step = -np.linalg.solve(h, g)
        decrement = -g @ step
        if decrement < 1e-10:
            break
        s = 1.0
        while value(x + s * step)[0] > f - 0.25 * s * decrement and s > 1e-12:
            s *= 0.5
        x = x + s * step
    return x


def fit(pi0, a, b, w, weights=10.0 ** np.arange(-6, 9)):
    """The fit: min divergence(pi, pi0) + rho |w (a pi - b)|^2 for rho over ``weights`` (each from the last)."""
    basis = [pseudo(e) for e in np.eye(10)]
    aw, bw = a * w[:, None], b * w
    pi = pi0.copy()
    for rho in weights:
        def value(x, rho=rho):
            f, g, h = _barrier(x, basis, _ref_inv(pi0))
            r = aw @ x - bw
            return f + rho * r @ r, g + 2 * rho * aw.T @ r, h + 2 * rho * aw.T @ aw
        pi = _newton(pi, value)
    return pi


def bound(inside, pi0, a, objective, weights=10.0 ** np.arange(0, 7)) -> float:
    """min objective . pi over the consistent sets with the same D as ``inside`` (a consistent one):
    ``t * objective . pi + divergence(pi, pi0)`` for growing t, in the null space of ``a`` (D stays what it
    is).  The divergence is the barrier that keeps each link consistent and bounds the directions D does
    not see; its share of the optimum falls as 1 / t."""
    basis = [pseudo(e) for e in np.eye(10)]
    _, sv, vt = np.linalg.svd(a)
    null = vt[np.sum(sv > 1e-9 * sv[0]):].T
    z = np.zeros(null.shape[1])
    for t in weights:
        def value(x, t=t):
            f, g, h = _barrier(inside + null @ x, basis, _ref_inv(pi0))
            return t * objective @ (inside + null @ x) + f, null.T @ (t * objective + g), null.T @ h @ null
        z = _newton(z, value)
    return float(objective @ (inside + null @ z))


def consistent_target(a, b, tol) -> tuple[np.ndarray, np.ndarray]:
    """The printed entries moved, within their rounding, onto what some set of parameters can give.

    At the printed q the regressor has rank n(n+1)/2 - 1: one combination of D's last column is fixed by
    the geometry (the force of a rotation about axis 6 has no component along it).  The printed digits
    miss it by a rounding error; the smallest change, weighted by the tolerances, that meets it."""
    u, sv, _ = np.linalg.svd(a)
    null = u[:, np.flatnonzero(sv < 1e-9 * sv[0])]
    if null.shape[1] == 0:
        return b, np.zeros(0)
    corr = -null @ np.linalg.solve((null.T * tol**2) @ null, null.T @ b)
    return b + tol**2 * corr, null


def toml_text(spec, pi) -> str:
    lines = [
        "# PUMA 600 whose D(q) at the configuration of thesis Sect. 3.11 is the D printed there (to its printed",
        "# digits): the physically consistent set closest to Appendix II in the log-det divergence of the links'",
        "# pseudo-inertias.  Derived by bench/printed_d.py (docs/robots.md); geometry and limits are Appendix II's.",
        "# Not the thesis's data: a robot built to carry its only numeric check of the plant.",
        'name = "puma600-printed-d"',
        'source = "fitted to Waknis 1988, Sect. 3.11 (printed D), nearest Appendix II (bench/printed_d.py)"',
        f"gravity_m_s2 = [{', '.join(repr(float(x)) for x in spec.gravity_m_s2)}]",
        'trajectory = "thesis"',
    ]
    for i in range(spec.n):
        m, s, ic = link_properties(pi[10 * i:10 * i + 10])
        fmt = lambda v: "[" + ", ".join(f"{x if abs(x) > 1e-12 else 0.0:.12g}" for x in v) + "]"  # noqa: E731
        lines += ["", "[[link]]", f"alpha_deg = {np.rad2deg(spec.dh.alpha_rad[i]):.12g}", f"a_m = {spec.dh.a_m[i]:.12g}",
                  f"d_m = {spec.dh.d_m[i]:.12g}", f"q_min_deg = {np.rad2deg(spec.q_min_rad[i]):.12g}",
                  f"q_max_deg = {np.rad2deg(spec.q_max_rad[i]):.12g}", f"mass_kg = {m:.12g}", f"com_m = {fmt(s)}",
                  f"inertia_kg_m2 = {fmt(np.diag(ic))}", f"inertia_products_kg_m2 = {fmt([ic[0, 1], ic[0, 2], ic[1, 2]])}"]
    return "\n".join(lines) + "\n"


def report(spec, pi0, pi, a, b, tol, bounds) -> None:
    np.set_printoptions(precision=4, suppress=True, linewidth=140)
    r = (a @ pi - b) / tol
    print(f"residual: max |D - printed| = {np.abs(r).max():.3f} of the printed rounding; divergence from "
          f"Appendix II = {_barrier(pi, [pseudo(e) for e in np.eye(10)], _ref_inv(pi0))[0]:.1f}")
    print("link  mass kg (App. II)   CoM m (App. II)                         principal moments kg m^2   trngl")
    for i in range(spec.n):
        m, s, ic = link_properties(pi[10 * i:10 * i + 10])
        mom = np.linalg.eigvalsh(ic)
        print(f"{i + 1}  {m:9.3f} ({spec.mass_kg[i]:6.1f})  {np.round(s, 3)} ({spec.dh.com_m[i]})  {np.round(mom, 4)}  "
              f"{mom[2] <= mom[0] + mom[1]}")
    for label, value in bounds.items():
        print(f"bound: {label} = {value:.2f}")


def _ref_inv(pi0):
    return [np.linalg.inv(pseudo(pi0[10 * i:10 * i + 10])) for i in range(len(pi0) // 10)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"write {OUT.relative_to(ROBOT_DIR.parent.parent)}")
    args = parser.parse_args(argv)
    spec = load_robot("puma600")
    jac = jacobians(spec, np.deg2rad(PRINTED_Q_DEG))
    a = regressor(jac)
    d, tol = printed()
    upper = np.triu_indices(spec.n)
    b, null = consistent_target(a, d[upper], tol[upper])
    pi0 = parameters(spec)
    print(f"regressor rank {np.linalg.matrix_rank(a)} of {a.shape[0]}; the printed digits' miss of the fixed "
          f"combination: {abs(null[:, 0] @ d[upper]) if null.size else 0:.2e} (shift within rounding: "
          f"{np.abs((b - d[upper]) / tol[upper]).max():.2f} of it)")
    pi = fit(pi0, a, b, 1.0 / tol[upper])
    one = np.zeros((spec.n, 10 * spec.n))
    one[np.arange(spec.n), 10 * np.arange(spec.n)] = 1.0
    bounds = {
        "least m2 kg": bound(pi, pi0, a, one[1]),
        "most m3+m4+m5+m6 kg": -bound(pi, pi0, a, -one[2:].sum(0)),
        "least m1 + m2 kg": bound(pi, pi0, a, one[:2].sum(0)),
    }
    report(spec, pi0, pi, a, d[upper], tol[upper], bounds)
    if args.write:
        OUT.write_text(toml_text(spec, pi))
        print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
