"""Manufacturing and assembly scatter applied to a crankshaft description (dataset nuisances).

Pure functions: a :class:`~simulate.crankshaft.Crankshaft` and factors in, a new crankshaft out.
The dataset protocols (``data/configs/*.toml``, issue 6) draw the factors; here they only act:

* main-bearing stiffness and dashpot scatter, bearing by bearing (physics.md §4.3);
* section tolerances per throw — web width, web thickness, pin diameter — so the crank's mirror
  symmetry is not perfect. Each throw gets its own copies of the sections it uses (named
  ``"<section>@<throw label>"``), so scaling one throw leaves the others alone.
"""

from __future__ import annotations

import dataclasses

from .crankshaft import Crankshaft, Segment, Throw
from .errors import InputError


def with_bearing_scatter(crank: Crankshaft, stiffness_factors, damping_factor: float = 1.0) -> Crankshaft:
    """Scale bearing i's stiffness (both directions) by ``stiffness_factors[i]`` and every
    bearing's dashpots by ``damping_factor``."""
    factors = list(stiffness_factors)
    if len(factors) != len(crank.bearings):
        raise InputError(f"bearing stiffness factors: {len(factors)} given for {len(crank.bearings)} bearings")
    if any(not f > 0 for f in factors) or not damping_factor >= 0:
        raise InputError("bearing factors must be > 0 (stiffness) and ≥ 0 (damping)")
    bearings = tuple(
        dataclasses.replace(b, stiffness_n_per_m=tuple(k * f for k in b.stiffness_n_per_m),
                            damping_n_s_per_m=tuple(c * damping_factor for c in b.damping_n_s_per_m))
        for b, f in zip(crank.bearings, factors))
    return dataclasses.replace(crank, bearings=bearings)


def throws(crank: Crankshaft) -> list[Throw]:
    return [m for m in crank.members if isinstance(m, Throw)]


def with_throw_tolerances(crank: Crankshaft, factors) -> Crankshaft:
    """Scale each throw's sections: ``factors[j] = (web width, web thickness, pin diameter)``.

    Rectangles (webs) take the first two factors, circles (the pin) the third.
    """
    shaft_throws = throws(crank)
    factors = [tuple(f) for f in factors]
    if len(factors) != len(shaft_throws) or any(len(f) != 3 or min(f) <= 0 for f in factors):
        raise InputError(f"throw tolerances: need {len(shaft_throws)} triples of factors > 0")
    sections = list(crank.sections)
    scaled: dict[str, Throw] = {}
    for throw, (width, thickness, diameter) in zip(shaft_throws, factors):
        def own(segment: Segment) -> Segment:
            base = crank.section(segment.section)
            name = f"{base.name}@{throw.label}"
            if not any(s.name == name for s in sections):
                if base.shape == "rectangle":
                    sections.append(dataclasses.replace(base, name=name, width_m=base.width_m * width,
                                                        thickness_m=base.thickness_m * thickness))
                else:
                    sections.append(dataclasses.replace(base, name=name, diameter_m=base.diameter_m * diameter))
            return dataclasses.replace(segment, section=name)

        scaled[throw.label] = dataclasses.replace(
            throw, web_out=tuple(own(s) for s in throw.web_out), pin=own(throw.pin),
            web_in=tuple(own(s) for s in throw.web_in))
    members = tuple(scaled.get(m.label, m) for m in crank.members)
    return dataclasses.replace(crank, sections=tuple(sections), members=members)
