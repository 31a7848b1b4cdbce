"""A plain NumPy peer of sandstir's paper scene: what a scientist would write instead.

Heavy inelastic grains in the periodic box [0, L)^2, stirred by the alternating sine flow and
colliding with the paper's fixed-rate neighbourhood scheme, with sandstir's defaults
(docs/model.md, "Decisions"). Everything is vectorised over particles: the only Python
loops are over time steps and over the few conflict-resolution rounds of one collision step.
No numba, no compiled code of our own.

One step of length h (Decision 7, Lie splitting):
  1. free flight for h with Stokes drag, ETD2 (docs/model.md 1.2), the flow phase taken from the
     step's interval (docs/model.md 1.3; h divides T/2, so no step straddles a switch);
  2. the fixed-rate collision step (docs/model.md 3.4, participation convention, Decision 2).

Collision step and the "at most one collision per particle per round" rule
--------------------------------------------------------------------------
Each particle initiates with probability p = h/(2 tau_c). An initiator i draws its partner j
among the particles within distance R (minimum image) with probability |g_ij| / sum_k |g_ik|.
A vectorised step proposes all pairs at once, and two proposals that share a particle cannot
both be applied from the same pre-collision velocities. Keeping only a set of disjoint proposals
would lose about p/2 or more of the initiations (docs/model.md 3.4 quotes 1.2 % at p = 0.025), a bias
the comparison with the engine at N = 20000 can resolve. We **compensate exactly** instead:

  round k: every pending initiator draws a partner from the *current* velocities, excluding
           particles it has already collided with in this step (a pair never collides twice in
           one step); each proposal gets a uniform priority and is applied if it has the
           smallest priority of all proposals touching either of its two particles (so the
           applied proposals of a round are disjoint and can be applied with one fancy-index
           assignment); the other initiators stay pending for round k + 1.

The globally smallest priority always wins, so the rounds terminate (typically 2-4 rounds,
the later ones with a few particles). Every initiation therefore ends either in a collision or
in a counted skip (no neighbour: "lonely"; all weights zero: "still"), exactly as in the
engine's sequential sweep, where a particle may also take part in several collisions of one
step. Within a round each particle takes part in at most one collision. The order of the
collisions differs from the engine's (cell bands, slot order); docs/model.md 3.4 allows any order in
which every particle has the same initiation probability and no pair collides twice.

Neighbours come from a cell list rebuilt every step: cells of side >= R (so every neighbour of
a particle lies in its 3 x 3 stencil), particles sorted by cell with np.argsort, cell starts
from np.bincount.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def etd2_coefficients(h: float, tau: float):
    """Step coefficients of ETD2 for z = h/tau (docs/model.md 1.1 and 1.2).

    e = exp(-z), f = tau (1 - e) = -tau expm1(-z),
    phi1 = (1 - e^{-z})/z, phi2 = (z - 1 + e^{-z})/z^2, c_v = 1 - phi1, c_x = h (1/2 - phi2).
    For z < 1e-3 phi1 and phi2 come from their Taylor series (docs/model.md 1.2: z - 1 + e^{-z}
    cancels); above it, from expm1, which keeps z + expm1(-z) free of the 1 - 1 cancellation.
    """
    z = h / tau
    em1 = math.expm1(-z)  # e - 1
    e = 1.0 + em1
    f = -tau * em1
    if z < 1e-3:
        phi1 = 1.0 - z / 2.0 + z * z / 6.0 - z**3 / 24.0 + z**4 / 120.0
        phi2 = 0.5 - z / 6.0 + z * z / 24.0 - z**3 / 120.0 + z**4 / 720.0
    else:
        phi1 = -em1 / z
        phi2 = (z + em1) / (z * z)
    return e, f, 1.0 - phi1, h * (0.5 - phi2)


def near_square_grid(m: int):
    """The factor pair (kx, ky), kx * ky = m, kx >= ky, closest to square (Decision 8)."""
    ky = int(math.isqrt(m))
    while m % ky:
        ky -= 1
    return m // ky, ky


def dispersion(x, y, length: float, per_box: float = 5.0) -> float:
    """Index of dispersion of box counts (docs/model.md 7, Decision 8).

    M = round(N / per_box) boxes on the kx x ky grid closest to square (kx >= ky, kx boxes
    along x); D = sum_k (m_k - N/M)^2 / ((M - 1) N/M). Its null law: E[D] = 1,
    Var[D] = 2 (1 - 1/N)/(M - 1).
    """
    n = x.size
    m = max(1, int(math.floor(n / per_box + 0.5)))
    kx, ky = near_square_grid(m)
    ix = np.minimum((x * (kx / length)).astype(np.int64), kx - 1)
    iy = np.minimum((y * (ky / length)).astype(np.int64), ky - 1)
    counts = np.bincount(iy * kx + ix, minlength=m)
    mbar = n / m
    return float(((counts - mbar) ** 2).sum() / ((m - 1) * mbar)) if m > 1 else 0.0


class PaperPeer:
    """The paper scene in plain NumPy. Parameters are the resolved numbers of a sandstir scene.

    n: particle count N; length: box side L; alpha, period: sine flow (shear alpha, period T);
    tau: Stokes time; tau_c, restitution: the fixed-rate collision model; dt: time step (must
    divide T/2); radius: neighbourhood radius R (None: L / sqrt(pi N), Decision 3).
    """

    def __init__(self, n, length, alpha, period, tau, tau_c, restitution, dt, radius=None,
                 per_box=5.0, seed=0, amplitude="paper"):
        self.n = int(n)
        self.L = float(length)
        self.T = float(period)
        self.tau = float(tau)
        self.tau_c = float(tau_c)
        self.r = float(restitution)
        self.dt = float(dt)
        self.per_box = float(per_box)
        self.R = float(radius) if radius is not None else self.L / math.sqrt(math.pi * self.n)
        # Decision 1: "paper" amplitude U = 2 pi alpha L / T; "displacement" U = 2 alpha L / T.
        if amplitude == "paper":
            self.U = TWO_PI * alpha * self.L / self.T
        elif amplitude == "displacement":
            self.U = 2.0 * alpha * self.L / self.T
        else:
            raise ValueError(f"unknown amplitude {amplitude!r}")
        self.k = TWO_PI / self.L
        # docs/model.md 1.3, rule 1: keep T/2 on the step grid.
        half = 0.5 * self.T / self.dt
        if abs(half - round(half)) > 1e-9 * half:
            raise ValueError(f"dt = {dt} does not divide T/2 = {0.5 * self.T}")
        self.steps_per_half = int(round(half))
        self.coef = etd2_coefficients(self.dt, self.tau)
        # Decision 2: participation convention, p = dt / (2 tau_c) per particle and step.
        self.p = self.dt / (2.0 * self.tau_c)
        # Cell list: ncell cells per side, of side L/ncell >= R.
        self.ncell = int(math.floor(self.L / self.R))
        if self.ncell < 3:  # the 3 x 3 stencil would repeat cells: use one cell
            self.ncell = 1
            self.offsets = np.zeros((1, 2), dtype=np.int64)
        else:
            o = np.array([-1, 0, 1])
            self.offsets = np.stack(np.meshgrid(o, o, indexing="ij"), -1).reshape(-1, 2)
        self.rng = np.random.default_rng(seed)

        # Decision 5: uniform positions, velocities equal to the fluid velocity at t = 0
        # (first half period: u = (U sin(2 pi y / L), 0)).
        self.x = self.rng.random(self.n) * self.L
        self.y = self.rng.random(self.n) * self.L
        self.vx = self.U * np.sin(self.k * self.y)
        self.vy = np.zeros(self.n)
        self.steps = 0
        self.collisions = 0  # pairs collided
        self.initiations = 0
        self.lonely = 0      # initiators without a neighbour within R
        self.still = 0       # initiators whose neighbours all share their velocity
        self.dissipated = 0.0
        self.rounds = 0      # conflict-resolution rounds, summed over steps
        self.deferred = 0    # initiations not applied in their first round (retried later)

    # ---------------------------------------------------------------- observables
    @property
    def t(self):
        return self.steps * self.dt

    @property
    def energy(self):
        """E = <|v|^2> (docs/model.md intro: the paper's E, = 2T at zero mean velocity)."""
        return float(np.mean(self.vx * self.vx + self.vy * self.vy))

    def dispersion(self):
        return dispersion(self.x, self.y, self.L, self.per_box)

    # ---------------------------------------------------------------- free flight
    def _flight(self):
        """One ETD2 step (docs/model.md 1.2) through one half period of the sine flow (1.3).

        The phase comes from the step's interval: step s covers [s h, (s + 1) h], which lies
        in half period floor(s / steps_per_half); even halves have u = (U sin(k y), 0), odd
        halves u = (0, -U sin(k x)). Both ETD2 stages use that phase. Only the flowing
        component is computed (the other is zero):
          predictor (EXP1, 1.1):  x~ = x + u0 h + (v - u0) f,   v~ = u0 + (v - u0) e
          corrector:              u1 = u(x~),  v' = v~ + (u1 - u0) c_v,  x' = x~ + (u1 - u0) c_x
        """
        e, f, cv, cx = self.coef
        h, U, k, L = self.dt, self.U, self.k, self.L
        along_x = (self.steps // self.steps_per_half) % 2 == 0
        if along_x:   # flow along x, varying with y
            a, b, va, vb = self.x, self.y, self.vx, self.vy
            sign = 1.0
        else:         # flow along y, varying with x
            a, b, va, vb = self.y, self.x, self.vy, self.vx
            sign = -1.0
        u0 = (sign * U) * np.sin(k * b)
        # Transverse coordinate: no fluid velocity, pure drag: b~ = b + vb f, vb~ = vb e.
        b_new = b + vb * f
        vb_new = vb * e
        # Along the flow: EXP1 predictor with u0.
        dva = va - u0
        a_new = a + u0 * h + dva * f
        va_new = u0 + dva * e
        # Corrector with u1 = u(x~) (the same phase).
        du = (sign * U) * np.sin(k * b_new) - u0
        a_new += du * cx
        va_new += du * cv
        # Wrap into [0, L) (a step moves a particle by much less than L). x - L floor(x/L)
        # is several times cheaper than np.mod; it can return L itself for x = -tiny, which
        # the cell and box indices clip.
        a_new -= L * np.floor(a_new * (1.0 / L))
        b_new -= L * np.floor(b_new * (1.0 / L))
        if along_x:
            self.x, self.y, self.vx, self.vy = a_new, b_new, va_new, vb_new
        else:
            self.y, self.x, self.vy, self.vx = a_new, b_new, va_new, vb_new

    # ---------------------------------------------------------------- collisions
    def _cell_list(self):
        """Counting sort of the particles by cell: order, cell starts and counts."""
        nc = self.ncell
        s = nc / self.L
        cx = np.minimum((self.x * s).astype(np.int64), nc - 1)
        cy = np.minimum((self.y * s).astype(np.int64), nc - 1)
        cell = cy * nc + cx
        order = np.argsort(cell)  # any order inside a cell will do (introsort, not stable)
        counts = np.bincount(cell, minlength=nc * nc)
        starts = np.cumsum(counts) - counts
        return cx, cy, order, starts, counts

    def _propose(self, init, cells, exclude):
        """Partners for the initiators `init` (docs/model.md 3.4).

        Returns (ok, partner, lonely, still): ok is a mask over init of initiators with a
        partner. j is drawn with probability |g_ij| / sum_k |g_ik| over the particles within R
        (minimum image), excluding i itself and, when `exclude` is given (sorted keys
        min(i, j) * N + max(i, j)), the pairs that already collided in this step.
        """
        cx, cy, order, starts, counts = cells
        nc, L, R, n = self.ncell, self.L, self.R, self.n
        m = init.size
        # The 3 x 3 stencil of each initiator's cell, flattened per initiator.
        sx = (cx[init][:, None] + self.offsets[None, :, 0]) % nc
        sy = (cy[init][:, None] + self.offsets[None, :, 1]) % nc
        sc = (sy * nc + sx).ravel()
        cnt = counts[sc]
        tot = int(cnt.sum())
        # Candidate list: for each (initiator, stencil cell) the particles of that cell.
        seg_first = np.cumsum(cnt) - cnt
        pos = np.repeat(starts[sc] - seg_first, cnt) + np.arange(tot)
        cand = order[pos]
        owner = np.repeat(np.arange(m).repeat(self.offsets.shape[0]), cnt)
        i = init[owner]
        dx = self.x[cand] - self.x[i]
        dy = self.y[cand] - self.y[i]
        dx -= L * np.round(dx / L)   # minimum image
        dy -= L * np.round(dy / L)
        near = (dx * dx + dy * dy < R * R) & (cand != i)
        if exclude is not None and exclude.size:
            key = np.minimum(i, cand) * n + np.maximum(i, cand)
            near &= ~np.isin(key, exclude, assume_unique=False)
        gx = self.vx[i] - self.vx[cand]
        gy = self.vy[i] - self.vy[cand]
        w = np.where(near, np.hypot(gx, gy), 0.0)
        nnear = np.bincount(owner, weights=near, minlength=m)
        ocnt = np.bincount(owner, minlength=m)
        ofirst = np.cumsum(ocnt) - ocnt
        cw = np.cumsum(w)
        cw_excl = cw - w
        wtot = np.bincount(owner, weights=w, minlength=m)
        lonely = nnear == 0
        ok = wtot > 0
        still = ~lonely & ~ok
        # Inverse-CDF draw within each initiator's contiguous block of candidates.
        okidx = np.flatnonzero(ok)
        base = cw_excl[ofirst[okidx]]
        target = base + self.rng.random(okidx.size) * wtot[okidx]
        kk = np.searchsorted(cw, target, side="right")
        last = ofirst[okidx] + ocnt[okidx] - 1
        kk = np.minimum(kk, last)
        bad = w[kk] == 0.0  # rounding at the block's end: step back to a positive weight
        while bad.any():
            kk[bad] -= 1
            bad = w[kk] == 0.0
        partner = cand[kk]
        return ok, partner, lonely, still

    def _collide_pairs(self, a, b):
        """Inelastic collisions of the disjoint pairs (a, b) (docs/model.md 3.1), hard-disk normal (3.2).

        n = cos(theta) g^ + sin(theta) g^_perp with sin(theta) ~ U(-1, 1);
        v_a' = v_a - (1 + r)/2 (g.n) n, v_b' = v_b + (1 + r)/2 (g.n) n, g = v_a - v_b;
        energy lost per pair (1 - r^2)/4 (g.n)^2.
        """
        gx = self.vx[a] - self.vx[b]
        gy = self.vy[a] - self.vy[b]
        g = np.hypot(gx, gy)          # > 0: partners are drawn with weight |g|
        s = self.rng.uniform(-1.0, 1.0, a.size)
        c = np.sqrt(1.0 - s * s)
        ux, uy = gx / g, gy / g
        nx = c * ux - s * uy
        ny = c * uy + s * ux
        gn = gx * nx + gy * ny        # = |g| cos(theta)
        q = 0.5 * (1.0 + self.r) * gn
        self.vx[a] -= q * nx
        self.vy[a] -= q * ny
        self.vx[b] += q * nx
        self.vy[b] += q * ny
        self.dissipated += float(0.25 * (1.0 - self.r**2) * (gn * gn).sum())

    def _collisions(self):
        """The fixed-rate collision step with exact compensation of conflicts (module doc)."""
        n = self.n
        # Each particle initiates with probability p: a Binomial(N, p) count of distinct
        # particles chosen uniformly is the same law as N independent Bernoulli(p) draws.
        k = self.rng.binomial(n, self.p)
        if k == 0:
            return
        pending = self.rng.choice(n, size=k, replace=False)
        self.initiations += k
        cells = self._cell_list()
        done = None  # keys of the pairs collided in this step
        first = True
        while pending.size:
            self.rounds += 1
            ok, partner, lonely, still = self._propose(pending, cells, done)
            self.lonely += int(lonely.sum())
            self.still += int(still.sum())
            a = pending[ok]
            b = partner
            # Conflict resolution: a proposal is applied when its priority is the smallest
            # among all proposals touching either of its particles; the applied ones are
            # disjoint, the others stay pending (their initiator draws again next round).
            prio = self.rng.random(a.size)
            best = np.full(n, 2.0)
            np.minimum.at(best, a, prio)
            np.minimum.at(best, b, prio)
            win = (best[a] == prio) & (best[b] == prio)
            aw, bw = a[win], b[win]
            self._collide_pairs(aw, bw)
            self.collisions += int(aw.size)
            keys = np.minimum(aw, bw) * n + np.maximum(aw, bw)
            done = keys if done is None else np.concatenate([done, keys])
            pending = a[~win]
            if first:
                self.deferred += int(pending.size)
                first = False

    # ---------------------------------------------------------------- driver
    def step(self, nsteps=1):
        for _ in range(int(nsteps)):
            self._flight()
            if self.tau_c > 0.0 and math.isfinite(self.tau_c):
                self._collisions()
            self.steps += 1

    def run(self, t_end):
        self.step(int(round(t_end / self.dt)) - self.steps)


def from_scene(scene: dict, plan: dict, seed: int = 0) -> PaperPeer:
    """A peer with exactly the numbers of a resolved sandstir scene (`sim.scene`, `sim.plan`)."""
    fl, dr, co = scene["flow"], scene["drag"], scene["collisions"]
    if fl["kind"] != "sine" or co["model"] != "paper" or dr.get("scheme", "etd2") != "etd2":
        raise ValueError("the peer implements sine flow + ETD2 + the paper's collision model")
    if co.get("normal", "hard-disk") != "hard-disk" or scene["particles"]["init"] != "fluid":
        raise ValueError("the peer implements the hard-disk normal and init = 'fluid'")
    return PaperPeer(
        n=scene["particles"]["count"],
        length=scene["box"]["length"],
        alpha=fl["alpha"],
        period=fl["period"],
        tau=dr["tau"],
        tau_c=co["tau_c"],
        restitution=co["restitution"],
        dt=plan["dt"],
        radius=plan["radius"],
        per_box=scene["analysis"]["per_box"],
        seed=seed,
        amplitude=fl.get("amplitude", "paper"),
    )
