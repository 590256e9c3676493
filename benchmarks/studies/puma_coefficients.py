"""Why does the PUMA fit differ from the paper's eq. (24)?  A reproducible investigation.

The paper (Section 5.2) prints, for the 4-DOF PUMA 560 sub-manipulator over Q = (0, pi/2)^4,

    h(q) = -0.0274 q1 - 0.1862 q2 + 0.04414 q3 + 0 q4                                   (24)

while a fit of eq. (14) with the linear basis and a continuous W gives another vector and a
larger E/D (the figures this script prints are quoted in the README's PUMA section).  This
script tests the hypotheses one at a time, each with numbers:

H1  joint conventions of k(q) relative to M(q) (sign flips, pi/2 and pi offsets of q2, q3),
    plus an independent check of both printed formulas against the Armstrong-Khatib-Burdick
    (AKB) link parameters as tabulated in Corke's toolbox (``puma560akb``, modified DH);
H2  the region (4-D box, 3-D box with q4 fixed, other ranges, degrees read as radians);
H3  the weighting m(q) of eq. (13);
H4  the orientation of W = M^-1 K (a global sign, pointwise sign conventions, a sign-free
    functional), and the task (x, y) alone (s = 2);
H5  the model: inertia from the AKB link parameters, plausible typos, M = I, q4 left out;
H6  the functional itself: E(c_paper) against E(c*), and the paper's own quality measure
    delta (the leakage) over the box and along the paper's PUMA run.

For s = 1 the extended inverse J^E# depends on Dh = c^T only up to a non-zero factor, so the
column ``cos`` = |c . c_paper| / (|c| |c_paper|) is what decides whether two vectors give the
same algorithm.  Leakage statistics are over the row's own model and region; ``mean`` is the
finite-rule value of an integral that diverges wherever [J; Dh] is singular inside the box
(delta ~ 1 / dist^2), so the weighted median is the robust figure.

Finding (the printed tables show it): only H4 reproduces eq. (24). The printed model,
region and weighting give it when W is oriented at each node so that W3 > 0 (equivalently
Z3 = (T W)3 > 0). That is what a kernel routine returns when it sets the free variable to +1
(a reduced-row-echelon kernel, as Mathematica's NullSpace gives). The package's fit therefore
uses this "echelon" orientation by default (``fit(..., orientation=None)``), and offers the
continuous one (det [J; W^T M] > 0) as ``orientation="continuous"``. On the 3R box W3 > 0 holds
everywhere, so the two conventions agree on eq. (22). On the PUMA box the null direction
W ~ (0, r3, -r2, 0) turns far enough that the two conventions part company.

Run:  python -m ikgym.benchmarks.studies.puma_coefficients        (about 30 s)
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ikgym.benchmarks.scenarios import rollout
from ikgym.envs import KinematicEnv, ZeroPolicy
from ikgym.fitting import AugmentingMap
from ikgym.fitting.bases import Linear
from ikgym.fitting.functional import Integrands, approximation_error, integrands, ritz_matrices
from ikgym.fitting.quadrature import gauss_legendre, sobol
from ikgym.fitting.regions import Box
from ikgym.inverses import (
    extended_jacobian_inverse,
    leakage,
    pseudo_inverse,
)
from ikgym.robots import Puma560, planar3r
from ikgym.robots.akb import akb_frames, akb_inertia

C_PAPER = np.array([-0.0274, -0.1862, 0.04414, 0.0])  # eq. (24)
C_3R_PAPER = np.array([0.485, -0.064, 0.107])  # eq. (22)
HALF_PI = np.pi / 2
GAUSS = 16  # Gauss-Legendre nodes per axis for smooth (continuous-W) integrands, 3-D boxes
SOBOL = 2**14  # scrambled Sobol points for integrands with a jump (pointwise sign conventions)


def _T(a):
    return np.swapaxes(a, -1, -2)


# ---------------------------------------------------------------------------------------------
# Variant models: each overrides as little of Puma560 as it can.
# ---------------------------------------------------------------------------------------------
class Reparametrised(Puma560):
    """Printed inertia; kinematics evaluated at q2' = s2 q2 + o2, q3' = s3 q3 + o3 (H1)."""

    def __init__(self, s2=1, o2=0.0, s3=1, o3=0.0):
        self.s2, self.o2, self.s3, self.o3 = s2, o2, s3, o3

    def __repr__(self):
        return f"Reparametrised(s2={self.s2}, o2={self.o2:.4f}, s3={self.s3}, o3={self.o3:.4f})"

    def _reach(self, q):
        qq = np.array(q, dtype=float, copy=True)
        qq[..., 1] = self.s2 * q[..., 1] + self.o2
        qq[..., 2] = self.s3 * q[..., 2] + self.o3
        r, r2, r3, r22, r23, r33 = super()._reach(qq)
        s2, s3 = self.s2, self.s3
        return r, s2 * r2, s3 * r3, r22, s2 * s3 * r23, r33


class InertiaTypo(Puma560):
    """Printed kinematics; one printed inertia entry altered (H5). Only M(q) is changed: the
    derivative kernel (unused by the fit) still belongs to the printed matrix."""

    TYPOS = {
        "M11: 1.38 sin^2 q2": lambda M, s2, c2, s3, c3: M[..., 0, 0] + 1.38 * (s2**2 - c2**2),
        "M12: -0.69 sin q2": lambda M, s2, c2, s3, c3: M[..., 0, 1] - 1.38 * s2,
        "M22: 0.744 cos q3": lambda M, s2, c2, s3, c3: M[..., 1, 1] + 0.744 * (c3 - s3),
        "M23: 0.372 cos q3": lambda M, s2, c2, s3, c3: M[..., 1, 2] + 0.372 * (c3 - s3),
    }

    def __init__(self, typo: str):
        self.typo = typo

    def __repr__(self):
        return f"InertiaTypo({self.typo!r})"

    def _inertia(self, q):
        M = super()._inertia(q)
        s2, c2, s3, c3 = np.sin(q[..., 1]), np.cos(q[..., 1]), np.sin(q[..., 2]), np.cos(q[..., 2])
        i, j = {"M11": (0, 0), "M12": (0, 1), "M22": (1, 1), "M23": (1, 2)}[self.typo[:3]]
        M[..., i, j] = M[..., j, i] = self.TYPOS[self.typo](M, s2, c2, s3, c3)
        return M


class IdentityInertia(Puma560):
    """M = I: the DC inverse becomes the pseudo-inverse (a control, H5)."""

    def _inertia(self, q):
        return np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4)).copy()


class AKBInertia(Puma560):
    """Printed kinematics; M(q) recomputed from the AKB link parameters (joints 1-4, wrist
    joints 5, 6 locked at 0, motor inertias J_m G^2 on the diagonal) (H5)."""

    def _inertia(self, q):
        return akb_inertia(q)


class PumaXY(Puma560):
    """Task (x, y) only: n = 4, m = 2, s = 2 (not the paper's; H4)."""

    m = 2

    def _forward(self, q):
        return super()._forward(q)[..., :2]

    def _jacobian(self, q):
        return super()._jacobian(q)[..., :2, :]


class Puma3(Puma560):
    """Joints 1-3 and the task (x, y): n = 3, m = 2 (the 'q in R^3' of eq. (23); H5)."""

    n, m = 3, 2

    @staticmethod
    def _pad(q):
        return np.concatenate([q, np.zeros(q.shape[:-1] + (1,))], axis=-1)

    def _forward(self, q):
        return super()._forward(self._pad(q))[..., :2]

    def _jacobian(self, q):
        return super()._jacobian(self._pad(q))[..., :2, :3]

    def _inertia(self, q):
        return super()._inertia(self._pad(q))[..., :3, :3]


# ---------------------------------------------------------------------------------------------
# The fit under a chosen weighting m(q) and orientation of W.
# ---------------------------------------------------------------------------------------------
WEIGHTS = {
    "det JM^-1J^T": lambda J, M, m: m,  # the paper's, eq. (13)
    "1": lambda J, M, m: np.ones_like(m),
    "det JJ^T": lambda J, M, m: np.linalg.det(J @ _T(J)),
    "sqrt det JM^-1J^T": lambda J, M, m: np.sqrt(m),
    "sqrt det JJ^T": lambda J, M, m: np.sqrt(np.linalg.det(J @ _T(J))),
}


def orient(ing: Integrands, M: np.ndarray, how: str) -> Integrands:
    """Re-orient W pointwise. ``continuous`` is det [J; W^T M] > 0; ``-W`` flips
    it globally; ``Wk>0`` / ``Kk>0`` make component k of W / K = M W positive at every node
    (a kernel routine that normalises its free variable to +1 returns W3 > 0 here, since
    Z = T W with T upper triangular and W4 = 0)."""
    if how == "continuous":
        return ing
    if how == "-W":
        return dataclasses.replace(ing, W=-ing.W)
    vec = ing.W if how[0] == "W" else M @ ing.W
    k = int(how[1]) - 1
    sign = np.where(vec[:, k, :] < 0, -1.0, 1.0)  # (N, s)
    return dataclasses.replace(ing, W=ing.W * sign[:, None, :])


@dataclasses.dataclass
class Fit:
    c: np.ndarray  # (n, s)
    rel: float  # E(c*) / tr D
    Q: np.ndarray
    R: np.ndarray
    D: np.ndarray
    ing: Integrands
    nodes: np.ndarray
    weights: np.ndarray


def nodes_for(robot, box: Box, kind: str, size: int):
    """A rule over ``box``; joints beyond box.n (q4 for 3-D boxes) are held at 0."""
    nodes, w = gauss_legendre(box, size) if kind == "gauss" else sobol(box, size, seed=0)
    extra = robot.n - box.n
    if extra:
        nodes = np.concatenate([nodes, np.zeros((len(nodes), extra))], axis=-1)
    return nodes, w


def fit(robot, nodes, w, weight="det JM^-1J^T", orientation="continuous") -> Fit:
    ing = integrands(robot, nodes, orientation="continuous")
    q = nodes[ing.regular]
    J, M = robot.jacobian(q), robot.inertia(q)
    ing = dataclasses.replace(ing, m=WEIGHTS[weight](J, M, ing.m))
    ing = orient(ing, M, orientation)
    Q, R, D = ritz_matrices(Linear(robot.n), ing, nodes, w)
    c = np.linalg.solve(Q, R)
    return Fit(c, approximation_error(c, Q, R, D) / np.trace(D), Q, R, D, ing, nodes, w)


def sign_free_fit(f: Fit, starts, iters: int = 50) -> tuple[np.ndarray | None, float]:
    """Minimise E_|.|(c) = int (c^T P c - 2 |c^T W| + 1) m dq, the functional with the sign of
    K chosen at every node to suit Dh (J^E# cannot tell Dh from -Dh), by alternating between
    signs sigma = sign(c^T W) and c = Q^-1 R_sigma from several starts. Returns best c, E/D."""
    wm = f.weights[f.ing.regular] * f.ing.m
    Wv = f.ing.W[:, :, 0]
    best: tuple[np.ndarray | None, float] = (None, np.inf)
    for c in starts:
        c = np.asarray(c, dtype=float).reshape(-1)
        for _ in range(iters):
            sigma = np.where(Wv @ c < 0, -1.0, 1.0)
            c_new = np.linalg.solve(f.Q, (wm * sigma) @ Wv)
            if np.allclose(c_new, c, atol=1e-12):
                break
            c = c_new
        e = (c @ f.Q @ c - 2 * np.abs(Wv @ c) @ wm + wm.sum()) / wm.sum()
        if e < best[1]:
            best = (c, float(e))
    return best


# ---------------------------------------------------------------------------------------------
# Comparisons: direction, functional value, leakage.
# ---------------------------------------------------------------------------------------------
def pad(c, n=4):
    c = np.asarray(c, dtype=float)
    c = c[:, None] if c.ndim == 1 else c
    return np.concatenate([c, np.zeros((n - c.shape[0], c.shape[1]))]) if c.shape[0] < n else c


def cosine(c, ref=C_PAPER) -> float:
    """|c . ref| / (|c| |ref|) for s = 1; for s > 1 the cosine between ref and span(c)."""
    c = pad(c, len(ref))
    basis = np.linalg.qr(c)[0]
    return float(np.linalg.norm(basis.T @ ref) / np.linalg.norm(ref))


def best_scaled_error(f: Fit, c) -> float:
    """min over alpha of E(alpha c) / D = 1 - (c^T R)^2 / (c^T Q c D): the functional's verdict on
    the direction of c alone (s = 1)."""
    c = pad(c, f.Q.shape[0])[:, 0]
    return float(1 - (c @ f.R[:, 0]) ** 2 / (c @ f.Q @ c) / f.D[0, 0])


def weighted_median(x, w):
    order = np.argsort(x)
    cw = np.cumsum(w[order])
    return float(x[order][np.searchsorted(cw, 0.5 * cw[-1])])


def leak_stats(robot, nodes, w, c=None):
    """delta over the box for J^E# with Dh = c^T (or J^P# when c is None): weighted mean and
    median over the nodes where J and [J; Dh] are regular, per-node values, regular mask."""
    J, M = robot.jacobian(nodes), robot.inertia(nodes)
    ok = np.linalg.svd(J, compute_uv=False)[:, -1] > 1e-8
    if c is not None:
        Dh = np.broadcast_to(_T(pad(c, robot.n)), (len(nodes), pad(c, robot.n).shape[1], robot.n))
        sv = np.linalg.svd(np.concatenate([J, Dh], axis=-2), compute_uv=False)
        ok &= sv[:, -1] > 1e-8 * sv[:, 0]
    J, M = J[ok], M[ok]
    inv = pseudo_inverse(J) if c is None else extended_jacobian_inverse(J, Dh[ok])
    d = leakage(J, M, inv)
    return float(d @ w[ok] / w[ok].sum()), weighted_median(d, w[ok]), d, ok


# ---------------------------------------------------------------------------------------------
# The table.
# ---------------------------------------------------------------------------------------------
P = Puma560()
CUBE3, CUBE4 = Box.cube(3), Box.cube(4)


def case_list():
    """(group, label, robot, box, weight) for every hypothesis; 3-D boxes hold q4 = 0."""
    pi = np.pi
    rows = [
        ("base", "printed model, (0,pi/2)^4", P, CUBE4, "det JM^-1J^T"),
        ("base", "printed model, (0,pi/2)^3, q4 = 0", P, CUBE3, "det JM^-1J^T"),
    ]
    reparametrisations: list[tuple[str, dict[str, float]]] = [
        ("k: q2 -> -q2", dict(s2=-1)), ("k: q3 -> -q3", dict(s3=-1)),
        ("k: q2,q3 -> -q2,-q3", dict(s2=-1, s3=-1)),
        ("k: q2 -> q2 + pi/2", dict(o2=pi / 2)), ("k: q2 -> q2 - pi/2", dict(o2=-pi / 2)),
        ("k: q3 -> q3 + pi/2", dict(o3=pi / 2)), ("k: q3 -> q3 - pi/2", dict(o3=-pi / 2)),
        ("k: q3 -> q3 + pi (Craig)", dict(o3=pi))]
    for label, kw in reparametrisations:
        rows.append(("H1", label, Reparametrised(**kw), CUBE3, "det JM^-1J^T"))
    for label, box in [("Q = (-pi/2,pi/2)^3", Box.cube(3, -pi / 2, pi / 2)),
                       ("Q = (0,pi)^3", Box.cube(3, 0, pi)),
                       ("Q = (-pi/2,0)^3", Box.cube(3, -pi / 2, 0)),
                       ("Q = (0,90)^3 rad (deg misread)", Box.cube(3, 0, 90))]:
        rows.append(("H2", label, P, box, "det JM^-1J^T"))
    for weight in list(WEIGHTS)[1:]:
        rows.append(("H3", f"m = {weight}", P, CUBE3, weight))
    rows += [("H5", "M from AKB link params, (0,pi/2)^4", AKBInertia(), CUBE4, "det JM^-1J^T")]
    rows += [("H5", f"typo {t}", InertiaTypo(t), CUBE3, "det JM^-1J^T") for t in InertiaTypo.TYPOS]
    rows += [("H5", "M = I (DC -> pinv)", IdentityInertia(), CUBE3, "det JM^-1J^T"),
             ("H5", "q4 dropped: n=3, task (x,y)", Puma3(), CUBE3, "det JM^-1J^T")]
    return rows


def fmt_c(c):
    return " ".join(f"{x:+.5f}" for x in pad(c)[:, 0])


HEADER = (f"{'group':5} {'hypothesis':36} {'W':10} {'c1':>8} {'c2':>8} {'c3':>8} {'c4':>8} "
          f"{'E/D':>6} {'Ecp/D':>6} {'cos':>6} {'|c-cp|':>7} {'mean d':>9} {'med d':>8}")


def row(group, label, orientation, c, rel, ecp, mean_d, med_d):
    dist = np.linalg.norm(pad(c)[:, 0] - C_PAPER) if pad(c).shape[1] == 1 else np.nan
    ecp_s = f"{ecp:6.3f}" if np.isfinite(ecp) else f"{'n/a':>6}"
    print(f"{group:5} {label:36} {orientation:10} {fmt_c(c)} {rel:6.3f} {ecp_s} "
          f"{cosine(c):6.4f} {dist:7.4f} {mean_d:9.3g} {med_d:8.4f}")


def hypotheses_table():
    print("Hypotheses -> c* (the minimiser of eq. (14) with h = c^T q), E(c*)/D, Ecp/D = the best")
    print("E(alpha c_paper)/D over alpha, cos = |c.c_paper|/(|c||c_paper|), |c - c_paper|, and the")
    print("paper's quality measure delta over the row's own box (weighted mean and median).")
    print(f"c_paper = ({fmt_c(C_PAPER)}).  Rules: continuous W -> Gauss {GAUSS}/axis (12/axis on")
    print(f"4-D boxes); pointwise sign conventions (integrand with a jump) -> Sobol {SOBOL}.")
    for orientation in ("continuous", "W3>0"):
        print(f"\n-- orientation of W: {orientation} " + "-" * 60)
        print(HEADER)
        for group, label, robot, box, weight in case_list():
            if orientation != "continuous" and group == "base" and box.n == 4:
                continue
            kind, size = ("gauss", GAUSS if box.n == 3 else 12)
            if orientation != "continuous" or "misread" in label:
                kind, size = "sobol", SOBOL
            nodes, w = nodes_for(robot, box, kind, size)
            f = fit(robot, nodes, w, weight, orientation)
            ecp = best_scaled_error(f, C_PAPER[:robot.n])
            mean_d, med_d, *_ = leak_stats(robot, nodes, w, f.c)
            row(group, label, orientation, f.c, f.rel, ecp, mean_d, med_d)
        if orientation == "continuous":
            # H4: the orientation of W on the printed model, and the (x, y) task.
            nodes, w = nodes_for(P, CUBE3, "sobol", SOBOL)
            for how in ("-W", "W1>0", "W2>0", "W3>0", "K1>0", "K2>0", "K3>0"):
                f = fit(P, nodes, w, orientation=how)
                mean_d, med_d, *_ = leak_stats(P, nodes, w, f.c)
                row("H4", "printed model, orientation of W", how, f.c, f.rel,
                    best_scaled_error(f, C_PAPER), mean_d, med_d)
            f = fit(P, nodes, w)
            c_sf, e_sf = sign_free_fit(f, [f.c, -f.c, C_PAPER, np.eye(4)[1], np.eye(4)[2]])
            mean_d, med_d, *_ = leak_stats(P, nodes, w, c_sf)
            row("H4", "sign-free functional E_|.|", "min sign", c_sf, e_sf, np.nan, mean_d, med_d)
            gn, gw = nodes_for(PumaXY(), CUBE3, "gauss", GAUSS)
            f = fit(PumaXY(), gn, gw)
            mean_d, med_d, *_ = leak_stats(PumaXY(), gn, gw, f.c)
            row("H4", "task (x,y) only, s = 2: h1", "continuous", f.c[:, :1], f.rel, np.nan,
                mean_d, med_d)
            row("H4", "task (x,y) only, s = 2: h2", "continuous", f.c[:, 1:], f.rel, np.nan,
                mean_d, med_d)
            print(f"{'':5} {'  cos(c_paper, span(h1, h2))':36} {'':10} {cosine(f.c):.4f}")


def convergence_of_match():
    print("\nConvergence of the W3>0 fit on the printed model (q4 = 0; c4 = 0 exactly):")
    for kind, size in [("gauss", 12), ("gauss", 24), ("gauss", 32), ("sobol", 2**14),
                       ("sobol", 2**16), ("sobol", 2**17)]:
        nodes, w = nodes_for(P, CUBE3, kind, size)
        f = fit(P, nodes, w, orientation="W3>0")
        label = f"{kind} {size}" + ("/axis" if kind == "gauss" else " pts")
        print(f"  {label:16} c = ({fmt_c(f.c)})  E/D = {f.rel:.4f}  cos = {cosine(f.c):.6f}  "
              f"|c - c_paper| = {np.linalg.norm(f.c[:, 0] - C_PAPER):.1e}")
    print(f"  paper eq. (24)   c = ({fmt_c(C_PAPER)})")


def functional_and_leakage():
    print("\nH6: is c_paper a minimiser of eq. (14)?  E/D at c*, at c_paper, at the best multiple")
    print(f"of c_paper (printed model, (0,pi/2)^3 x {{q4 = 0}}, Sobol {SOBOL} points):")
    nodes, w = nodes_for(P, CUBE3, "sobol", SOBOL)
    fits = {how: fit(P, nodes, w, orientation=how) for how in ("continuous", "W3>0")}
    for how, f in fits.items():
        other = fits["W3>0" if how == "continuous" else "continuous"]
        e_paper = approximation_error(C_PAPER[:, None], f.Q, f.R, f.D) / f.D[0, 0]
        e_other = approximation_error(other.c, f.Q, f.R, f.D) / f.D[0, 0]
        print(f"  W {how:10}: E(c*)/D = {f.rel:.4f}  E(c_paper)/D = {e_paper:.4f}  "
              f"min_a E(a c_paper)/D = {best_scaled_error(f, C_PAPER):.4f}  "
              f"E(c* of the other W)/D = {e_other:.4f}")
    c_deg = fits["continuous"].c[:, 0] * np.pi / 180
    print(f"  H2 (units): with q in degrees, c_deg = c* pi/180 = ({fmt_c(c_deg)}): the same")
    print("  direction, 57 times smaller; eq. (24) is not a per-degree rescaling.")

    print("\nH6: the paper's quality measure delta = |J M^-1 (I - J^T J^#T)|_F^2 over (0,pi/2)^3:")
    sizes = (12, 24, 36)
    print(f"  {'inverse':26} " + " ".join(f"{'mean G' + str(k):>10}" for k in sizes)
          + f" {'median':>8} {'P(d<d_pinv)':>11} {'P(sing<1e-2)':>12}")
    cands = [("J^E#, c* (continuous W)", fits["continuous"].c),
             ("J^E#, c_paper (eq. 24)", C_PAPER), ("J^E#, c* (W3>0)", fits["W3>0"].c),
             ("J^P# (pseudo-inverse)", None)]
    n_k, w_k = nodes_for(P, CUBE3, "gauss", sizes[-1])
    d_pinv = leak_stats(P, n_k, w_k)[2]
    J = P.jacobian(n_k)
    for name, c in cands:
        means = [leak_stats(P, nodes, w, c)[0]
                 for nodes, w in (nodes_for(P, CUBE3, "gauss", k) for k in sizes[:-1])]
        mean_d, med_d, d, ok = leak_stats(P, n_k, w_k, c)
        extra = f"{'-':>11} {'-':>12}"
        if c is not None:
            Dh = np.broadcast_to(pad(c).T, (len(n_k), 1, 4))
            sv = np.linalg.svd(np.concatenate([J, Dh], axis=-2), compute_uv=False)
            near = w_k[sv[:, -1] < 1e-2 * sv[:, 0]].sum() / w_k.sum()
            better = w_k[ok][d < d_pinv[ok]].sum() / w_k.sum()
            extra = f"{better:11.3f} {near:12.3f}"
        print(f"  {name:26} " + " ".join(f"{x:10.3g}" for x in means + [mean_d])
              + f" {med_d:8.4f} {extra}")
    print("  J^DC# has delta = 0. The mean grows with the rule wherever [J; Dh] is singular")
    print("  inside the box (the integral diverges); the median converges. P(sing<1e-2) = share")
    print("  of the box where sigma_min/sigma_max of [J; Dh] < 1e-2.")
    return fits


def paper_run(fits):
    """Section 5.2's PUMA run through the kinematic env (the ``ik`` scenario of ikgym bench):
    q(0) = (pi/2, pi/2, pi/2, 0), y_d = (-0.13, 0.2, pi/3), gamma = 0.5, T = 15 s."""
    print("\nH6: the paper's PUMA run (Figs. 8-12): delta(q(t)) along q' = -0.5 J^#(k(q) - y_d),")
    print("q(0) = (pi/2, pi/2, pi/2, 0), y_d = (-0.13, 0.2, pi/3), T = 15 s (KinematicEnv):")

    def ej(c):
        return {"inverse": "ej", "ritz_map": AugmentingMap(Linear(4), pad(c))}

    methods = [("J^E#, c* (continuous W)", ej(fits["continuous"].c)),
               ("J^E#, c_paper (eq. 24)", ej(C_PAPER)),
               ("J^E#, c* (W3>0)", ej(fits["W3>0"].c)),
               ("J^P# (pseudo-inverse)", {"inverse": "pinv"}),
               ("J^DC#", {"inverse": "dc"})]
    for name, kwargs in methods:
        env = KinematicEnv("puma560", task="reach", **kwargs)
        tr = rollout(env, _zero_policy(env))
        ended_by = tr.singular or tr.diverged
        note = f"  (ended at t = {tr.t[-1]:.2f} s: {ended_by})" if ended_by else ""
        d, q = tr.leakage[1:], tr.q[-1]
        print(f"  {name:25} mean delta = {np.mean(d):9.3g}  max = {np.max(d):9.3g}  "
              f"|e(T)| = {tr.task_error[-1]:.1e}  q(T) = ({', '.join(f'{x:+.3f}' for x in q)})"
              f"{note}")


def _zero_policy(env) -> ZeroPolicy:
    return ZeroPolicy(env.action_space)


def planar_robustness():
    print("\n3R control (eq. (22), printed (0.485, -0.064, 0.107)): c* vs Gauss nodes per axis;")
    print("W3 > 0 holds on the whole 3R box, so the two orientations give the same c there:")
    for k in (4, 6, 8, 12, 16, 24, 32, "sobol"):
        if k == "sobol":
            nodes, w = sobol(Box.cube(3), 2**17, seed=0)
        else:
            nodes, w = gauss_legendre(Box.cube(3), int(k))
        f = fit(planar3r(), nodes, w)
        g = fit(planar3r(), nodes, w, orientation="W3>0")
        rule = "Sobol 2^17" if k == "sobol" else f"{k:2}/axis"
        print(f"  {rule:10}  c = ({' '.join(f'{x:+.5f}' for x in f.c[:, 0])})  E/D = {f.rel:.4f}  "
              f"|c - c_paper| = {np.linalg.norm(f.c[:, 0] - C_3R_PAPER):.1e}  "
              f"same with W3>0: {np.allclose(f.c, g.c)}")


def akb_consistency():
    print("\nH1/H5 cross-check against the AKB link parameters (Corke's puma560akb, modified DH):")
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (2000, 4))
    k_akb = akb_frames(q)[..., 3, :2, 3]  # wrist centre (x, y)
    print(f"  max |k_printed(q) - k_AKB(q)| over 2000 random q: "
          f"{np.max(np.abs(P.forward(q)[:, :2] - k_akb)):.1e} m (same zero and sign conventions)")
    dM = P.inertia(q) - AKBInertia().inertia(q)
    names = ["M11", "M12", "M13", "M22", "M23", "M33", "M44"]
    idx = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2), (3, 3)]
    ranges = [f"{n} [{dM[:, i, j].min():+.3f}, {dM[:, i, j].max():+.3f}]"
              for n, (i, j) in zip(names, idx, strict=True)]
    print("  printed M - AKB-link M, range over the same q:")
    print("    " + ", ".join(ranges[:4]))
    print("    " + ", ".join(ranges[4:]))


def main():
    t0 = time.perf_counter()
    np.set_printoptions(precision=5, suppress=True)
    hypotheses_table()
    convergence_of_match()
    fits = functional_and_leakage()
    paper_run(fits)
    planar_robustness()
    akb_consistency()
    print(f"\n({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
