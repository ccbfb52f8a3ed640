"""``fpijax.analysis._fisher``: what a weighted sensitivity matrix says about learning its
parameters (pure NumPy; the sensitivities come from :mod:`fpijax.analysis._identifiability`).

Given W·S, the stacked rows S[k, z, :]·√(τ/Δ)/σ_z of the sensitivities ∂z_k/∂ln p_j of
every measured signal component z at every summarised cycle k:

- FIM = (W·S)ᵀ(W·S);
- a parameter whose column norm is below ``NO_EFFECT`` × the largest has no measurable effect
  and is removed before anything else;
- sd_j = √((FIM⁺)_jj), the Cramér–Rao bound of the standard deviation of ln p_j (0.05 reads
  5 %), FIM⁺ the pseudo-inverse at relative tolerance ``PINV_RTOL``; ∞ for a parameter that
  has a component in the numerical null space;
- δ_j = ‖column j of W·S‖/√(rows), the sensitivity measure δ^msqr of Brun, Reichert and
  Künsch (2001);
- the collinearity index γ_K = 1/√λ_min(S̃_Kᵀ S̃_K), S̃ the columns scaled to unit length
  (Brun et al. 2001): γ ≥ 10 means the set's errors can compensate each other;
- the invisible directions: eigenvectors of S̃ᵀS̃ with eigenvalue ≤ 1e-2, mapped back to ln p.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

NO_EFFECT = 1e-9  # column norm below this × the largest: no measurable effect
PINV_RTOL = 1e-12  # pseudo-inverse tolerance, relative to the largest eigenvalue of the FIM
COLLINEAR = 10.0  # γ at or above it: the set's errors compensate each other
LEARNABLE_SD = 0.1  # learnable: sd ≤ 10 % of the parameter
INVISIBLE = 1e-2  # eigenvalues of S̃ᵀS̃ at or below it are directions the experiment cannot see
ALONE = 0.99  # a null eigenvector this concentrated on one parameter is that parameter's own
DROP = 0.05  # coefficients of an invisible direction smaller than this are dropped


def _gamma(normed: np.ndarray, cols: Sequence[int]) -> float:
    """γ of the columns ``cols`` of the unit-column matrix: 1/√λ_min (∞ at λ_min ≤ 0)."""
    sub = normed[:, list(cols)]
    lam = float(np.linalg.eigvalsh(sub.T @ sub)[0])
    return 1.0 / math.sqrt(lam) if lam > 0 else math.inf


def _short(key: str) -> str:
    return key.split(".", 1)[1] if "." in key else key


def direction_text(coefficients: dict[str, float]) -> str:
    """'ln a − ln b' style text of a direction in ln p, scaled so its largest coefficient
    is +1 (coefficients within 1 % of ±1 are written without a number)."""
    if not coefficients:
        return "0"
    top = max(coefficients.values(), key=abs)
    parts = []
    for key, c in coefficients.items():
        c = c / top
        size = "" if abs(abs(c) - 1.0) < 0.01 else f"{abs(c):.2g} "
        sign = "−" if c < 0 else "+"
        parts.append((sign, f"{size}ln {_short(key)}"))
    text = parts[0][1] if parts[0][0] == "+" else f"−{parts[0][1]}"
    return text + "".join(f" {s} {t}" for s, t in parts[1:])


def learnable_text(coefficients: dict[str, float]) -> str:
    """What the experiment learns where a two-parameter direction is invisible: the
    combination orthogonal to it, as a ratio or a product of powers (a, b along
    c_a ln a + c_b ln b invisible: a^c_b / b^c_a); for more parameters, the combinations
    of their ln p orthogonal to the direction."""
    keys = list(coefficients)
    if len(keys) == 1:
        return f"nothing about {_short(keys[0])}"
    if len(keys) > 2:
        return "only the combinations of " + ", ".join(f"ln {_short(k)}" for k in keys) + \
            " orthogonal to it"
    (a, ca), (b, cb) = coefficients.items()
    # The ln-combination cb·ln a − ca·ln b is orthogonal to (ca, cb): a^cb · b^(−ca),
    # up to an overall power (chosen so that the first positive exponent is 1).
    top = max(abs(ca), abs(cb))
    pa, pb = cb / top, -ca / top
    if pa < 0 and pb < 0:
        pa, pb = -pa, -pb

    def power(name, p):
        p = abs(p)
        return _short(name) if abs(p - 1.0) < 0.01 else f"{_short(name)}^{p:.2g}"

    if pa > 0 and pb > 0:
        return f"{power(a, pa)}·{power(b, pb)}"
    up, down = ((a, pa), (b, pb)) if pa > 0 else ((b, pb), (a, pa))
    return f"{power(*up)}/{power(*down)}"

def invisible_directions(normed: np.ndarray, norms: np.ndarray, fim: np.ndarray):
    """[(u, λ)]: the directions in ln p the experiment cannot see, unit length.

    The eigenvectors v of S̃ᵀS̃ with λ ≤ INVISIBLE, mapped back to ln p (v_j / norm_j). One
    such eigenvector gives u = that map, normalised. Where several are (nearly) degenerate,
    any basis of their subspace is one, and mapping an arbitrary one back lets a parameter of
    tiny norm swamp every vector; so the subspace they span in ln p is kept and split along
    the eigenvectors of the FIM restricted to it (the least visible first), each paired with
    the S̃ eigenvalue of the same rank.
    """
    lam, vec = np.linalg.eigh(normed.T @ normed)
    low = lam <= INVISIBLE
    if not low.any():
        return []
    mapped = vec[:, low] / norms[:, None]
    if mapped.shape[1] == 1:
        return [(mapped[:, 0] / np.linalg.norm(mapped[:, 0]), float(lam[low][0]))]
    basis, _, _ = np.linalg.svd(mapped, full_matrices=False)
    _, inner = np.linalg.eigh(basis.T @ fim @ basis)
    dirs = basis @ inner
    return [(dirs[:, i] / np.linalg.norm(dirs[:, i]), float(e))
            for i, e in enumerate(lam[low])]


def weighted(S: np.ndarray, mask: np.ndarray, sigma: np.ndarray, weight: float) -> np.ndarray:
    """W·S: the rows S[k, z, :]·√(τ/Δ)/σ_z of the counted cycles, stacked (rows, K)."""
    rows = S[mask] * (weight / sigma)[None, :, None]
    return rows.reshape(-1, S.shape[2])



def analyse(WS: np.ndarray, keys: Sequence[str]) -> dict:
    """Everything reported about learning ``keys`` from the weighted sensitivities.

    **Arguments:**

    - `WS`: (rows, K) the weighted sensitivity matrix W·S (dimensionless).
    - `keys`: the K parameter keys of its columns.

    **Returns:**

    A dict: ``fim`` (K × K, over the parameters that have an effect, others 0), per key
    ``sd``, ``delta``, ``norm``, ``effect`` (False: no measurable effect), ``partner`` and
    ``partner_gamma`` (the worst pair), ``learnable``; ``gamma`` of the set, ``pairs``
    {(a, b): γ}, ``triple`` (keys, γ) or None; ``invisible``: a list of
    {coefficients, text, learns, eigenvalue}; ``rows``.
    """
    WS = np.asarray(WS, dtype=float)
    keys = list(keys)
    rows = WS.shape[0]
    norms = np.linalg.norm(WS, axis=0)
    top = float(norms.max()) if norms.size else 0.0
    effect = norms >= NO_EFFECT * top if top > 0 else np.zeros(len(keys), bool)
    kept = [j for j in range(len(keys)) if effect[j]]
    kk = [keys[j] for j in kept]
    sd = {k: math.inf for k in keys}
    fim_full = np.zeros((len(keys), len(keys)))
    out = {"rows": rows, "effect": {k: bool(effect[j]) for j, k in enumerate(keys)},
           "norm": {k: float(norms[j]) for j, k in enumerate(keys)},
           "delta": {k: float(norms[j] / math.sqrt(max(rows, 1))) for j, k in enumerate(keys)}}
    pairs: dict[tuple[str, str], float] = {}
    triple = None
    gamma = math.nan
    invisible = []
    if kept:
        A = WS[:, kept]
        fim = A.T @ A
        fim_full[np.ix_(kept, kept)] = fim
        lam, vec = np.linalg.eigh(fim)
        cut = PINV_RTOL * lam[-1]
        good = lam > cut
        inv = (vec[:, good] / lam[good]) @ vec[:, good].T
        # In the null space: a component of at least DROP in one of its eigenvectors.
        in_null = (np.abs(vec[:, ~good]) >= DROP).any(axis=1)
        for i, k in enumerate(kk):
            var = inv[i, i]
            sd[k] = math.inf if in_null[i] or var <= 0 else math.sqrt(var)
        normed = A / norms[kept]
        gamma = _gamma(normed, range(len(kept)))
        for i, j in itertools.combinations(range(len(kept)), 2):
            pairs[(kk[i], kk[j])] = _gamma(normed, (i, j))
        for trio in itertools.combinations(range(len(kept)), 3):
            g = _gamma(normed, trio)
            if triple is None or g > triple[1]:
                triple = (tuple(kk[i] for i in trio), g)
        # A parameter that alone spans a null direction of the FIM (it acts, but below the
        # FIM's resolution, as two_mass's kc while spring 1 never compresses) is its own
        # invisible direction; left in S̃, its tiny norm would swamp every mapped direction.
        alone = [i for i in range(len(kk))
                 if (np.abs(vec[i, ~good]) >= ALONE).any()]
        for i in alone:
            invisible.append({"coefficients": {kk[i]: 1.0}, "text": f"ln {_short(kk[i])}",
                              "learns": learnable_text({kk[i]: 1.0}),
                              "eigenvalue": 0.0, "kind": "null space"})
        rest = [i for i in range(len(kk)) if i not in alone]
        directions = invisible_directions(normed[:, rest], norms[kept][rest],
                                          fim[np.ix_(rest, rest)]) if rest else []
        for u, e in directions:
            # The sign that makes the first written coefficient positive.
            first = next(c for c in u if abs(c) >= DROP)
            u = u if first > 0 else -u
            coeffs = {kk[rest[i]]: float(c) for i, c in enumerate(u) if abs(c) >= DROP}
            invisible.append({"coefficients": coeffs, "text": direction_text(coeffs),
                              "learns": learnable_text(coeffs), "eigenvalue": float(e),
                              "kind": "collinear"})
    partner, partner_gamma = {}, {}
    for k in keys:
        best = None
        for (a, b), g in pairs.items():
            if k in (a, b) and (best is None or g > best[1]):
                best = (b if a == k else a, g)
        partner[k] = best[0] if best else None
        partner_gamma[k] = best[1] if best else math.nan
    out.update(
        fim=fim_full, sd=sd, gamma=gamma, pairs=pairs, triple=triple, invisible=invisible,
        partner=partner, partner_gamma=partner_gamma,
        learnable={k: bool(sd[k] <= LEARNABLE_SD) for k in keys},
    )
    return out
