"""The fast solver (Warp kernels, float32) against the float64 native solver and closed forms.

Tolerances: float32 carries 24 bits (relative 6e-8 per operation); forces summed over a node's links
and contacts keep about 1e-6 of the largest term, so stage-by-stage comparisons use 1e-5 of the
largest force. Rest states are compared with the native solver's converged ones at 0.5%: both
solve F(x) = 0 for the same laws, and what is left is friction's path dependence (the fast solver's
friction spring and the native stick/slip anchors hold the same cone but take different paths) and
the settle tolerance (a residual of 1e-3 of the load, about 0.1% of D_mean).
"""

from __future__ import annotations

import dataclasses
import platform
import warnings

import numpy as np
import pytest

import springmesh as sm
from springmesh import metrics
from springmesh import rotations as rot
from springmesh.benchmarks.bench import sheet as sheet_scene
from springmesh.benchmarks.bench import sj_sheet
from springmesh.errors import SceneError, SimulationError

from ..conftest import build, sheet, square_of_nodes

pytest.importorskip("warp")

from springmesh.solvers.fast import FastSolver, auto_substeps, pick_device  # noqa: E402
from springmesh.solvers.native import NativeSolver  # noqa: E402

SCHEMES = ["jacobi", "cg"]


def _with_scheme(scene, scheme):
    return scene.with_updates({"fast": {"scheme": scheme}})


def _random_state(model, rng, spin=True, turn=0.3):
    s = sm.State.initial(model)
    free = ~model.node_lock[:, :3]
    s.positions = s.positions + 0.2 * rng.standard_normal(s.positions.shape) * free
    s.velocities = rng.standard_normal(s.velocities.shape) * free
    if spin:
        rv = turn * rng.standard_normal((model.node_count, 3)) * ~model.node_lock[:, 3:]
        from springmesh import rotations as rot

        s.rotations = rot.from_rotation_vector(rv)
        s.angular_velocities = rng.standard_normal((model.node_count, 3)) * ~model.node_lock[:, 3:]
    return s


def _native_forces(model, s, static):
    ns = NativeSolver(model)
    X, Q, V, W = ns._unpack(s)
    asm, body_f, node_f = ns.forces(X, Q, V, W, matrix=False, static=static)
    return np.where(ns.free, asm.force, 0.0)


def _fast_forces(model, s, moving):
    fs = FastSolver(model)
    fs.load(s)
    fs._links(fs.x, fs.q, moving)
    fs._contacts(fs.x, fs.x, fs.q, moving, 2)
    F = fs.F.numpy().T.astype(float) + fs.a_weight.numpy()  # common.VS: component by component
    T = fs.T.numpy().T.astype(float)
    out = np.concatenate([F, T], axis=1)
    return np.where(~np.concatenate([model.node_lock, model.body_lock]), out, 0.0)


@pytest.mark.parametrize("law,kind", [("anchor", "rigid"), ("configurable", "rigid"), ("distance", "point"), ("anchor",
    "point")])
@pytest.mark.parametrize("moving", [False, True])
def test_link_forces_match_native(law, kind, moving):
    """Every link law's generalized forces and torques, with turning attachment points and CJ drives."""
    data = sheet(mesh__nodes__kind=kind, links__law=law, links__tolerance=0.05 if law == "anchor" else 0.0,
                 mesh__nodes__radius=0.0, mesh__nodes__angular_drag=0.0)
    if kind == "rigid":  # perimeter turns (SpringJoint semantics), interior free
        data["freeze"] = [{"select": "perimeter", "lock": "position"}]
    if law == "configurable":
        data["links"].update({"limit": 1.05, "limit_stiffness_factor": 10.0, "limit_damping_factor": 10.0})
    model = build(data)
    s = _random_state(model, np.random.default_rng(3), spin=kind == "rigid")
    ref = _native_forces(model, s, static=not moving)
    got = _fast_forces(model, s, 1.0 if moving else 0.0)
    scale = np.abs(ref).max()
    assert scale > 1.0  # the perturbation loads the links
    np.testing.assert_allclose(got, ref, atol=1e-5 * scale)


def _mixed_laws(moving_nodes=True):
    """A sheet of turning rigid nodes whose links take the three laws in turn: configurable, anchor, distance."""

    data = sheet(mesh__nodes__kind="rigid", links__law="configurable", mesh__nodes__radius=0.0,
                 mesh__nodes__angular_drag=0.0)
    data["freeze"] = [{"select": "perimeter", "lock": "position"}]
    data["links"].update({"limit": 1.05, "limit_stiffness_factor": 10.0, "limit_damping_factor": 10.0})
    model = build(data)
    law = model.link_law.copy()
    law[1::3] = sm.LinkLaw.ANCHOR
    law[2::3] = sm.LinkLaw.DISTANCE
    return dataclasses.replace(model, link_law=law, link_tolerance=np.where(law == sm.LinkLaw.ANCHOR, 0.05, 0.0))


@pytest.mark.parametrize("moving", [False, True])
def test_mixed_link_laws_match_native(moving):
    """Links of all three laws in one model: the solver orders them (distance and anchor ones to radial.py's
    pass, configurable ones to forces.links), and the forces on each node are still the native solver's."""
    model = _mixed_laws()
    s = _random_state(model, np.random.default_rng(5))
    ref = _native_forces(model, s, static=not moving)
    got = _fast_forces(model, s, 1.0 if moving else 0.0)
    assert np.abs(ref).max() > 1.0
    np.testing.assert_allclose(got, ref, atol=1e-5 * np.abs(ref).max())


@pytest.mark.parametrize("fused", [True, False])
@pytest.mark.parametrize("block,min_run", [(None, None), (7, None), (None, 4), (7, 4)])
@pytest.mark.parametrize("scheme", SCHEMES)
def test_split_passes_compute_what_the_one_kernel_pass_does(scheme, block, min_run, fused):
    """split.py's passes (radial.py for distance and anchor links, configurable.py for ConfigurableJoints)
    against forces.links, on the same links: forces, torques, the diagonal blocks (Jacobi's majorant with
    it, CG's exact ones without) and the blocks the CG scheme keeps for A p. The native comparison above
    checks forces only; the blocks decide the update. float32: 1e-5 of the largest. block = 7: the passes in
    blocks of 7 links (the last one short), as large sheets run them on the CPU. min_run = 4: runs of 4 links
    and more are gathered as runs (split.layout; on this small sheet none reaches the default), with dummy
    links across the gaps. The random state turns nodes up to 180 degrees against their neighbours, so both
    ranges of configurable.py's arctangent, and links beyond and inside the soft limit, are met. fused =
    False: above FastOptions.fused_max_nodes, where the jacobi scheme's runs take two launches too (law_run,
    scatter_run_b), as the CG scheme's do."""
    from springmesh.solvers.fast.vectorized import configurable, radial

    model = _mixed_laws()
    layout = {"cpu_block": block, "min_run": min_run, "fused_max_nodes": None if fused else 0}
    options = dataclasses.replace(model.options.fast, **{k: v for k, v in layout.items() if v is not None})
    s = _random_state(model, np.random.default_rng(6), turn=1.5)
    rv = rot.to_rotation_vector(rot.multiply(s.rotations[model.link_ends[:, 0]],
                                             rot.conjugate(s.rotations[model.link_ends[:, 1]])))
    angle = np.linalg.norm(rv, axis=1)[model.link_law == sm.LinkLaw.CONFIGURABLE]
    assert np.any(angle > np.pi / 2) and np.any(angle < np.pi / 2)  # both ranges of the arctangent
    out = {}
    for split_on in (True, False):
        fs = FastSolver(model, options=dataclasses.replace(options, split_passes=split_on), scheme=scheme)
        assert [p.module for p in fs.passes] == ([radial, configurable] if split_on else [])
        assert fs.L_split == (fs.L if split_on else 0)
        if split_on and block is not None:
            assert all(p.block == block for p in fs.passes) and fs.passes[0].count % block != 0
        runs = [blk for p in fs.passes for blk in p.blocks if blk[4] is not None]
        dummies = int(np.count_nonzero(fs.link_order < 0))
        if split_on and min_run is not None:
            assert len(runs) >= 4 and dummies > 0
        else:
            assert not runs and dummies == 0
        # outside the CG scheme's store a run is one link_run launch, node a's side in a second set (flat.merge)
        assert (fs.fused_a_side is not None) == (bool(runs) and fused)
        fs.load(s)
        fs._links(fs.x, fs.q, 1.0, store=scheme == "cg")
        real = fs.link_order >= 0
        back = np.argsort(fs.link_order[real])  # to the model's link order
        assert np.array_equal(fs.link_order[real][back], np.arange(model.link_count))
        out[split_on] = [a.numpy()[real][back] if a.shape[0] == fs.L else a.numpy()
                         for a in (fs.F, fs.T, fs.Dt, fs.Dr, fs.cg_direction, fs.cg_scales, fs.cg_arm)]
        assert fs.F.shape == fs.T.shape == (3, fs.total) and fs.Dt.shape == fs.Dr.shape == (6, fs.total)
    if scheme == "cg":  # the stored direction is zero inside the soft limit: links on both sides of it
        u = np.linalg.norm(out[False][4][model.link_law == sm.LinkLaw.CONFIGURABLE], axis=1)
        assert np.any(u == 0.0) and np.any(u > 0.99)
    for name, got, want in zip(("F", "T", "Dt", "Dr", "st_u", "st_s", "st_arm"), out[True], out[False]):
        scale = max(np.abs(want).max(), 1e-30)
        if scheme == "cg" or name in ("F", "T", "Dt", "Dr"):
            assert scale > 1e-6, name
        np.testing.assert_allclose(got, want, atol=1e-5 * scale, err_msg=name)


@pytest.mark.parametrize("block", [None, 7])
@pytest.mark.parametrize("min_run", [4, 12])
def test_cg_product_over_runs_is_the_one_kernel_product(min_run, block):
    """vectorized/matvec.links_run (the CG's J^T S J p over a run of links, each node's side into rows that the dot
    pass adds in) against cg.cg_matvec_links over every link, on the blocks a random state's link pass stores
    and a random p: SpringJoints that turn their attachment, distance links and ConfigurableJoints with angular
    blocks, in runs of 4 links and more (every link of this sheet in a run) or of 12 (some links left to the
    general kernel), and in blocks of 7 links (the last one short). float32 sums in another order: 1e-5 of the
    largest entry."""
    import warp as wp

    from springmesh.solvers.fast import cg
    from springmesh.solvers.fast.vectorized.matvec import links_run

    model = _mixed_laws()
    layout = {"min_run": min_run} if block is None else {"min_run": min_run, "cpu_block": block}
    fs = FastSolver(model, options=dataclasses.replace(model.options.fast, **layout), scheme="cg")
    rng = np.random.default_rng(8)
    fs.load(_random_state(model, rng, turn=1.5))
    fs._links(fs.x, fs.q, 1.0, store=True)
    plan = fs._cg_link_launches()
    kernels = [k for k, _, _ in plan]
    assert kernels.count(links_run) >= 4 and (cg.cg_matvec_links in kernels) == (min_run > 4)
    assert np.any(fs.cg_scales.numpy()[:, 2] > 0) and np.any(np.abs(fs.cg_arm.numpy()) > 0)
    c = fs.cg
    c.pt.assign(rng.standard_normal((fs.total, 3)).astype(np.float32))
    c.pr.assign(rng.standard_normal((fs.total, 3)).astype(np.float32))
    out = []
    for launches in (plan, [(cg.cg_matvec_links, fs.L, [0, fs.l_a, fs.l_b, fs.cg_direction, fs.cg_scales,
                                                        fs.cg_arm, c.pt, c.pr, c.yt, c.yr])]):
        for arr in (c.yt, c.yr, c.sides):
            arr.zero_()
        for kernel, dim, args in launches:
            wp.launch(kernel, dim, args, device=fs.device)
        sides = c.sides.numpy()
        out.append(np.concatenate([c.yt.numpy() + (sides[0:3] + sides[6:9]).T,
                                   c.yr.numpy() + (sides[3:6] + sides[9:12]).T]))
    got, want = out
    assert np.abs(want).max() > 1e-3
    np.testing.assert_allclose(got, want, atol=1e-5 * np.abs(want).max())


@pytest.mark.parametrize("law", ["SJ", "CJ"])
def test_cg_flat_kernels_follow_the_general_ones(law):
    """vectorized/cgnodes (the CG iteration's per-body passes on flat views, the dot products summed a scene at a
    time) against cg.py's kernels (FastOptions.flat_kernels off), on a batch of two of the paper's 6x6 sheets
    over the cube's landing (250 steps, the cube's contacts and the CJ sheet's turning nodes and angular blocks
    in the solve): the same positions to 1e-4 m and the same D_mean to 1e-4 of it in each scene (float32 products
    in another order, over 250 steps of a landing), and both scenes alike to the digit (each scene's sums its
    own). Runs of 4 links and more (min_run = 4), so that both paths add the link runs' sums (matvec.SIDES) into
    y: cgnodes.dot, and cg.cg_dot where the CPU's runs meet the general per-body kernels."""
    model = sm.build(sheet_scene(law, 6))
    out = {}
    for flat in (True, False):
        options = dataclasses.replace(model.options.fast, flat_kernels=flat, min_run=4)  # runs: matvec.SIDES
        fs = FastSolver([model, model], options=options, scheme="cg")
        assert (fs._cg_flat_launches() is not None) == flat
        assert any(blk[4] is not None for p_ in fs.passes for blk in p_.blocks)
        fs.advance(250)
        out[flat] = fs.positions(), fs.metrics()[:, 0]
        assert fs.states()[0].body_contact_force[0, 1] > 1.0  # the cube is on the sheet
        assert out[flat][1][0] == out[flat][1][1]
    np.testing.assert_allclose(out[True][0], out[False][0], atol=1e-4)
    np.testing.assert_allclose(out[True][1], out[False][1], rtol=1e-4)
    assert out[True][1][0] < -0.1


def test_layout_puts_a_grid_in_one_run_per_family_and_keeps_every_link():
    """split.layout on the paper's 50x50 grid: its four families (offsets 1, 50, 51, 52) become four runs, with
    a dummy link at each row end (148), and every link is in exactly one slot with its own ends. On a lattice
    with 45% of its links taken away at random the runs break where gaps exceed MAX_GAP, and the same
    holds: each real link once, dummies only inside runs, and every run affine (slot k joins a0 + k, b0 + k)."""
    from springmesh.solvers.fast.vectorized import split

    model = sm.build(sheet_scene("SJ", 50))
    ends, min_run = model.link_ends, model.options.fast.min_run
    rng = np.random.default_rng(11)
    for case, (a, b) in {"grid": ends.T, "thinned": ends[rng.random(len(ends)) < 0.55].T}.items():
        link, sa, sb, segments = split.layout(a, b, min_run)
        real = link >= 0
        assert np.array_equal(np.sort(link[real]), np.arange(a.size)), case
        assert np.array_equal(sa[real], a[link[real]]) and np.array_equal(sb[real], b[link[real]]), case
        covered = 0
        for first, count, affine in segments:
            assert first == covered
            covered += count
            k = np.arange(count)
            if affine:
                assert count >= min_run
                assert np.array_equal(sa[first:first + count], sa[first] + k)
                assert np.array_equal(sb[first:first + count], sb[first] + k)
            else:
                assert np.all(real[first:first + count])  # no dummies outside runs
        assert covered == link.size
        if case == "grid":
            assert len(segments) == 4 and all(affine for *_, affine in segments)
            assert np.count_nonzero(~real) == 148
        else:  # both kinds of segment
            assert {affine for *_, affine in segments} == {True, False}


def test_flat_kernels_do_what_the_general_ones_do():
    """flat.py's update_nodes and predict (flat float views, selects, the turn's sine and cosine by doubling)
    against integration.update and integration.predict on the same state, forces and blocks: the predicted positions and
    rotations (predict_rows' too, and its rows: exact copies of the predicted state), then velocities, positions, spins
    and rotations after one jacobi update of the nodes. The sheet has nodes locked in position (the perimeter), in
    rotation (three nodes), in
    one translation or rotation axis (six nodes, one for each axis), and spins from 1e-3 to 4 rad of half-angle
    a substep, so the series and the doubled series are both met. float32 round-off: 1e-5 of each quantity's
    largest value (the rotations: of 1)."""
    data = sheet(mesh__nodes__kind="rigid", links__law="configurable", mesh__nodes__radius=0.0,
                 mesh__nodes__angular_drag=0.05, mesh__nodes__drag=0.1, mesh__nodes__gravity=True)
    data["freeze"] = [{"select": "perimeter", "lock": "position"},
                      {"select": "indices", "indices": [8, 9, 10], "lock": "rotation"}]
    model = build(data)
    lock = model.node_lock.copy()
    for axis, node in enumerate((15, 16, 17, 22, 23, 24)):
        lock[node, axis] = True  # one translation or rotation axis locked on each of six interior nodes
    model = dataclasses.replace(model, node_lock=lock)
    s = _random_state(model, np.random.default_rng(8), turn=1.0)
    rng = np.random.default_rng(9)
    half = np.exp(rng.uniform(np.log(1e-3), np.log(4.0), model.node_count))  # the turn's half-angle a substep
    out = {}
    for vectorized in (True, False):
        # min_run = 4: runs on this small sheet, and so link_run's rows
        options = dataclasses.replace(model.options.fast, min_run=4, flat_kernels=vectorized)
        fs = FastSolver(model, options=options, scheme="jacobi")
        assert (fs._node_update is not None) == (fs._predict is not None) == vectorized
        w = np.random.default_rng(10).standard_normal((model.node_count, 3))
        w *= (2.0 * half / fs.h / np.linalg.norm(w, axis=1))[:, None]
        s2 = s.copy()
        s2.angular_velocities = w  # on locked axes too: neither update may turn a node that cannot spin
        fs.load(s2)
        if vectorized:  # predict_rows: predict, and the predicted state as rows for link_run, copied exactly
            assert fs._predict_all(rows=True)
            xp, qp = fs.xp.numpy(), fs.qp.numpy()
            for rows, want in zip(fs.rows, (xp, qp, fs.v.numpy(), fs.w.numpy())):
                np.testing.assert_array_equal(rows.numpy(), want.T)
            fs.xp.zero_()
        fs._predict_all()
        if vectorized:
            np.testing.assert_array_equal(fs.xp.numpy(), xp)
            np.testing.assert_array_equal(fs.qp.numpy(), qp)
        fs._links(fs.x, fs.q, 1.0)
        fs._contacts(fs.x, fs.x, fs.q, 1.0, 0)
        if vectorized:  # what _substep launches for the nodes
            from springmesh.solvers.fast.vectorized.flat import update_nodes

            fs.wp.launch(update_nodes, fs.N, fs._node_update, device=fs.device)
        else:
            fs._update(0, fs.N)
        out[vectorized] = [a.numpy()[: fs.N] for a in (fs.xp, fs.qp, fs.v, fs.x, fs.w, fs.q)]
    assert np.linalg.norm(out[False][4], axis=1).max() * fs.h / 2 > 1.0  # spins beyond the series' range
    for name, got, want in zip(("xp", "qp", "v", "x", "w", "q"), out[True], out[False]):
        scale = 1.0 if name in ("q", "qp") else np.abs(want).max()
        assert scale > 1e-3, name
        np.testing.assert_allclose(got, want, atol=1e-5 * scale, err_msg=name)


def test_contact_forces_match_native():
    """Nodes pressed into a box, a sphere and a plane: the same C1 penalty normal forces on nodes and bodies."""
    data = sheet(mesh__nodes__radius=0.5, contact={"stiffness": 1e4})
    data["bodies"] = [
        {"name": "box", "shape": "box", "size": [2.0, 1.0, 2.0], "mass": 5.0, "position": [2.5, 0.45, 2.5]},
        {"name": "ball", "shape": "sphere", "radius": 1.0, "mass": 5.0, "position": [4.0, -0.9, 4.0]},
        {"name": "floor", "shape": "plane", "motion": "static", "position": [0.0, -0.45, 0.0]},
    ]
    model = build(data)
    s = sm.State.initial(model)
    rng = np.random.default_rng(5)
    s.positions = s.positions + 0.03 * rng.standard_normal(s.positions.shape) * ~model.node_lock[:, :3]
    ns = NativeSolver(model)
    X, Q, V, W = ns._unpack(s)
    ns._start = (X, Q, np.zeros((X.shape[0], 6)))
    asm, body_f, node_f = ns.forces(X, Q, V, W, matrix=False, static=True)
    ref = np.where(ns.free, asm.force, 0.0)
    got = _fast_forces(model, s, 0.0)
    assert np.count_nonzero(np.linalg.norm(node_f, axis=1)) >= 10  # many contacts on every shape
    scale = np.abs(ref).max()
    np.testing.assert_allclose(got[:, :3], ref[:, :3], atol=1e-5 * scale)


def test_free_fall_is_the_semi_implicit_sequence():
    """A free sheet under gravity (its links stay at rest): v_k = k h g, x_k = x_0 + h^2 g k (k + 1) / 2 after k
    substeps."""
    data = sheet(mesh__nodes__gravity=True, mesh__nodes__radius=0.0, freeze=[])
    model = build(data)
    fs = FastSolver(model, substeps=3)
    fs.advance(10)
    k, h = 30, model.dt / 3
    s = fs.states()[0]
    g = -9.81
    np.testing.assert_allclose(s.velocities[:, 1], k * h * g, rtol=1e-5)
    np.testing.assert_allclose(s.positions[:, 1] - model.node_position[:, 1], h * h * g * k * (k + 1) / 2, rtol=1e-5)


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="subnormal flushing is x86-64 only")
def test_subnormals_are_flushed_while_stepping_and_the_caller_mode_is_restored():
    """Subnormal float32 values (below 1.2e-38) cost x86 CPUs about a hundred cycles an operation
    (common.flush_subnormals): the solver flushes them to zero while it steps, and leaves the
    caller's floating-point mode as it found it. A node at rest, 1e-39 m from its start and moving at
    1e-39 m/s, with no force on it: flushed, both are exactly 0 after a step; kept, x would stay 1e-39."""
    tiny = np.float32(1e-39)
    assert tiny * np.float32(1.0) != 0.0  # this process keeps subnormals before the solver runs
    model = build(sheet(mesh__nodes__radius=0.0, freeze=[]))
    fs = FastSolver(model, scheme="jacobi")
    fs.x.numpy()[5] = (tiny, 0.0, 0.0)  # on the CPU, views of the device arrays: the displacement itself
    fs.v.numpy()[5] = (0.0, tiny, 0.0)
    assert fs.x.numpy()[5, 0] == tiny
    fs.advance(1)
    assert fs.x.numpy()[5, 0] == 0.0 and fs.v.numpy()[5, 1] == 0.0
    assert tiny * np.float32(1.0) == tiny  # the caller's mode is back


def _rotation_kernels():
    import warp as wp

    from springmesh.solvers.fast import common

    @wp.kernel
    def log_maps(q: wp.array(dtype=wp.quat), out: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        out[i] = common.log_map(q[i])

    @wp.kernel
    def turns(q: wp.array(dtype=wp.quat), w: wp.array(dtype=wp.vec3), h: float, out: wp.array(dtype=wp.quat)):
        i = wp.tid()
        out[i] = common.turn(q[i], w[i], h)

    return wp, log_maps, turns


def _turns_and_axes(rng, count):
    """Rotation angles from 1e-7 rad to pi, log-spaced, about random axes; both sides of the kernels'
    series branches (90 degrees for log_map, 0.2 rad a substep for turn) are inside the range."""
    axes = rng.standard_normal((count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return np.geomspace(1e-7, np.pi * 0.999, count), axes


def test_rotation_vector_of_a_quaternion_is_exact_to_float32():
    """common.log_map (used by the angular drives) against scipy's float64 rotation vector: within
    4e-7 rad + 4e-7 of the angle, a few float32 round-offs (6e-8 each), on both of its branches."""
    from scipy.spatial.transform import Rotation

    wp, log_maps, _ = _rotation_kernels()
    rng = np.random.default_rng(3)
    angles, axes = _turns_and_axes(rng, 400)
    rv = axes * angles[:, None]
    quats = Rotation.from_rotvec(rv).as_quat()  # x, y, z, w: Warp's order
    quats[::2] *= -1.0  # either sign of a quaternion is the same rotation
    out = wp.zeros(len(rv), dtype=wp.vec3, device="cpu")
    wp.launch(log_maps, len(rv), [wp.array(quats.astype(np.float32), dtype=wp.quat, device="cpu"), out], device="cpu")
    err = np.linalg.norm(out.numpy() - rv, axis=1)
    assert np.all(err <= 4e-7 + 4e-7 * angles), err.max()


def test_turning_a_quaternion_is_exact_to_float32():
    """common.turn (every spinning node, every substep) against scipy's composition exp(h w) q in float64:
    within 3e-7 in each component (five float32 round-offs of 6e-8), on both sides of its series branch."""
    from scipy.spatial.transform import Rotation

    wp, _, turns = _rotation_kernels()
    rng = np.random.default_rng(4)
    angles, axes = _turns_and_axes(rng, 400)
    h = 0.004
    w = axes * (angles / h)[:, None]
    q0 = Rotation.random(len(w), random_state=5)
    want = (Rotation.from_rotvec(h * w) * q0).as_quat()
    out = wp.zeros(len(w), dtype=wp.quat, device="cpu")
    wp.launch(turns, len(w), [wp.array(q0.as_quat().astype(np.float32), dtype=wp.quat, device="cpu"),
                              wp.array(w.astype(np.float32), dtype=wp.vec3, device="cpu"), h, out], device="cpu")
    got = out.numpy()
    got *= np.sign(np.sum(got * want, axis=1))[:, None]
    assert np.abs(got - want).max() <= 3e-7


def test_hanging_spring_rest_length_is_exact():
    """A node hanging from two distance springs (drag damps its swing): the fast and the native solver's rest positions
    agree."""
    data = sheet(mesh__cells=[1, 1], mesh__nodes__gravity=True, mesh__nodes__radius=0.0, mesh__nodes__mass=0.5,
                 mesh__nodes__drag=2.0,
                 links__law="distance", links__stiffness=50.0, links__damping=20.0, mesh__connectivity=4,
                 freeze=[{"select": "indices", "indices": [0, 1, 2], "lock": "all"}])
    model = build(data)
    sim = sm.Simulator(model, "fast")
    res = sim.run(60.0)
    assert res.settled, res.max_speed
    # node 3 hangs from nodes 1 and 2 by two springs of rest length 1 at right angles: the statics solved
    # independently on the native solver (float64 Newton); float32 positions near 1 m keep 1e-7 m
    ref = sm.Simulator(model, "native").run(60.0)
    assert ref.settled
    np.testing.assert_allclose(res.state.positions[3], ref.state.positions[3], atol=2e-5)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("law", ["SJ", "CJ"])
def test_paper_sheet_rests_where_native_does(law, scheme):
    """The paper's sheets under the 10 kg cube (SJ 10x10 cells; CJ 6x6, with turning nodes and angular
    drives): D_mean within 0.5% of the converged native solve, and the cube's weight carried by the contacts."""
    cells, duration = (10, 60.0) if law == "SJ" else (6, 90.0)
    scene = _with_scheme(sheet_scene(law, cells).with_updates({"simulation.duration": duration}), scheme)
    model = sm.build(scene)
    fast = sm.Simulator(model, "fast").run()
    native = sm.Simulator(model, "native").run()
    assert fast.settled and native.settled, (fast.error, native.error)
    d_f, d_n = metrics.d_mean(model, fast.state), metrics.d_mean(model, native.state)
    assert d_n < -0.1
    assert abs(d_f - d_n) <= 0.005 * abs(d_n), (d_f, d_n)
    np.testing.assert_allclose(fast.state.body_contact_force[0, 1], 98.1, rtol=2e-3)


def test_a_node_pressed_into_the_cubes_side_comes_to_rest():
    """The paper's CJ 50x50 sheet under the 10 kg, 1 m cube, with a drag of 1/s so that it stops swinging: nodes
    squeezed between the cube's side and their links once flipped in and out of contact every substep (1 m/s at
    t = 12 s, the cube's contact force 105 N for its 98.1 N weight), because each substep took a contact in only
    where the prediction x + h v touched. At 12 s every node is within 0.02 m/s of rest (the swing decays to
    about 0.006 m/s by then), the contacts carry the weight within 0.5%, and D_mean is within 0.5% of the
    stored converged native answer (a drag from t = 0 moves the rest state by less than that here)."""
    from springmesh.experiments import paper

    scene = paper.paper_scene("CJ", 50, 10.0, 1.0, dt=None).with_updates({"mesh.nodes.drag": 1.0,
                                                                           "bodies.cube.drag": 1.0})
    model = sm.build(scene)
    s = sm.Simulator(model, "fast").step(1200)
    assert np.max(np.linalg.norm(s.velocities, axis=1)) < 0.02
    assert metrics.contact_force(model, s)[1] == pytest.approx(98.1, rel=0.005)
    ref = paper.native_reference()[0][paper.reference_key("CJ", "original", 50, 10.0, 1.0)]
    assert abs(metrics.d_mean(model, s)) == pytest.approx(ref.d_mean_m, rel=paper.REFERENCE_TOLERANCE)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_batch_equals_one_by_one(scheme):
    """Three sheets of different stiffness in one launch give what each gives alone (CPU sums run in order)."""
    scenes = [_with_scheme(sj_sheet(6).with_updates({"links.stiffness": k}), scheme) for k in (10.0, 20.0, 40.0)]
    models = [sm.build(s) for s in scenes]
    batch = FastSolver(models)
    batch.advance(150)
    together = batch.metrics()[:, 0]
    alone = []
    for m in models:
        fs = FastSolver(m, substeps=batch.substeps)  # a batch runs at the substeps its stiffest scene needs
        fs.advance(150)
        alone.append(fs.metrics()[0, 0])
    np.testing.assert_allclose(together, alone, rtol=1e-6)
    assert together[0] < together[1] < together[2] < 0  # stiffer sheets dent less: the scenes really differ


def test_device_metrics_match_host_metrics():
    model = sm.build(sj_sheet(6))
    fs = FastSolver(model)
    fs.advance(100)
    s = fs.states()[0]
    d_mean, d_max = fs.metrics()[0]
    assert d_mean == pytest.approx(metrics.d_mean(model, s), rel=1e-5)
    assert d_max == pytest.approx(abs(metrics.d_max(model, s)), rel=1e-5)


def test_every_kernel_compiles_for_an_h100(tmp_path):
    """The CUDA build of the fast solver's kernels, made here without a GPU: Warp ships NVRTC, which compiles
    for sm_90 (H100) with no driver. A kernel that builds for the CPU but not for CUDA (a native snippet
    left unguarded, an intrinsic the GPU lacks) fails here instead of on the first GPU run."""
    import warp as wp

    from springmesh.solvers.fast import cg, common, contacts, forces, integration, metrics
    from springmesh.solvers.fast.vectorized import cgnodes, configurable, flat, matvec, radial

    if 90 not in wp.get_cuda_supported_archs():
        pytest.skip("this Warp build has no NVRTC for sm_90")
    stages = ((common, 2), (forces, 2), (contacts, 4), (integration, 3), (cg, 10), (metrics, 3))
    for module, least in (*stages, (radial, 6), (configurable, 6), (flat, 3), (matvec, 1), (cgnodes, 6)):
        (ptx,) = wp.compile_aot_module(module, arch=90, module_dir=tmp_path, use_ptx=True)
        entries = {line.split()[2].split("(")[0] for line in ptx.read_text().splitlines()
                   if line.startswith(".visible .entry")}
        keys = {k.key for k in vars(module).values() if isinstance(k, wp.Kernel)}
        assert len(keys) >= least
        built = {key for key in keys
                 if any(e.startswith(key + "_") and e.endswith("_cuda_kernel_forward") for e in entries)}
        assert built == keys, module.__name__


def test_cuda_request_falls_back_to_cpu_with_a_warning():
    import warp as wp

    if wp.get_cuda_device_count() > 0:
        pytest.skip("this machine has a GPU: nothing to fall back from")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert pick_device("cuda") == "cpu"
    assert any("no CUDA GPU" in str(w.message) for w in caught)
    assert pick_device("auto") == "cpu"
    with pytest.raises(SceneError, match="fast.device"):
        pick_device("tpu")


def test_substeps_follow_the_stability_bound():
    """h^2 k_ii / m_i <= 0.5 on every node: 4x stiffer links need 2x the substeps."""
    base = sm.build(sj_sheet(10))
    stiff = sm.build(sj_sheet(10).with_updates({"links.stiffness": 160.0}))
    assert auto_substeps(stiff) >= 4 * auto_substeps(base) - 1


def _rubber(cells=10, **updates):
    return sm.load_scene("rubber-sheet-cube").with_updates(
        {"mesh.cells": [cells, cells], "mesh.spacing": 0.2 / cells, "mesh.nodes.radius": 0.1 / cells, **updates})


@pytest.mark.parametrize("moving", [False, True])
def test_material_element_forces_match_native(moving):
    """Hinge and area elements of a calibrated rubber sheet (with its links), at a random state."""
    model = sm.build(_rubber(6, bodies=[], **{"metrics.load": None}))
    assert model.hinge_nodes.shape[0] and model.area_nodes.shape[0]
    rng = np.random.default_rng(11)
    s = sm.State.initial(model)
    free = ~model.node_lock[:, :3]
    s.positions = s.positions + 0.003 * rng.standard_normal(s.positions.shape) * free
    s.velocities = 0.1 * rng.standard_normal(s.velocities.shape) * free
    ref = _native_forces(model, s, static=not moving)
    got = _fast_forces(model, s, 1.0 if moving else 0.0)
    scale = np.abs(ref).max()
    assert scale > 1e-3
    np.testing.assert_allclose(got, ref, atol=1e-5 * scale)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_material_sheet_rests_where_native_does(scheme):
    """The calibrated rubber sheet under its 200 g cube (10x10 cells, hinges and area terms): D_mean within 0.5%."""
    model = sm.build(_with_scheme(_rubber(10), scheme))
    fast = sm.Simulator(model, "fast").run()
    native = sm.Simulator(model, "native").run()
    assert fast.settled and native.settled, (fast.error, native.error)
    d_f, d_n = metrics.d_mean(model, fast.state), metrics.d_mean(model, native.state)
    assert abs(d_f - d_n) <= 0.005 * abs(d_n), (d_f, d_n)


@pytest.mark.parametrize("moving", [False, True])
def test_self_contact_forces_match_native(moving):
    """Rigid node spheres overlapping their neighbours (radius 0.6 of the spacing, positions shaken, spinning):
    the node-node normal force, its damper and the viscous-Coulomb friction, with their torques, as the native
    solver computes them. 1e-5 of the largest force: float32 sums of a few terms (links alone meet this too)."""
    data = sheet(mesh__nodes__kind="rigid", mesh__nodes__radius=0.6, mesh__nodes__angular_drag=0.0,
                 mesh__nodes__friction_static=0.6, mesh__nodes__friction_dynamic=0.4,
                 contact={"self_collision": True, "stiffness": 50.0, "slip_speed": 0.5})
    data["freeze"] = [{"select": "perimeter", "lock": "position"}]
    model = build(data)
    s = _random_state(model, np.random.default_rng(11))
    no_contact = build({**data, "contact": {"self_collision": False, "stiffness": 50.0}})
    ref = _native_forces(model, s, static=not moving)
    got = _fast_forces(model, s, 1.0 if moving else 0.0)
    links_only = _native_forces(no_contact, s, static=not moving)
    scale = np.abs(ref).max()
    # the contacts carry a good part of the forces; moving, their friction turns the nodes too
    # (a normal force acts along the arm and has no torque)
    assert np.abs(ref - links_only)[:, :3].max() > 0.2 * scale
    if moving:
        assert np.abs(ref - links_only)[:, 3:].max() > 0.01 * scale
    np.testing.assert_allclose(got, ref, atol=1e-5 * scale)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_self_collision_rests_a_node_on_another_at_the_penalty_depth(scheme):
    """Node 3 of a 1x1 square (negligible springs) dropped 0.5 m onto frozen node 0 rests where the C1
    penalty carries its weight: k (d - s/2) = m g, s = 0.001 r, so its centre sits 2r - d above node 0.
    Within 2% of d (d = 1.2 mm; float32 positions near 1 m round at 1e-7 m). Without self-collision it
    falls past."""
    k, m, r, g = 100.0, 0.01, 0.5, 9.81
    data = square_of_nodes(duration=3.0, contact={"self_collision": True, "stiffness": k}, fast={"scheme": scheme})
    assert (data["mesh"]["nodes"]["mass"], data["mesh"]["nodes"]["radius"]) == (m, r)
    depth = m * g / k + 0.5 * 1e-3 * r
    for on in (True, False):
        data["contact"]["self_collision"] = on
        sim = sm.Simulator(build(data), "fast")
        s = sim.state()
        s.positions[3] = [0.0, 1.5, 0.0]
        sim.set_state(s)
        sim.run(3.0, until_settled=False)
        y = sim.state().positions[3, 1]
        if on:
            assert y == pytest.approx(2 * r - depth, abs=0.02 * depth)
        else:
            assert y < -5.0


@pytest.mark.parametrize("scheme", SCHEMES)
def test_sheet_pressed_by_its_own_spheres_rests_where_native_does(scheme):
    """A frozen-perimeter sheet sagging under its weight whose node spheres overlap their four neighbours by
    0.1 of the spacing (frictionless): the contacts' in-plane push (8 N per pair, against 10 N/m links) is a
    compression that softens the sheet, so it sags about 38% more than without self-collision. D_mean within
    0.5% of native (the float32 rest-state tolerance of the other fast-solver tests; measured 1e-5); the runs
    without self-collision show that the tolerance separates the two."""
    data = sheet(mesh__cells=[8, 8], mesh__nodes__radius=0.55, mesh__nodes__gravity=True,
                 mesh__nodes__friction_static=0.0, mesh__nodes__friction_dynamic=0.0,
                 contact={"self_collision": True, "stiffness": 80.0}, fast={"scheme": scheme})
    out = {}
    for on in (True, False):
        data["contact"]["self_collision"] = on
        model = build(data)
        fast = sm.Simulator(model, "fast").run()
        native = sm.Simulator(model, "native").run()
        assert fast.settled and native.settled, (fast.error, native.error)
        out[on] = metrics.d_mean(model, fast.state), metrics.d_mean(model, native.state)
    (d_f, d_n), (_, d_off) = out[True], out[False]
    assert abs(d_f - d_n) <= 0.005 * abs(d_n), (d_f, d_n)
    assert 1.25 < d_n / d_off < 1.5, (d_n, d_off)


def test_batched_self_collision_keeps_scenes_apart():
    """Two copies of one sheet at the same coordinates in one batch: their spheres overlap in space but
    belong to different scenes, so each rests as it does alone (the grid's groups)."""
    data = sheet(mesh__nodes__radius=0.55, mesh__nodes__gravity=True, contact={"self_collision": True,
                                                                               "stiffness": 80.0})
    model = build(data)
    alone = FastSolver(model)
    alone.advance(200)
    pair = FastSolver([model, model])
    pair.advance(200)
    a, (b0, b1) = alone.states()[0], pair.states()
    np.testing.assert_allclose(b0.positions, a.positions, atol=1e-6)
    np.testing.assert_allclose(b1.positions, a.positions, atol=1e-6)


def test_nan_mid_run_is_reported_and_keeps_the_last_good_state():
    model = sm.build(sj_sheet(6))
    sim = sm.Simulator(model, "fast")
    sim.step(5)
    bad = sim.state()
    bad.velocities[7] = np.nan
    sim.set_state(bad)
    res = sim.run(1.0)
    assert res.error is not None and "fast.substeps" in res.error
    with pytest.raises(SimulationError):
        sim.solver.step(bad)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_trajectory_converges_to_native_as_dt_shrinks(scheme):
    """A sheet pulled by a point force from rest: the fast and the native path agree better as dt falls.

    Both schemes are first order (backward Euler; one block-Jacobi iteration of it per substep), so
    their gap at fixed times must shrink with dt: below 2% of the final displacement at dt = 1 ms, and
    less than 0.6x the gap at 2 ms (first order would give 0.5x).
    """
    gaps = {}
    for dt in (0.002, 0.001):
        data = sheet(simulation={"dt": dt, "duration": 1.0, "gravity": [0.0, -9.81, 0.0]}, mesh__nodes__radius=0.0)
        data["forces"] = [{"select": "indices", "indices": [24], "force": [0.0, -5.0, 0.0]}]
        data["fast"] = {"scheme": scheme}
        model = build(data)
        paths = {}
        every = int(round(0.1 / dt))
        for solver in ("native", "fast"):
            sim = sm.Simulator(model, solver)
            ys = []
            for k in range(6 * every):
                sim.step()
                if (k + 1) % every == 0:
                    ys.append(sim.state().positions[24, 1])
            paths[solver] = np.array(ys)
        gaps[dt] = float(np.abs(paths["fast"] - paths["native"]).max())
        final = abs(paths["native"][-1])
    assert gaps[0.001] <= 0.02 * final, gaps
    assert gaps[0.001] < 0.6 * gaps[0.002], gaps


def test_cg_scheme_follows_a_falling_cloth_as_native_does():
    """A stiff, damped cloth (the original's Scene 2 settings, 10x10, rigid nodes) hung by two corners.

    After 0.5 s the native solver's lowest node has fallen 1.29 m. The cg scheme solves backward Euler each
    substep, so it falls nearly as far (within 15%: it takes two substeps of dt / 2 where native takes one dt,
    and backward Euler's numerical damping is first order in the step); one jacobi sweep per substep lets the
    cloth fall only a few cm, which is why the jacobi scheme is for rest states only.
    """
    data = sheet(mesh__cells=[10, 10], mesh__spacing=0.5, mesh__origin=[0.0, 13.0, 0.0],
                 mesh__nodes__kind="rigid", mesh__nodes__radius=0.25, mesh__nodes__gravity=True,
                 mesh__nodes__drag=0.1, links__stiffness=1000.0, links__damping=100.0, links__tolerance=0.025,
                 freeze=[{"select": "indices", "indices": [0, 10], "lock": "position"}])
    drops = {}
    for name, scheme in (("native", None), ("cg", "cg"), ("jacobi", "jacobi")):
        if scheme:
            data["fast"] = {"scheme": scheme}
        model = build(data)
        sim = sm.Simulator(model, "native" if scheme is None else "fast")
        sim.step(50)
        drops[name] = 13.0 - float(sim.state().positions[:, 1].min())
    assert drops["native"] > 1.0
    assert drops["cg"] == pytest.approx(drops["native"], rel=0.15), drops
    assert drops["jacobi"] < 0.2 * drops["native"], drops


def test_turning_grasp_friction_stays_near_native(tmp_path):
    """The grippers test's strip, flipped on both solvers: the jaws' friction must stay as small as
    native's (tens of N at most: the strip weighs 0.15 N and turns with the jaws). The jaws squeeze each
    node 0.1 m deep; if the two bodies' velocities were compared at different points (the node's
    surface and the jaw's face), the nodes would roll at 0.6 of the jaws' turn rate and the friction
    springs would load up to hundreds of N. 5x native's peak is the bar."""
    from ..physics.test_grippers import STRIP

    path = tmp_path / "strip.toml"
    path.write_text(STRIP)
    sc = sm.load_scene(path).with_updates({"fast": {"substeps": 2, "cg_iterations": 20}})
    peaks = {}
    for solver in ("native", "fast"):
        sim = sm.simulator(sm.build(sc), solver)
        peak = [0.0]
        sim.run(on_step=lambda s: peak.__setitem__(0, max(peak[0], float(np.linalg.norm(s.body_friction_force[0])))))
        peaks[solver] = peak[0]
    assert peaks["fast"] < 5.0 * max(peaks["native"], 1.0), peaks


@pytest.mark.parametrize("scheme", SCHEMES)
def test_self_collision_grid_follows_the_nodes_in_a_captured_step(scheme, monkeypatch):
    """Two free nodes 10 m apart run head-on at 1 m/s (gravity off, negligible springs): they meet 4.5 s
    later, 4.5 m from where the hash grid first saw them, and bounce there. The step runs as a captured
    Warp graph; replayed, it must rebuild the grid as launching the kernels one by one does (a grid left
    as captured sees the nodes 10 m apart, and they pass through each other). The pair's momentum stays
    zero: each thread writes its own side of the pair, and the two balance."""
    data = square_of_nodes(spacing=10.0, frozen=(2, 3), gravity=(0.0, 0.0, 0.0), duration=8.0,
                           contact={"self_collision": True, "stiffness": 100.0}, fast={"scheme": scheme})
    ends = []
    for capture in (True, False):
        if not capture:
            monkeypatch.setattr(FastSolver, "_can_capture", lambda self: False)
        sim = sm.Simulator(build(data), "fast")
        s = sim.state()
        s.velocities[0] = [1.0, 0.0, 0.0]
        s.velocities[1] = [-1.0, 0.0, 0.0]
        sim.set_state(s)
        sim.run(8.0, until_settled=False)
        assert (sim.solver._graph is not None) == capture
        ends.append(sim.state())
    end, direct = ends
    assert end.positions[1, 0] - end.positions[0, 0] > 1.0  # apart again, in their first order
    assert end.velocities[0, 0] < 0.0 < end.velocities[1, 0]  # moving away (the damped contact keeps little)
    assert abs(end.velocities[0, 0] + end.velocities[1, 0]) < 1e-5
    np.testing.assert_allclose(end.positions, direct.positions, atol=1e-6)


def _ball_on_beehive(friction: float):
    """The calibrated beehive sheet of issue 20 (10x10 cells of 1 cm, E 0.5 MPa, nu 0.45, t 3 mm, perimeter held)
    under a 50 g sphere of radius 1.5 cm, which may only move vertically (the paper's cube convention): free, it rolls
    around its dent like a marble on both solvers, and its rest place depends on that path."""
    return sm.scene_from_dict({
        "name": "beehive-sphere", "simulation": {"dt": 0.01, "duration": 5.0},
        "mesh": {"topology": "beehive", "cells": [10, 10], "spacing": 0.01,
                 "nodes": {"kind": "point", "radius": 0.005, "friction_static": friction,
                           "friction_dynamic": friction}},
        "links": {"law": "distance"},
        "material": {"youngs_modulus": 0.5e6, "poisson_ratio": 0.45, "thickness": 0.003, "density": 1100.0},
        "freeze": [{"select": "perimeter", "lock": "position"}],
        "bodies": [{"name": "ball", "shape": "sphere", "radius": 0.015, "mass": 0.05, "position": [0.05, 0.0, 0.045],
                    "place_on_mesh": True, "lock_position": [True, False, True], "lock_rotation": [True, True, True],
                    "friction_static": friction, "friction_dynamic": friction}]})


def _box_on_pad():
    """A 3-layer pad of 6x6 cells of 1 cm (1 g point nodes, 5 mm colliders on every layer, zero-length anchors of
    50 N/m), its bottom layer held, under a 0.1 kg box that may only move vertically."""
    return sm.scene_from_dict({
        "name": "pad-box", "simulation": {"dt": 0.01, "duration": 30.0},
        "mesh": {"topology": "grid", "cells": [6, 6], "spacing": 0.01, "layers": 3,
                 "nodes": {"kind": "point", "mass": 0.001, "radius": 0.005}},
        "links": {"law": "anchor", "stiffness": 50.0, "damping": 0.5, "tolerance": 0.0},
        "freeze": [{"select": "bottom-layer", "lock": "position"}],
        "bodies": [{"name": "box", "shape": "box", "size": [0.03, 0.01, 0.03], "mass": 0.1,
                    "position": [0.03, 0.0, 0.03], "place_on_mesh": True, "lock_position": [True, False, True],
                    "lock_rotation": [True, True, True]}]})


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("case", ["beehive-sphere", "pad-box"])
def test_loads_on_a_beehive_and_a_pad_rest_where_native_does(case, scheme):
    """Issue 20's cases: fast carried 0.106 N of the sphere's 0.49 N and never settled; the pad never settled.

    Causes: the CG scheme reported each contact's force at the substep's prediction, not the one it applied (off by
    up to ten times the load with a 0.2 g node on a 1.2e5 N/m contact), and its iteration count ignored a heavy
    body's block of many stiff contacts (the pad stayed unconverged at 10 iterations). On jacobi the box moved
    explicitly against its contacts at h omega about 4 and jittered (integration.grade). The sphere case is
    frictionless: with friction the nodes under it stick where their different paths left them (25 um apart), and
    the rest state is not unique. D_mean within 0.5% (the float32 rest-state tolerance of the other tests), the
    load's weight carried within 0.2%."""
    scene = _with_scheme(_ball_on_beehive(0.0) if case == "beehive-sphere" else _box_on_pad(), scheme)
    model = sm.build(scene)
    fast = sm.Simulator(model, "fast").run()
    native = sm.Simulator(model, "native").run()
    assert fast.settled and native.settled, (fast.error, native.error)
    d_f, d_n = metrics.d_mean(model, fast.state), metrics.d_mean(model, native.state)
    assert d_n < 0
    assert abs(d_f - d_n) <= 0.005 * abs(d_n), (d_f, d_n)
    weight = metrics.load_weight(model)
    np.testing.assert_allclose(fast.state.body_contact_force[0, 1], weight, rtol=2e-3)
    np.testing.assert_allclose(native.state.body_contact_force[0, 1], weight, rtol=2e-3)


def test_the_reported_contact_force_is_the_applied_one_while_moving():
    """The free sphere rolls around its dent on both solvers without settling in 2 s; over its last second the mean
    contact force the fast solver reports is the sphere's weight (its momentum barely changes), within 2%. Before,
    it reported the force at each substep's prediction: 5.3 N against 0.49 N."""
    scene = _ball_on_beehive(0.4).with_updates({"bodies.ball.lock_position": [False, False, False],
                                               "bodies.ball.lock_rotation": [False, False, False]})
    model = sm.build(scene)
    sim = sm.Simulator(model, "fast")
    sim.step(100)
    v0 = sim.state().body_velocities[0, 1]
    forces = [sim.step().body_contact_force[0, 1] for _ in range(100)]
    v1 = sim.state().body_velocities[0, 1]
    weight = metrics.load_weight(model)
    expected = weight + model.body_mass[0] * (v1 - v0) / 1.0  # the mean force over the second that moved it so
    assert np.mean(forces) == pytest.approx(expected, rel=0.02)
