"""A crankshaft described as data: TOML file → validated frozen dataclasses (physics.md §4.1–4.3).

The file is written in the units an engine drawing (and the paper) prints — lengths in mm,
masses in kg, inertias in kg m², stiffnesses in N/m — and converted to SI once, here. Every field
is checked where it is read; a bad file raises :class:`~simulate.errors.InputError` with a
one-line message naming the field (``members[3].length_mm = -1: must be > 0``).

File layout (see ``data/crankshafts/paper_4cyl.toml`` for a complete, commented example)::

    name = "…"
    engine = "../engines/NAME.toml"      (optional: the engine file, relative to this file)
    shear_coefficient = "cowper"         (optional: "cowper", physics.md D2, or "hutchinson")
    [material]           youngs_modulus_gpa, poisson_ratio, density_kg_m3
    [sections.NAME]      shape = "circle" (diameter_mm) | "rectangle" (width_mm, thickness_mm)
    [webs]               NAME = [{section, length_mm[, elements]}, …]   journal → pin
    [[members]]          kind = "shaft": label, section, length_mm[, elements]
                         kind = "throw": label, angle_deg, web_out, pin_section, pin_length_mm,
                                         [pin_elements], web_in, [pin_end_mass_kg]
    [[lumped_masses]]    label, member, position, mass_kg[, inertia_kg_m2 = [Ixx, Iyy, Izz]]
    [[bearings]]         label, member[, position], stiffness_n_per_m = [k_y, k_z],
                         damping_n_s_per_m = [c_y, c_z] | damping_ratio + tributary_mass_kg

Members are listed from the pulley end (node 1) to the flywheel end along +X.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError
from .tomlread import Table, read_toml
from .sections import SHEAR_COEFFICIENTS, Material, SectionProperties, circle_section, rectangle_section

MM = 1e-3
SHAFT_POSITIONS = ("start", "middle", "end")
THROW_POSITIONS = ("start", "end", "pin_start", "pin_middle", "pin_end")


# ----------------------------------------------------------------------------- descriptions


@dataclass(frozen=True)
class Section:
    """A named cross-section: a circle (diameter) or a rectangle (width along e2, thickness e3)."""

    name: str
    shape: str  # "circle" | "rectangle"
    diameter_m: float | None = None
    width_m: float | None = None
    thickness_m: float | None = None

    def properties(self, material: Material, shear_coefficient: str = "cowper") -> SectionProperties:
        if self.shape == "circle":
            return circle_section(self.diameter_m, material.poisson_ratio, shear_coefficient)
        return rectangle_section(self.width_m, self.thickness_m, material.poisson_ratio, shear_coefficient)


@dataclass(frozen=True)
class Segment:
    """A straight run of equal beam elements of one section."""

    section: str
    length_m: float
    elements: int = 1


@dataclass(frozen=True)
class ShaftMember:
    """A coaxial member on the shaft axis (journal, shaft end, flange)."""

    label: str
    segment: Segment


@dataclass(frozen=True)
class Throw:
    """One crank throw: web out to the pin, the pin, web back to the axis.

    ``angle_deg`` is the pin's direction in the rotating frame, from +Y toward +Z. The webs are
    radial lines in an X = const plane (physics.md D4); ``web_out``/``web_in`` are listed from the
    journal to the pin, so ``web_in`` is traversed in reverse.
    """

    label: str
    angle_deg: float
    web_out: tuple[Segment, ...]
    pin: Segment
    web_in: tuple[Segment, ...]
    pin_end_mass_kg: float = 0.0

    @property
    def crank_radius_m(self) -> float:
        return sum(s.length_m for s in self.web_out)


@dataclass(frozen=True)
class LumpedMass:
    """A rigid attachment (pulley, flywheel, counterweight) lumped at one node."""

    label: str
    member: str
    position: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)  # about X, Y, Z


@dataclass(frozen=True)
class Bearing:
    """A main bearing: springs and dashpots on u_Y, u_Z at one node (physics.md §4.3)."""

    label: str
    member: str
    position: str
    stiffness_n_per_m: tuple[float, float]  # fixed-frame (k_yy, k_zz)
    damping_n_s_per_m: tuple[float, float]  # (c_yy, c_zz)


@dataclass(frozen=True)
class Crankshaft:
    name: str
    material: Material
    sections: tuple[Section, ...]
    members: tuple[ShaftMember | Throw, ...]
    lumped_masses: tuple[LumpedMass, ...]
    bearings: tuple[Bearing, ...]
    source: str = ""
    engine_path: Path | None = None  # the engine this crankshaft belongs to, if the file names one
    shear_coefficient: str = "cowper"  # every section's Timoshenko coefficient (sections.SHEAR_COEFFICIENTS)

    def section(self, name: str) -> Section:
        for s in self.sections:
            if s.name == name:
                return s
        raise KeyError(name)

    def member(self, label: str) -> ShaftMember | Throw:
        for m in self.members:
            if m.label == label:
                return m
        raise KeyError(label)


# ----------------------------------------------------------------------------- reading


def load_crankshaft(path: str | Path) -> Crankshaft:
    """Read and validate a crankshaft TOML file; raises InputError with a one-line message."""
    data = read_toml(path, "crankshaft file")
    return parse_crankshaft(data, str(path), Path(path).parent)


def parse_crankshaft(data: dict, where: str = "crankshaft", base_dir: Path | None = None) -> Crankshaft:
    """Validate a parsed TOML document (see the module docstring for its layout).

    ``engine`` (optional) names the engine file, relative to ``base_dir`` (the file's folder).
    """
    top = Table(data, "", where)
    name = top.text("name")
    source = top.text("source", "")
    engine = top.text("engine", "")
    engine_path = (base_dir or Path(".")) / engine if engine else None  # checked when used

    mat = top.table("material", {})
    material = Material(
        youngs_modulus_pa=mat.number("youngs_modulus_gpa", 210.0, positive=True) * 1e9,
        poisson_ratio=mat.number("poisson_ratio", 0.3, minimum=0.0, maximum=0.4999),
        density_kg_m3=mat.number("density_kg_m3", 7850.0, positive=True),
    )
    mat.done()

    shear_coefficient = top.text("shear_coefficient", "cowper", choices=SHEAR_COEFFICIENTS)
    sections = _read_sections(top.table("sections"))
    for section in sections:  # a section outside the coefficient's range fails here, by name
        try:
            section.properties(material, shear_coefficient)
        except InputError as err:
            raise InputError(f"sections.{section.name}: {err}") from None
    section_names = {s.name for s in sections}
    webs = _read_webs(top.table("webs", {}), section_names)

    members: list[ShaftMember | Throw] = []
    labels: set[str] = set()
    member_tables = top.tables("members")
    if not member_tables:
        raise InputError(f"{where}: members: at least one member is needed")
    for t in member_tables:
        member = _read_member(t, section_names, webs)
        if member.label in labels:
            raise t.fail("label", "duplicate member label")
        labels.add(member.label)
        members.append(member)

    by_label = {m.label: m for m in members}
    lumped = tuple(_read_lumped(t, by_label) for t in top.tables("lumped_masses", []))
    bearings = tuple(_read_bearing(t, by_label) for t in top.tables("bearings", []))
    for kind, items in (("lumped_masses", lumped), ("bearings", bearings)):
        seen: set[str] = set()
        for i, item in enumerate(items):
            if item.label in seen:
                raise InputError(f"{where}: {kind}[{i}].label = {item.label!r}: duplicate label")
            seen.add(item.label)
    top.done()
    return Crankshaft(name, material, sections, tuple(members), lumped, bearings, source, engine_path,
                      shear_coefficient)


def _read_sections(t: Table) -> tuple[Section, ...]:
    out = []
    for key in t.data:
        s = t.table(key)
        shape = s.text("shape", choices=("circle", "rectangle"))
        if shape == "circle":
            out.append(Section(key, shape, diameter_m=s.number("diameter_mm", positive=True) * MM))
        else:
            out.append(Section(key, shape, width_m=s.number("width_mm", positive=True) * MM,
                               thickness_m=s.number("thickness_mm", positive=True) * MM))
        s.done()
    if not out:
        raise InputError(f"{t.where}: sections: at least one section is needed")
    return tuple(out)


MAX_SEGMENT_ELEMENTS = 1000  # elements of one straight run in a file (the paper's runs have 1–4)


def _read_segment(t: Table, section_names: set[str], prefix: str = "") -> Segment:
    section = t.text(prefix + "section")
    if section not in section_names:
        raise t.fail(prefix + "section", f"no such section (defined: {', '.join(sorted(section_names))})")
    return Segment(section, t.number(prefix + "length_mm", positive=True) * MM,
                   t.integer(prefix + "elements", 1, maximum=MAX_SEGMENT_ELEMENTS))


def _read_webs(t: Table, section_names: set[str]) -> dict[str, tuple[Segment, ...]]:
    webs = {}
    for key in t.data:
        items = t.tables(key)
        if not items:
            raise t.fail(key, "a web needs at least one segment")
        segments = []
        for s in items:
            segments.append(_read_segment(s, section_names))
            s.done()
        webs[key] = tuple(segments)
    t.used.update(t.data)
    return webs


def _read_member(t: Table, section_names: set[str], webs: dict) -> ShaftMember | Throw:
    kind = t.text("kind", choices=("shaft", "throw"))
    label = t.text("label")
    if kind == "shaft":
        member = ShaftMember(label, _read_segment(t, section_names))
    else:
        def web(key: str) -> tuple[Segment, ...]:
            name = t.text(key)
            if name not in webs:
                raise t.fail(key, f"no such web (defined: {', '.join(sorted(webs)) or 'none'})")
            return webs[name]

        member = Throw(
            label=label,
            angle_deg=t.number("angle_deg", minimum=-360.0, maximum=360.0),
            web_out=web("web_out"),
            pin=_read_segment(t, section_names, "pin_"),
            web_in=web("web_in"),
            pin_end_mass_kg=t.number("pin_end_mass_kg", 0.0, minimum=0.0),
        )
        r_out = member.crank_radius_m
        r_in = sum(s.length_m for s in member.web_in)
        if abs(r_out - r_in) > 1e-9:
            raise t.fail("web_in", f"radial length {r_in / MM:g} mm differs from web_out's "
                         f"{r_out / MM:g} mm: the webs of a throw must meet the same pin")
    t.done()
    return member


def _check_position(t: Table, by_label: dict) -> tuple[str, str]:
    label = t.text("member")
    if label not in by_label:
        raise t.fail("member", f"no such member (defined: {', '.join(by_label)})")
    allowed = SHAFT_POSITIONS if isinstance(by_label[label], ShaftMember) else THROW_POSITIONS
    position = t.text("position", "middle" if "middle" in allowed else "pin_middle", choices=allowed)
    return label, position


def _read_lumped(t: Table, by_label: dict) -> LumpedMass:
    label = t.text("label")
    member, position = _check_position(t, by_label)
    item = LumpedMass(label, member, position, t.number("mass_kg", minimum=0.0),
                      t.numbers("inertia_kg_m2", 3, (0.0, 0.0, 0.0), minimum=0.0))
    t.done()
    return item


def _read_bearing(t: Table, by_label: dict) -> Bearing:
    label = t.text("label")
    member, position = _check_position(t, by_label)
    stiffness = t.numbers("stiffness_n_per_m", 2, positive=True)
    if t.has("damping_n_s_per_m"):
        if t.has("damping_ratio") or t.has("tributary_mass_kg"):
            raise t.fail("damping_n_s_per_m", "give either damping_n_s_per_m or "
                         "damping_ratio with tributary_mass_kg, not both")
        damping = t.numbers("damping_n_s_per_m", 2, minimum=0.0)
    else:
        # physics.md D12: c = 2 ζ_b sqrt(k m_b) per direction.
        zeta = t.number("damping_ratio", 0.0, minimum=0.0)
        mass = t.number("tributary_mass_kg", 0.0, minimum=0.0)
        damping = tuple(2.0 * zeta * math.sqrt(k * mass) for k in stiffness)
    t.done()
    return Bearing(label, member, position, stiffness, damping)
