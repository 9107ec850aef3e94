r"""Materials: from Young's modulus, Poisson ratio, thickness and density to link constants.

`calibrate(topology, material, law=...)` returns per-link stiffness and damping, node masses,
and the extra elements the lattice needs (an area or volume term for the Poisson ratio, hinges
for bending). The method, with the sources in docs/materials.md:

1. **Cells own the links.** Every cell (grid square, beehive triangle, pad cube) hands a share of
   a link constant to each link it contains: square cells 1 unit to each edge (shared by two
   cells) and to each diagonal, so interior axial links get twice the diagonal's constant, the
   isotropic ratio of the 8-link grid (the Unity original does the opposite, sqrt(2) on
   diagonals); beehive triangles 1/2 per edge; pad cubes 1/4 per edge and 1/2 per face diagonal.
   A boundary link belongs to fewer cells and so gets less, which makes a finite sheet respond
   to a uniform strain exactly as the infinite lattice.
2. **The lattice is homogenised numerically**, on a patch generated with the same code as the
   user's mesh: C = (1/V) sum k B^T B over the elements of a whole number of lattice periods
   (Cauchy-Born: every element follows the affine strain). For central springs B maps the strain
   to the link's stretch L n.eps.n; for the zero-length Unity laws to the offset change L eps n.
3. **Scale and area term.** The spring scale s matches the shear modulus mu; central springs
   carry lambda = mu (the Cauchy relation, so nu = 1/3 in 2D and 1/4 in 3D); an area (volume)
   energy W = kappa/2 V0 (dV/V0)^2 adds kappa to lambda only and sets any other nu. Zero-length
   links carry lambda = 0 (nu = 0), so kappa = lambda. A negative kappa is accepted only when a
   free patch of the lattice stays stable (its stiffness has no negative or extra zero modes).
4. **Bending** (sheets): hinges on every interior edge of the triangulation (both splits of a
   grid at half weight), k_theta = s_b |e|^2 / A_e, with s_b fitted so that the homogenised
   bending stiffness under a uniform curvature equals D = E t^3 / (12 (1 - nu^2)).
5. **Mass and damping.** Each cell gives its mass rho V equally to its nodes. Damping is
   stiffness-proportional (Rayleigh): every dashpot is beta times its spring, beta = 2 zeta /
   omega_ref, so the damping ratio is zeta at omega_ref and zeta omega / omega_ref elsewhere.

Units: SI. Sheets are in the xz plane (y up); 2D moduli are per unit length [N/m] (E_2D = E t).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import permutations

import numpy as np

from . import links
from .elements import dihedral
from .errors import SceneError
from .topology import LinkKind, Topology, beehive, grid, stack
from .topology.cells import Cells, cells, hinges, period, triangulations


def _zero_length(law: str) -> bool:
    """Whether the law is a zero-length spring at small strain (the Unity joints) or a rest-length one."""
    return links.law(law).zero_length


@dataclass(frozen=True)
class Material:
    """An isotropic elastic material, SI units."""

    youngs_modulus: float
    """E [Pa]."""
    poisson_ratio: float
    """nu [-]: sheets take any value in (-1, 1/2) (below 1/3 for the distance law, or below 0 for the
    zero-length laws, through a negative area term, accepted after a stability check); pads take
    1/4 <= nu < 1/2 (distance law) or 0 <= nu < 1/2 (zero-length laws)."""
    thickness: float | None
    """t [m]: the sheet's thickness (membrane E_2D = E t, bending D = E t^3 / (12 (1 - nu^2)));
    ignored for pads, whose thickness is their layers."""
    density: float
    """rho [kg/m^3]."""
    damping_ratio: float = 0.0
    """zeta [-] at `damping_frequency`."""
    damping_frequency: float | None = None
    """Frequency at which the damping ratio holds [Hz]; default: the lattice's highest frequency,
    2 sqrt(k/m) for its stiffest link and node, so that no mode is over-damped for zeta <= 1."""
    bending: bool = True
    """Sheets: add hinges with D = E t^3 / (12 (1 - nu^2)); False: a membrane (cloth-like, no bending)."""

    def __post_init__(self):
        checks = [
            ("youngs_modulus", self.youngs_modulus > 0, "must be positive [Pa], e.g. 1e6 for a soft rubber"),
            ("poisson_ratio", -1 < self.poisson_ratio < 0.5, "must lie in (-1, 0.5) for a stable isotropic solid"),
            ("density", self.density > 0, "must be positive [kg/m^3], e.g. 1100 for rubber"),
            ("damping_ratio", self.damping_ratio >= 0, "must be zero or positive"),
        ]
        if self.thickness is not None:
            checks.append(("thickness", self.thickness > 0, "must be positive [m]"))
        if self.damping_frequency is not None:
            checks.append(("damping_frequency", self.damping_frequency > 0, "must be positive [Hz]"))
        for name, ok, why in checks:
            value = getattr(self, name)
            if not (ok and math.isfinite(value)):
                raise SceneError(f"material field `{name}` = {value!r} {why}")

    @property
    def bending_stiffness(self) -> float:
        """D = E t^3 / (12 (1 - nu^2)) [N m]."""
        return self.youngs_modulus * self.thickness**3 / (12 * (1 - self.poisson_ratio**2))


@dataclass(frozen=True)
class Calibration:
    """Constants for one topology; arrays are per link, node or element of that topology."""

    law: str
    link_stiffness: np.ndarray
    """[N/m], (link_count,)."""
    link_damping: np.ndarray
    """[N s/m], (link_count,)."""
    node_mass: np.ndarray
    """[kg], (node_count,)."""
    area_nodes: np.ndarray
    """Triangles of the area term, (T, 3)."""
    area_stiffness: np.ndarray
    """c of U = c/2 (A - A0)^2 [N/m^3], (T,)."""
    volume_nodes: np.ndarray
    """Tetrahedra of the volume term, (V, 4)."""
    volume_stiffness: np.ndarray
    """c of U = c/2 (V - V0)^2 [N/m^5], (V,)."""
    hinge_nodes: np.ndarray
    """(edge start, edge end, apex A, apex B), (H, 4)."""
    hinge_stiffness: np.ndarray
    """k_theta of U = k_theta/2 theta^2 [N m/rad^2], (H,)."""
    rayleigh_beta: float
    """Every dashpot = beta x its spring [s]."""
    predicted: dict = field(default_factory=dict)
    """Effective properties of the calibrated lattice from the numerical homogenisation."""
    notes: tuple[str, ...] = ()


# ---------------------------------------------------------------------------------- targets
def lame_2d(E: float, nu: float, t: float) -> tuple[float, float]:
    """Plane-stress Lame constants of a sheet [N/m]: (lambda_2D, mu_2D) = (E t nu / (1 - nu^2), E t / (2 (1 + nu)))."""
    return E * t * nu / (1 - nu**2), E * t / (2 * (1 + nu))


def lame_3d(E: float, nu: float) -> tuple[float, float]:
    """(lambda, mu) [Pa] = (E nu / ((1 + nu)(1 - 2 nu)), E / (2 (1 + nu)))."""
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def moduli(C: np.ndarray) -> dict:
    """(Voigt stiffness: 3x3 for a sheet in (xx, zz, xz), 6x6 for a solid in (xx, yy, zz, yz, xz, xy))
    -> engineering constants: E along each axis, Poisson ratios, shear moduli, anisotropy."""
    S = np.linalg.inv(C)
    if C.shape == (3, 3):
        # 1/E(phi) = S11 c^4 + (2 S12 + S33) c^2 s^2 + S22 s^4, at phi = 45 degrees (c^2 = s^2 = 1/2)
        e45 = 1.0 / (0.25 * (S[0, 0] + S[1, 1] + 2 * S[0, 1] + S[2, 2]))
        return {
            "E_x": 1 / S[0, 0], "E_z": 1 / S[1, 1], "nu_xz": -S[0, 1] / S[0, 0], "G_xz": 1 / S[2, 2],
            "E_45": e45, "anisotropy": e45 * S[0, 0] - 1.0,
        }
    return {
        "E_x": 1 / S[0, 0], "E_y": 1 / S[1, 1], "E_z": 1 / S[2, 2],
        "nu_xy": -S[0, 1] / S[0, 0], "nu_xz": -S[0, 2] / S[0, 0], "nu_zx": -S[2, 0] / S[2, 2],
        "G_yz": 1 / S[3, 3], "G_xz": 1 / S[4, 4], "G_xy": 1 / S[5, 5],
        "anisotropy": 2 * C[5, 5] / (C[0, 0] - C[0, 1]) - 1.0,  # Zener ratio - 1 (0: isotropic)
    }


# ---------------------------------------------------------------------------------- cell shares
def _link_lookup(topo: Topology):
    n = topo.node_count
    a, b = topo.edges.T
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key)

    def find(i, j):
        k = np.minimum(i, j) * n + np.maximum(i, j)
        pos = np.searchsorted(key[order], k)
        pos = np.minimum(pos, len(order) - 1)
        hit = key[order][pos] == k
        return np.where(hit, order[pos], -1)

    return find


_CELL_SHARES = {
    # cell shape -> [(local node pairs, share of the unit link constant each gets from this cell)]
    "quad": [([(0, 1), (1, 2), (2, 3), (3, 0)], 1.0), ([(0, 2), (1, 3)], 1.0)],
    "triangle": [([(0, 1), (1, 2), (2, 0)], 0.5)],
    "hexahedron": [
        ([(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)], 0.25),
        ([(0, 2), (1, 3), (4, 6), (5, 7), (0, 5), (1, 4), (1, 6), (2, 5), (2, 7), (3, 6), (3, 4), (0, 7)], 0.5),
    ],
}


def link_shares(topo: Topology, cs: Cells) -> np.ndarray:
    """(topology, its cells) -> the unit link constant each link collects from the cells containing it,
    (link_count,)."""
    if cs.shape not in _CELL_SHARES:
        raise SceneError(
            f"[material] cannot calibrate a {topo.kind} stack (triangular prisms with braces are not an "
            'isotropic lattice): use mesh.topology = "grid" for multi-layer pads'
        )
    find = _link_lookup(topo)
    share = np.zeros(topo.edge_count)
    for pairs, w in _CELL_SHARES[cs.shape]:
        for i, j in pairs:
            idx = find(cs.nodes[:, i], cs.nodes[:, j])
            if np.any(idx < 0):
                raise SceneError(
                    f"[material] needs every link of a {cs.shape} cell: set mesh.connectivity = 8"
                    + (' and mesh.layer_links = "x-brace"' if cs.shape == "hexahedron" else "")
                )
            np.add.at(share, idx, w)
    if np.any(share == 0):
        raise SceneError("[material]: some links lie in no cell; this lattice cannot be calibrated")
    return share


def node_masses(topo: Topology, cs: Cells, material: Material) -> np.ndarray:
    """Each cell's mass rho * (area * t | volume) shared equally by its nodes [kg], (node_count,)."""
    X = topo.vertices
    if cs.shape in ("quad", "triangle"):
        p = X[cs.nodes]
        if cs.shape == "quad":
            size = 0.5 * np.abs(_cross2(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]))
        else:
            size = 0.5 * np.abs(_cross2(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
        cell_mass = material.density * material.thickness * size
    else:
        cell_mass = material.density * np.abs(_hex_tets(cs.nodes, X)[1]).reshape(-1, 6).sum(axis=1)
    mass = np.zeros(topo.node_count)
    np.add.at(mass, cs.nodes.ravel(), np.repeat(cell_mass / cs.nodes.shape[1], cs.nodes.shape[1]))
    return mass


def _cross2(u, v):
    """z-component of the cross product of xz-plane vectors (x, ., z)."""
    return u[:, 0] * v[:, 2] - u[:, 2] * v[:, 0]


_KUHN = None


def _hex_tets(hexes: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(hexahedra (C, 8), positions) -> six tetrahedra per cube along its main diagonal (Kuhn), (6C, 4), and their
    signed volumes."""
    global _KUHN
    if _KUHN is None:
        # local corner ids: quad order (x,z): 0 (0,0), 1 (1,0), 2 (1,1), 3 (0,1); +4 for the layer below
        corner = {(0, 0, 0): 0, (1, 0, 0): 1, (1, 0, 1): 2, (0, 0, 1): 3,
                  (0, 1, 0): 4, (1, 1, 0): 5, (1, 1, 1): 6, (0, 1, 1): 7}
        tets = []
        for order in permutations(range(3)):
            p = [0, 0, 0]
            path = [corner[tuple(p)]]
            for axis in order:
                p[axis] = 1
                path.append(corner[tuple(p)])
            tets.append(path)
        _KUHN = np.array(tets)
    t = hexes[:, _KUHN].reshape(-1, 4)
    p = X[t]
    vol = np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])) / 6.0
    return t, vol


# ---------------------------------------------------------------------------------- homogenisation
def _window(X: np.ndarray, per: np.ndarray, dims: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """A box of whole lattice periods in the middle of the points, shifted off every element centre."""
    lo, hi = X.min(axis=0), X.max(axis=0)
    start, stop = lo.copy(), hi.copy()
    for d in dims:
        count = max(1, int((hi[d] - lo[d]) / per[d]) // 2)
        mid = 0.5 * (lo[d] + hi[d])
        start[d] = mid - 0.5 * count * per[d] + 0.2371 * per[d]
        stop[d] = start[d] + count * per[d]
    return start, stop


def _voigt_dims(dim3: bool):
    if dim3:  # (xx, yy, zz, yz, xz, xy)
        return [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)]
    return [(0, 0), (2, 2), (0, 2)]


def _strain_basis(dim3: bool) -> np.ndarray:
    """Voigt unit strains as 3x3 tensors (engineering shear: eps_ij = gamma / 2)."""
    out = []
    for i, j in _voigt_dims(dim3):
        e = np.zeros((3, 3))
        if i == j:
            e[i, i] = 1.0
        else:
            e[i, j] = e[j, i] = 0.5
        out.append(e)
    return np.array(out)


def elastic_tensor(
    topo: Topology,
    link_stiffness: np.ndarray,
    *,
    law: str = "distance",
    area: tuple[np.ndarray, np.ndarray] | None = None,
    volume: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """(lattice, per-link k, law, optional (elements, c) of area/volume terms) -> Voigt stiffness of the
    lattice under a uniform strain: 3x3 [N/m] for a sheet, 6x6 [Pa] for a stack, per Cauchy-Born.

    Averaged over a whole number of lattice periods in the middle of the patch, so it is the
    infinite lattice's tensor when the patch is large enough for its middle to be bulk.
    """
    dim3 = topo.layer_count > 1
    X = topo.vertices
    per = period(topo)
    dims = [0, 1, 2] if dim3 else [0, 2]
    start, stop = _window(X, per, dims)
    size = float(np.prod((stop - start)[dims]))
    basis = _strain_basis(dim3)  # (m, 3, 3)
    a, b = topo.edges.T
    d = X[b] - X[a]
    mid = 0.5 * (X[a] + X[b])
    inside = np.all((mid[:, dims] > start[dims]) & (mid[:, dims] < stop[dims]), axis=1)
    k = link_stiffness[inside]
    d = d[inside]
    L = np.linalg.norm(d, axis=1)
    n = d / L[:, None]
    if _zero_length(law):
        # offset change eps.d: 3 components per link -> B (links, 3, m)
        B = np.einsum("mij,ej->eim", basis, d)
        C = np.einsum("e,eim,eip->mp", k, B, B)
    else:
        B = L[:, None] * np.einsum("ei,mij,ej->em", n, basis, n)  # stretch L n.eps.n
        C = np.einsum("e,em,ep->mp", k, B, B)
    for elements in (area, volume):
        if elements is None or elements[0].size == 0:
            continue
        nodes, c = elements
        centre = X[nodes].mean(axis=1)
        ins = np.all((centre[:, dims] > start[dims]) & (centre[:, dims] < stop[dims]), axis=1)
        p = X[nodes[ins]]
        if nodes.shape[1] == 3:
            size0 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
        else:
            size0 = np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]))) / 6
        tr = np.einsum("mii->m", basis)  # dM / M0 = tr(eps) for an area in the plane or a volume
        C = C + np.sum(c[ins] * size0**2) * np.outer(tr, tr)
    return C / size


def bending_tensor(topo: Topology, hinge_nodes: np.ndarray, hinge_stiffness: np.ndarray) -> np.ndarray:
    """(sheet, hinges, k_theta) -> bending stiffness D in Voigt form (kxx, kzz, 2 kxz), 3x3 [N m].

    Imposes y = 1/2 (kxx x^2 + 2 kxz x z + kzz z^2) at a tiny amplitude, measures every hinge's
    dihedral angle with the solver's own function, and averages the energy over whole periods
    (each hinge counted where its edge's midpoint lies). Dihedral angles ignore the affine part of
    the field, so every copy of a hinge class sees the same angle: the average is the bulk value.
    """
    X = topo.vertices.copy()
    per = period(topo)
    start, stop = _window(X, per, [0, 2])
    size = float((stop[0] - start[0]) * (stop[2] - start[2]))
    mid = 0.5 * (X[hinge_nodes[:, 0]] + X[hinge_nodes[:, 1]])
    inside = (mid[:, 0] > start[0]) & (mid[:, 0] < stop[0]) & (mid[:, 2] > start[2]) & (mid[:, 2] < stop[2])
    h = hinge_nodes[inside]
    k = hinge_stiffness[inside]
    centre = X.mean(axis=0)
    x = X[:, 0] - centre[0]
    z = X[:, 2] - centre[2]
    amp = 1e-6 / max(topo.spacing, 1e-300)

    def energy(kxx, kzz, kxz):
        Y = X.copy()
        Y[:, 1] += amp * 0.5 * (kxx * x * x + 2 * kxz * x * z + kzz * z * z)
        theta, _ = dihedral(*(Y[h[:, j]] for j in range(4)))
        return 0.5 * np.sum(k * theta**2) / size / amp**2

    modes = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 0.5)]  # Voigt unit curvatures (2 kxz = 1)
    D = np.zeros((3, 3))
    for i in range(3):
        D[i, i] = 2 * energy(*modes[i])
    for i in range(3):
        for j in range(i + 1, 3):
            both = tuple(np.add(modes[i], modes[j]))
            D[i, j] = D[j, i] = energy(*both) - 0.5 * (D[i, i] + D[j, j])
    return D


# ---------------------------------------------------------------------------------- stability
def _in_plane_stiffness(topo: Topology, k: np.ndarray, law: str, area_nodes, area_c) -> np.ndarray:
    """Dense stiffness of a free patch at rest, translations only: central links k n n^T, zero-length
    links k I, area terms c grad(A) grad(A)^T."""
    from .elements import triangle_area

    n = topo.node_count
    K = np.zeros((3 * n, 3 * n))
    X = topo.vertices
    a, b = topo.edges.T
    d = X[a] - X[b]
    u = d / np.linalg.norm(d, axis=1)[:, None]
    blocks = np.einsum("e,ei,ej->eij", k, u, u) if not _zero_length(law) else k[:, None, None] * np.eye(3)
    for p, q, sgn in ((a, a, 1), (b, b, 1), (a, b, -1), (b, a, -1)):
        for i in range(3):
            for j in range(3):
                np.add.at(K, (3 * p + i, 3 * q + j), sgn * blocks[:, i, j])
    if area_nodes is not None and area_nodes.size:
        _, g = triangle_area(*(X[area_nodes[:, j]] for j in range(3)))
        for r in range(3):
            for s in range(3):
                blk = area_c[:, None, None] * g[:, r, :, None] * g[:, s, None, :]
                for i in range(3):
                    for j in range(3):
                        np.add.at(K, (3 * area_nodes[:, r] + i, 3 * area_nodes[:, s] + j), blk[:, i, j])
    return K


def _stable_patch(topo_kind: str, spacing: float, k_scale: float, kappa: float, law: str) -> tuple[bool, float]:
    """Whether a free 4x4 patch with these constants has no negative or spurious zero in-plane modes."""
    topo = grid(4, 4, spacing) if topo_kind == "grid" else beehive(5, 8, spacing)
    cs = cells(topo)
    k = k_scale * link_shares(topo, cs)
    tri, c = _area_elements(topo, kappa)
    K = _in_plane_stiffness(topo, k, law, tri, c)
    keep = np.ravel(np.column_stack([3 * np.arange(topo.node_count), 3 * np.arange(topo.node_count) + 2]))
    ev = np.linalg.eigvalsh(K[np.ix_(keep, keep)])
    rigid = 3 if not _zero_length(law) else 2  # zero-length links with locked rotations resist a turn
    scale = np.abs(ev).max()
    low = ev[rigid] / scale
    return bool(ev.min() > -1e-9 * scale and low > 1e-9), float(low)


# ---------------------------------------------------------------------------------- elements
def _area_elements(topo: Topology, kappa: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of the area term and their c = weight * kappa / A0 [N/m^3]."""
    if kappa == 0.0:
        return np.zeros((0, 3), dtype=np.int64), np.zeros(0)
    tris, cs = [], []
    for tri, w in triangulations(topo):
        p = topo.vertices[tri]
        A0 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
        tris.append(tri)
        cs.append(w * kappa / A0)
    return np.concatenate(tris), np.concatenate(cs)


def _volume_elements(topo: Topology, cs: Cells, kappa: float) -> tuple[np.ndarray, np.ndarray]:
    if kappa == 0.0:
        return np.zeros((0, 4), dtype=np.int64), np.zeros(0)
    t, vol = _hex_tets(cs.nodes, topo.vertices)
    return t, kappa / np.abs(vol)


def _hinge_elements(topo: Topology) -> tuple[np.ndarray, np.ndarray]:
    """Hinges of every triangulation and their shape weight share * |e|^2 / A_e [-]."""
    hs, ws = [], []
    X = topo.vertices
    for tri, w in triangulations(topo):
        h = hinges(tri)
        e = X[h[:, 1]] - X[h[:, 0]]
        area_a = 0.5 * np.linalg.norm(np.cross(e, X[h[:, 2]] - X[h[:, 0]]), axis=1)
        area_b = 0.5 * np.linalg.norm(np.cross(X[h[:, 3]] - X[h[:, 0]], e), axis=1)
        hs.append(h)
        ws.append(w * np.sum(e * e, axis=1) / (area_a + area_b))
    return np.concatenate(hs), np.concatenate(ws)


def _hinge_class(topo: Topology, h: np.ndarray) -> np.ndarray:
    """`LinkKind` of each hinge's edge (AXIAL or DIAGONAL), (H,)."""
    find = _link_lookup(topo)
    return topo.edge_kind[find(h[:, 0], h[:, 1])].astype(np.int64)


def _hinge_factors(patch: Topology, h: np.ndarray, w: np.ndarray, kind: np.ndarray, D: float) -> np.ndarray:
    """Per edge-kind factors on the hinge weights: bending stiffness D along x and the same in every
    direction (2 D_twist = D_xx - D_xz), from each kind's homogenised tensor.

    On the grid the axial-edge hinges alone are isotropic (D_xz = 0, 2 D_twist = D_xx) and the
    diagonal-edge hinges add only twist stiffness, so the solve gives them weight 0.
    """
    kinds = np.unique(kind)
    tensors = [bending_tensor(patch, h, np.where(kind == c, w, 0.0)) for c in kinds]
    factors = np.zeros(int(LinkKind.BRACE) + 1)
    if len(kinds) == 1:
        factors[kinds[0]] = D / tensors[0][0, 0]
        return factors
    iso = [2 * T[2, 2] - T[0, 0] + T[0, 1] for T in tensors]
    A = np.array([[T[0, 0] for T in tensors], iso])
    sol = np.linalg.lstsq(A, np.array([D, 0.0]), rcond=None)[0]
    sol = np.where(np.abs(sol) < 1e-9 * np.abs(sol).max(), 0.0, sol)
    if np.any(sol < 0):
        raise SceneError("[material]: this lattice's hinges cannot give isotropic bending; "
                         "set material.bending = false")
    factors[kinds] = sol
    return factors


def _patch_like(topo: Topology) -> Topology:
    """A lattice of the same kind, spacing and layer gap, big enough for a bulk middle."""
    base = grid(12, 12, topo.spacing) if topo.kind == "grid" else beehive(13, 24, topo.spacing)
    if topo.layer_count > 1:
        return stack(base, 6, topo.layer_gap, links=topo.meta.get("layer_links", "x-brace"))
    return base


# ---------------------------------------------------------------------------------- calibrate
def calibrate(topo: Topology, material: Material, *, law: str = "distance") -> Calibration:
    """(topology, material, link law) -> Calibration; SceneError when the lattice cannot represent it."""
    if law not in links.LAWS:
        raise SceneError(f"unknown link law '{law}'; one of {', '.join(links.law_names())}")
    E, nu = material.youngs_modulus, material.poisson_ratio
    dim3 = topo.layer_count > 1
    cs = cells(topo)
    share = link_shares(topo, cs)
    notes = []
    if dim3:
        if not math.isclose(topo.layer_gap, topo.spacing, rel_tol=1e-9):
            raise SceneError(
                f"[material] on a pad needs cubic cells: mesh.layer_gap ({topo.layer_gap} m) must equal "
                f"mesh.spacing ({topo.spacing} m)"
            )
        lam, mu = lame_3d(E, nu)
    else:
        if material.thickness is None:
            raise SceneError("material field `thickness` [m] is required for a single-layer sheet")
        lam, mu = lame_2d(E, nu, material.thickness)

    # homogenise the unit pattern on a bulk patch; its tensor is linear in the scale
    patch = _patch_like(topo)
    patch_share = link_shares(patch, cells(patch))
    C_unit = elastic_tensor(patch, patch_share, law=law)
    shear = 5 if dim3 else 2
    mu_unit = C_unit[shear, shear]
    lam_unit = C_unit[0, 1]
    scale = mu / mu_unit
    kappa = lam - scale * lam_unit
    if abs(kappa) < 1e-12 * mu:
        kappa = 0.0
    if kappa < 0:
        if dim3:
            least = "0" if _zero_length(law) else "0.25"
            raise SceneError(
                f"material poisson_ratio = {nu} is below what this pad reaches: its {law} links alone give {least} "
                f"and a volume term can only raise it; use poisson_ratio >= {least}"
            )
        ok, low = _stable_patch(topo.kind, topo.spacing, scale, kappa, law)
        if not ok:
            raise SceneError(
                f"material poisson_ratio = {nu} needs a negative area term (kappa = {kappa:.4g} N/m) that makes a "
                f"free {topo.kind} patch unstable (lowest deformation mode {low:.3g}); raise poisson_ratio towards 1/3"
            )
        notes.append(f"poisson_ratio {nu} < 1/3: negative area term kappa = {kappa:.4g} N/m, checked stable on a free "
                     f"patch")
    if _zero_length(law):
        notes.append(
            f"{law} links are zero-length springs on the whole offset, and the area term gives all of the "
            "Poisson ratio's lambda: with nodes that cannot turn (nodes.kind = point) they also resist an "
            "in-plane rotation of the sheet; with turning nodes (rigid) the attachment points turn too, "
            "which changes the response within a few cells of a free edge (40x40 cells, uniaxial: E +0.2%, "
            "nu +0.9%)"
        )
    k = scale * share

    # elements
    if dim3:
        area_nodes, area_c = np.zeros((0, 3), dtype=np.int64), np.zeros(0)
        vol_nodes, vol_c = _volume_elements(topo, cs, kappa)
        patch_area, patch_vol = None, _volume_elements(patch, cells(patch), kappa)
    else:
        area_nodes, area_c = _area_elements(topo, kappa)
        vol_nodes, vol_c = np.zeros((0, 4), dtype=np.int64), np.zeros(0)
        patch_area, patch_vol = _area_elements(patch, kappa), None
    C = elastic_tensor(patch, scale * patch_share, law=law, area=patch_area, volume=patch_vol)
    predicted = {"lattice": topo.kind + (" stack" if dim3 else ""), "law": law}
    predicted.update({key: float(v) for key, v in moduli(C).items()})
    predicted["tensor_voigt"] = C.tolist()
    if dim3:
        predicted["target"] = {"E": E, "nu": nu}
    else:
        predicted["target"] = {"E_2D": E * material.thickness, "nu": nu}

    hinge_nodes, hinge_k = np.zeros((0, 4), dtype=np.int64), np.zeros(0)
    if not dim3 and material.bending:
        D = material.bending_stiffness
        h_patch, w_patch = _hinge_elements(patch)
        class_patch = _hinge_class(patch, h_patch)
        factors = _hinge_factors(patch, h_patch, w_patch, class_patch, D)
        hinge_nodes, w = _hinge_elements(topo)
        hinge_k = w * factors[_hinge_class(topo, hinge_nodes)]
        keep = hinge_k > 0
        hinge_nodes, hinge_k = hinge_nodes[keep], hinge_k[keep]
        Db = bending_tensor(patch, h_patch, w_patch * factors[class_patch])
        predicted["bending"] = {
            "D": D, "D_x": float(Db[0, 0]), "D_z": float(Db[1, 1]), "nu_bending": float(Db[0, 1] / Db[0, 0]),
            # 2 D_twist = D_x - D_xz for bending that is the same in every direction
            "bending_anisotropy": float(2 * Db[2, 2] / (Db[0, 0] - Db[0, 1]) - 1.0),
            "tensor_voigt": Db.tolist(),
        }

    mass = node_masses(topo, cs, material)
    k_max = float(np.max(k))
    omega_max = 2.0 * math.sqrt(k_max / float(np.min(mass)))
    omega_ref = 2 * math.pi * material.damping_frequency if material.damping_frequency else omega_max
    beta = 2.0 * material.damping_ratio / omega_ref
    predicted["omega_max_rad_per_s"] = omega_max
    predicted["rayleigh_beta_s"] = beta
    predicted["critical_dt_explicit_s"] = 2.0 / omega_max
    return Calibration(
        law=law,
        link_stiffness=k,
        link_damping=beta * k,
        node_mass=mass,
        area_nodes=area_nodes,
        area_stiffness=area_c,
        volume_nodes=vol_nodes,
        volume_stiffness=vol_c,
        hinge_nodes=hinge_nodes,
        hinge_stiffness=hinge_k,
        rayleigh_beta=beta,
        predicted=predicted,
        notes=tuple(notes),
    )


__all__ = ["Calibration", "Material", "bending_tensor", "calibrate", "elastic_tensor", "lame_2d", "lame_3d", "moduli"]
