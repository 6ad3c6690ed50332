"""Model variants, all built from the same Body and Element objects.

- `rigid_base(system)`: the classic 6-DOF engine on a rigid base (every other body fixed).
- `vehicle_16dof(...)`: the paper's vehicle (engine 6, chassis 6, wheels FL, RL, RR, FR z).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from mountopt.model.system import Body, Element, System

WHEELS = ("FL", "RL", "RR", "FR")  # the paper's order (Table I)


def rigid_base(system: System, body: str = "engine") -> System:
    """Keep only `body`; elements joining it to anything else now join it to ground."""
    kept = system.body(body)
    # An element from another body to `body` has L of the opposite sign: K is the same.
    elements = [_with_ends(e, body, None) for e in system.elements if body in (e.body_a, e.body_b)]
    return System((kept,), tuple(elements), f"{system.name} (rigid base)", system.meta)


def _with_ends(e: Element, a: str, b: str | None) -> Element:
    return Element(e.name, a, b, e.point, e.rates, e.angles, e.damping, e.loss_factor, e.kind)


def vehicle_16dof(
    engine: Body,
    mounts: Sequence[Element],
    chassis: Body,
    wheel_mass: Mapping[str, float],
    wheel_points: Mapping[str, tuple[float, float, float]],
    suspension_rates: Mapping[str, tuple[float, float, float]],
    tyre_rates: Mapping[str, float],
    name: str = "vehicle_16dof",
) -> System:
    """Engine on mounts on a chassis, on four suspension springs and four z-only wheels.

    A wheel has z only, so the x and y rates of its suspension element act between the chassis
    and ground: they are the horizontal compliance (suspension bushes in series with the tyre)
    that gives the chassis its fore-aft, lateral and yaw modes (the paper's Table II).
    """
    bodies = [engine, chassis]
    elements = list(mounts)
    for w in WHEELS:
        wname = f"wheel_{w}"
        p = wheel_points[w]
        bodies.append(Body(wname, wheel_mass[w], p, ((1, 0, 0), (0, 1, 0), (0, 0, 1)), ("z",)))
        elements.append(Element(f"suspension_{w}", chassis.name, wname, p, suspension_rates[w],
                                kind="suspension"))
        elements.append(Element(f"tyre_{w}", wname, None, p, (1.0, 1.0, tyre_rates[w]),
                                kind="tyre"))
    return System(tuple(bodies), tuple(elements), name)
