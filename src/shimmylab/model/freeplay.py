"""The 5-state gear of Thota et al. (2009) with torsional freeplay in the torque links.

The restoring moment of the strut is zero inside a dead band |ψ| < ψ_fp and kψ (ψ ∓ ψ_fp)
outside (:class:`shimmylab.model.components.Freeplay`); everything else is eqs. (2)-(4) of
the paper.  With ψ_fp = 0 the model is :class:`~shimmylab.model.thota2009.Thota2009`
exactly, to the last bit.  Straight rolling (x = 0) lies inside the dead band for ψ_fp > 0,
where the strut has no torsional stiffness: its linear stability is that of a free castor,
the same for every ψ_fp > 0 (at 150 kN with Table 1, Hopf points at 1.07 and 101.2 m/s
against 5.61 and 93.4 m/s without play).  The moment kψ (ψ − clip(ψ, ±ψ_fp)) is homogeneous
of degree one in (ψ, ψ_fp): where the rest of the gear is nearly linear (small slip angles),
orbits near straight rolling scale with ψ_fp.  The edges of the band, ψ = ±ψ_fp, are
switching surfaces of the model (see :attr:`CompiledModel.switching
<shimmylab.model._codegen.CompiledModel.switching>`).
"""

from __future__ import annotations

import math

from shimmylab.model.thota2009 import TABLE_1, Thota2009


class Thota2009Freeplay(Thota2009):
    """Torsion + lateral bending with a torsional dead band ±ψ_fp (one parameter more)."""

    name = "thota2009_freeplay"
    description = "thota2009 with torsional freeplay ±ψ_fp in the torque links"
    parameters = (*Thota2009.parameters, "psi_fp")
    laws = {**Thota2009.laws, "restoring": "freeplay"}
    presets = {"thota2009_freeplay": {**TABLE_1, "psi_fp": math.radians(0.5)}}
