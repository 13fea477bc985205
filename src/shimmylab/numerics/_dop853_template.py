"""Compiled Dormand–Prince 8(5,3) integrator (DOP853) with dense output of order 7.

This module is a template.  ``shimmylab.numerics.integrate.build_solver`` replaces the block
between the ``# <rhs>`` and ``# </rhs>`` comment lines by an import of a compiled model kernel
under the name ``_rhs``, writes the result to the cache folder and imports it.  Because the
loop then calls the kernel as a global jitted function of a real file, numba can cache the
compiled loop on disk (``cache=True``).  As it stands the module is importable, with a zero
right-hand side, so that linters and type checkers can read it.

The kernel has the signature ``_rhs(t, x, p, out)``: time ``t`` in s, state ``x`` and
parameters ``p`` as float64 arrays; it writes dx/dt into ``out`` and returns nothing.

Method
------
E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential Equations I: Nonstiff
Problems*, 2nd ed., Springer 1993: the explicit 8(5,3) pair of Dormand and Prince (Sect. II.5),
its dense output of order 7 (Sect. II.6), the step-size control and starting step
(Sect. II.4), all as implemented in Hairer's Fortran code DOP853.  The coefficients are those
of DOP853; they were written once as float literals with ``repr`` (exact round trip) from the
data module ``scipy.integrate._ivp.dop853_coefficients``.  Numba treats module-level floats as
compile-time constants, so no array globals are referenced (those would prevent caching).

Step-size control (DOP853 defaults, parameter ``beta = 0``): the error norm is
``err = |h| * E5^2 / sqrt(n * (E5^2 + 0.01 * E3^2))``, where ``E5^2`` and ``E3^2`` are the sums
of squares of the 5th- and 3rd-order error estimates divided by
``atol_i + rtol * max(|x_i|, |x1_i|)``.  A step is accepted if ``err <= 1``; the next step is
``h * min(6, max(0.333, 0.9 * err**(-1/8)))``, not larger than ``h`` right after a rejection,
and a rejected step is retried with ``h * max(0.333, 0.9 * err**(-1/8))``.  A step that would
end within 1 % of ``t_end`` is stretched to end there.  The last stage of an accepted step is
the first of the next (FSAL); the three extra stages of the dense output are evaluated only on
steps that contain an output time strictly inside the step.

The starting step follows HINIT but with RMS instead of Euclidean norms (as in Sect. II.4).
A step whose error estimate, new state or new derivative is NaN or infinite is rejected and
retried with ``0.333 * h``; if the step size then collapses below ``10 * eps * |t|`` the status
is 3 (not finite) instead of 2 (step too small).  Rejections are counted from the first step
on (DOP853 ignores those before the first accepted step).
"""

import math

import numpy as np
from numba import njit


# fmt: off
# <rhs>
@njit(cache=True)
def _rhs(t, x, p, out):  # replaced by the kernel import when generated
    out[:] = 0.0
# </rhs>
# fmt: on


SAFETY = 0.9
FAC_MIN = 0.333  # smallest ratio h_new / h
FAC_MAX = 6.0  # largest ratio h_new / h
EXPONENT = 0.125  # 1 / 8: the error estimate behaves like h**8
EPS = 2.220446049250313e-16  # float64 machine epsilon

STATUS_SUCCESS = 0
STATUS_MAX_STEPS = 1
STATUS_STEP_TOO_SMALL = 2
STATUS_NOT_FINITE = 3

# Nodes c_i (c_1 = 0).
C2 = 0.05260015195876773
C3 = 0.0789002279381516
C4 = 0.1183503419072274
C5 = 0.2816496580927726
C6 = 0.3333333333333333
C7 = 0.25
C8 = 0.3076923076923077
C9 = 0.6512820512820513
C10 = 0.6
C11 = 0.8571428571428571
C12 = 1.0
C13 = 1.0
C14 = 0.1
C15 = 0.2
C16 = 0.7777777777777778

# Stage coefficients a_ij, zero entries omitted; rows 14-16 are the extra stages of the
# dense output (they use k13 = f(t + h, y1)).
A2_1 = 0.05260015195876773
A3_1 = 0.0197250569845379
A3_2 = 0.0591751709536137
A4_1 = 0.02958758547680685
A4_3 = 0.08876275643042054
A5_1 = 0.2413651341592667
A5_3 = -0.8845494793282861
A5_4 = 0.924834003261792
A6_1 = 0.037037037037037035
A6_4 = 0.17082860872947386
A6_5 = 0.12546768756682242
A7_1 = 0.037109375
A7_4 = 0.17025221101954405
A7_5 = 0.06021653898045596
A7_6 = -0.017578125
A8_1 = 0.03709200011850479
A8_4 = 0.17038392571223998
A8_5 = 0.10726203044637328
A8_6 = -0.015319437748624402
A8_7 = 0.008273789163814023
A9_1 = 0.6241109587160757
A9_4 = -3.3608926294469414
A9_5 = -0.868219346841726
A9_6 = 27.59209969944671
A9_7 = 20.154067550477894
A9_8 = -43.48988418106996
A10_1 = 0.47766253643826434
A10_4 = -2.4881146199716677
A10_5 = -0.590290826836843
A10_6 = 21.230051448181193
A10_7 = 15.279233632882423
A10_8 = -33.28821096898486
A10_9 = -0.020331201708508627
A11_1 = -0.9371424300859873
A11_4 = 5.186372428844064
A11_5 = 1.0914373489967295
A11_6 = -8.149787010746927
A11_7 = -18.52006565999696
A11_8 = 22.739487099350505
A11_9 = 2.4936055526796523
A11_10 = -3.0467644718982196
A12_1 = 2.273310147516538
A12_4 = -10.53449546673725
A12_5 = -2.0008720582248625
A12_6 = -17.9589318631188
A12_7 = 27.94888452941996
A12_8 = -2.8589982771350235
A12_9 = -8.87285693353063
A12_10 = 12.360567175794303
A12_11 = 0.6433927460157636
A14_1 = 0.056167502283047954
A14_7 = 0.25350021021662483
A14_8 = -0.2462390374708025
A14_9 = -0.12419142326381637
A14_10 = 0.15329179827876568
A14_11 = 0.00820105229563469
A14_12 = 0.007567897660545699
A14_13 = -0.008298
A15_1 = 0.03183464816350214
A15_6 = 0.028300909672366776
A15_7 = 0.053541988307438566
A15_8 = -0.05492374857139099
A15_11 = -0.00010834732869724932
A15_12 = 0.0003825710908356584
A15_13 = -0.00034046500868740456
A15_14 = 0.1413124436746325
A16_1 = -0.42889630158379194
A16_6 = -4.697621415361164
A16_7 = 7.683421196062599
A16_8 = 4.06898981839711
A16_9 = 0.3567271874552811
A16_13 = -0.0013990241651590145
A16_14 = 2.9475147891527724
A16_15 = -9.15095847217987

# Weights b_j of the 8th-order solution (b_2 ... b_5 = 0).
B1 = 0.054293734116568765
B6 = 4.450312892752409
B7 = 1.8915178993145003
B8 = -5.801203960010585
B9 = 0.3111643669578199
B10 = -0.1521609496625161
B11 = 0.20136540080403034
B12 = 0.04471061572777259

# Error estimators: 5th-order (E5) and 3rd-order (E3) differences, zero entries omitted.
E5_1 = 0.01312004499419488
E5_6 = -1.2251564463762044
E5_7 = -0.4957589496572502
E5_8 = 1.6643771824549864
E5_9 = -0.35032884874997366
E5_10 = 0.3341791187130175
E5_11 = 0.08192320648511571
E5_12 = -0.022355307863886294
E3_1 = -0.18980075407240762
E3_6 = 4.450312892752409
E3_7 = 1.8915178993145003
E3_8 = -5.801203960010585
E3_9 = -0.4226823213237919
E3_10 = -0.1521609496625161
E3_11 = 0.20136540080403034
E3_12 = 0.02265179219836082

# Dense-output coefficients d_ij (rows 4-7 of Hairer's CONTD8), zero entries omitted.
D4_1 = -8.428938276109013
D4_6 = 0.5667149535193777
D4_7 = -3.0689499459498917
D4_8 = 2.38466765651207
D4_9 = 2.117034582445028
D4_10 = -0.871391583777973
D4_11 = 2.2404374302607883
D4_12 = 0.6315787787694688
D4_13 = -0.08899033645133331
D4_14 = 18.148505520854727
D4_15 = -9.194632392478356
D4_16 = -4.436036387594894
D5_1 = 10.427508642579134
D5_6 = 242.28349177525817
D5_7 = 165.20045171727028
D5_8 = -374.5467547226902
D5_9 = -22.113666853125306
D5_10 = 7.733432668472264
D5_11 = -30.674084731089398
D5_12 = -9.332130526430229
D5_13 = 15.697238121770845
D5_14 = -31.139403219565178
D5_15 = -9.35292435884448
D5_16 = 35.81684148639408
D6_1 = 19.985053242002433
D6_6 = -387.0373087493518
D6_7 = -189.17813819516758
D6_8 = 527.8081592054236
D6_9 = -11.57390253995963
D6_10 = 6.8812326946963
D6_11 = -1.0006050966910838
D6_12 = 0.7777137798053443
D6_13 = -2.778205752353508
D6_14 = -60.19669523126412
D6_15 = 84.32040550667716
D6_16 = 11.99229113618279
D7_1 = -25.69393346270375
D7_6 = -154.18974869023643
D7_7 = -231.5293791760455
D7_8 = 357.6391179106141
D7_9 = 93.40532418362432
D7_10 = -37.45832313645163
D7_11 = 104.0996495089623
D7_12 = 29.8402934266605
D7_13 = -43.53345659001114
D7_14 = 96.32455395918828
D7_15 = -39.17726167561544
D7_16 = -149.72683625798564


@njit(cache=True)
def _all_finite(v):
    for i in range(v.size):
        if not math.isfinite(v[i]):
            return False
    return True


@njit(cache=True)
def _initial_step(t0, x0, f0, p, rtol, atol, h_max, x1, f1):
    """Starting step size (HNW I, Sect. II.4; DOP853's HINIT with RMS norms); one rhs call."""
    n = x0.size
    dnf = 0.0
    dny = 0.0
    for i in range(n):
        sk = atol[i] + rtol * abs(x0[i])
        dnf += (f0[i] / sk) ** 2
        dny += (x0[i] / sk) ** 2
    dnf = math.sqrt(dnf / n)
    dny = math.sqrt(dny / n)
    if dnf <= 1e-5 or dny <= 1e-5:
        h = 1e-6
    else:
        h = 0.01 * dny / dnf
    h = min(h, h_max)
    for i in range(n):
        x1[i] = x0[i] + h * f0[i]
    _rhs(t0 + h, x1, p, f1)
    der2 = 0.0
    for i in range(n):
        sk = atol[i] + rtol * abs(x0[i])
        der2 += ((f1[i] - f0[i]) / sk) ** 2
    der2 = math.sqrt(der2 / n) / h
    if not math.isfinite(der2):
        return h
    der12 = max(der2, dnf)
    if der12 <= 1e-15:
        h1 = max(1e-6, h * 1e-3)
    else:
        h1 = (0.01 / der12) ** EXPONENT
    return min(100.0 * h, h1, h_max)


@njit(cache=True)
def _stages(t, x, h, p, k, xs):
    """Stages 2-12 of a step of size ``h`` from ``(t, x)``; ``k[0]`` holds ``f(t, x)``."""
    n = x.size
    k1 = k[0]
    k2 = k[1]
    k3 = k[2]
    k4 = k[3]
    k5 = k[4]
    k6 = k[5]
    k7 = k[6]
    k8 = k[7]
    k9 = k[8]
    k10 = k[9]
    k11 = k[10]
    k12 = k[11]
    for i in range(n):
        xs[i] = x[i] + h * (A2_1 * k1[i])
    _rhs(t + C2 * h, xs, p, k2)
    for i in range(n):
        xs[i] = x[i] + h * (A3_1 * k1[i] + A3_2 * k2[i])
    _rhs(t + C3 * h, xs, p, k3)
    for i in range(n):
        xs[i] = x[i] + h * (A4_1 * k1[i] + A4_3 * k3[i])
    _rhs(t + C4 * h, xs, p, k4)
    for i in range(n):
        xs[i] = x[i] + h * (A5_1 * k1[i] + A5_3 * k3[i] + A5_4 * k4[i])
    _rhs(t + C5 * h, xs, p, k5)
    for i in range(n):
        xs[i] = x[i] + h * (A6_1 * k1[i] + A6_4 * k4[i] + A6_5 * k5[i])
    _rhs(t + C6 * h, xs, p, k6)
    for i in range(n):
        xs[i] = x[i] + h * (A7_1 * k1[i] + A7_4 * k4[i] + A7_5 * k5[i] + A7_6 * k6[i])
    _rhs(t + C7 * h, xs, p, k7)
    for i in range(n):
        xs[i] = x[i] + h * (
            A8_1 * k1[i] + A8_4 * k4[i] + A8_5 * k5[i] + A8_6 * k6[i] + A8_7 * k7[i]
        )
    _rhs(t + C8 * h, xs, p, k8)
    for i in range(n):
        xs[i] = x[i] + h * (
            A9_1 * k1[i] + A9_4 * k4[i] + A9_5 * k5[i] + A9_6 * k6[i] + A9_7 * k7[i] + A9_8 * k8[i]
        )
    _rhs(t + C9 * h, xs, p, k9)
    for i in range(n):
        xs[i] = x[i] + h * (
            A10_1 * k1[i]
            + A10_4 * k4[i]
            + A10_5 * k5[i]
            + A10_6 * k6[i]
            + A10_7 * k7[i]
            + A10_8 * k8[i]
            + A10_9 * k9[i]
        )
    _rhs(t + C10 * h, xs, p, k10)
    for i in range(n):
        xs[i] = x[i] + h * (
            A11_1 * k1[i]
            + A11_4 * k4[i]
            + A11_5 * k5[i]
            + A11_6 * k6[i]
            + A11_7 * k7[i]
            + A11_8 * k8[i]
            + A11_9 * k9[i]
            + A11_10 * k10[i]
        )
    _rhs(t + C11 * h, xs, p, k11)
    for i in range(n):
        xs[i] = x[i] + h * (
            A12_1 * k1[i]
            + A12_4 * k4[i]
            + A12_5 * k5[i]
            + A12_6 * k6[i]
            + A12_7 * k7[i]
            + A12_8 * k8[i]
            + A12_9 * k9[i]
            + A12_10 * k10[i]
            + A12_11 * k11[i]
        )
    _rhs(t + C12 * h, xs, p, k12)


@njit(cache=True)
def _solution_and_error(x, h, k, rtol, atol, x1):
    """Write the 8th-order solution into ``x1`` and return the DOP853 error norm."""
    n = x.size
    k1 = k[0]
    k6 = k[5]
    k7 = k[6]
    k8 = k[7]
    k9 = k[8]
    k10 = k[9]
    k11 = k[10]
    k12 = k[11]
    s5 = 0.0
    s3 = 0.0
    for i in range(n):
        x1[i] = x[i] + h * (
            B1 * k1[i]
            + B6 * k6[i]
            + B7 * k7[i]
            + B8 * k8[i]
            + B9 * k9[i]
            + B10 * k10[i]
            + B11 * k11[i]
            + B12 * k12[i]
        )
        sk = atol[i] + rtol * max(abs(x[i]), abs(x1[i]))
        e5 = (
            E5_1 * k1[i]
            + E5_6 * k6[i]
            + E5_7 * k7[i]
            + E5_8 * k8[i]
            + E5_9 * k9[i]
            + E5_10 * k10[i]
            + E5_11 * k11[i]
            + E5_12 * k12[i]
        ) / sk
        e3 = (
            E3_1 * k1[i]
            + E3_6 * k6[i]
            + E3_7 * k7[i]
            + E3_8 * k8[i]
            + E3_9 * k9[i]
            + E3_10 * k10[i]
            + E3_11 * k11[i]
            + E3_12 * k12[i]
        ) / sk
        s5 += e5 * e5
        s3 += e3 * e3
    if s5 == 0.0 and s3 == 0.0:
        return 0.0
    return abs(h) * s5 / math.sqrt(n * (s5 + 0.01 * s3))


@njit(cache=True)
def _dense_coefficients(t, x, x1, h, p, k, xs, r):
    """Evaluate the extra stages 14-16 and fill ``r`` with the interpolation coefficients.

    ``k[12]`` must hold ``f(t + h, x1)``.  With ``s = (t_out - t) / h`` the interpolant is
    ``x + s*(r0 + (1-s)*(r1 + s*(r2 + (1-s)*(r3 + s*(r4 + (1-s)*(r5 + s*r6))))))``.
    """
    n = x.size
    k1 = k[0]
    k6 = k[5]
    k7 = k[6]
    k8 = k[7]
    k9 = k[8]
    k10 = k[9]
    k11 = k[10]
    k12 = k[11]
    k13 = k[12]
    k14 = k[13]
    k15 = k[14]
    k16 = k[15]
    for i in range(n):
        xs[i] = x[i] + h * (
            A14_1 * k1[i]
            + A14_7 * k7[i]
            + A14_8 * k8[i]
            + A14_9 * k9[i]
            + A14_10 * k10[i]
            + A14_11 * k11[i]
            + A14_12 * k12[i]
            + A14_13 * k13[i]
        )
    _rhs(t + C14 * h, xs, p, k14)
    for i in range(n):
        xs[i] = x[i] + h * (
            A15_1 * k1[i]
            + A15_6 * k6[i]
            + A15_7 * k7[i]
            + A15_8 * k8[i]
            + A15_11 * k11[i]
            + A15_12 * k12[i]
            + A15_13 * k13[i]
            + A15_14 * k14[i]
        )
    _rhs(t + C15 * h, xs, p, k15)
    for i in range(n):
        xs[i] = x[i] + h * (
            A16_1 * k1[i]
            + A16_6 * k6[i]
            + A16_7 * k7[i]
            + A16_8 * k8[i]
            + A16_9 * k9[i]
            + A16_13 * k13[i]
            + A16_14 * k14[i]
            + A16_15 * k15[i]
        )
    _rhs(t + C16 * h, xs, p, k16)
    for i in range(n):
        dx = x1[i] - x[i]
        bspl = h * k1[i] - dx
        r[0, i] = dx
        r[1, i] = bspl
        r[2, i] = dx - h * k13[i] - bspl
        r[3, i] = h * (
            D4_1 * k1[i]
            + D4_6 * k6[i]
            + D4_7 * k7[i]
            + D4_8 * k8[i]
            + D4_9 * k9[i]
            + D4_10 * k10[i]
            + D4_11 * k11[i]
            + D4_12 * k12[i]
            + D4_13 * k13[i]
            + D4_14 * k14[i]
            + D4_15 * k15[i]
            + D4_16 * k16[i]
        )
        r[4, i] = h * (
            D5_1 * k1[i]
            + D5_6 * k6[i]
            + D5_7 * k7[i]
            + D5_8 * k8[i]
            + D5_9 * k9[i]
            + D5_10 * k10[i]
            + D5_11 * k11[i]
            + D5_12 * k12[i]
            + D5_13 * k13[i]
            + D5_14 * k14[i]
            + D5_15 * k15[i]
            + D5_16 * k16[i]
        )
        r[5, i] = h * (
            D6_1 * k1[i]
            + D6_6 * k6[i]
            + D6_7 * k7[i]
            + D6_8 * k8[i]
            + D6_9 * k9[i]
            + D6_10 * k10[i]
            + D6_11 * k11[i]
            + D6_12 * k12[i]
            + D6_13 * k13[i]
            + D6_14 * k14[i]
            + D6_15 * k15[i]
            + D6_16 * k16[i]
        )
        r[6, i] = h * (
            D7_1 * k1[i]
            + D7_6 * k6[i]
            + D7_7 * k7[i]
            + D7_8 * k8[i]
            + D7_9 * k9[i]
            + D7_10 * k10[i]
            + D7_11 * k11[i]
            + D7_12 * k12[i]
            + D7_13 * k13[i]
            + D7_14 * k14[i]
            + D7_15 * k15[i]
            + D7_16 * k16[i]
        )


@njit(cache=True)
def _interpolate(x, r, s, out):
    """Dense output at ``s = (t_out - t) / h`` in [0, 1] of the step from ``(t, x)``."""
    s1 = 1.0 - s
    for i in range(x.size):
        inner = r[4, i] + s1 * (r[5, i] + s * r[6, i])
        out[i] = x[i] + s * (r[0, i] + s1 * (r[1, i] + s * (r[2, i] + s1 * (r[3, i] + s * inner))))


@njit(cache=True)
def dop853_solve(x0, p, t0, t_end, t_eval, rtol, atol, h0, max_steps):
    """Integrate ``dx/dt = _rhs(t, x, p)`` from ``t0`` to ``t_end`` with DOP853.

    Parameters
    ----------
    x0 : float64[:]
        Initial state (n components).
    p : float64[:]
        Parameters passed to the kernel.
    t0, t_end : float
        Start and end time in s; ``t_end > t0``.
    t_eval : float64[:]
        Output times in s, sorted increasing within ``[t0, t_end]``; may be empty.
    rtol : float
        Relative tolerance.
    atol : float64[:]
        Absolute tolerance per component (n values, > 0).
    h0 : float
        First step in s; ``h0 <= 0`` selects it automatically.
    max_steps : int
        Largest number of attempted (accepted or rejected) steps.

    Returns
    -------
    y_eval : float64[:, :]
        State at ``t_eval``, shape ``(len(t_eval), n)``; NaN after ``t_reached``.
    status : int
        0 success, 1 ``max_steps`` reached, 2 step size below ``10 * eps * |t|``,
        3 non-finite state or derivative (a step-size collapse caused by NaN or inf).
    t_reached : float
        Time in s of the last accepted step (``t_end`` on success).
    y_end : float64[:]
        State at ``t_reached``.
    nfev : int
        Number of kernel evaluations, including the starting-step and dense-output ones.
    n_accept, n_reject : int
        Numbers of accepted and rejected steps.
    """
    n = x0.size
    m = t_eval.size
    y_eval = np.full((m, n), np.nan)
    x = x0.copy()
    x1 = np.empty(n)
    xs = np.empty(n)
    k = np.empty((16, n))
    r = np.empty((7, n))
    nfev = 0
    n_accept = 0
    n_reject = 0
    t = t0
    j = 0
    while j < m and t_eval[j] <= t0:
        y_eval[j, :] = x0
        j += 1

    _rhs(t, x, p, k[0])
    nfev += 1
    if not _all_finite(k[0]):
        return y_eval, STATUS_NOT_FINITE, t, x, nfev, n_accept, n_reject

    h_max = t_end - t0
    if h0 > 0.0:
        h = min(h0, h_max)
    else:
        h = _initial_step(t, x, k[0], p, rtol, atol, h_max, xs, k[1])
        nfev += 1

    status = STATUS_SUCCESS
    n_steps = 0
    rejected = False
    not_finite = False
    while True:
        if n_steps >= max_steps:
            status = STATUS_MAX_STEPS
            break
        if not h > 10.0 * EPS * abs(t):
            status = STATUS_NOT_FINITE if not_finite else STATUS_STEP_TOO_SMALL
            break
        last = t + 1.01 * h >= t_end
        if last:
            h = t_end - t
        n_steps += 1

        _stages(t, x, h, p, k, xs)
        nfev += 11
        err = _solution_and_error(x, h, k, rtol, atol, x1)
        if math.isfinite(err) and err <= 1.0:
            t1 = t_end if last else t + h
            _rhs(t1, x1, p, k[12])
            nfev += 1
            ok = _all_finite(x1) and _all_finite(k[12])
        else:
            ok = False
        if not ok:
            # Rejected: too large an error, or NaN / inf somewhere in the step.
            not_finite = not math.isfinite(err) or err <= 1.0
            if not_finite:
                h *= FAC_MIN
            else:
                h *= max(FAC_MIN, SAFETY * err**-EXPONENT)
            rejected = True
            n_reject += 1
            continue

        n_accept += 1
        dense = False
        while j < m and t_eval[j] <= t1:
            if t_eval[j] == t1:
                y_eval[j, :] = x1
            else:
                if not dense:
                    _dense_coefficients(t, x, x1, h, p, k, xs, r)
                    nfev += 3
                    dense = True
                _interpolate(x, r, (t_eval[j] - t) / h, y_eval[j])
            j += 1

        ratio = FAC_MAX if err == 0.0 else min(FAC_MAX, max(FAC_MIN, SAFETY * err**-EXPONENT))
        if rejected:
            ratio = min(ratio, 1.0)
        rejected = False
        not_finite = False
        for i in range(n):
            x[i] = x1[i]
            k[0, i] = k[12, i]
        t = t1
        if last:
            break
        h = min(h * ratio, h_max)

    return y_eval, status, t, x, nfev, n_accept, n_reject
