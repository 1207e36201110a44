"""Independent 3D solid check of the crack element: gmsh meshes, CalculiX solves (issue: solid FE).

Nothing here is crankcrack's own physics: gmsh (PyPI wheel) builds and meshes the geometry with
quadratic tetrahedra, CalculiX (``ccx``, Debian package ``calculix-ccx``) extracts the natural
frequencies. The crack is a thin slot (default 0.3 mm) at 45° to the cross-section, through the
whole width. Each cracked model is solved twice on the *same* mesh — once with the slot's
material removed, once with it kept — so that the frequency drop is free of the mesh's own error.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .sections import Material

# gmsh's 10-node tetrahedron numbers its last two edge nodes (3-2, 3-1) the other way round from
# CalculiX/Abaqus C3D10 (1-3, 2-3, 0-based).
GMSH_TO_C3D10 = [0, 1, 2, 3, 4, 5, 6, 7, 9, 8]


@dataclass(frozen=True)
class SolidMesh:
    """Mesh sizes (m): far field, at the slot tip, along the slot faces; slot width; and the
    grading at the re-entrant edges where round shafts meet webs (``edge_ratio``: the mesh is
    ``edge_ratio`` times finer on those edges, growing to the far size within ``edge_reach``
    far sizes; 1 = no grading).

    Why grade there: a 270° re-entrant edge is a stress singularity (r^(λ−1), λ ≈ 0.54), so with a
    uniform mesh the stored energy — and each frequency — converges only like h^(2λ) ≈ h^1.1,
    and the single-cylinder solid moved 0.33–0.69% per 1.41× refinement. Sizes graded toward the
    edge by a fixed ratio divide that error by ≈ ratio^(2λ) at the cost of the thin tubes around
    the edges. Bars have no such edges and are not affected."""

    size_m: float = 0.010
    tip_size_m: float = 0.0004
    face_size_m: float = 0.0016
    slot_width_m: float = 0.3e-3
    edge_ratio: float = 1.0
    edge_reach: float = 2.0

    def refined(self, factor: float) -> "SolidMesh":
        return SolidMesh(self.size_m / factor, self.tip_size_m / factor, self.face_size_m / factor,
                         self.slot_width_m, self.edge_ratio, self.edge_reach)

    def key(self) -> list[float]:
        """The cache key's mesh part (ungraded meshes keep the key they had before grading existed)."""
        sizes = [self.size_m, self.tip_size_m, self.face_size_m, self.slot_width_m]
        return sizes if self.edge_ratio == 1.0 else sizes + [self.edge_ratio, self.edge_reach]

    def tag(self) -> str:
        """File-name part: far size, and the grading where there is one."""
        graded = "" if self.edge_ratio == 1.0 else f"_e{self.edge_ratio:g}x{self.edge_reach:g}"
        return f"h{self.size_m * 1e3:.2f}mm{graded}"


@dataclass(frozen=True, eq=False)
class SolidModes:
    frequencies_hz: np.ndarray  # elastic modes, ascending (rigid modes dropped)
    kinds: list[str]  # "axial" | "torsion" | "bending_xz" | "bending_xy"
    n_nodes: int


def ccx_available() -> str | None:
    return shutil.which("ccx")


def require_tools() -> None:
    if ccx_available() is None:
        raise InputError("validate-crack: CalculiX 'ccx' not found (apt-get install calculix-ccx)")
    try:
        import gmsh  # noqa: F401
    except ImportError:
        raise InputError("validate-crack: the gmsh Python package is missing (pip install gmsh)") from None


def _bar_with_slot(length_m, width_m, thickness_m, depth_ratio, mesh: SolidMesh, angle_deg=45.0):
    """Mesh a bar along X (width along Y, thickness along Z) with a slot from the face z = −h/2
    at mid-length, diving toward +x. Returns (coords, tets, bar_volume_tets_mask)."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("bar")
        occ = gmsh.model.occ
        lx, w, h = length_m, width_m, thickness_m
        bar = occ.addBox(0, -w / 2, -h / 2, lx, w, h)
        phi = math.radians(angle_deg)
        alpha = depth_ratio * h
        slot_tag = None
        if alpha > 0:
            t = mesh.slot_width_m
            # Slot frame: x across the slot, y along the width, z along the depth; tilt by φ.
            slot = occ.addBox(-t / 2, -w / 2, -t, t, w, alpha + t)
            occ.rotate([(3, slot)], 0, 0, 0, 0, 1, 0, phi)
            occ.translate([(3, slot)], lx / 2, 0, -h / 2)
            keep = occ.addBox(0, -w / 2, -h / 2, lx, w, h)
            inside, _ = occ.intersect([(3, slot)], [(3, keep)])
            pieces, mapping = occ.fragment([(3, bar)], inside)
            occ.synchronize()
            slot_vols = {v for _, v in mapping[1]}
            bar_vols = [v for _, v in pieces if v not in slot_vols]
            slot_tag = sorted(slot_vols)
        else:
            occ.synchronize()
            bar_vols = [bar]
        tip = None
        if slot_tag:
            tip = (np.array([lx / 2 + alpha * math.sin(phi), 0.0, -h / 2 + alpha * math.cos(phi)]),
                   np.array([0.0, 1.0, 0.0]))
        return _mesh_volumes(bar_vols, slot_tag or [], tip, mesh)
    finally:
        gmsh.finalize()


def _mesh_volumes(body_vols, slot_vols, tip, mesh: SolidMesh):
    """Mesh the synchronized OCC model with quadratic tetrahedra, fine at the slot.

    ``tip`` = (a point on the slot's tip line, its direction), or None without a slot.
    Returns (coords, C3D10 connectivity, mask of the tets outside the slot).
    """
    import gmsh

    occ = gmsh.model.occ
    if slot_vols:
        point, direction = tip
        faces = set()
        for v in slot_vols:
            faces.update(f for _, f in gmsh.model.getBoundary([(3, v)], oriented=False))

        def off_tip_line(f):
            d = np.array(occ.getCenterOfMass(2, f)) - point
            return np.linalg.norm(d - (d @ direction) * direction)

        tip_faces = [f for f in faces if off_tip_line(f) < 2 * mesh.slot_width_m]
    field = gmsh.model.mesh.field
    sizes = []  # Threshold fields; the mesh size is their minimum

    def size_near(tag: int, entities: str, near, size_min: float, dist_min: float, dist_max: float,
                  sampling: int):
        """Mesh size size_min within dist_min of the faces or curves, growing to the far size."""
        field.add("Distance", tag)
        field.setNumbers(tag, entities, list(near))
        field.setNumber(tag, "Sampling", sampling)
        field.add("Threshold", tag + 1)
        field.setNumber(tag + 1, "InField", tag)
        for name, value in (("SizeMin", size_min), ("SizeMax", mesh.size_m),
                            ("DistMin", dist_min), ("DistMax", dist_max)):
            field.setNumber(tag + 1, name, value)
        sizes.append(tag + 1)

    if slot_vols:
        size_near(1, "FacesList", tip_faces, mesh.tip_size_m, 0.5 * mesh.tip_size_m, 0.8 * mesh.size_m, 200)
        size_near(3, "FacesList", sorted(faces), mesh.face_size_m, 0.1 * mesh.size_m, 1.2 * mesh.size_m, 100)
    if mesh.edge_ratio > 1.0:
        edges = reentrant_edges(body_vols)
        if edges:
            size_near(5, "CurvesList", edges, mesh.size_m / mesh.edge_ratio, 0.0,
                      mesh.edge_reach * mesh.size_m, 400)
    if sizes:
        field.add("Min", 9)
        field.setNumbers(9, "FieldsList", sizes)
        field.setAsBackgroundMesh(9)
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeMax", mesh.size_m)
    gmsh.option.setNumber("Mesh.ElementOrder", 2)
    gmsh.option.setNumber("Mesh.HighOrderOptimize", 0)
    gmsh.model.mesh.generate(3)
    body = set(body_vols)
    volumes = list(body_vols) + list(slot_vols)
    coords, blocks = c3d10_mesh(volumes)
    in_body = [np.full(block.shape[0], v in body) for v, block in zip(volumes, blocks)]
    return coords, np.vstack(blocks), np.concatenate(in_body)


def c3d10_mesh(volumes=None) -> tuple[np.ndarray, list[np.ndarray]]:
    """The generated gmsh model's node coordinates (n, 3) and, per volume of ``volumes`` (None:
    the whole model as one), its 10-node tetrahedra as 0-based C3D10 connectivity (m, 10)."""
    import gmsh

    tags, xyz, _ = gmsh.model.mesh.getNodes()
    index = np.zeros(int(tags.max()) + 1, int)
    index[tags.astype(int)] = np.arange(tags.size)
    blocks = []
    for v in ([-1] if volumes is None else volumes):
        types, _, nodes = gmsh.model.mesh.getElements(3, v)
        quadratic = [enodes for etype, enodes in zip(types, nodes) if etype == 11]  # 10-node tetrahedra
        blocks.append(np.vstack([index[enodes.astype(int)].reshape(-1, 10)[:, GMSH_TO_C3D10]
                                 for enodes in quadratic]) if quadratic else np.zeros((0, 10), int))
    return xyz.reshape(-1, 3), blocks


def reentrant_edges(volumes) -> list[int]:
    """The curves where a round shaft or pin meets a web: the circles and B-splines of the body.

    Box edges are straight (convex, no singularity); a cylinder's circle or its intersection
    with a web face is curved and, except at the crankshaft's two free ends, re-entrant (the two
    free-end circles are refined too: harmless, and cheaper than telling them apart)."""
    import gmsh

    curves = set()
    for v in volumes:
        for _, f in gmsh.model.getBoundary([(3, v)], oriented=False):
            for _, c in gmsh.model.getBoundary([(2, f)], oriented=False):
                if gmsh.model.getType(1, abs(c)) in ("Circle", "Ellipse", "BSpline"):
                    curves.add(abs(c))
    return sorted(curves)


def _frame_transform(origin, e1, e2, e3) -> list[float]:
    """gmsh's 3×4 affine matrix (row-major) taking local (x', y', z') to origin + x'e1 + y'e2 + z'e3."""
    r = np.column_stack([e1, e2, e3])
    return [*r[0], origin[0], *r[1], origin[1], *r[2], origin[2]]


def _crankshaft_with_slot(beam_mesh, site, depth_ratio: float, mesh: SolidMesh,
                          mouth_offset_m: float = 0.0, angle_deg: float = 45.0):
    """Mesh a solid crankshaft built from the beam model's own elements, with a slot in one web.

    Shafts and pins are cylinders (or boxes, for rectangular sections) between their end nodes;
    each web element is a box along its radial line, width along e2, thickness along e3. A web
    element that meets a journal is extended back past the axis by the journal's radius, one that
    meets the pin forward by the pin's radius, so that both are wholly seated in the web (the
    beam model's webs end on the axes). The slot's mouth sits on the face z' = s_f h/2 at the
    site's cracked end, moved ``mouth_offset_m`` into the element (off a section step), and it
    leans by the site's s_l, through the whole width.
    """
    import gmsh

    crank = beam_mesh.crankshaft
    xyz = beam_mesh.coordinates_m
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("crankshaft")
        occ = gmsh.model.occ
        parts, web_box = [], None
        radius_at = {}  # node → radius of a round shaft or pin ending there
        for el in beam_mesh.elements:
            sec = crank.section(el.section)
            if el.role != "web" and sec.shape == "circle":
                for node in (el.nodes[0], el.nodes[2]):
                    radius_at[node] = max(radius_at.get(node, 0.0), sec.diameter_m / 2)
        for el in beam_mesh.elements:
            sec = crank.section(el.section)
            a, b = xyz[el.nodes[0] - 1], xyz[el.nodes[2] - 1]
            e1, e2, e3 = el.rotation
            if el.role == "web":
                back = radius_at.get(el.nodes[0], 0.0)
                ahead = radius_at.get(el.nodes[2], 0.0)
                box = occ.addBox(-back, -sec.width_m / 2, -sec.thickness_m / 2,
                                 el.length_m + back + ahead, sec.width_m, sec.thickness_m)
                occ.affineTransform([(3, box)], _frame_transform(a, e1, e2, e3))
                parts.append(box)
                if el is site.element:
                    web_box = occ.copy([(3, box)])[0][1]
            elif sec.shape == "circle":
                parts.append(occ.addCylinder(*a, *(b - a), sec.diameter_m / 2))
            else:
                box = occ.addBox(0, -sec.width_m / 2, -sec.thickness_m / 2, el.length_m, sec.width_m,
                                 sec.thickness_m)
                occ.affineTransform([(3, box)], _frame_transform(a, e1, e2, e3))
                parts.append(box)
        body, _ = occ.fuse([(3, parts[0])], [(3, p) for p in parts[1:]])
        w, h = site.width_m, site.thickness_m
        phi = math.radians(angle_deg)
        alpha = depth_ratio * h
        e1, e2, e3 = site.element.rotation
        inward = 1.0 if site.cracked_end == "i" else -1.0
        mouth = xyz[site.cracked_node - 1] + inward * mouth_offset_m * e1 + site.mouth_sign * h / 2 * e3
        sl, sf = site.lean_sign, site.mouth_sign
        depth_dir = sl * math.sin(phi) * e1 - sf * math.cos(phi) * e3  # into the web, §3.1
        across = math.cos(phi) * e1 + sl * sf * math.sin(phi) * e3
        if np.linalg.det(np.column_stack([across, e2, depth_dir])) < 0:
            across = -across
        slot_vols, tip = [], None
        if alpha > 0:
            t = mesh.slot_width_m
            slot = occ.addBox(-t / 2, -w / 2, -t, t, w, alpha + t)
            occ.affineTransform([(3, slot)], _frame_transform(mouth, across, e2, depth_dir))
            inside, _ = occ.intersect([(3, slot)], [(3, web_box)])
            pieces, mapping = occ.fragment(body, inside)
            occ.synchronize()
            slot_vols = sorted({v for _, v in mapping[1]})
            body_vols = [v for _, v in pieces if v not in slot_vols]
            tip = (mouth + alpha * depth_dir, e2)
        else:
            if web_box is not None:
                occ.remove([(3, web_box)], recursive=True)
            occ.synchronize()
            body_vols = [v for _, v in body]
        return _mesh_volumes(body_vols, slot_vols, tip, mesh)
    finally:
        gmsh.finalize()


def _write_ccx(path: Path, coords, tets, material: Material, n_modes: int, end_nodes) -> None:
    used = np.unique(tets)
    with open(path, "w") as f:
        f.write("*HEADING\ncrankcrack solid check\n*NODE\n")
        for i in used:
            x, y, z = coords[i]
            f.write(f"{i + 1},{x:.12g},{y:.12g},{z:.12g}\n")
        f.write("*ELEMENT, TYPE=C3D10, ELSET=SOLID\n")
        for k, t in enumerate(tets, start=1):
            f.write(f"{k}," + ",".join(str(n + 1) for n in t) + "\n")
        f.write("*NSET, NSET=ENDS\n")
        ends = [n for n in end_nodes if n in set(used)]
        for i in range(0, len(ends), 12):
            f.write(",".join(str(n + 1) for n in ends[i:i + 12]) + "\n")
        f.write(f"*MATERIAL, NAME=STEEL\n*ELASTIC\n{material.youngs_modulus_pa:.8g},{material.poisson_ratio}\n"
                f"*DENSITY\n{material.density_kg_m3}\n*SOLID SECTION, ELSET=SOLID, MATERIAL=STEEL\n"
                f"*STEP\n*FREQUENCY\n{n_modes + 6}\n*NODE PRINT, NSET=ENDS\nU\n*END STEP\n")


def _parse_dat(path: Path, n_total: int):
    text = path.read_text()
    block = text.split("E I G E N V A L U E   O U T P U T")[1].split("P A R T I C I P A T I O N")[0]
    freqs = []
    for line in block.splitlines():
        parts = line.split()
        if len(parts) == 5 and parts[0].isdigit():
            freqs.append(float(parts[3]))
    sections = re.split(r"displacements \(vx,vy,vz\) for set ENDS", text)[1:]
    disp = []
    for sec in sections[:n_total]:
        rows = [line.split() for line in sec.splitlines()[1:]]
        rows = [r for r in rows if len(r) == 4 and r[0].isdigit()]
        disp.append({int(r[0]) - 1: np.array([float(v) for v in r[1:]]) for r in rows})
    return np.array(freqs), disp


def classify_end_motion(coords: np.ndarray, disp: dict[int, np.ndarray], length_m: float) -> str:
    """Kind of a free–free mode from the rigid motion of the two end faces.

    Each end face's nodal displacements are projected on the six rigid fields of the face; the
    energy in u_x (axial), rotation about x (torsion), u_z with rotation about y (bending in x–z)
    and u_y with rotation about z (bending in x–y) decides.
    """
    groups = {"axial": 0.0, "torsion": 0.0, "bending_xz": 0.0, "bending_xy": 0.0}
    for at_end in (0.0, length_m):
        nodes = [n for n in disp if abs(coords[n, 0] - at_end) < 1e-9]
        if not nodes:
            continue
        p = coords[nodes] - coords[nodes].mean(axis=0)
        u = np.array([disp[n] for n in nodes])
        y, z = p[:, 1], p[:, 2]
        one, zero = np.ones_like(y), np.zeros_like(y)
        fields = {  # rigid fields of a face normal to x
            "ux": (one, zero, zero), "uy": (zero, one, zero), "uz": (zero, zero, one),
            "rx": (zero, -z, y), "ry": (z, zero, zero), "rz": (-y, zero, zero),
        }
        basis = np.array([np.concatenate(f) for f in fields.values()]).T
        coef, *_ = np.linalg.lstsq(basis, u.T.reshape(-1), rcond=None)
        energy = {k: float(np.sum((basis[:, i] * coef[i]) ** 2)) for i, k in enumerate(fields)}
        groups["axial"] += energy["ux"]
        groups["torsion"] += energy["rx"]
        groups["bending_xz"] += energy["uz"] + energy["ry"]
        groups["bending_xy"] += energy["uy"] + energy["rz"]
    return max(groups, key=groups.get)


def solid_bar_modes(length_m: float, width_m: float, thickness_m: float, depth_ratio: float,
                    material: Material, mesh: SolidMesh = SolidMesh(), n_modes: int = 10,
                    workdir: str | Path = "validate-crack", threads: int | None = None,
                    angle_deg: float = 45.0) -> tuple[SolidModes, SolidModes]:
    """(cracked, uncracked-on-the-same-mesh) free–free modes of a slotted bar, the slot at
    ``angle_deg`` to the cross-section (45° the paper's; 0° a perpendicular crack)."""
    require_tools()
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    key = dict(length_m=length_m, width_m=width_m, thickness_m=thickness_m, depth_ratio=depth_ratio,
               material=[material.youngs_modulus_pa, material.poisson_ratio, material.density_kg_m3],
               mesh=mesh.key(), n_modes=n_modes)
    angle_tag = ""
    if angle_deg != 45.0:  # the 45° solves keep the key and name they had before angles existed
        key["angle_deg"] = angle_deg
        angle_tag = f"_phi{angle_deg:g}"
    cache = workdir / (f"bar_{length_m * 1e3:g}x{width_m * 1e3:g}x{thickness_m * 1e3:g}_a{depth_ratio:.3f}"
                       f"{angle_tag}_{mesh.tag()}.json")
    cached = _load_cached(cache, key)
    if cached is not None:
        return cached
    coords, tets, in_bar = _bar_with_slot(length_m, width_m, thickness_m, depth_ratio, mesh, angle_deg)
    out = _solve_cracked_and_intact(workdir, f"bar_a{depth_ratio:.3f}{angle_tag}", mesh, coords, tets, in_bar,
                                    material, n_modes, length_m, threads)
    result = (out[0], out[-1])
    _save_cached(cache, key, result)
    return result


def _load_cached(cache: Path, key: dict):
    if cache.exists():  # a solve costs minutes: reuse one made with exactly these inputs
        saved = json.loads(cache.read_text())
        if saved.get("key") == key:
            return tuple(SolidModes(np.array(m["frequencies_hz"]), m["kinds"], m["n_nodes"])
                         for m in saved["modes"])
    return None


def _save_cached(cache: Path, key: dict, result) -> None:
    tmp = cache.with_suffix(".tmp")
    tmp.write_text(json.dumps({"key": key, "modes": [
        {"frequencies_hz": m.frequencies_hz.tolist(), "kinds": m.kinds, "n_nodes": m.n_nodes} for m in result]}))
    os.replace(tmp, cache)


def _solve_cracked_and_intact(workdir: Path, stem: str, mesh: SolidMesh, coords, tets, in_body,
                              material: Material, n_modes: int, length_m: float, threads) -> list[SolidModes]:
    """CalculiX free–free modes with the slot removed and kept (same mesh); kinds from the ends
    x = 0 and x = length_m."""
    ends = np.flatnonzero((coords[:, 0] < 1e-9) | (coords[:, 0] > length_m - 1e-9))
    out = []
    variants = [("cracked", in_body), ("intact", np.ones_like(in_body))] if not in_body.all() else \
        [("intact", in_body)]
    for name, mask in variants:
        run = f"{stem}_{name}_{mesh.tag()}"
        _write_ccx(workdir / f"{run}.inp", coords, tets[mask], material, n_modes, ends)
        env = dict(os.environ, OMP_NUM_THREADS=str(threads or os.cpu_count() or 1))
        proc = subprocess.run(["ccx", "-i", run], cwd=workdir, capture_output=True, text=True, env=env)
        dat = workdir / f"{run}.dat"
        if proc.returncode != 0 or not dat.exists() or "E I G E N" not in dat.read_text():
            tail = (proc.stdout + proc.stderr).strip().splitlines()[-3:]
            raise RuntimeError(f"CalculiX failed on {run}: {' | '.join(tail)}")
        freqs, disp = _parse_dat(dat, n_modes + 6)
        elastic = [i for i, f in enumerate(freqs) if f > 1.0]
        kinds = [classify_end_motion(coords, disp[i], length_m) for i in elastic]
        out.append(SolidModes(freqs[elastic], kinds, int(np.unique(tets[mask]).size)))
    return out


def solid_crankshaft_modes(beam_mesh, site, depth_ratio: float, mesh: SolidMesh = SolidMesh(),
                           mouth_offset_m: float = 0.0, n_modes: int = 12,
                           workdir: str | Path = "validate-crack", threads: int | None = None
                           ) -> tuple[SolidModes, SolidModes]:
    """(cracked, uncracked-on-the-same-mesh) free–free modes of the solid crankshaft that
    :func:`_crankshaft_with_slot` builds from ``beam_mesh``, crack in ``site``'s web element."""
    require_tools()
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    crank = beam_mesh.crankshaft
    xyz = beam_mesh.coordinates_m
    if abs(xyz[:, 0].min()) > 1e-12:
        raise ValueError("the crankshaft's first node must be at x = 0")
    length_m = float(xyz[:, 0].max())
    material = crank.material
    key = dict(crankshaft=crank.name, element=site.element.number, cracked_end=site.cracked_end,
               mouth_sign=site.mouth_sign, lean_sign=site.lean_sign, mouth_offset_m=mouth_offset_m,
               depth_ratio=depth_ratio, nodes=np.round(xyz, 9).tolist(),
               material=[material.youngs_modulus_pa, material.poisson_ratio, material.density_kg_m3],
               mesh=mesh.key(), n_modes=n_modes)
    stem = f"crank_e{site.element.number}_a{depth_ratio:.3f}"
    cache = workdir / f"{stem}_{mesh.tag()}.json"
    cached = _load_cached(cache, key)
    if cached is not None:
        return cached
    coords, tets, in_body = _crankshaft_with_slot(beam_mesh, site, depth_ratio, mesh, mouth_offset_m)
    out = _solve_cracked_and_intact(workdir, stem, mesh, coords, tets, in_body, material, n_modes,
                                    length_m, threads)
    result = (out[0], out[-1])
    _save_cached(cache, key, result)
    return result
