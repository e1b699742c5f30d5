# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The model's variants as data (docs/model.md, "Variants"): the switches
the equations read, and what the validation needs to show and judge each.

A variant is one record here. ``StripModel`` reads its switches (the stall
test of Eqs. 23-24 and the resolution of the attached-flow forces of
Eqs. 26, 33-34); ``config`` offers its name as ``model.variant``; the
validation takes its linear-theory suction law, tolerances and plot style
from it. A third variant is a third record (and a transcription of it in
``test/spec_transcription.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType


@dataclass(frozen=True)
class Variant:
    """One variant of the model.

    Attributes:
        name: its ``model.variant`` value.
        label: a line for legends and reports.
        stall_on_flow_angle: Eqs. 23-24 test the flow angle tau at the
            quarter chord (the seed paper), or alpha' + theta_bar (DeLaurier
            1993).
        forces_on_flow_angle: the circulatory normal force, the leading-edge
            suction and the camber drag (Eqs. 26, 33-34) are resolved with
            cos(tau) and sin(tau) of the instantaneous flow (the seed paper),
            or take q and the square of the suction angle (DeLaurier 1993).
        linear_suction_law: the suction law of the variant's linear limit:
            "seed" (Eq. 33's own small-amplitude form, thrust through
            Re C(k)) or "garrick" (|C(k)|^2), see validation/theodorsen.py.
        garrick_tolerance: the plunging-plate thrust against Garrick with
            Theodorsen's exact C(k): what the single-pole C'(k) costs with
            this suction law (docs/model.md).
        okamoto_stalled_share: the stalled share of the paper's case cycle
            the validation expects (low, high).
        okamoto_uvlm_tolerance: the paper's case against the UVLM's 2-D
            extrapolation, per compared quantity.
        plot_color, plot_line: matplotlib color and line style.
    """

    name: str
    label: str
    stall_on_flow_angle: bool
    forces_on_flow_angle: bool
    linear_suction_law: str
    garrick_tolerance: float
    okamoto_stalled_share: tuple[float, float]
    okamoto_uvlm_tolerance: MappingProxyType
    plot_color: str
    plot_line: str


def _frozen(mapping: dict) -> MappingProxyType:
    return MappingProxyType(dict(mapping))


#: The variants, by name; the first is the default (the paper as written).
VARIANTS: MappingProxyType[str, Variant] = MappingProxyType({
    "seed": Variant(
        name="seed", label="the seed paper as written",
        stall_on_flow_angle=True, forces_on_flow_angle=True,
        linear_suction_law="seed",
        # Re C within 7 % of the exact Theodorsen function.
        garrick_tolerance=0.07,
        # Today 0.483: tau passes +-13 deg.
        okamoto_stalled_share=(0.43, 0.53),
        # Today -0.121, -0.354, -2.1 deg, 0.379, 0.185 (the stall clips C_L),
        # with a margin (a quarter, or the 8 deg the phase moves on the
        # coarser mesh).
        okamoto_uvlm_tolerance=_frozen({
            "mean C_T difference": 0.15, "C_L amplitude ratio - 1": 0.42,
            "C_L phase difference [deg]": 12.0, "C_L RMS difference": 0.46,
            "C_T RMS difference": 0.23}),
        plot_color="tab:red", plot_line="-"),
    "delaurier1993": Variant(
        name="delaurier1993", label="DeLaurier's 1993 suction and stall criterion",
        stall_on_flow_angle=False, forces_on_flow_angle=False,
        linear_suction_law="garrick",
        # |C|^2 within 15 % of the exact Theodorsen function.
        garrick_tolerance=0.15,
        # Never stalls: its lagged alpha' stays below +-13 deg.
        okamoto_stalled_share=(0.0, 0.02),
        # Today -0.016, -0.071, 2.3 deg, 0.077, 0.021, with a margin.
        okamoto_uvlm_tolerance=_frozen({
            "mean C_T difference": 0.03, "C_L amplitude ratio - 1": 0.10,
            "C_L phase difference [deg]": 12.0, "C_L RMS difference": 0.12,
            "C_T RMS difference": 0.04}),
        plot_color="tab:blue", plot_line="--"),
})
VARIANT_NAMES: tuple[str, ...] = tuple(VARIANTS)


def variant_of(name: str) -> Variant:
    """The record of a variant name, or a ValueError naming the valid ones."""
    try:
        return VARIANTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"variant: got {name!r}, expected one of "
                         + ", ".join(VARIANT_NAMES)) from None
