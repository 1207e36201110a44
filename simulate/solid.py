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

from .atomic import written_whole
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
    """Mesh a solid crankshaft built from the beam model's own elements, with a slot in one web
    (none where ``site`` is None or ``depth_ratio`` is 0).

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
                if site is not None and el is site.element:
                    web_box = occ.copy([(3, box)])[0][1]
            elif sec.shape == "circle":
                parts.append(occ.addCylinder(*a, *(b - a), sec.diameter_m / 2))
            else:
                box = occ.addBox(0, -sec.width_m / 2, -sec.thickness_m / 2, el.length_m, sec.width_m,
                                 sec.thickness_m)
                occ.affineTransform([(3, box)], _frame_transform(a, e1, e2, e3))
                parts.append(box)
        body, _ = occ.fuse([(3, parts[0])], [(3, p) for p in parts[1:]])
        if site is None or depth_ratio == 0.0:  # the intact solid
            if web_box is not None:
                occ.remove([(3, web_box)], recursive=True)
            occ.synchronize()
            return _mesh_volumes([v for _, v in body], [], None, mesh)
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
        t = mesh.slot_width_m
        slot = occ.addBox(-t / 2, -w / 2, -t, t, w, alpha + t)
        occ.affineTransform([(3, slot)], _frame_transform(mouth, across, e2, depth_dir))
        inside, _ = occ.intersect([(3, slot)], [(3, web_box)])
        pieces, mapping = occ.fragment(body, inside)
        occ.synchronize()
        slot_vols = sorted({v for _, v in mapping[1]})
        body_vols = [v for _, v in pieces if v not in slot_vols]
        return _mesh_volumes(body_vols, slot_vols, (mouth + alpha * depth_dir, e2), mesh)
    finally:
        gmsh.finalize()


def _write_ccx(path: Path, coords, tets, material: Material, n_modes: int, end_nodes, masses=()) -> None:
    """CalculiX input: C3D10 mesh, ``end_nodes`` printed; ``masses`` = [(tie_nodes, [(xyz, kg), …]), …]
    adds point masses (MASS elements) held with the mesh nodes ``tie_nodes`` in one *RIGID BODY."""
    used = np.unique(tets)
    with open(path, "w") as f:
        f.write("*HEADING\ncrankcrack solid check\n*NODE\n")
        for i in used:
            x, y, z = coords[i]
            f.write(f"{i + 1},{x:.12g},{y:.12g},{z:.12g}\n")
        next_node = int(coords.shape[0]) + 1
        mass_nodes = []
        for _, points in masses:
            ids = []
            for xyz, _kg in points:
                f.write(f"{next_node},{xyz[0]:.12g},{xyz[1]:.12g},{xyz[2]:.12g}\n")
                ids.append(next_node)
                next_node += 1
            mass_nodes.append(ids)
        f.write("*ELEMENT, TYPE=C3D10, ELSET=SOLID\n")
        for k, t in enumerate(tets, start=1):
            f.write(f"{k}," + ",".join(str(n + 1) for n in t) + "\n")
        element = len(tets) + 1
        for b, ((ties, points), ids) in enumerate(zip(masses, mass_nodes)):
            for p, ((_, kg), node) in enumerate(zip(points, ids)):
                f.write(f"*ELEMENT, TYPE=MASS, ELSET=PM{b}_{p}\n{element},{node}\n*MASS, ELSET=PM{b}_{p}\n{kg:.12g}\n")
                element += 1
            members = sorted({int(n) + 1 for n in ties}) + ids
            f.write(f"*NSET, NSET=RB{b}\n")
            for i in range(0, len(members), 12):
                f.write(",".join(str(n) for n in members[i:i + 12]) + "\n")
            f.write(f"*RIGID BODY, NSET=RB{b}, REF NODE={ids[0]}\n")
        f.write("*NSET, NSET=ENDS\n")
        kept = set(used.tolist())
        ends = [n for n in end_nodes if n in kept]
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


def _crankshaft_solve_key(beam_mesh, mesh: SolidMesh, n_modes: int, **fields) -> dict:
    """The cache key of a crankshaft solid solve: the geometry (node coordinates), material, mesh
    and mode count, and whatever else ``fields`` names (the crack, the masses)."""
    material = beam_mesh.crankshaft.material
    return dict(crankshaft=beam_mesh.crankshaft.name, nodes=np.round(beam_mesh.coordinates_m, 9).tolist(),
                material=[material.youngs_modulus_pa, material.poisson_ratio, material.density_kg_m3],
                mesh=mesh.key(), n_modes=n_modes, **fields)


def _load_cached(cache: Path, key: dict):
    if cache.exists():  # a solve costs minutes: reuse one made with exactly these inputs
        saved = json.loads(cache.read_text())
        if saved.get("key") == key:
            return tuple(SolidModes(np.array(m["frequencies_hz"]), m["kinds"], m["n_nodes"])
                         for m in saved["modes"])
    return None


def _save_cached(cache: Path, key: dict, result) -> None:
    with written_whole(cache) as partial:
        partial.write_text(json.dumps({"key": key, "modes": [
            {"frequencies_hz": m.frequencies_hz.tolist(), "kinds": m.kinds, "n_nodes": m.n_nodes} for m in result]}))


def _run_ccx_modes(workdir: Path, run: str, coords, tets, material: Material, n_modes: int, print_nodes,
                   threads, masses=()) -> tuple[np.ndarray, list[dict[int, np.ndarray]]]:
    """One CalculiX free–free *FREQUENCY step (n_modes + the 6 rigid ones): frequencies (Hz) and,
    per mode, the displacements of ``print_nodes`` (0-based node → (3,)); ``masses`` as
    :func:`_write_ccx` takes them."""
    _write_ccx(workdir / f"{run}.inp", coords, tets, material, n_modes, print_nodes, masses)
    env = dict(os.environ, OMP_NUM_THREADS=str(threads or os.cpu_count() or 1))
    proc = subprocess.run(["ccx", "-i", run], cwd=workdir, capture_output=True, text=True, env=env)
    dat = workdir / f"{run}.dat"
    if proc.returncode != 0 or not dat.exists() or "E I G E N" not in dat.read_text():
        tail = (proc.stdout + proc.stderr).strip().splitlines()[-3:]
        raise RuntimeError(f"CalculiX failed on {run}: {' | '.join(tail)}")
    return _parse_dat(dat, n_modes + 6)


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
        freqs, disp = _run_ccx_modes(workdir, run, coords, tets[mask], material, n_modes, ends, threads)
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
    key = _crankshaft_solve_key(beam_mesh, mesh, n_modes, element=site.element.number, cracked_end=site.cracked_end,
                                mouth_sign=site.mouth_sign, lean_sign=site.lean_sign, mouth_offset_m=mouth_offset_m,
                                depth_ratio=depth_ratio)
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


# ----------------------------------------------------------------------------- mode shapes on the beam's nodes


@dataclass(frozen=True, eq=False)
class SolidSectionModes:
    """Free–free elastic modes of a solid, each read as the rigid motion of the material around
    each of a beam model's nodes — the beam's own six dofs, so the two can be paired by MAC."""

    frequencies_hz: np.ndarray  # (n,) ascending, rigid modes dropped
    motions: np.ndarray  # (n, n_points, 6): u_x, u_y, u_z (m), θ_x, θ_y, θ_z (rad), global axes
    misfit: np.ndarray  # (n, n_points): |residual| / |u| of that rigid fit (0: the material moves rigidly there)
    n_nodes: int


def rigid_motion_fit(points: np.ndarray, displacements: np.ndarray, centre: np.ndarray
                     ) -> tuple[np.ndarray, float]:
    """Least-squares rigid motion u_i ≈ t + θ × (x_i − c) of points (k, 3) moving by (k, 3).

    Returns ([t, θ] (6,), |residual| / |u|). Exact for a rigid field (a test); needs at least
    three points off one line."""
    r = np.asarray(points, float) - np.asarray(centre, float)
    u = np.asarray(displacements, float).reshape(-1)
    a = np.zeros((3 * r.shape[0], 6))
    a[:, :3] = np.tile(np.eye(3), (r.shape[0], 1))
    # θ × r = −[r]× θ, [r]× the cross-product matrix of r
    skew = np.zeros((r.shape[0], 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
    skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = r[:, 2], -r[:, 1], r[:, 0]
    a[:, 3:] = -skew.reshape(-1, 3)
    coef, *_ = np.linalg.lstsq(a, u, rcond=None)
    norm = float(np.linalg.norm(u))
    return coef, (float(np.linalg.norm(a @ coef - u)) / norm if norm > 0 else 0.0)


@dataclass(frozen=True)
class PointMass:
    """A rigid lumped mass at a point: mass and principal moments of inertia about global axes
    through the point (the beam model's lumped masses, ``crankshaft.LumpedMass``, in SI)."""

    position_m: tuple[float, float, float]
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)


def point_mass_cloud(mass: PointMass) -> list[tuple[np.ndarray, float]]:
    """Point masses (position, kg) with the same mass, centre and inertia tensor as ``mass``.

    For a solver whose point masses carry no rotary inertia: a pair m_k at ±r along each axis k
    gives I_xx = 2r²(m_y + m_z) and so on, and Σ I = 2r²M fixes r; then
    m_k = M (Σ I − 2 I_k) / (2 Σ I) ≥ 0 wherever the inertias obey I_k ≤ Σ I / 2 (every real
    body's). Without inertia, one point."""
    p = np.asarray(mass.position_m, float)
    inertia = np.asarray(mass.inertia_kg_m2, float)
    total = float(inertia.sum())
    if total == 0.0:
        return [(p, mass.mass_kg)]
    if not mass.mass_kg > 0.0 or np.any(inertia < 0.0) or np.any(2 * inertia > total * (1 + 1e-12)):
        raise InputError(f"point mass {mass.mass_kg:g} kg, inertia {inertia.tolist()}: no rigid body has "
                         "these (each moment must be ≥ 0 and at most the sum of the other two)")
    r = math.sqrt(total / (2 * mass.mass_kg))
    out = []
    for k in range(3):
        m_k = max(mass.mass_kg * (total - 2 * inertia[k]) / (2 * total), 0.0)
        if m_k > 0.0:
            out += [(p + r * np.eye(3)[k], m_k), (p - r * np.eye(3)[k], m_k)]
    return out


def solid_section_modes(coords: np.ndarray, tets: np.ndarray, material: Material, points: np.ndarray,
                        n_modes: int, workdir: Path, run: str, threads: int | None = None,
                        neighbours: int = 30, masses=()) -> SolidSectionModes:
    """CalculiX free–free modes of a C3D10 mesh, each fitted by a rigid motion around every point
    of ``points`` (m, 3) from the ``neighbours`` mesh nodes nearest to it. ``masses`` =
    [(PointMass, tie_nodes), …]: each held rigidly with those mesh nodes (0-based)."""
    from scipy.spatial import cKDTree

    used = np.unique(tets)
    tree = cKDTree(coords[used])
    _, near = tree.query(np.asarray(points, float), k=neighbours)
    near = used[near]  # (m, neighbours) 0-based mesh nodes
    clouds = [(np.asarray(ties), point_mass_cloud(pm)) for pm, ties in masses]
    freqs, disp = _run_ccx_modes(Path(workdir), run, coords, tets, material, n_modes,
                                 sorted(set(near.ravel().tolist())), threads, clouds)
    elastic = [i for i, f in enumerate(freqs) if f > 1.0]
    motions = np.zeros((len(elastic), len(points), 6))
    misfit = np.zeros((len(elastic), len(points)))
    for j, i in enumerate(elastic):
        for p, nodes in enumerate(near):
            u = np.array([disp[i][n] for n in nodes])
            motions[j, p], misfit[j, p] = rigid_motion_fit(coords[nodes], u, points[p])
    return SolidSectionModes(freqs[elastic], motions, misfit, int(used.size))


def crankshaft_point_masses(beam_mesh) -> list[PointMass]:
    """The beam model's lumped masses (pulley, flywheel) and piston–rod masses at the pin ends
    (translations only, simulate.assembly), as point masses at their nodes."""
    crank, xyz = beam_mesh.crankshaft, beam_mesh.coordinates_m
    out = [PointMass(tuple(xyz[beam_mesh.node(lump.member, lump.position) - 1]), lump.mass_kg,
                     tuple(lump.inertia_kg_m2)) for lump in crank.lumped_masses]
    for member in crank.members:
        mass = getattr(member, "pin_end_mass_kg", 0.0)
        if mass > 0.0:
            out += [PointMass(tuple(xyz[beam_mesh.node(member.label, pos) - 1]), mass)
                    for pos in ("pin_start", "pin_end")]
    return out


def _mass_ties(coords, used, mass: PointMass, neighbours: int, face_radius_m: float) -> np.ndarray:
    """Mesh nodes a point mass is held by: the whole end face within ``face_radius_m`` where the
    mass sits on an end plane of the shaft (a flange: a flywheel or pulley drives the whole face,
    and a small patch would add a local torsion compliance no beam node has), else the
    ``neighbours`` nodes nearest to it (translation only: a piston–rod mass on the pin axis)."""
    p = np.asarray(mass.position_m)
    pts = coords[used]
    for end in (pts[:, 0].min(), pts[:, 0].max()):
        if abs(p[0] - end) < 1e-9:
            on_face = (np.abs(pts[:, 0] - end) < 1e-9) & (np.linalg.norm(pts[:, 1:] - p[1:], axis=1)
                                                         <= face_radius_m + 1e-9)
            return used[on_face]
    order = np.argsort(np.linalg.norm(pts - p, axis=1))[:neighbours]
    return used[order]


def solid_crankshaft_section_modes(beam_mesh, mesh: SolidMesh = SolidMesh(edge_ratio=4.0), n_modes: int = 40,
                                   workdir: str | Path = "validate-modes", threads: int | None = None,
                                   neighbours: int = 30, with_masses: bool = False) -> SolidSectionModes:
    """Free–free modes of the intact solid that :func:`_crankshaft_with_slot` builds from
    ``beam_mesh``, read on the beam's nodes (:func:`solid_section_modes`); ``with_masses`` adds
    the beam model's lumped and piston–rod masses (:func:`crankshaft_point_masses`), each held
    rigidly by the solid around its node. Cached in ``workdir`` under a key of every input."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    crank, xyz = beam_mesh.crankshaft, beam_mesh.coordinates_m
    material = crank.material
    masses = crankshaft_point_masses(beam_mesh) if with_masses else []
    key = _crankshaft_solve_key(beam_mesh, mesh, n_modes, neighbours=neighbours)
    stem = "".join(c if c.isalnum() else "_" for c in crank.name)
    if masses:  # the bare solves keep the key and name they had before masses existed
        key["masses"] = [[list(m.position_m), m.mass_kg, list(m.inertia_kg_m2)] for m in masses]
        stem += "_masses"

    def solve():
        require_tools()  # only to solve: a cached result reads without gmsh or CalculiX
        coords, tets, _ = _crankshaft_with_slot(beam_mesh, None, 0.0, mesh)
        used = np.unique(tets)
        end_radius = max((crank.section(el.section).diameter_m / 2 for el in beam_mesh.elements
                          if crank.section(el.section).shape == "circle"), default=0.0)
        ties = [(m, _mass_ties(coords, used, m, neighbours, end_radius)) for m in masses]
        return (solid_section_modes(coords, tets, material, xyz, n_modes, workdir, f"modes_{stem}_{mesh.tag()}",
                                    threads, neighbours, ties),)

    return _cached_section_modes(workdir / f"modes_{stem}_{n_modes}_{mesh.tag()}.json", key, solve)[0]


def _cached_section_modes(cache: Path, key: dict, solve) -> tuple[SolidSectionModes, ...]:
    """``solve()``'s modes, or those saved in ``cache`` under exactly ``key`` (a solve costs minutes)."""
    def read():
        saved = json.loads(cache.read_text())
        if saved.get("key") != key:
            return None
        modes = saved["modes"] if "modes" in saved else [saved]  # a single solve is saved flat
        return tuple(SolidSectionModes(np.array(m["frequencies_hz"]), np.array(m["motions"]),
                                       np.array(m["misfit"]), m["n_nodes"]) for m in modes)

    if cache.exists() and (cached := read()) is not None:
        return cached
    # 7 significant digits: far below the solid's own error, and a third of the file
    short = np.vectorize(lambda v: float(f"{v:.7g}"), otypes=[float])
    rows = [{"frequencies_hz": short(m.frequencies_hz).tolist(), "motions": short(m.motions).tolist(),
             "misfit": short(m.misfit).tolist(), "n_nodes": m.n_nodes} for m in solve()]
    with written_whole(cache) as partial:
        partial.write_text(json.dumps({"key": key, **rows[0]} if len(rows) == 1 else {"key": key, "modes": rows}))
    return read()  # what a rerun will read, so the first run and the cached ones agree to the bit


def solid_crankshaft_cracked_section_modes(beam_mesh, site, depth_ratio: float,
                                           mesh: SolidMesh = SolidMesh(edge_ratio=4.0), n_modes: int = 30,
                                           mouth_offset_m: float = 0.0, workdir: str | Path = "validate-modes",
                                           threads: int | None = None, neighbours: int = 30
                                           ) -> tuple[SolidSectionModes, SolidSectionModes]:
    """(cracked, uncracked-on-the-same-mesh) free–free modes of the bare solid crankshaft with a
    slot in ``site``'s web (:func:`_crankshaft_with_slot`), read on the beam's nodes; the two
    share every node, so the frequency drops carry no mesh error. Cached like the others."""
    if not 0.0 < depth_ratio <= 0.6:
        raise InputError(f"depth {depth_ratio:g}: must be in (0, 0.6] for the solid check")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    crank, xyz = beam_mesh.crankshaft, beam_mesh.coordinates_m
    material = crank.material
    key = _crankshaft_solve_key(beam_mesh, mesh, n_modes, neighbours=neighbours, element=site.element.number,
                                cracked_end=site.cracked_end, mouth_sign=site.mouth_sign, lean_sign=site.lean_sign,
                                mouth_offset_m=mouth_offset_m, depth_ratio=depth_ratio)
    stem = "".join(c if c.isalnum() else "_" for c in crank.name) + f"_e{site.element.number}_a{depth_ratio:.3f}"

    def solve():
        require_tools()
        coords, tets, in_body = _crankshaft_with_slot(beam_mesh, site, depth_ratio, mesh, mouth_offset_m)
        return tuple(solid_section_modes(coords, tets[mask], material, xyz, n_modes, workdir,
                                         f"modes_{stem}_{name}_{mesh.tag()}", threads, neighbours)
                     for name, mask in (("cracked", in_body), ("intact", np.ones_like(in_body))))

    return _cached_section_modes(workdir / f"modes_{stem}_{n_modes}_{mesh.tag()}.json", key, solve)
