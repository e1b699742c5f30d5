"""The aircraft beyond the wings: body drag, and the wings' thrust against it."""

from __future__ import annotations

from orni_aero.aero.model import CycleResult
from orni_aero.config import Config


def body_drag(cfg: Config, airspeed: float) -> float:
    """Drag of the body without wings, 0.5*rho*U^2*CdA [N]."""
    return 0.5 * cfg.air.density_kg_m3 * airspeed**2 * cfg.body.drag_area_m2


def performance(cfg: Config, result: CycleResult, airspeed: float) -> dict[str, float]:
    """The cycle summary plus the body drag and thrust-to-drag ratio T/D."""
    out = result.summary()
    drag = body_drag(cfg, airspeed)
    out["body_drag_n"] = drag
    out["thrust_to_drag"] = result.thrust / drag if drag > 0 else float("nan")
    return out
