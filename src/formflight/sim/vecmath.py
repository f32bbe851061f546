"""Elementary functions written in plain arithmetic, so that a loop over runs vectorises.

libm's ``pow``, ``sin`` and ``cos`` are calls: a loop that contains one stays scalar.
The functions here are made of multiplications, fused multiply-adds, one division,
bit reinterpretations and selects, all of which LLVM turns into vector instructions, so
the batched kernel (:mod:`formflight.sim.lanes`) advances several runs per instruction.

Accuracy (``tests/test_lanes.py`` checks it against libm on random arguments):

* :func:`power` ``x^a`` for finite ``x >= 0`` and ``0 < a <= 2``: within 3 ulp of libm. ``x^a =
  2^(k a) exp(a ln m)`` with ``x = 2^k m``, ``m`` in ``[sqrt(1/2), sqrt(2))``. ``ln m =
  2 atanh(s)``, ``s = (m - 1)/(m + 1)``, from its odd series to ``s^21`` (``|s| <= 0.172``,
  so the first term left out is below 2.2e-19). ``k a`` is split into an integer and a
  fraction with the exact rounding error of the product (one FMA), and the exponential of
  the reduced argument ``|h| <= ln 2 / 2`` is its Taylor series to ``h^13`` (remainder below
  5e-18).
* :func:`sin_cos` for ``|x| <= 1e6`` (the engine's default divergence bound): within 1
  ulp in the range of attitude angles. ``x = n pi/2 + r`` with ``pi/2`` in three doubles (an
  FMA each, exact products), then minimax polynomials on ``|r| <= pi/4`` (coefficients of
  the classic fdlibm kernels) and the quadrant's swap and signs.

Both differ from libm by round-off only: the batched kernel agrees with the scalar one to
round-off amplified by the closed loop (see :mod:`formflight.sim.lanes`).
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from ..core.jit import jit_inline


@intrinsic
def float_bits(typingctx, x):
    """The 64 bits of a float64 as an int64 (a bit cast, no conversion)."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def bits_float(typingctx, b):
    """The float64 whose 64 bits are those of an int64 (a bit cast, no conversion)."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@intrinsic
def fma(typingctx, a, b, c):
    """``a b + c`` with one rounding (``llvm.fma``; a vector FMA inside a vectorised loop)."""

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return types.float64(types.float64, types.float64, types.float64), codegen


@intrinsic
def floor(typingctx, x):
    """The largest integer not above ``x``, as a float64 (``llvm.floor``).

    ``math.floor`` returns an int64 in numba: a loop that goes on computing with it in floats
    converts it and back, and without AVX-512 (no vector conversion between int64 and float64)
    LLVM does each conversion lane by lane. This one stays a float, with the same value.
    """

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.floor", [d], ir.FunctionType(d, [d]))
        return builder.call(fn, args)

    return types.float64(types.float64), codegen


@intrinsic
def prefer_512_bit_vectors(typingctx):
    """Mark the calling compiled function ``"prefer-vector-width"="512"`` (no code is emitted).

    LLVM's tuning for Skylake-class CPUs with AVX-512 vectorises loops 256 bits wide (4
    doubles) unless a function asks for more, as clang's ``-mprefer-vector-width=512`` does
    with this attribute. Only :func:`formflight.sim.lanes.run_group` and the three per-stage
    functions it calls ask (docs/performance.md, "vector width"). On CPUs without AVX-512 the
    attribute changes nothing. Element-wise arithmetic gives the same bits at any width.
    """

    def codegen(context, builder, signature, args):
        # llvmlite's attribute set admits only flag attributes: a key="value" attribute goes
        # in through set.add, and is printed as written
        set.add(builder.function.attributes, '"prefer-vector-width"="512"')
        return context.get_dummy_value()

    return types.none(), codegen


LN2_HI = 6.93147180369123816490e-01  # ln 2 in two parts: LN2_HI has 32 significant bits
LN2_LO = 1.90821492927058770002e-10
LN2 = math.log(2.0)
INV_LN2 = 1.0 / LN2
SQRT2 = math.sqrt(2.0)
MANTISSA = 0x000FFFFFFFFFFFFF
ONE_BITS = 0x3FF0000000000000
SMALLEST_NORMAL = 2.2250738585072014e-308
TWO54 = 2.0**54
#: ``n + TWO52`` holds the integer ``0 <= n < 2^52`` in its low mantissa bits, ``n + ROUNDING_SHIFT``
#: the integer ``|n| < 2^51`` as ``2^51 + n`` there (the int64 conversion without a conversion).
TWO52 = 2.0**52
ROUNDING_SHIFT = 1.5 * 2.0**52

#: pi/2 as the sum of three doubles (computed from 80 digits of pi).
PIO2_1 = 1.5707963267948966
PIO2_2 = 6.123233995736766e-17
PIO2_3 = -1.4973849048591698e-33
TWO_OVER_PI = 0.6366197723675814
#: Minimax coefficients on |r| <= pi/4: sin r = r + r^3 S(r^2), cos r = 1 - r^2/2 + r^4 C(r^2).
S1, S2, S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
S4, S5, S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
C1, C2, C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
C4, C5, C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


#: exp h = 1 + h + h^2 E(h): E's coefficients, lowest first: 1/2!, 1/3!, ..., 1/13! (Taylor series).
EXP_TAIL = tuple(1.0 / math.factorial(k) for k in range(2, 14))
#: ln m = 2 s + s^3 Q(s^2): Q's coefficients, lowest first: 2/3, 2/5, ..., 2/21 (atanh series).
LOG_ATANH = tuple(2.0 / k for k in range(3, 22, 2))


@jit_inline
def estrin4(x, x2, c0, c1, c2, c3):
    """``c0 + c1 x + c2 x^2 + c3 x^3`` as ``(c0 + c1 x) + x^2 (c2 + c3 x)``: the unit of Estrin's
    scheme, two independent FMAs and one that joins them (``x2 = x^2`` given)."""
    return fma(x2, fma(c3, x, c2), fma(c1, x, c0))


@jit_inline
def exp_tail(h):
    """``E(h) = sum_{k=0}^{11} h^k / (k+2)!`` by Estrin's scheme: :func:`estrin4` on each four
    coefficients, joined with ``h^4`` and ``h^8``. Four dependent FMAs instead of Horner's eleven:
    the lanes wait on the chain, not on the arithmetic."""
    c = EXP_TAIL
    h2 = h * h
    h4 = h2 * h2
    h8 = h4 * h4
    q0 = estrin4(h, h2, c[0], c[1], c[2], c[3])
    q1 = estrin4(h, h2, c[4], c[5], c[6], c[7])
    q2 = estrin4(h, h2, c[8], c[9], c[10], c[11])
    return fma(h8, q2, fma(h4, q1, q0))


@jit_inline
def log_series(z):
    """``Q(z) = sum_{k=0}^{9} 2 z^k / (2k+3)`` by Estrin's scheme (as :func:`exp_tail`; the last two
    coefficients a pair)."""
    c = LOG_ATANH
    z2 = z * z
    z4 = z2 * z2
    z8 = z4 * z4
    q0 = estrin4(z, z2, c[0], c[1], c[2], c[3])
    q1 = estrin4(z, z2, c[4], c[5], c[6], c[7])
    return fma(z8, fma(c[9], z, c[8]), fma(z4, q1, q0))


@jit_inline
def exp_reduced(r):
    """``(p, n)`` with ``exp(r) = p 2^n``: ``n = round(r / ln 2)``, ``p = exp(h)``,
    ``h = r - n ln 2`` (``|h| <= ln 2 / 2``), from the Taylor series to ``h^13``:
    ``p = 1 + h (1 + h E(h))``, the last two steps of Horner's rule (each rounded once, as Horner's
    are) on the tail :func:`exp_tail`."""
    n = floor(r * INV_LN2 + 0.5)
    h = fma(-n, LN2_HI, r)
    h = fma(-n, LN2_LO, h)
    p = fma(fma(exp_tail(h), h, 1.0), h, 1.0)
    return p, n


@jit_inline
def power(x, a):
    """``x^a`` for finite ``x >= 0`` (0 at x = 0 for a > 0) and ``0 < a <= 2``, within 3 ulp of libm.

    ``x = 2^k m`` (subnormal x scaled by 2^54 first); ``x^a = 2^(k a) m^a``; ``k a = n0 + f``
    with ``n0`` an integer and ``f`` carrying the product's exact rounding error, so
    ``x^a = 2^n0 exp(f ln 2 + a ln m)``. The result is assembled as ``p 2^e1 2^e2`` so that
    results near the ends of the float range neither overflow nor underflow early.
    """
    tiny = x < SMALLEST_NORMAL
    xs = x * TWO54 if tiny else x
    bits = float_bits(xs)
    k = (bits >> 52) - (1023 + 54 if tiny else 1023)
    m = bits_float((bits & MANTISSA) | ONE_BITS)
    high = m > SQRT2
    m = m * 0.5 if high else m
    kf = float(k + 1 if high else k)
    s = (m - 1.0) / (m + 1.0)
    s2 = s * s
    q = log_series(s2)
    ln_m = fma(s * s2, q, 2.0 * s)
    ka = kf * a
    ka_err = fma(kf, a, -ka)
    n0 = floor(ka + 0.5)
    f = (ka - n0) + ka_err
    p, n1 = exp_reduced(fma(f, LN2, a * ln_m))
    n = min(max(n0 + n1, -2200.0), 2200.0)
    h1 = floor(0.5 * n)
    # the biased exponents e in [0, 2046] shifted into place: the bits of e + 2^52 end in e, and
    # the shift by 52 pushes the rest out
    e1 = float_bits(min(max(h1 + 1023.0, 0.0), 2046.0) + TWO52) << 52
    e2 = float_bits(min(max(n - h1 + 1023.0, 0.0), 2046.0) + TWO52) << 52
    y = p * bits_float(e1) * bits_float(e2)
    return 0.0 if x == 0.0 else y


@jit_inline
def sin_cos(x):
    """``(sin x, cos x)`` for ``|x| <= 1e6``: ``x = n pi/2 + r``, polynomials on ``|r| <= pi/4``."""
    n = floor(x * TWO_OVER_PI + 0.5)
    r = fma(-n, PIO2_1, x)
    r = fma(-n, PIO2_2, r)
    r = fma(-n, PIO2_3, r)
    z = r * r
    ps = fma(fma(fma(fma(fma(S6, z, S5), z, S4), z, S3), z, S2), z, S1)
    sn = fma(r * z, ps, r)
    pc = fma(fma(fma(fma(fma(C6, z, C5), z, C4), z, C3), z, C2), z, C1)
    hz = 0.5 * z
    w = 1.0 - hz
    cs = w + (((1.0 - w) - hz) + z * z * pc)
    # the quadrant n mod 4 (2^51 + n ends in the bits of n): odd ones swap sin and cos; sin is
    # negative in quadrants 2 and 3, cos in 1 and 2
    q = float_bits(n + ROUNDING_SHIFT) & 3
    swap = (q & 1) == 1
    sign_s = -1.0 if (q & 2) != 0 else 1.0
    sign_c = -1.0 if (q == 1) | (q == 2) else 1.0
    s_out = (cs if swap else sn) * sign_s
    c_out = (sn if swap else cs) * sign_c
    return s_out, c_out

