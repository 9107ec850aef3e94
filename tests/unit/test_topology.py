"""Topology invariants: the paper's Table 1 counts, each link once, rest lengths, Euler's formula."""

import numpy as np
import pytest

from springmesh.topology import LinkKind, beehive, beehive_cells_for_extent, grid, stack


@pytest.mark.parametrize(
    "topo, nodes, links",
    [
        (lambda: grid(6, 7, 1.0), 56, 181),  # paper Table 1
        (lambda: beehive(6, 7, 1.0), 28, 63),  # paper Table 1
        (lambda: grid(50, 50, 0.4), 2601, 10100),  # the original's Scene 3
        (lambda: beehive(50, 50, 1.0), 1300, 3749),  # the original's Scene 7
        (lambda: stack(grid(20, 20, 1.0), 3, 1.0, links="x-brace"), 1323, 9162),  # Scene 6 (V3)
        (lambda: stack(grid(20, 20, 1.0), 3, 1.0, links="vertical"), 1323, 4920 + 882),  # Scenes 4, 5
        (lambda: grid(6, 7, 1.0, connectivity=4), 56, 6 * 8 + 7 * 7),
    ],
)
def test_counts(topo, nodes, links):
    t = topo()
    assert t.node_count == nodes
    assert t.edge_count == links


def test_x_brace_split_by_kind():
    c = stack(grid(20, 20, 1.0), 3, 1.0, links="x-brace").counts()["links_by_kind"]
    assert c["axial"] + c["diagonal"] == 4920 and c["vertical"] == 882 and c["brace"] == 3360


@pytest.mark.parametrize("t", [grid(5, 4, 0.7), grid(3, 6, 1.0, connectivity=4), beehive(7, 6, 0.5),
                               stack(grid(4, 3, 1.0), 3, 0.5, links="x-brace"), stack(beehive(5, 6, 1.0), 2, 1.0)])
def test_each_link_once_and_valid(t):
    e = t.edges
    assert np.all(e[:, 0] != e[:, 1])
    key = np.sort(e, axis=1)
    assert len({tuple(k) for k in key}) == len(key), "a node pair is linked twice"
    assert e.min() >= 0 and e.max() < t.node_count


def test_grid_indexing_and_lengths():
    t = grid(6, 7, 0.5, origin=(1.0, 2.0, 3.0))
    x, z = 4, 5
    i = z * 7 + x  # i = z*(x_cells+1) + x
    assert np.allclose(t.vertices[i], [1.0 + 4 * 0.5, 2.0, 3.0 + 5 * 0.5])
    L = t.edge_lengths()
    assert np.allclose(L[t.edge_kind == LinkKind.AXIAL], 0.5)
    assert np.allclose(L[t.edge_kind == LinkKind.DIAGONAL], 0.5 * np.sqrt(2))
    assert t.degree().max() == 8
    assert t.perimeter.sum() == 2 * 7 + 2 * 8 - 4


def test_beehive_is_equilateral_triangular_lattice():
    t = beehive(10, 12, 2.0)
    assert np.allclose(t.edge_lengths(), 2.0)  # all three link rules have length s
    assert t.degree().max() == 6
    assert np.all((t.grid_index.sum(axis=1) % 2) == 1)  # slots with x+z odd


@pytest.mark.parametrize("t", [grid(5, 4, 1.0), grid(9, 2, 0.3), beehive(6, 7, 1.0), beehive(9, 8, 1.0)])
def test_triangles_euler_and_normals(t):
    tri = t.triangles
    edges = {tuple(sorted(p)) for f in tri for p in ((f[0], f[1]), (f[1], f[2]), (f[0], f[2]))}
    used = np.unique(tri)
    # a triangulated disk: V - E + F = 1
    assert len(used) - len(edges) + len(tri) == 1
    v = t.vertices
    normal = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    assert np.all(normal[:, 1] > 0), "render triangles must face +y"
    if t.kind == "beehive":
        link_set = {tuple(sorted(p)) for p in t.edges}
        assert edges <= link_set, "every beehive triangle edge is a link"


def test_grid_render_triangles_count():
    assert grid(6, 7, 1.0).triangles.shape[0] == 2 * 6 * 7
    assert beehive(6, 7, 1.0).triangles.shape[0] == 6 * (7 - 1)  # xSize*(zSize-1), the original's count


def test_layers_geometry():
    t = stack(grid(3, 3, 1.0), 3, 0.25, links="x-brace")
    n = 16
    assert np.allclose(t.vertices[2 * n:, 1], -0.5)
    brace = t.edges[t.edge_kind == LinkKind.BRACE]
    assert np.all(t.layer[brace[:, 1]] == t.layer[brace[:, 0]] + 1)
    assert np.allclose(t.edge_lengths()[t.edge_kind == LinkKind.BRACE], np.hypot(1.0, 0.25))


def test_beehive_sized_by_extent_covers_it():
    x, z = beehive_cells_for_extent(20.0, 20.0, 1.0)
    t = beehive(x, z, 1.0)
    span = t.vertices.max(axis=0) - t.vertices.min(axis=0)
    assert abs(span[0] - 20.0) <= np.cos(np.radians(30)) * 2 and abs(span[2] - 20.0) <= 1.0
    # at equal settings the original's beehive covers only ~43% of the grid's area
    b, g = beehive(50, 50, 1.0), grid(50, 50, 1.0)
    area = lambda tt: np.prod((tt.vertices.max(0) - tt.vertices.min(0))[[0, 2]])
    assert 0.40 < area(b) / area(g) < 0.46


@pytest.mark.parametrize("bad", [lambda: grid(0, 3, 1.0), lambda: grid(3, 3, -1.0), lambda: grid(3, 3, 1.0,
    connectivity=6),
                                 lambda: beehive(3, 1, 1.0), lambda: stack(grid(2, 2, 1.0), 2, 0.0)])
def test_bad_topology_arguments(bad):
    with pytest.raises(ValueError):
        bad()
