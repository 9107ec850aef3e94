"""The live web viewer (viser): the sheet coloured by height, bodies, nodes and links on demand; play,
pause, step, reset; the original's runtime parameters and a Regenerate button; pushes on the load
and a node; a live chart of D_mean and the contact force on the load. Also replays recordings.

    viewer = Viewer.for_scene("paper-cube-sj", port=8080)   # or Viewer.for_recording(rec)
    viewer.serve_forever()                                  # or viewer.start() ... viewer.stop()

The server binds to 127.0.0.1 unless told otherwise. Topology goes to the browser once per mesh;
each update sends positions only.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from .. import links
from ..errors import SpringmeshError
from ..model import Shape
from .picture import HEIGHT_COLORS

BANDS = 16  # height bands, each one mesh in one colour of the original's gradient
UPDATE_S = 0.05  # at most 20 scene updates a second


def _import_viser():
    try:
        import viser
    except ImportError:
        raise SpringmeshError("the web viewer needs viser: pip install 'springmesh[viewer]'") from None
    return viser


def _band_colors() -> np.ndarray:
    from matplotlib.colors import LinearSegmentedColormap

    cmap = LinearSegmentedColormap.from_list("springmesh-height", HEIGHT_COLORS)
    return (np.array([cmap(k / (BANDS - 1))[:3] for k in range(BANDS)]) * 255).astype(np.uint8)


def _unit_sphere(level: int = 1):
    """An icosphere of radius 1: (vertices (V, 3) float32, faces (F, 3) uint32)."""
    t = (1 + 5 ** 0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
         [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6],
         [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
         [8, 6, 7], [9, 8, 1]]
    v = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(level):
        cache, nf = {}, []

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                p = v[a] + v[b]
                v.append(p / np.linalg.norm(p))
                cache[key] = len(v) - 1
            return cache[key]

        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    return np.array(v, dtype=np.float32), np.array(f, dtype=np.uint32)


class Viewer:
    """One viser server showing one simulation (or one recording)."""

    def __init__(self, *, host: str = "127.0.0.1", port: int = 8080, solver: str = "native"):
        viser = _import_viser()
        self.solver = solver
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.scene.set_up_direction("+y")
        self.lock = threading.RLock()
        self.playing = False
        self.sim = None
        self.model = None
        self.recording = None
        self.frame = 0
        self._stop = threading.Event()
        self._thread = None
        self._history = {"t": [], "d_mean": [], "force": []}
        self._colors = _band_colors()
        self._last_draw = 0.0
        self._scale = 0.0  # the colour scale's largest |displacement| so far [m]: it grows, never flickers

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    # ------------------------------------------------------------------ construction
    @classmethod
    def for_scene(cls, scene, *, host: str = "127.0.0.1", port: int = 8080, solver: str = "native") -> "Viewer":
        from ..scene import load_scene

        v = cls(host=host, port=port, solver=solver)
        v.scene = load_scene(scene) if isinstance(scene, str) else scene
        v._build_gui_run()
        v._build_gui_material()
        v._build_gui_push()
        v._build_chart()
        v._build_tactile()
        v.regenerate(v.scene)
        return v

    @classmethod
    def for_recording(cls, rec, *, host: str = "127.0.0.1", port: int = 8080) -> "Viewer":
        v = cls(host=host, port=port)
        v.recording = rec
        gui = v.server.gui
        with gui.add_folder("Replay"):
            v.status = gui.add_markdown(f"**{rec.name}**: {rec.frame_count} frames")
            v.legend = gui.add_markdown("")
            v.play_box = gui.add_checkbox("Play", initial_value=False)
            v.frame_slider = gui.add_slider("Frame", min=0, max=max(rec.frame_count - 1, 1), step=1, initial_value=0)
        v.play_box.on_update(lambda _: setattr(v, "playing", v.play_box.value))
        v.frame_slider.on_update(lambda _: v._show_frame(int(v.frame_slider.value)))
        v._build_chart()
        v._triangles = np.asarray(rec.triangles)
        v._aim_camera(np.asarray(rec.positions[0], dtype=float))
        v._show_frame(0)
        return v

    # ------------------------------------------------------------------ GUI
    def _build_gui_run(self):
        gui = self.server.gui
        with gui.add_folder("Run"):
            self.status = gui.add_markdown("starting")
            self.legend = gui.add_markdown("")
            self.play_box = gui.add_checkbox("Play", initial_value=False)
            step = gui.add_button("Step")
            reset = gui.add_button("Reset")
            save = gui.add_button("Save shape")
            self.show_nodes = gui.add_checkbox("Show nodes", initial_value=False)
            self.show_links = gui.add_checkbox("Show links", initial_value=False)
        self.play_box.on_update(lambda _: setattr(self, "playing", self.play_box.value))
        step.on_click(lambda _: self.step(1))
        reset.on_click(lambda _: self.regenerate(self.scene))
        save.on_click(lambda _: self.save_shape())
        self.show_nodes.on_update(lambda _: self.draw(force=True))
        self.show_links.on_update(lambda _: self.draw(force=True))

    def _build_gui_material(self):
        gui = self.server.gui
        sc = self.scene
        ns, ls = sc.mesh.nodes, sc.links
        calibrated = sc.material is not None
        if calibrated:  # k and c come from E, nu, t: show what the model uses, not the unused defaults
            from .. import build

            m = build(sc)
            k_shown, c_shown = float(np.mean(m.link_stiffness)), float(np.mean(m.link_damping))
        else:
            k_shown, c_shown = float(ls.stiffness), float(ls.damping)
        with gui.add_folder("Material"):
            cells = sc.mesh.cells or (10, 10)
            self.p_cells = gui.add_number("Cells", initial_value=int(cells[0]), min=1, max=200, step=1)
            self.p_spacing = gui.add_number("Spacing [m]", initial_value=float(sc.mesh.spacing), min=1e-4, step=0.01)
            label = " (calibrated, mean)" if calibrated else ""
            self.p_k = gui.add_number(f"k [N/m]{label}", initial_value=k_shown, min=0.0, disabled=calibrated)
            self.p_c = gui.add_number(f"c [N s/m]{label}", initial_value=c_shown, min=0.0, disabled=calibrated)
            if calibrated:
                mat = sc.material
                gui.add_markdown(f"From [material]: E = {mat.youngs_modulus:.3g} Pa, nu = {mat.poisson_ratio:g}"
                                 + (f", t = {mat.thickness:g} m" if mat.thickness else ""))
            self.p_friction = gui.add_number("Friction", initial_value=float(ns.friction_static), min=0.0, step=0.05)
            self.p_bounce = gui.add_number("Bounciness", initial_value=float(ns.restitution), min=0.0, max=1.0,
                                           step=0.05)
            radius = ns.radius if ns.radius is not None else sc.mesh.spacing
            self.p_radius = gui.add_number("Collider radius [m]", initial_value=float(radius), min=0.0, step=0.01)
            self.p_layers = gui.add_number("Layers", initial_value=int(sc.mesh.layers), min=1, max=10, step=1)
            self.p_law = gui.add_dropdown("Link law", options=links.law_names(),
                                          initial_value=ls.law)
            regen = gui.add_button("Regenerate")
            self.message = gui.add_markdown("")
        regen.on_click(lambda _: self._regenerate_from_panel())

    def _build_gui_push(self):
        gui = self.server.gui
        with gui.add_folder("Push"):
            down = gui.add_button("Push load down")
            up = gui.add_button("Lift load")
            kick = gui.add_button("Kick centre node")
        down.on_click(lambda _: self.push_load(-1.0))
        up.on_click(lambda _: self.push_load(1.0))
        kick.on_click(lambda _: self.kick_node())

    def _build_chart(self):
        import viser.uplot as uplot

        z = np.zeros(1)
        self.chart = self.server.gui.add_uplot(
            data=(z, z, z),
            series=(uplot.Series(label="t [s]"), uplot.Series(label="D_mean [m]", stroke="#1f3fff", scale="m"),
                    uplot.Series(label="contact force [N]", stroke="#e0201b", scale="N")),
            scales={"x": uplot.Scale(time=False), "m": uplot.Scale(), "N": uplot.Scale()},
            axes=(uplot.Axis(), uplot.Axis(scale="m"), uplot.Axis(scale="N", side=1)),
            title="D_mean and contact force", aspect=1.6,
        )

    def _build_tactile(self):
        """The top layer's contact forces as a pressure image beside the 3D view (viewer.tactile)."""
        gui = self.server.gui
        with gui.add_folder("Tactile (top layer)"):
            self.tactile_legend = gui.add_markdown("")
            self.tactile = gui.add_image(np.zeros((8, 8, 3), dtype=np.uint8), label="normal force")
        self._tactile_top = 0.0  # its colour scale's largest node force so far [N]: it grows, never flickers

    def _draw_tactile(self, state):
        from .tactile import TactileLog, image

        frame = TactileLog(self.model)
        frame(state)
        normal = frame.normal[-1]
        if not np.any(np.isfinite(normal)):
            self.tactile_legend.content = f"the {self.sim.solver.name} solver does not measure node contact forces"
            return
        self._tactile_top = max(self._tactile_top, float(np.nanmax(normal)))
        self.tactile.image = image(normal, self._tactile_top)
        self.tactile_legend.content = (f"total normal force {np.nansum(normal):.4g} N; black 0 to white "
                                       f"{self._tactile_top:.3g} N per node")

    # ------------------------------------------------------------------ actions
    def _regenerate_from_panel(self):
        updates = {
            "mesh.cells": [int(self.p_cells.value)] * 2, "mesh.size": None, "mesh.spacing": float(self.p_spacing.value),
            "mesh.nodes.friction_static": float(self.p_friction.value),
            "mesh.nodes.restitution": float(self.p_bounce.value), "mesh.nodes.radius": float(self.p_radius.value),
            "mesh.layers": int(self.p_layers.value), "links.law": str(self.p_law.value),
        }
        if self.scene.material is None:  # a calibrated scene's k and c follow from its material
            updates.update({"links.stiffness": float(self.p_k.value), "links.damping": float(self.p_c.value)})
        if links.law(updates["links.law"]).rigid_nodes:
            updates["mesh.nodes.kind"] = "rigid"
        if self.scene.bodies:
            side = updates["mesh.cells"][0] * updates["mesh.spacing"]
            for b in self.scene.bodies:
                if b.place_on_mesh:
                    updates[f"bodies.{b.name}.position"] = [side / 2, 0.0, side / 2]
        try:
            scene = self.scene.with_updates(updates)
        except SpringmeshError as err:
            self.message.content = f"**Not regenerated:** {err}"
            return
        self.message.content = ""
        self.regenerate(scene)

    def regenerate(self, scene):
        """Build the material anew from `scene` and show it at rest, paused."""
        from ..build import build
        from ..simulation import simulator

        with self.lock:
            self.scene = scene
            self.model = build(scene)
            self.sim = simulator(self.model, self.solver)
            self._scale = 0.0
            self._tactile_top = 0.0
            self._triangles = self.model.topology.triangles
            self._history = {"t": [], "d_mean": [], "force": []}
            self.server.scene.reset()
            self.server.scene.set_up_direction("+y")
            self._aim_camera(self.model.node_position)
            self._draw_static_bodies()
            self.draw(force=True)

    def step(self, count: int = 1):
        from .. import metrics

        with self.lock:
            if self.sim is None:
                return
            try:
                self.sim.step(count)
            except SpringmeshError as err:
                self.playing = False
                self.status.content = f"**Stopped:** {err}"
                return
            st = self.sim._state
            self._history["t"].append(st.time)
            self._history["d_mean"].append(metrics.d_mean(self.model, st))
            self._history["force"].append(float(metrics.contact_force(self.model, st)[1]))
        self.draw(force=count == 1)

    def save_shape(self, folder="results/shapes"):
        """Save the current node positions as a shape template (the original's G key): an .npz whose
        `positions` a scene takes as `mesh.rest_shape`."""
        from pathlib import Path

        with self.lock:
            st = self.sim.state()
            path = Path(folder) / f"{self.scene.name}-t{st.time:.2f}.npz"
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez(path, positions=st.positions, time=st.time, scene=self.scene.name)
        self.status.content = f"saved the shape to {path}; use it as mesh.rest_shape"
        return path

    def push_load(self, direction: float):
        """Move the load by a tenth of the spacing up or down (the original's keyboard push), keeping its speed."""
        with self.lock:
            m = self.model
            if m is None or m.load_index < 0:
                return
            st = self.sim.state()
            st.body_positions[m.load_index, 1] += direction * 0.1 * m.topology.spacing
            self.sim.set_state(st)
        self.draw(force=True)

    def kick_node(self, speed: float = 1.0):
        """Give the free node nearest the sheet's centre a downward velocity [m/s]."""
        with self.lock:
            m = self.model
            st = self.sim.state()
            free = np.flatnonzero(~m.node_frozen)
            if free.size == 0:
                return
            centre = m.node_position.mean(axis=0)
            i = free[np.argmin(np.linalg.norm(m.node_position[free] - centre, axis=1))]
            st.velocities[i, 1] -= speed
            self.sim.set_state(st)

    # ------------------------------------------------------------------ drawing
    def _aim_camera(self, X: np.ndarray):
        """Look at the sheet from above one corner, for new browsers and those already connected."""
        centre = X.mean(axis=0)
        span = float(np.max(X.max(axis=0) - X.min(axis=0))) or 1.0
        eye = centre + np.array([0.55 * span, 0.75 * span, 1.05 * span])
        cam = self.server.initial_camera
        cam.position = tuple(eye)
        cam.look_at = tuple(centre)
        for client in self.server.get_clients().values():
            client.camera.position = tuple(eye)
            client.camera.look_at = tuple(centre)

    def _draw_static_bodies(self):
        m = self.model
        for b in range(m.body_count):
            if m.body_shape[b] == Shape.PLANE:
                self.server.scene.add_grid(f"/bodies/{m.body_name[b]}", width=50, height=50,
                                           position=tuple(m.body_position[b]), plane="xz")

    def _sheet(self, pos: np.ndarray, rest: np.ndarray):
        """The mesh in BANDS colours of vertical displacement from `rest`, on a scale that only grows (so a colour
        keeps its meaning from frame to frame); the legend says what the colours span."""
        tris = self._triangles
        dy = pos[:, 1] - rest[:, 1]
        self._scale = max(self._scale, float(np.abs(dy).max(initial=0.0)))
        lo, hi = -self._scale, self._scale
        h = dy[tris].mean(axis=1)
        band = (np.full(len(tris), BANDS // 2) if hi <= lo
                else np.clip(((h - lo) / (hi - lo) * BANDS).astype(int), 0, BANDS - 1))
        self.legend.content = (f"Colour: vertical displacement, from {lo:+.3g} m (first colour) to {hi:+.3g} m (last); "
                               "the scale only widens")
        for k in range(BANDS):
            faces = tris[band == k]
            if faces.size == 0:
                faces = tris[:1]
                visible = False
            else:
                visible = True
            self.server.scene.add_mesh_simple(f"/sheet/band{k:02d}", vertices=pos, faces=faces,
                                              color=tuple(int(c) for c in self._colors[k]), side="double",
                                              visible=visible)

    def draw(self, force: bool = False):
        """Send the current positions (at most every UPDATE_S seconds unless forced)."""
        now = time.perf_counter()
        if not force and now - self._last_draw < UPDATE_S:
            return
        self._last_draw = now
        from .. import metrics

        with self.lock:
            m = self.model
            st = self.sim._state
            pos = st.positions.astype(np.float32)
            self._sheet(pos, m.node_position)
            self._optional("nodes", self.show_nodes.value, lambda: self._node_spheres(pos))
            self._optional("links", self.show_links.value, lambda: self.server.scene.add_line_segments(
                "/links", points=pos[m.link_ends], colors=(30, 30, 30), line_width=1.0))
            for b in range(m.body_count):
                self._body(b, m.body_shape[b], m.body_half_extents[b], st.body_positions[b], st.body_rotations[b],
                           m.body_name[b])
            self.status.content = (f"t = {st.time:.2f} s, step {st.step}, D_mean = {metrics.d_mean(m, st):.4g} m"
                                   + (", playing" if self.playing else ", paused"))
            self._update_chart()
            if hasattr(self, "tactile"):
                self._draw_tactile(st)

    def _node_spheres(self, pos):
        """Every node's collider sphere (or a small marker where it has none), as one instanced mesh."""
        m = self.model
        if not hasattr(self, "_sphere"):
            self._sphere = _unit_sphere()
        radius = np.where(m.node_radius > 0, m.node_radius, 0.1 * m.topology.spacing).astype(np.float32)
        v, f = self._sphere
        n = pos.shape[0]
        return self.server.scene.add_batched_meshes_simple(
            "/nodes", vertices=v, faces=f, batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)).astype(np.float32),
            batched_positions=pos, batched_scales=radius, batched_colors=(70, 70, 80), opacity=0.35)

    def _optional(self, key, shown, add):
        handles = self.__dict__.setdefault("_handles", {})
        if shown:
            handles[key] = add()
        elif key in handles:
            handles.pop(key).remove()

    def _body(self, b, shape, half, pos, quat, name):
        if shape == Shape.BOX:
            self.server.scene.add_box(f"/bodies/{name}", dimensions=tuple(2 * half), color=(140, 140, 155),
                                      position=tuple(pos), wxyz=tuple(quat))
        elif shape == Shape.SPHERE:
            self.server.scene.add_icosphere(f"/bodies/{name}", radius=float(half[0]), color=(140, 140, 155),
                                            position=tuple(pos), wxyz=tuple(quat))

    def _update_chart(self):
        h = self._history
        if len(h["t"]) < 2:
            return
        self.chart.data = (np.array(h["t"]), np.array(h["d_mean"]), np.array(h["force"]))

    def _show_frame(self, k: int):
        rec = self.recording
        k = int(np.clip(k, 0, rec.frame_count - 1))
        self.frame = k
        pos = np.asarray(rec.positions[k], dtype=np.float32)
        self._sheet(pos, np.asarray(rec.positions[0], dtype=np.float32))
        for b, name in enumerate(rec.body_names):
            self._body(b, rec.body_shapes[b], rec.body_half_extents[b], rec.body_positions[k][b],
                       rec.body_rotations[k][b], name)
        self.status.content = f"**{rec.name}**: frame {k} of {rec.frame_count - 1}, t = {rec.times[k]:.2f} s"
        self._history = {"t": list(rec.times[: k + 1]), "d_mean": list(rec.d_mean[: k + 1]),
                         "force": list(rec.contact_force[: k + 1])}
        self._update_chart()

    # ------------------------------------------------------------------ loop
    def _tick(self):
        # nobody watching: no simulation steps (a run left playing kept a core busy after the browser closed)
        watched = self.recording is not None or bool(self.server.get_clients())
        if not self.playing or not watched:
            time.sleep(0.05)
            return
        if self.recording is not None:
            nxt = self.frame + 1
            if nxt >= self.recording.frame_count:
                self.playing = False
                return
            self.frame_slider.value = nxt
            time.sleep(0.05)
        else:
            self.step(1)

    def serve_forever(self):
        try:
            while not self._stop.is_set():
                self._tick()
        except KeyboardInterrupt:
            pass
        finally:
            self.server.stop()

    def start(self) -> "Viewer":
        """Run the loop in a background thread (tests, notebooks); `stop()` ends it."""
        self._thread = threading.Thread(target=self.serve_forever, daemon=True)
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)


__all__ = ["Viewer"]
