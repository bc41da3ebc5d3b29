"""Realizing a spring torque profile τ(q) with a linear elastic element over a spool of varying radius.

Schmit & Okada 2013 (section 6, Fig. 8, after their ref. [36]) realize each optimal nonlinear spring by
a *linear* spring pulled by a cable wound on a non-circular spool fixed to one link; van der Spaa et al.
2019 (section III-B, Fig. 5) do the same with a cam and a follower. This module computes such a
spool: pure NumPy, on a grid of positions.

The construction (one spool)
----------------------------
A linear spring of stiffness k [N/m] is stretched by s(q) [m] when the joint is at q. The cable leaves
the spool tangentially; r(q) is its moment arm about the joint axis (the spool's support function, the
distance from the axis to the cable line). Turning the joint by dq winds (or unwinds) a length r dq of
cable, so

    s(q) = s₀ + ∫_{q_a}^{q} r(q') dq'                      (elongation, s₀ the pretension at q_a)   (R1)
    τ_c(q) = k s(q) r(q)                                     (the cable's torque about the joint)    (R2)

and the elastic energy ½ k s² is the spring's potential: d/dq (½ k s²) = k s r = τ_c, i.e.
½ k s(q)² = ½ k s₀² + ∫_{q_a}^{q} τ_c dq'. Given the torque τ_c > 0 on [q_a, q_b] this inverts in closed form:

    E(q) = ∫_{q_a}^{q} τ_c dq',   s(q) = √(s₀² + 2 E(q)/k),   r(q) = τ_c(q) / (k s(q)).              (R3)

r > 0 wherever τ_c > 0; r = 0 where τ_c = 0 (the cable would pass through the axis) and a negative τ_c
cannot be produced by one cable at all: a cable only pulls. That is why Schmit & Okada realize a profile
that changes sign by "the antagonistic action of two cable-spool mechanisms": the profile shifted up
by a constant until it is "strictly positive" on one spool, and a constant-torque spool pulling the
other way (section 6).

Winding sense. With ``direction = +1`` the spring stretches as q grows (R1 as written) and the torque
it applies to the joint is −τ_c (it pulls back towards smaller q). With ``direction = −1`` it stretches
as q decreases (the integral runs from q_b down), and the torque on the joint is +τ_c.

Choosing k and s₀. (R3) has two free parameters: k scales the spool (r ∝ 1/√k at a fixed ratio
s_max/s₀, Schmit & Okada's remark that "the size of the spool mechanism can be scaled ... by changing
the stiffness of the linear spring"), and s₀ sets how much of the spring's stroke is pretension. Here
s₀ follows from a stretch ratio β = s_max/s₀ (default 2): s₀² (β² − 1) = 2 ΔE/k with ΔE = E(q_b), and
then k from the largest moment arm R (default 0.05 m): with g(q) = √(2ΔE/(β² − 1) + 2E(q)),
k s(q) = √k g(q), so √k = max_q (τ_c/g) / R (with a ratio n, τ_c/n and the spool's arm r_s ≤ R). Both may
be given instead.

Which profile goes where (:func:`realize_spring`), for the spring torque w(q) on the joint:
* w < 0 on the whole range, |w| ≥ ``min_fraction`` max|w|: one spool, direction +1, τ_c = −w;
* w > 0 likewise: one spool, direction −1, τ_c = w;
* otherwise (w changes sign, or comes close to 0): two antagonistic spools, w = (w + c) − c with
  c = max(−min w, 0) + δ (max w − min w), δ = ``min_fraction``: the main spool (direction −1) realizes
  w + c ≥ δ (max w − min w) > 0, the counter spool (direction +1) the constant c > 0 (a pre-loaded
  cable); or mirrored, w = c' − (c' − w) with c' = max(max w, 0) + δ (max w − min w), whichever needs
  the smaller constant. Both cable torques are positive by construction, for every w: a profile that
  stays positive but dips below δ max|w| (0 < min w < δ max|w|) gets a positive preload too (with
  c = −min w + δ(…) it would have been negative, and the counter cable would have had to push). The
  constant-torque spool is (R3) with τ_c ≡ c: s = √(s₀² + 2c(q − q_a)/k), r = c/(k s), a spiral.
* a w the construction cannot take (NaN or ±inf samples, a degenerate grid): no spool, mode
  ``unrealized`` and a note saying why; :func:`realize_spring` never raises, so a post-processing
  step can never throw a solved result away (issue 22, defect 12).

The check (:func:`reevaluate`). The realized torque is re-evaluated from the radius samples alone, by
(R1) with the trapezoidal rule on r and (R2), not from (R3): the integrand there is τ, here r. Its
error against the designed profile, max_q |Σ τ_realized − w| / max_q |w|, is what the result reports
(the quadrature error of both rules, O(h²); below 1e-6 with 2001 points on the shipped springs).

The spool's contour (:func:`spool_contour`). If the cable keeps its direction in the link that carries
the spring (an anchor far away, or a guide pulley), the spool turns by −q relative to it, so in the
spool's frame the cable line has normal n(φ) = (cos φ, sin φ) at φ = −q and lies at the distance r from
the axis: r is the support function of the spool's profile, which is the envelope of these lines,
x(φ) = r n(φ) + (dr/dφ) n'(φ), convex exactly where r + d²r/dφ² > 0 (a concave stretch would be
bridged by the cable, not followed).

Reduction ratio. Schmit & Okada introduce "a reduction ratio ... between the joint and the spool to
adjust the rotation range of the spool": the spool turns θ = n q and carries τ/n, so (R1)–(R3) hold in
θ for τ/n, with the spool's moment arm r_s = r/n (r the arm referred to the joint) and the joint torque
n k s r_s. Without it a spring acting over a small range of q needs a spool whose radius changes fast
with its angle, and its contour (dr/dφ large) runs far from the axis. The default n = (3π/2)/(q_b − q_a)
lets the spool turn ¾ of a turn over the range (so its profile never overlaps itself); ``spool_turn``
changes it, ``None`` means n = 1. The contour above is the spool's, in φ = −θ.
Prismatic joints: q in m, τ in N, r is dimensionless (metres of cable per metre of travel, a cam's
slope); the contour does not apply.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: default largest moment arm of a spool [m] (Schmit & Okada's spools reach 19–93 mm, their section 6)
MAX_RADIUS = 0.05
#: default s_max / s₀ of the linear spring
STRETCH_RATIO = 2.0
#: default angle a spool turns through over the range of q (¾ of a turn: the profile does not overlap)
SPOOL_TURN = 1.5 * np.pi
#: a profile keeps one sign "safely" when min|w| ≥ this fraction of max|w|; also the antagonistic margin
MIN_FRACTION = 0.1


def cumulative_trapezoid(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """∫_{x₀}^{x_k} y dx at every grid point (trapezoidal rule), starting at 0."""
    y, x = np.asarray(y, float), np.asarray(x, float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(x))])


def _from_start(values: np.ndarray, q: np.ndarray, direction: int) -> np.ndarray:
    """∫ from the unstretched end: from q_a up (direction +1) or from q_b down (direction −1)."""
    if direction > 0:
        return cumulative_trapezoid(values, q)
    return cumulative_trapezoid(values[::-1], -q[::-1])[::-1]


@dataclass
class Spool:
    """One cable spool with a linear spring: radius r(q) [m] (or [m/m]), elongation s(q) [m]."""

    q: np.ndarray
    radius: np.ndarray
    elongation: np.ndarray
    stiffness: float  # k [N/m]
    pretension: float  # s₀ [m], the elongation at the unstretched end of the range
    direction: int  # +1: stretches as q grows (torque on the joint −n k s r); −1: as q decreases (+n k s r)
    role: str = "main"  # main | counter (the constant-torque spool of an antagonistic pair)
    ratio: float = 1.0  # n: the spool turns θ = n q; ``radius`` is the spool's, r_s = r/n

    @property
    def angle(self) -> np.ndarray:
        """The spool's angle θ = n q [rad] (its own zero at q = 0)."""
        return self.ratio * self.q

    @property
    def torque(self) -> np.ndarray:
        """Torque on the joint by (R2) from the stored r_s and s: −direction · n k s r_s."""
        return -self.direction * self.ratio * self.stiffness * self.elongation * self.radius


def spool_for(q, tension_torque, direction: int = 1, stiffness: float | None = None,
              pretension: float | None = None, max_radius: float = MAX_RADIUS,
              stretch_ratio: float = STRETCH_RATIO, role: str = "main", ratio: float = 1.0) -> Spool:
    """The spool (R3) producing the cable torque ``tension_torque`` τ_c(q) > 0 on the grid ``q``.

    ``ratio`` n: a transmission between joint and spool, the spool turns θ = n q and carries τ_c/n; the
    spool is (R3) in θ for τ_c/n, so r_s = τ_c / (n k s) and ``max_radius`` bounds r_s.

    ``stiffness`` k and ``pretension`` s₀ default to the choice of the module docstring (largest radius
    ``max_radius``, s_max/s₀ = ``stretch_ratio``); given alone, the other one is chosen for it. Raises
    ``ValueError`` if τ_c is not positive everywhere (a cable cannot push).
    """
    q_joint = np.asarray(q, float)
    if not ratio > 0:
        raise ValueError("ratio must be positive")
    q = ratio * q_joint  # the spool's angle θ; τ_c/n its torque
    tau = np.asarray(tension_torque, float) * np.ones_like(q) / ratio
    if q.ndim != 1 or q.size < 2 or np.any(np.diff(q) <= 0):
        raise ValueError("q must be an increasing grid of at least 2 points")
    if not np.all(tau > 0):
        raise ValueError(f"a cable only pulls: the torque must be positive on the whole range (min {tau.min():.3g})")
    if direction not in (1, -1):
        raise ValueError("direction must be +1 or -1")
    energy = _from_start(tau, q, direction)  # E(q) ≥ 0, 0 at the unstretched end
    total = float(energy.max())
    beta2 = stretch_ratio**2 - 1.0
    if stiffness is None and pretension is None:
        if not beta2 > 0:
            raise ValueError("stretch_ratio must exceed 1")
        g = np.sqrt(2 * total / beta2 + 2 * energy)  # k s = √k g
        stiffness = float(np.max(tau / g) / max_radius) ** 2
    elif stiffness is None:  # s₀ given: k s = √(k² s₀² + 2kE); the smallest k keeping max r ≤ R (bisection)
        def worst(k):
            return float(np.max(tau / np.sqrt(k * k * pretension**2 + 2 * k * energy)))

        lo, hi = 1e-12, 1e12
        for _ in range(200):
            mid = np.sqrt(lo * hi)
            lo, hi = (lo, mid) if worst(mid) <= max_radius else (mid, hi)
        stiffness = hi
    if pretension is None:
        pretension = float(np.sqrt(2 * total / (stiffness * beta2))) if beta2 > 0 else 0.0
    k, s0 = float(stiffness), float(pretension)
    s = np.sqrt(s0**2 + 2 * energy / k)
    return Spool(q_joint, tau / (k * s), s, k, s0, direction, role, float(ratio))


def reevaluate(spool: Spool, q: np.ndarray | None = None, radius: np.ndarray | None = None) -> np.ndarray:
    """Torque on the joint from the radius samples alone: s = s₀ + n ∫ r_s dq (trapezoid, R1), −dir · n k s r_s
    (R2).

    ``q`` and ``radius`` default to the spool's; pass the values read back from an exported file to check
    the file.
    """
    q = spool.q if q is None else np.asarray(q, float)
    r = spool.radius if radius is None else np.asarray(radius, float)
    n = spool.ratio
    s = spool.pretension + n * _from_start(r, q, spool.direction)
    return -spool.direction * n * spool.stiffness * s * r


def spool_contour(spool: Spool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The spool's profile in its own frame, x(φ) = r n(φ) + r_φ n'(φ) at φ = −θ = −n q (module docstring):
    (x, y, convex) with ``convex`` = r + d²r/dφ² > 0 at each sample (finite differences)."""
    phi = -spool.angle
    r = spool.radius
    dr = np.gradient(r, phi)
    d2r = np.gradient(dr, phi)
    c, s = np.cos(phi), np.sin(phi)
    return r * c - dr * s, r * s + dr * c, (r + d2r) > 0


@dataclass
class Realization:
    """A spring torque profile w(q) (torque on the joint) as one spool or an antagonistic pair."""

    joint: str
    q: np.ndarray
    designed: np.ndarray  # w(q), the torque the spring applies to the joint
    spools: list[Spool] = field(default_factory=list)
    mode: str = "single"  # single | antagonistic | none (w ≡ 0) | unrealized (no spool can; ``note`` says why)
    offset: float = 0.0  # c of the antagonistic split
    note: str = ""

    @property
    def realized(self) -> np.ndarray:
        """Σ over the spools of the torque re-evaluated from their radii (:func:`reevaluate`)."""
        out = np.zeros_like(self.q)
        for sp in self.spools:
            out = out + reevaluate(sp)
        return out

    def error(self, realized: np.ndarray | None = None) -> float:
        """max |τ_realized − w| / max |w| (0 for a zero spring)."""
        scale = float(np.max(np.abs(self.designed)))
        if scale == 0:
            return 0.0
        got = self.realized if realized is None else np.asarray(realized, float)
        return float(np.max(np.abs(got - self.designed)) / scale)

    def summary(self) -> dict:
        """The numbers a designer needs (for result.json): mode, offset, per spool k, s₀, radii, stroke."""
        spools = []
        for sp in self.spools:
            x, y, convex = spool_contour(sp)
            spools.append({"role": sp.role, "direction": sp.direction, "ratio": sp.ratio, "stiffness": sp.stiffness,
                           "pretension": sp.pretension, "max_elongation": float(sp.elongation.max()),
                           "min_radius": float(sp.radius.min()), "max_radius": float(sp.radius.max()),
                           "convex": bool(np.all(convex))})
        return {"mode": self.mode, "offset": self.offset, "relative_error": self.error(), "spools": spools,
                "note": self.note}


def realize_spring(q, torque, joint: str = "", max_radius: float = MAX_RADIUS,
                   stretch_ratio: float = STRETCH_RATIO, min_fraction: float = MIN_FRACTION,
                   spool_turn: float | None = SPOOL_TURN) -> Realization:
    """The spool(s) realizing the spring torque ``torque`` w(q) on the joint (module docstring).

    ``spool_turn``: the angle the spool turns over the range of q, which sets the ratio n =
    spool_turn / (q_b − q_a) (``None``: n = 1, e.g. for a prismatic joint).
    """
    q, w = np.asarray(q, float), np.asarray(torque, float)
    try:
        return _realize(q, w, joint, max_radius, stretch_ratio, min_fraction, spool_turn)
    except (ValueError, FloatingPointError, ZeroDivisionError) as exc:
        return Realization(joint, q, w, [], "unrealized", 0.0,
                           f"not realized by a cable spool ({exc}); the designed torque is in spring_{joint}.csv")


def _realize(q: np.ndarray, w: np.ndarray, joint: str, max_radius: float, stretch_ratio: float,
             min_fraction: float, spool_turn: float | None) -> Realization:
    """:func:`realize_spring` without the fallback: raises ``ValueError`` for a w no spool can realize."""
    if q.ndim != 1 or q.shape != w.shape or not (np.all(np.isfinite(q)) and np.all(np.isfinite(w))):
        raise ValueError("the torque samples are not finite numbers on one grid")
    scale = float(np.max(np.abs(w))) if w.size else 0.0
    if scale == 0:
        return Realization(joint, q, w, [], "none", 0.0, "zero spring: nothing to realize")
    ratio = 1.0 if spool_turn is None else float(spool_turn / (q[-1] - q[0]))
    kw = {"max_radius": max_radius, "stretch_ratio": stretch_ratio, "ratio": ratio}
    if w.min() >= min_fraction * scale:
        return Realization(joint, q, w, [spool_for(q, w, -1, **kw)], "single", 0.0,
                           "one spool, stretching as q decreases (torque on the joint +k s r)")
    if w.max() <= -min_fraction * scale:
        return Realization(joint, q, w, [spool_for(q, -w, 1, **kw)], "single", 0.0,
                           "one spool, stretching as q increases (torque on the joint −k s r)")
    margin = min_fraction * float(w.max() - w.min())
    # preloads: positive whatever the sign of w (both cables pull on the whole range, module docstring)
    up, down = max(-float(w.min()), 0.0) + margin, max(float(w.max()), 0.0) + margin
    if up <= down:  # w = (w + c) − c
        main = spool_for(q, w + up, -1, **kw)
        counter = spool_for(q, np.full_like(q, up), 1, role="counter", **kw)
        note = (f"w changes sign: antagonistic pair (Schmit & Okada sec. 6), the main spool realizes w + {up:.4g} "
                f"(stretching as q decreases), the counter spool the constant {up:.4g} the other way")
        return Realization(joint, q, w, [main, counter], "antagonistic", up, note)
    main = spool_for(q, down - w, 1, **kw)  # w = c' − (c' − w)
    counter = spool_for(q, np.full_like(q, down), -1, role="counter", **kw)
    note = (f"w changes sign: antagonistic pair (Schmit & Okada sec. 6), the main spool realizes {down:.4g} − w "
            f"(stretching as q increases), the counter spool the constant {down:.4g} the other way")
    return Realization(joint, q, w, [main, counter], "antagonistic", -down, note)
