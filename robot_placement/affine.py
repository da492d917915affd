"""First-order Taylor models (affine arithmetic with a rigorous remainder), batched on numpy arrays.

A quantity ``v`` over a cell of normalized parameters ``eps in [-1, 1]^K`` is an :class:`Affine`
``(c, g, r)``: for every ``eps`` of the cell, ``|v(eps) - c - g . eps| <= r`` (elementwise over the batch
shape of ``c``; ``g`` has one more axis in front, of length K: the sums over it are K vectorized adds). Its
range is ``c +- w`` with ``w = |g|_1 + r``.

Rules (each exact in real arithmetic; ``L = g . eps``, ``|L| <= n = |g|_1``):

* sums, differences, products by constants: exact on ``c`` and ``g``, remainders added (times |constant|);
* product: ``(ca + La + Ra)(cb + Lb + Rb) = ca cb + ca Lb + cb La + [ca Rb + cb Ra + (La + Ra)(Lb + Rb)]``, so
  ``r = |ca| rb + |cb| ra + (na + ra)(nb + rb)``, except that the square terms of ``La Lb``,
  ``sum_k ga_k gb_k eps_k^2`` with ``eps_k^2 in [0, 1]``, are enclosed by their midpoint ``sum_k ga_k gb_k / 2``
  (added to the centre) and radius ``sum_k |ga_k gb_k| / 2``;
* a smooth function ``f`` of one operand (Lagrange form about ``c``):
  ``f(v) = f(c) + f'(c) L + f'(c) R + f''(xi) (v - c)^2 / 2``, so ``r = |f'(c)| r + M2 w^2 / 2`` with ``M2`` a bound
  of ``|f''|`` over the operand's range ``c +- w``: sin, cos (``min(1, |f(c)| + w)``), sqrt (``x^-3/2 / 4`` at the
  range's low end, which must be above 0), 1/x (``2 / min|x|^3``, the range must not contain 0), atan
  (``min(2 (|c| + w), 0.65)``: ``|f''| = 2|t| / (1 + t^2)^2 <= 3 sqrt(3) / 8``), asin and acos
  (``m / (1 - m^2)^3/2`` with ``m = |c| + w``, which must be below 1). Where ``f''`` keeps one sign over the range
  (sqrt; 1/x; sin, cos, asin, acos where the operand stays on one side of the zero of ``f''``) the last term lies
  in ``[0, M2 w^2 / 2]`` (or its negative) and is enclosed by its midpoint and half its width;
* ``atan2(y, x)`` relative to the centre's angle ``a = atan2(y_c, x_c)``: with ``x' = cos a x + sin a y`` and
  ``y' = -sin a x + cos a y``, ``atan2(y, x) = a + atan(y' / x')`` (modulo 2 pi) wherever ``x' > 0``, which the
  range of ``x'`` must prove; the value is then continuous over the cell (no branch cut crossed) and equal
  modulo 2 pi to what ``np.arctan2`` returns at every point of it.

An operand outside a rule's domain (sqrt, asin, acos or 1/x whose range touches the domain's edge, atan2 whose
``x'`` range reaches 0: near the origin) makes the result's remainder ``inf``: the enclosure fails there
(:meth:`Affine.ok`), it never returns a wrong value.

Floating point: the centres and coefficients are computed in double precision without directed rounding; every
result's remainder is inflated by ``ROUND_REL`` (relative to ``|c| + |g|_1 + r``), about 45 ulps per operation,
which covers the rounding of the operation itself (a few ulps, including numpy's sin, cos, sqrt, arctan).
"""

from __future__ import annotations

import numpy as np

ROUND_REL = 1e-14  # the remainder of every operation grows by this relative amount (floating-point rounding)
ATAN_M2 = 0.6496  # max |atan''| = 3 sqrt(3) / 8 = 0.64952, rounded up


class Affine:
    """A first-order Taylor model over the cell ``eps in [-1, 1]^K`` (value type, module doc).

    Attributes:
        c: the centres, any batch shape S.
        g: the linear coefficients, shape (K,) + S.
        r: the remainders (>= 0; inf where the enclosure failed), shape S.
    """

    __slots__ = ("c", "g", "r", "_norm")

    def __init__(self, c, g, r, norm=None):
        self.c, self.g, self.r, self._norm = c, g, r, norm

    @property
    def norm(self) -> np.ndarray:
        """``|g|_1``: the largest linear variation over the cell (computed once)."""
        if self._norm is None:
            self._norm = np.add.reduce(np.abs(self.g), axis=0)
        return self._norm

    @property
    def width(self) -> np.ndarray:
        """The radius of the range, ``|g|_1 + r``."""
        return self.norm + self.r

    def lo(self) -> np.ndarray:
        return self.c - self.width

    def hi(self) -> np.ndarray:
        return self.c + self.width

    def ok(self) -> np.ndarray:
        """Where the enclosure holds (finite centre, coefficients and remainder)."""
        return np.isfinite(self.c) & np.isfinite(self.r) & np.all(np.isfinite(self.g), axis=0)

    def __add__(self, o):
        if isinstance(o, Affine):
            return _made(self.c + o.c, self.g + o.g, self.r + o.r)
        o = np.asarray(o, float)
        return _made(self.c + o, self.g + 0.0 * o, self.r + 0.0 * o)

    __radd__ = __add__

    def __neg__(self):
        return Affine(-self.c, -self.g, self.r, self._norm)

    def __sub__(self, o):
        return self + (-o)

    def __rsub__(self, o):
        return (-self) + o

    def __mul__(self, o):
        if isinstance(o, Affine):
            return mul(self, o)
        o = np.asarray(o, float)
        return _made(self.c * o, self.g * o, self.r * np.abs(o))

    __rmul__ = __mul__

    def __getitem__(self, idx):
        idx = idx if isinstance(idx, tuple) else (idx,)
        return Affine(self.c[idx], self.g[(slice(None),) + idx], self.r[idx])


def _made(c, g, r) -> Affine:
    """The result of an operation, its remainder inflated for the operation's rounding (module doc)."""
    n = np.add.reduce(np.abs(g), axis=0)
    return Affine(c, g, r + ROUND_REL * (np.abs(c) + n + r), n)


def variables(K: int, shape=()) -> list[Affine]:
    """The K normalized parameters ``eps_k`` themselves (centre 0, coefficient e_k), broadcast to ``shape``."""
    out = []
    for k in range(K):
        g = np.zeros((K,) + tuple(shape))
        g[k] = 1.0
        out.append(Affine(np.zeros(shape), g, np.zeros(shape)))
    return out


def mul(a: Affine, b: Affine) -> Affine:
    """The product (module doc)."""
    diag = np.add.reduce(a.g * b.g, axis=0)  # the eps_k^2 terms of La Lb, each in [0, ga_k gb_k]
    half = 0.5 * np.add.reduce(np.abs(a.g * b.g), axis=0)
    c = a.c * b.c + 0.5 * diag
    g = a.c * b.g + b.c * a.g
    na, nb = a.norm, b.norm
    r = np.abs(a.c) * b.r + np.abs(b.c) * a.r + (na * nb - half) + na * b.r + a.r * nb + a.r * b.r
    return _made(c, g, r)


def _unary(a: Affine, f0, f1, M2, curvature=0.0) -> Affine:
    """``f(a)`` from its value f0 and slope f1 at the centre and a bound M2 of |f''| over the range (module doc).

    ``curvature``: +1 or -1 where f'' has that sign over the whole range, 0 where unknown.
    """
    w = a.width
    with np.errstate(invalid="ignore", over="ignore"):
        q = 0.5 * M2 * w * w  # the Lagrange term: within [-q, q], or [0, q] / [-q, 0] where f'' is one-signed
        one = curvature != 0
        c = f0 + np.where(one, 0.5 * curvature * q, 0.0)
        r = np.abs(f1) * a.r + np.where(one, 0.5 * q, q)
    return _made(c, f1 * a.g, r)


def _failed(ok: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x where ok, inf elsewhere (the remainder of an operand outside the rule's domain)."""
    return np.where(ok, x, np.inf)


def sin(a: Affine) -> Affine:
    s = np.sin(a.c)
    w = a.width
    # sin'' = -sin: one-signed where |sin c| > w (sin moves by at most w over the range)
    return _unary(a, s, np.cos(a.c), np.minimum(1.0, np.abs(s) + w), np.where(np.abs(s) > w, -np.sign(s), 0.0))


def cos(a: Affine) -> Affine:
    c = np.cos(a.c)
    w = a.width
    return _unary(a, c, -np.sin(a.c), np.minimum(1.0, np.abs(c) + w), np.where(np.abs(c) > w, -np.sign(c), 0.0))


def sqrt(a: Affine) -> Affine:
    """sqrt, where the operand's range lies above 0."""
    lo = a.lo()
    ok = lo > 0.0
    safe = np.where(ok, lo, 1.0)
    c = np.sqrt(np.where(ok, a.c, 1.0))
    out = _unary(a, c, 0.5 / c, 0.25 * safe**-1.5, -1.0)  # sqrt'' < 0
    return Affine(out.c, out.g, _failed(ok, out.r), out._norm)


def reciprocal(a: Affine) -> Affine:
    """1/x, where the operand's range does not contain 0."""
    low = np.abs(a.c) - a.width
    ok = low > 0.0
    safe = np.where(ok, low, 1.0)
    c = 1.0 / np.where(ok, a.c, 1.0)
    out = _unary(a, c, -c * c, 2.0 / safe**3, np.sign(c))  # (1/x)'' = 2 / x^3: the sign of x
    return Affine(out.c, out.g, _failed(ok, out.r), out._norm)


def atan(a: Affine) -> Affine:
    return _unary(a, np.arctan(a.c), 1.0 / (1.0 + a.c * a.c), np.minimum(2.0 * (np.abs(a.c) + a.width), ATAN_M2))


def _arc(a: Affine, f0, sign: float) -> Affine:
    w = a.width
    m = np.abs(a.c) + w
    ok = m < 1.0
    safe = np.where(ok, m, 0.0)
    d = 1.0 / np.sqrt(np.where(ok, 1.0 - a.c * a.c, 1.0))
    # asin'' = x / (1 - x^2)^3/2 (acos'' its negative): the sign of x where the range keeps it
    curvature = np.where(np.abs(a.c) > w, sign * np.sign(a.c), 0.0)
    out = _unary(a, f0, sign * d, safe / (1.0 - safe * safe) ** 1.5, curvature)
    return Affine(out.c, out.g, _failed(ok, out.r), out._norm)


def asin(a: Affine) -> Affine:
    """asin, where the operand's range lies inside (-1, 1)."""
    return _arc(a, np.arcsin(np.clip(a.c, -1.0, 1.0)), 1.0)


def acos(a: Affine) -> Affine:
    """acos, where the operand's range lies inside (-1, 1)."""
    return _arc(a, np.arccos(np.clip(a.c, -1.0, 1.0)), -1.0)


def atan2(y: Affine, x: Affine) -> Affine:
    """atan2 relative to the centre's angle (module doc): continuous over the cell, equal to it modulo 2 pi."""
    a = np.arctan2(y.c, x.c)
    ca, sa = np.cos(a), np.sin(a)
    xr = x * ca + y * sa
    yr = y * ca - x * sa
    t = atan(yr * reciprocal(xr))  # reciprocal fails unless x' stays away from 0; x' > 0 at the centre
    ok = xr.lo() > 0.0
    return Affine(t.c + a, t.g, _failed(ok, t.r), t._norm)


def square(a: Affine) -> Affine:
    return mul(a, a)


def hypot(x: Affine, y: Affine) -> Affine:
    """sqrt(x^2 + y^2), where the pair's range stays away from the origin."""
    return sqrt(square(x) + square(y))


def expand(a: Affine, n: int = 2) -> Affine:
    """The model with ``n`` trailing axes of length 1 (to broadcast a scalar model against matrices)."""
    idx = (Ellipsis,) + (None,) * n
    return Affine(a.c[idx], a.g[idx], a.r[idx], None if a._norm is None else a._norm[idx])


def constant(value, like: Affine) -> Affine:
    """A constant (no linear part, no remainder) broadcast to ``like``'s batch shape plus its own shape."""
    value = np.asarray(value, float)
    c = np.broadcast_to(value, like.c.shape + value.shape).copy()
    K = like.g.shape[0]
    return Affine(c, np.zeros((K,) + c.shape), np.zeros(c.shape))


def matmul_const(a: Affine, M: np.ndarray) -> Affine:
    """``a @ M`` for a model of matrices or vectors (last axis contracted) and a constant M: exact, |M| on r."""
    M = np.asarray(M, float)

    def prod(X, A):  # the contraction written out: numpy's stacked 3x3 matmul (and BLAS on tiny rows) is slower
        out = X[..., 0, None] * A[0] if A.ndim == 2 else X[..., 0] * A[0]
        for i in range(1, A.shape[0]):
            out = out + (X[..., i, None] * A[i] if A.ndim == 2 else X[..., i] * A[i])
        return out

    return _made(prod(a.c, M), prod(a.g, M), prod(a.r, np.abs(M)))


def take(a: Affine, idx) -> Affine:
    """Entries ``idx`` of the last axis."""
    return Affine(a.c[..., idx], a.g[..., idx], a.r[..., idx])


def total(a: Affine, axis: int = -1) -> Affine:
    """The sum over one axis of the batch shape (a negative axis: counted from the end)."""
    return _made(a.c.sum(axis=axis), a.g.sum(axis=axis), a.r.sum(axis=axis))


def cross(a: Affine, b: Affine) -> Affine:
    """The cross product of models of 3-vectors (last axis)."""
    i, j = [1, 2, 0], [2, 0, 1]
    return mul(take(a, i), take(b, j)) - mul(take(a, j), take(b, i))


def dot(a: Affine, b: Affine) -> Affine:
    """The dot product of models of vectors (last axis)."""
    return total(mul(a, b))
