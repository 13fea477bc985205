"""Every number and statement of Thota, Krauskopf & Lowenberg (2009) that ``shimmylab
paper`` reproduces, as data, and the rows of the validation table.

Each :class:`Claim` holds what the paper says, its value (where it states one), the
tolerance, how our value is measured (a function of the stage results of
:mod:`shimmylab.paper.figures`) and, for the differences we know and explain, the
documented deviation.  Tolerances are those of the project's validation document where it
has them; values the paper gives as approximate ("~", read off a figure) get 5 % of the
span of that axis of the figure; structural statements (a closed curve, the order of points,
signs of criticality coefficients) are checked as structure.

Row status: ``pass``; ``documented deviation`` (the check fails, and the difference is the
one explained in :attr:`Claim.deviation`); ``FAIL`` (an unexplained failure); ``reported``
(the paper states no number: ours is given for the record).  For another model or gear
than the paper's the claims are not expected to hold: each row is a comparison, ``agrees``
or ``differs`` (``not measured`` when the gear has no such feature), never a failure.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

Results = dict[str, dict[str, Any]]
Measure = Callable[[Results], tuple[Any, str]]
"""Stage results → (our value: a float, or a bool for a structural check, or None when
there is nothing to compare; the text shown)."""

PASS, DEVIATION, FAIL, REPORTED = "pass", "documented deviation", "FAIL", "reported"
AGREES, DIFFERS, UNMEASURED = "agrees", "differs", "not measured"
COMPARISON = "comparison"
"""Overall status of a run on another model or gear than the paper's."""

LOWER_HT_150 = (
    "With Table 1 exactly as printed the model puts the lower torsional Hopf point at "
    "150 kN at 5.61 m/s, not 4.6 m/s, while the upper one (93.4 m/s) and both double-Hopf "
    "points agree to 0.1 m/s.  Table 1 is kept and no parameter is tuned; the torsion-only "
    "model (ref. [19], same tyre) gives 5.07 m/s, so lateral bending alone does not "
    "explain it.  Likeliest causes: a parameter rounded or changed between the computation "
    "and the printed table, or a value read off a plotted diagram.")
DH_RIGHT = (
    "The two degenerate Hopf points (l1 = 0 on Ht) lie at 478.7 kN on the low-speed flank "
    "of Ht, inside the paper's 450-550 kN, and at 398.5 kN on the high-speed flank, below "
    "it: along the right-hand flank l1 passes through zero at 398.5 kN and stays positive "
    "up to the top.  Located where l1 (exact derivatives) changes sign, with l1 of opposite "
    "signs at the neighbouring curve points; not tuned.")


BISTABLE_RIGHT = (
    "The right-hand edge of the bistable region is the torus curve Tt (then the right SL "
    "curve), which comes down to the double-Hopf point HH2: its speed falls as Fz grows, "
    "from about 152 m/s just above 300 kN.  The paper places HH2 itself at "
    "154.9 m/s (we agree to 0.1 m/s) with Tt ending there, so its bistable region too must "
    "reach about 150 m/s just above 300 kN; its 'between about 5 and 140 m/s' reads as a "
    "typical, rounded extent, which the median edge over the force rows (132 m/s) matches "
    "within the tolerance.  Not a difference of the model.")


@dataclass(frozen=True)
class Claim:
    """One statement of the paper and how ours is measured.

    Attributes
    ----------
    key
        Short unique name.
    figure
        Where the paper states it (``"Fig. 2(a)"``, ``"Sect. 3"``, ...).
    statement
        What the paper says, in words.
    paper
        The paper's value as shown in the table (with unit).
    value
        The paper's number, in ``unit``, or None for a structural statement.
    tolerance
        Allowed absolute difference, in ``unit`` (None: structure, or nothing stated).
    unit
        Unit of ``value`` and ``tolerance`` (display units: m/s, kN, Hz, ...).
    how
        How our value is measured.
    measure
        Stage results → (our value or structural truth, text).
    deviation
        The explanation of a known, documented difference, or None.
    """

    key: str
    figure: str
    statement: str
    paper: str
    value: float | None
    tolerance: float | None
    unit: str
    how: str
    measure: Measure
    deviation: str | None = None


# --------------------------------------------------------------------------- measures
def _hopf_150(which: str) -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        hs = sorted(r["fig2a"]["hopf_torsional"], key=lambda h: h["V"])
        if len(hs) != 2:
            return None, f"{len(hs)} torsional Hopf points"
        h = hs[0] if which == "lower" else hs[1]
        return h["V"], f"{h['V']:.3f} m/s"
    return m


def _supercritical_150(r: Results) -> tuple[Any, str]:
    hs = r["fig2a"]["hopf_torsional"]
    ok = len(hs) == 2 and all(h.get("l1", 1.0) < 0 for h in hs)
    return ok, "l1 = " + ", ".join(f"{h.get('l1', float('nan')):.3g}" for h in hs)


def _branch_150(r: Results) -> tuple[Any, str]:
    d = r["fig2a"]
    ok = d["orbit_joins"] == ["Ht1", "Ht2"] and d["orbit_stable"] and not d["orbit_special"]
    return ok, (f"joins {'–'.join(d['orbit_joins']) or 'nothing'}, "
                f"{'stable throughout' if d['orbit_stable'] else 'NOT stable throughout'}, "
                f"max ψ {d['max_psi_deg']:.1f}°")


def _hopf_500(label: str, q: str = "V") -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        h = next((h for h in r["fig2b"]["hopf"] if h["label"] == label), None)
        if h is None:
            return None, f"no {label}"
        if q == "crit":
            return h.get("l1", -1.0) > 0, f"{label}: l1 = {h.get('l1', float('nan')):+.3g}"
        return h["V"], f"{h['V']:.3f} m/s"
    return m


def _orbit_500(label: str) -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        p = next((p for p in r["fig2b"]["orbit_points"] if p["label"] == label), None)
        if p is None:
            return None, f"no {label}"
        return p["V"], f"{label} {p['V']:.3f} m/s"
    return m


def _unstable_below_500(r: Results) -> tuple[Any, str]:
    d = r["fig2b"]
    below = [h for h in d["hopf"] if h.get("mode") == "lateral"
             and h["V"] < next((x["V"] for x in d["hopf"] if x["label"] == "Ht1"), 0.0)]
    ok = bool(d["unstable_below_Ht1"])
    extra = f", Hl at {below[0]['V']:.3f} m/s" if below else ""
    return ok, ("unstable just below Ht1" if ok else "stable below Ht1") + extra


def _order_500(r: Results) -> tuple[Any, str]:
    d = r["fig2b"]
    labels = [p["label"] for p in d["orbit_points"]]
    v = {p["label"]: p["V"] for p in d["orbit_points"]}
    ht2 = next((h for h in d["hopf"] if h["label"] == "Ht2"), None)
    ok = (labels == ["SL1", "Tt1", "SL2", "Tt2"] and d["stable_between_Tt1_SL2"]
          and v["Tt2"] < v["SL2"] and ht2 is not None and "Hopf" in d["orbit_message"]
          and abs(d["orbit_end_V"] - ht2["V"]) < 0.5)
    text = " → ".join(labels) + (f" → Ht2 ({ht2['V']:.3f} m/s)" if ht2 else "")
    return ok, text + ("; stable from Tt1 to SL2" if d["stable_between_Tt1_SL2"] else "")


def _fig4(q: str) -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        d = r["fig4"]
        if q == "above":
            ok = not d["torsional_hopf"]
            return ok, "no torsional Hopf point at 650 kN" if ok else "Ht present"
        if not d.get("found"):
            return False, "no isolated branch found"
        if q == "isola":
            sl = sorted(p["V"] for p in d["sl"])
            ok = d["closed"] and len(sl) == 2
            return ok, (f"{'closed' if d['closed'] else 'open'}, SL at "
                        + ", ".join(f"{v:.3f}" for v in sl) + " m/s")
        if q == "stable":
            return d["larger_psi_stable"], ("larger-ψ orbits stable" if d["larger_psi_stable"]
                                            else "larger-ψ orbits not all stable")
        trs = d["tr"]
        ok = len(trs) == 2 and all(t["on_smaller_psi_part"] for t in trs)
        return ok, (f"{len(trs)} Tt, at " + ", ".join(f"{t['V']:.2f}" for t in trs)
                    + " m/s, " + ("on the smaller-ψ (unstable) part" if ok else
                                  "not all on the unstable part"))
    return m


def _curve(d: dict[str, Any], kind: str, mode: str | None = None) -> list[dict[str, Any]]:
    return [c for c in d["curves"] if c["kind"] == kind and (mode is None or c["mode"] == mode)]


def _points(d: dict[str, Any], kind: str) -> list[dict[str, Any]]:
    return sorted((p for p in d["points"] if p["kind"] == kind), key=lambda p: p["V"])


def _ht_closed(r: Results) -> tuple[Any, str]:
    ht = _curve(r["fig3"], "hopf", "torsional")
    if not ht:
        return False, "no Ht curve"
    c = ht[0]
    return c["closed"], (f"{'closed' if c['closed'] else 'open'}, V {c['V_range'][0]:.2f}–"
                         f"{c['V_range'][1]:.2f} m/s, top at {c['Fz_range'][1] / 1e3:.1f} kN")


def _ht_supercritical(r: Results) -> tuple[Any, str]:
    ht = _curve(r["fig3"], "hopf", "torsional")
    if not ht:
        return None, "no Ht curve"
    f = ht[0]["subcritical_Fz_min"] / 1e3
    return bool(f >= 450.0), f"l1 > 0 from {f:.1f} kN up"


def _dh(which: str) -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        dh = _points(r["fig3"], "DH")
        if len(dh) != 2:
            return None, f"{len(dh)} DH points"
        p = dh[0] if which == "left" else dh[1]
        fz = p["Fz"] / 1e3
        return bool(450.0 < fz < 550.0), f"({p['V']:.3f} m/s, {fz:.1f} kN)"
    return m


def _sl_from_dh(r: Results) -> tuple[Any, str]:
    d = r["fig3"]
    dh = {p["label"] for p in _points(d, "DH")}
    sl = _curve(d, "sl")
    ok = len(sl) == 2 and sorted(c["from"] for c in sl) == sorted(dh)
    return ok, f"{len(sl)} SL curves, from " + ", ".join(str(c["from"]) for c in sl)


def _hl_crosses(r: Results) -> tuple[Any, str]:
    d = r["fig3"]
    hl = _curve(d, "hopf", "lateral")
    if not hl:
        return False, "no Hl curve"
    v0, v1 = hl[0]["V_range"]
    ok = v0 < 5.0 and v1 > 195.0 and not hl[0]["closed"]
    return ok, f"open, V {v0:.2f}–{v1:.2f} m/s"


def _hh(k: int, q: str, fig: str = "fig3") -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        hh = _points(r[fig], "HH")
        if len(hh) != 2:
            return None, f"{len(hh)} HH points"
        p = hh[k]
        return ((p["V"], f"{p['V']:.3f} m/s") if q == "V"
                else (p["Fz"] / 1e3, f"{p['Fz'] / 1e3:.2f} kN"))
    return m


def _torus_connect(r: Results) -> tuple[Any, str]:
    d = r["fig3"]
    hh = sorted(p["label"] for p in _points(d, "HH"))
    tor = _curve(d, "torus")
    modes = sorted(c["mode"] for c in tor)
    ok = modes == ["lateral", "torsional"] and all(c["ends_at"] == hh for c in tor)
    return ok, "; ".join(f"T{c['mode'][0]}: {'–'.join(c['ends_at'])}" for c in tor)


def _tl_lower(r: Results) -> tuple[Any, str]:
    d = r["fig3"]
    tt, tl = _curve(d, "torus", "torsional"), _curve(d, "torus", "lateral")
    if not tt or not tl:
        return False, "missing torus curve"
    a, b = tt[0]["Fz_range"][1] / 1e3, tl[0]["Fz_range"][1] / 1e3
    return bool(b < a), f"Tt up to {a:.1f} kN, Tl up to {b:.1f} kN"


_KINDS = ("straight rolling", "torsional shimmy", "lateral shimmy",
          "bistable: torsional + lateral")


def _regions(r: Results) -> tuple[Any, str]:
    reg = r["fig3"]["regions"]
    ok = all(k in reg for k in _KINDS)
    return ok, ", ".join(f"{k} {100 * v:.1f} %" for k, v in reg.items())


def _bistable_low(r: Results) -> tuple[Any, str]:
    f = r["fig3"]["bistable_Fz_min"] / 1e3
    return f, f"bistability from {f:.1f} kN up"


def _torsional_only_below(r: Results) -> tuple[Any, str]:
    d = r["fig3"]
    share = d["below_lateral_share"]
    vr = d["below_lateral_V_range"]
    ok = share < 0.05 and d["below_lateral_mid_V"] == 0
    where = (f"lateral shimmy {100 * share:.1f} % of the shimmy area, at V "
             f"{vr[0]:.1f}–{vr[1]:.1f} m/s (left of HH1), none at 5–140 m/s" if vr
             else "no lateral shimmy")
    return ok, f"below {d['bistable_Fz_min'] / 1e3:.0f} kN: {where}"


def _bistable_v(k: int) -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        v = r["fig3"]["bistable_V_range"][k]
        extra = (f" (median over the force rows: {r['fig3']['bistable_right_edge_median']:.1f}"
                 " m/s)" if k == 1 else "")
        return v, f"{v:.1f} m/s{extra}"
    return m


def _series(fig: str, q: str) -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        d = r[fig]
        if q == "motion":
            want = "torsional shimmy" if fig == "fig5a" else "lateral shimmy"
            return d["motion"] == want, (f"{d['motion']}, ψ amplitude "
                                         f"{d['psi_amplitude_deg']:.1f}°, δ* "
                                         f"{d['delta_star_amplitude_mm']:.1f} mm")
        f = max(d["frequency_Hz"].values())
        return f, f"{f:.2f} Hz"
    return m


def _fig5c(q: str) -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        d = r["fig5c"]
        if q == "unstable":
            ok = not d["orbit_stable"] and d["orbit_largest_multiplier"] > 1.0
            return ok, (f"period {d['orbit_period_s']:.5f} s, largest |multiplier| "
                        f"{d['orbit_largest_multiplier']:.4f} (complex pair): "
                        + ("unstable" if ok else "stable"))
        if q == "both":
            both = d["both_s"]
            if both is None:
                return False, "never both frequencies"
            span = both[1] - both[0]
            b10 = d["both10_s"]
            extra = (f"; each ≥ 10 % of its amplitude {b10[0]:.0f}–{b10[1]:.0f} s"
                     if b10 is not None else "")
            return bool(span >= 20.0), (
                f"both ≥ 1 % of their own amplitude from {both[0]:.0f} to {both[1]:.0f} s "
                f"({span:.0f} s){extra}; the lateral part grows with e-folding time "
                f"{d['growth_e_folding_s']:.1f} s (torus multipliers)")
        if q == "end":
            ok = d["end_motion"] == "lateral shimmy"
            return ok, f"{d['end_motion']} at {d['end_frequency_Hz']:.2f} Hz"
        if q == "ft":
            f = d["torsional_Hz"]
            lin = d["mode_frequencies_Hz"].get("torsional", float("nan"))
            return None, (f"{f:.2f} Hz (orbit period; linear torsional mode {lin:.2f} Hz; "
                          f"peak of the first window {d['peak_first_Hz']:.2f} Hz)")
        if q == "fl":
            f = d["lateral_Hz"]
            lin = d["mode_frequencies_Hz"].get("lateral", float("nan"))
            return None, (f"{f:.2f} Hz (settled lateral shimmy; linear lateral mode "
                          f"{lin:.2f} Hz; peak of the last window {d['peak_last_Hz']:.2f} Hz)")
        s = d["switch_s"]
        return None, (f"{s:.0f} s after the start (δ kick {d['kick_rad']:g} rad)"
                      if s is not None else "no switch")
    return m


def _fig6a_same(r: Results) -> tuple[Any, str]:
    a, b = r["fig6a"], r["fig3"]
    kinds = sorted((c["kind"], c["mode"]) for c in a["curves"])
    ok = (kinds == sorted((c["kind"], c["mode"]) for c in b["curves"])
          and sorted(p["kind"] for p in a["points"]) == ["DH", "DH", "HH", "HH"])
    hh = _points(a, "HH")
    dh = _points(a, "DH")
    text = (f"{len(a['curves'])} curves ({', '.join(k + ' ' + m for k, m in kinds)}); HH "
            + ", ".join(f"({p['V']:.2f}, {p['Fz'] / 1e3:.1f} kN)" for p in hh) + "; DH "
            + ", ".join(f"({p['V']:.2f}, {p['Fz'] / 1e3:.1f} kN)" for p in dh))
    return ok, text


def _fig6a_scale(r: Results) -> tuple[Any, str]:
    a = _curve(r["fig6a"], "hopf", "torsional")
    b = _curve(r["fig3"], "hopf", "torsional")
    if not a or not b:
        return False, "missing Ht"
    va, fa = a[0]["V_range"][1], a[0]["Fz_range"][1] / 1e3
    vb, fb = b[0]["V_range"][1], b[0]["Fz_range"][1] / 1e3
    ok = (a[0]["closed"] and va > vb + 50 and fa > fb + 100 and va <= 300.0
          and fa <= 1000.0 and va > 250.0 and fa > 700.0)
    return ok, (f"Ht closed, to {va:.1f} m/s and {fa:.1f} kN (at φ = 9°: {vb:.1f} m/s, "
                f"{fb:.1f} kN)")


def _rake(name: str, q: str) -> Measure:
    def m(r: Results) -> tuple[Any, str]:
        d = r["fig6b"][name]
        dv = d["V_end"] - d["V_start"]
        if q == "linear":
            return bool(d["r_squared"] >= 0.99), (
                f"{d['V_start']:.3f} → {d['V_end']:.3f} m/s over {d['phi_start_deg']:.0f}–"
                f"{d['phi_end_deg']:.0f}°, {d['slope_m_s_per_deg']:+.3f} m/s per degree, "
                f"R² {d['r_squared']:.4f}")
        other = r["fig6b"]["Hmax_t"]
        if q == "barely":
            big = other["V_end"] - other["V_start"]
            ratio = abs(dv) / abs(big) if big else float("inf")
            return bool(ratio < 0.1), (f"changes by {dv:+.2f} m/s, {100 * ratio:.1f} % of "
                                       f"the change of Hmax_t ({big:+.1f} m/s)")
        return bool(d["slope_m_s_per_deg"] < 0), f"{d['slope_m_s_per_deg']:+.2f} m/s per degree"
    return m


# --------------------------------------------------------------------------- the claims
_V5 = 0.05 * 199.5  # 5 % of the V axis of Fig. 3 (0.5-200 m/s)
_F5 = 0.05 * 690.0  # 5 % of the Fz axis of Fig. 3 (10-700 kN)

CLAIMS: tuple[Claim, ...] = (
    Claim("ht150_lower", "Fig. 2(a)", "lower torsional Hopf point Ht at 150 kN", "≈ 4.6 m/s",
          4.6, 0.5, "m/s", "Hopf point of the straight-rolling branch in V (torsional mode)",
          _hopf_150("lower"), deviation=LOWER_HT_150),
    Claim("ht150_upper", "Fig. 2(a)", "upper torsional Hopf point Ht at 150 kN",
          "≈ 93.3 m/s", 93.3, 0.5, "m/s", "as above", _hopf_150("upper")),
    Claim("ht150_super", "Fig. 2(a)", "both Ht at 150 kN supercritical", "l1 < 0, l1 < 0",
          None, None, "", "first Lyapunov coefficient from exact derivatives",
          _supercritical_150),
    Claim("branch150", "Fig. 2(a)", "torsional shimmy branch joins the two Ht and is stable "
          "throughout", "stable throughout", None, None, "",
          "collocation orbit branch from Ht1, Floquet multipliers", _branch_150),
    Claim("sr500_unstable", "Fig. 2(b)", "at 500 kN straight rolling already unstable "
          "(lateral mode) below Ht", "unstable below Ht", None, None, "",
          "stability of the equilibrium branch just below Ht1", _unstable_below_500),
    Claim("ht500", "Fig. 2(b)", "first Ht at 500 kN", "≈ 4.1 m/s", 4.1, 0.3, "m/s",
          "Hopf point of the straight-rolling branch", _hopf_500("Ht1")),
    Claim("ht500_sub", "Fig. 2(b)", "first Ht at 500 kN subcritical", "l1 > 0", None, None, "",
          "first Lyapunov coefficient", _hopf_500("Ht1", "crit")),
    Claim("sl1_500", "Fig. 2(b)", "then SL (between Ht at 4.1 and Tt at 4.3 m/s)",
          "≈ 4.3 m/s", 4.3, 0.3, "m/s", "fold of the collocation orbit branch",
          _orbit_500("SL1")),
    Claim("tt1_500", "Fig. 2(b)", "then Tt: stable torsional shimmy from here", "≈ 4.3 m/s",
          4.3, 0.3, "m/s", "torus point of the orbit branch (complex multiplier pair)",
          _orbit_500("Tt1")),
    Claim("sl2_500", "Fig. 2(b)", "SL at the end of stable torsional shimmy", "≈ 133 m/s",
          133.0, 3.0, "m/s", "fold of the orbit branch", _orbit_500("SL2")),
    Claim("order500", "Fig. 2(b)", "order: Ht, SL, Tt, stable shimmy, SL, then Tt, then the "
          "second Ht", "SL → Tt → SL → Tt → Ht", None, None, "",
          "labels along the orbit branch and where it ends", _order_500),
    Claim("ht500_2_sub", "Fig. 2(b)", "the second Ht at 500 kN subcritical", "l1 > 0", None,
          None, "", "first Lyapunov coefficient", _hopf_500("Ht2", "crit")),
    Claim("fig4_above", "Fig. 4", "650 kN lies above the top of Ht", "no Ht", None, None, "",
          "Hopf points of straight rolling at 650 kN", _fig4("above")),
    Claim("fig4_isola", "Fig. 4", "isolated shimmy branch born and lost at two SL points",
          "closed, two SL", None, None, "", "isolated_branches: reached from a lower force, "
          "continued in V until it closes", _fig4("isola")),
    Claim("fig4_stable", "Fig. 4", "larger-ψ orbit of the isola stable", "stable", None, None,
          "", "multipliers of the larger-ψ orbit at 21 speeds between the SL points",
          _fig4("stable")),
    Claim("fig4_tt", "Fig. 4", "two Tt points on the unstable part", "two Tt", None, None, "",
          "torus points of the isola, on its smaller-ψ part", _fig4("tt")),
    Claim("ht_closed", "Fig. 3", "Ht is a closed curve (isola)", "closed", None, None, "",
          "two-parameter Hopf continuation returns to its start", _ht_closed),
    Claim("ht_super450", "Fig. 3", "Ht supercritical for Fz < 450 kN", "l1 < 0 below 450 kN",
          None, None, "", "lowest Fz with l1 > 0 on Ht", _ht_supercritical,
          deviation=DH_RIGHT),
    Claim("dh_left", "Fig. 3", "DH on the low-speed flank bounds the subcritical upper part",
          "450 < Fz < 550 kN", None, None, "", "where l1 changes sign on Ht", _dh("left")),
    Claim("dh_right", "Fig. 3", "DH on the high-speed flank bounds the subcritical upper part",
          "450 < Fz < 550 kN", None, None, "", "where l1 changes sign on Ht", _dh("right"),
          deviation=DH_RIGHT),
    Claim("sl_from_dh", "Fig. 3", "SL curves emerge from the two DH points", "two SL curves",
          None, None, "", "fold-of-cycles curves by shooting from each DH", _sl_from_dh),
    Claim("hl_crosses", "Fig. 3", "Hl crosses the plane from left to right", "crosses", None,
          None, "", "extent of the lateral Hopf curve in the window", _hl_crosses),
    Claim("hh1_V", "Fig. 3", "double Hopf HH1, V", "3.8 m/s", 3.8, 0.2, "m/s",
          "intersection of Ht and Hl", _hh(0, "V")),
    Claim("hh1_Fz", "Fig. 3", "double Hopf HH1, Fz", "300.0 kN", 300.0, 3.0, "kN", "as above",
          _hh(0, "Fz")),
    Claim("hh2_V", "Fig. 3", "double Hopf HH2, V", "154.9 m/s", 154.9, 0.2, "m/s", "as above",
          _hh(1, "V")),
    Claim("hh2_Fz", "Fig. 3", "double Hopf HH2, Fz", "274.9 kN", 274.9, 3.0, "kN", "as above",
          _hh(1, "Fz")),
    Claim("torus_hh", "Fig. 3", "torus curves Tt and Tl both connect the two HH points",
          "HH1–HH2, twice", None, None, "", "ends of the shooting torus curves", _torus_connect),
    Claim("tl_lower", "Fig. 3", "Tl lower, Tt higher", "Tl below Tt", None, None, "",
          "highest Fz of each torus curve", _tl_lower),
    Claim("regions", "Fig. 3", "regions: stable straight rolling, torsional, lateral shimmy, "
          "bistable", "four kinds", None, None, "",
          "region map from the curves and the rows' branch stability", _regions),
    Claim("bistable_from", "Sect. 3", "below ~300 kN only torsional shimmy; bistability above",
          "~300 kN", 300.0, _F5, "kN", "lowest Fz of the bistable region of the map",
          _bistable_low),
    Claim("torsional_only", "Sect. 3", "below ~300 kN only torsional shimmy (in the Ht isola)",
          "torsional only", None, None, "",
          "shimmy of the map below the bistable region: lateral under 5 % of the area, "
          "none at 5-140 m/s", _torsional_only_below),
    Claim("bistable_vmin", "Sect. 3", "bistability for V between ~5 ...", "~5 m/s", 5.0, _V5,
          "m/s", "lowest V of the bistable region above 300 kN", _bistable_v(0)),
    Claim("bistable_vmax", "Sect. 3", "... and ~140 m/s", "~140 m/s", 140.0, _V5, "m/s",
          "highest V of the bistable region above 300 kN", _bistable_v(1),
          deviation=BISTABLE_RIGHT),
    Claim("fig5a_f", "Fig. 5(a)", "torsional shimmy at (40 m/s, 150 kN): frequency",
          "≈ 10.6 Hz", 10.6, 0.3, "Hz", "dominant frequency, last 10 s of 20 s from ψ = 0.01",
          _series("fig5a", "f")),
    Claim("fig5a_kind", "Fig. 5(a)", "torsional shimmy (ψ large, δ* follows)", "torsional",
          None, None, "", "classification of the settled motion", _series("fig5a", "motion")),
    Claim("fig5b_f", "Fig. 5(b)", "lateral shimmy at (175 m/s, 350 kN): frequency",
          "≈ 16.1 Hz", 16.1, 0.3, "Hz", "dominant frequency, last 30 s of 60 s",
          _series("fig5b", "f")),
    Claim("fig5b_kind", "Fig. 5(b)", "lateral shimmy (δ* large, ψ small)", "lateral", None,
          None, "", "classification of the settled motion", _series("fig5b", "motion")),
    Claim("fig5c_start", "Fig. 5(c)", "at (155 m/s, 350 kN) torsional shimmy has lost "
          "stability (Tt crossed)", "unstable", None, None, "",
          "torsional orbit by collocation at exactly 155 m/s, its multipliers",
          _fig5c("unstable")),
    Claim("fig5c_both", "Fig. 5(c)", "long quasiperiodic transient with both frequencies "
          "('over several tens of seconds')", "both, tens of s", None, None, "",
          "short-time spectra (Hann, 4 s): torsional band of ψ and lateral band of δ* each "
          "≥ 1 % of the amplitude of its own settled motion, together for ≥ 20 s",
          _fig5c("both")),
    Claim("fig5c_end", "Fig. 5(c)", "ends in lateral shimmy", "lateral", None, None, "",
          "classification of 20 s more from the last state", _fig5c("end")),
    Claim("fig5c_ft", "Fig. 5(c)", "the torsional frequency of the transient",
          "torsional mode", None, None, "Hz", "1 / period of the start orbit", _fig5c("ft")),
    Claim("fig5c_fl", "Fig. 5(c)", "the lateral frequency of the transient", "lateral mode",
          None, None, "Hz", "dominant frequency of the settled end", _fig5c("fl")),
    Claim("fig5c_switch", "Fig. 5(c)", "switching time to lateral shimmy", "(not stated)",
          None, None, "s", "last window where the torsional band is the stronger",
          _fig5c("switch")),
    Claim("fig6a_same", "Fig. 6(a)", "φ = 0: the same bifurcations", "same curves and points",
          None, None, "", "kinds and modes of the curves, codimension-two points",
          _fig6a_same),
    Claim("fig6a_scale", "Fig. 6(a)", "on a larger scale (V to 300 m/s, Fz to 1000 kN)",
          "larger scale", None, None, "", "extent of the Ht isola at φ = 0 against φ = 9°",
          _fig6a_scale),
    Claim("hmin_linear", "Fig. 6(b)", "Hmin_t depends linearly on φ", "linear", None, None, "",
          "least-squares line over 0°–10°, R² ≥ 0.99", _rake("Hmin_t", "linear")),
    Claim("hmax_linear", "Fig. 6(b)", "Hmax_t depends linearly on φ", "linear", None, None, "",
          "as above", _rake("Hmax_t", "linear")),
    Claim("hmin_barely", "Fig. 6(b)", "Hmin_t barely changes", "barely", None, None, "",
          "its change under a tenth of that of Hmax_t", _rake("Hmin_t", "barely")),
    Claim("hmax_falls", "Fig. 6(b)", "Hmax_t moves to lower V as φ grows", "falls", None, None,
          "", "sign of the slope", _rake("Hmax_t", "falls")),
)
"""Every statement of the paper's results checked by ``shimmylab paper``."""


# --------------------------------------------------------------------------- rows
def _status(ok: bool | None, claim: Claim) -> str:
    if ok is None:
        return REPORTED if claim.value is None and claim.tolerance is None else FAIL
    if ok:
        return PASS
    return DEVIATION if claim.deviation else FAIL


def validation_rows(results: Results, paper_gear: bool = True) -> list[dict[str, Any]]:
    """One row per :data:`CLAIMS` entry: figure, claim, paper, ours, difference (in the
    claim's unit, for numbers), tolerance, status, how it is measured and the note of a
    documented deviation.  A claim whose stage is missing or whose measure fails is FAIL
    for the paper's gear; for another (``paper_gear`` False) the rows are comparisons."""
    rows = []
    for c in CLAIMS:
        broken = False
        try:
            ours, text = c.measure(results)
        except (KeyError, IndexError, TypeError, ValueError, StopIteration) as err:
            what = f"{err.args[0]!r} missing" if isinstance(err, KeyError) and err.args \
                else f"{type(err).__name__}: {err}"
            ours, text = None, f"not measured ({what})"
            broken = True
        ok: bool | None = False if broken else None
        diff = None
        if ok is False:
            pass
        elif isinstance(ours, (bool, np.bool_)):
            ok = bool(ours)
        elif ours is not None and c.value is not None and c.tolerance is not None:
            diff = float(ours) - c.value
            ok = bool(abs(diff) <= c.tolerance)
        elif ours is None and c.value is not None:
            ok = False
        status = FAIL if broken else _status(ok, c)
        if not paper_gear:
            status = (UNMEASURED if broken else REPORTED if status == REPORTED else
                      AGREES if status == PASS else DIFFERS)
        rows.append({
            "key": c.key, "figure": c.figure, "claim": c.statement, "paper": c.paper,
            "paper_value": c.value, "ours": text,
            "ours_value": float(ours) if isinstance(ours, (float, int, np.floating))
            and not isinstance(ours, (bool, np.bool_)) else None,
            "difference": diff, "tolerance": (f"±{c.tolerance:.3g} {c.unit}"
                                              if c.tolerance is not None else
                                              "structure" if status != REPORTED else "—"),
            "unit": c.unit, "status": status, "how": c.how,
            "note": c.deviation if status == DEVIATION else ""})
    return rows


def overall(rows: list[dict[str, Any]]) -> str:
    """``pass``, ``pass except documented discrepancies`` or ``fail``; ``comparison`` for
    the rows of another model or gear."""
    statuses = {r["status"] for r in rows}
    if statuses & {AGREES, DIFFERS, UNMEASURED}:
        return COMPARISON
    if FAIL in statuses:
        return "fail"
    return "pass except documented discrepancies" if DEVIATION in statuses else "pass"


def markdown(rows: list[dict[str, Any]], status: str, header: str = "") -> str:
    """The validation table as markdown, then each documented deviation explained."""
    lines = ["# Validation of `shimmylab paper` against Thota, Krauskopf & Lowenberg (2009)",
             "", header, "", f"**Overall: {status}.**", "",
             "| figure | claim | paper | ours | difference | tolerance | status |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        diff = f"{r['difference']:+.3g} {r['unit']}" if r["difference"] is not None else ""
        cells = [r["figure"], r["claim"], r["paper"], r["ours"], diff, r["tolerance"],
                 f"**{r['status']}**" if r["status"] != PASS else r["status"]]
        lines.append("| " + " | ".join(str(x).replace("|", "\\|") for x in cells) + " |")
    notes: dict[str, list[str]] = {}
    for r in rows:
        if r["note"]:
            notes.setdefault(r["note"], []).append(f"{r['figure']}: {r['claim']}")
    if notes:
        lines += ["", "## Documented deviations", ""]
        for note, where in notes.items():
            lines += [f"- **{'; '.join(where)}.** {note}", ""]
    lines += ["## How each value is measured", ""]
    lines += [f"- {r['figure']}, {r['claim']}: {r['how']}." for r in rows]
    return "\n".join(lines) + "\n"
