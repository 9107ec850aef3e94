"""The springmesh command line: thin; it parses, calls the library, prints."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Optional

import typer

from . import __version__
from .errors import SpringmeshError
from .experiments.single import clean
from .links import law_names
from .simulation import AUTO, AUTO_TEXT, SOLVERS_TEXT

# no rich markup: it read the units in brackets ([s], [m]) as tags and dropped them
app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="Elastic sheets, cloth and pads as mass-spring-damper networks.")


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _num(value, spec: str = ".4g") -> str:
    """A number for people: `spec` digits, never "-0" (a negative zero is round-off), "n/a" for NaN or None."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    text = format(value, spec)
    return text[1:] if text.startswith("-") and float(text) == 0 else text


class _LazyProgress:
    """A rich progress bar on stderr that appears only once a run has taken a couple of seconds."""

    def __init__(self, label: str, enabled: bool, delay: float = 2.0):
        self.label, self.enabled, self.delay = label, enabled, delay
        self.t0 = time.perf_counter()
        self.progress = None
        self.task = None

    def __call__(self, t: float, t_end: float) -> None:
        if not self.enabled:
            return
        if self.progress is None:
            if time.perf_counter() - self.t0 < self.delay:
                return
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self.progress = Progress(
                TextColumn("{task.description}"), BarColumn(),
                TextColumn("{task.completed:.1f}/{task.total:.1f} s simulated"),
                TimeElapsedColumn(), console=Console(stderr=True), transient=True,
            )
            self.progress.start()
            self.task = self.progress.add_task(self.label, total=t_end)
        self.progress.update(self.task, completed=t)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()


@app.command()
def run(
    scene: str = typer.Argument(..., help="A scene TOML file, or a preset name (see `springmesh scenes`)."),
    solver: str = typer.Option(AUTO, help=f"Solver: {AUTO_TEXT}; {SOLVERS_TEXT}."),
    device: Optional[str] = typer.Option(None,
                                         help="fast solver only: cpu, cuda or auto (default: the scene's [fast] "
                                              "device, cpu)."),
    duration: Optional[float] = typer.Option(None, min=0.0, help="Longest simulated time [s]; default: the scene's."),
    out: Optional[Path] = typer.Option(None, help="Output folder; default results/<scene name>."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object on stdout, no progress bar."),
    picture: bool = typer.Option(True, help="Write a height-coloured picture of the final state (sheet.png)."),
    record: bool = typer.Option(False,
                                help="Also write recording.npz: the topology once, positions every --record-every "
                                     "steps."),
    record_every: int = typer.Option(5, min=1, help="Steps between recorded frames."),
    contact_log: bool = typer.Option(False,
                                     help="Write contacts.csv: every step, each body's normal and friction force from "
                                          "the mesh [N]."),
    tactile: bool = typer.Option(False, help="Write tactile.npz and tactile.png: the top layer's contact forces "
                                             "node by node every --record-every steps (a pressure image)."),
) -> None:
    """Run a scene until it settles (or for its duration); write summary.json and state.npz."""
    from . import build, load_scene, simulator
    from .experiments.single import run_to_folder
    from .simulation import SOLVERS

    if solver not in (*SOLVERS, AUTO):
        _fail(f"--solver {solver!r} is not available; choose one of: {', '.join((AUTO, *SOLVERS))}")
    if device is not None and solver not in ("fast", AUTO):
        _fail(f"--device {device}: only the fast solver has a device; add --solver fast")
    try:
        sc = load_scene(scene)
        if device is not None:
            sc = sc.with_updates({"fast": {**(sc.fast.model_dump() if sc.fast else {}), "device": device}})
        model = build(sc)
        sim = simulator(model, solver=solver)  # a solver refuses here what it cannot express
    except SpringmeshError as err:
        _fail(str(err))
    if device is not None and sim.solver_name != "fast":
        _fail(f"--device {device}: only the fast solver has a device, and this scene runs on {sim.solver_name}")
    solver = sim.solver_name
    out = out or Path("results") / sc.name
    bar = _LazyProgress(f"{sc.name} [{solver}]", enabled=not json_out)
    try:
        result, summary = run_to_folder(model, sim, out, solver=solver, duration=duration, progress=bar,
                                        record=record, record_every=record_every, contact_log=contact_log,
                                        picture=picture, tactile=tactile)
    finally:
        bar.close()
    if json_out:
        typer.echo(json.dumps(summary))
    else:
        m = summary["metrics"]
        typer.echo(f"{sc.name}: {model.node_count} nodes, {model.link_count} links, solver {solver}")
        if result.error:
            typer.echo(f"FAILED: {result.error}", err=True)
        elif result.settled:
            typer.echo(f"settled at t = {result.settle_time:.2f} s (speed < {model.settle_speed:g} m/s, "
                       f"residual force < {model.settle_force:.3g} N for {sc.simulation.settle.hold:g} s)")
        else:
            advice = "" if duration is not None else " (raise simulation.duration, or pass --duration)"
            typer.echo(f"NOT SETTLED after {result.state.time:.2f} s: max speed {_num(result.max_speed, '.3g')} m/s, "
                       f"residual force {_num(result.residual_force, '.3g')} N; the metrics below are not a rest "
                       f"state{advice}")

        def fmt(v, unit):
            return "n/a" if v is None else f"{_num(v)} {unit}"
        typer.echo(f"  D_mean = {fmt(m['d_mean_m'], 'm')}   D_max = {fmt(m['d_max_m'], 'm')}   "
                   f"K_eq = {fmt(m['k_eq_N_per_m'], 'N/m')}")
        if "contact_force_N" in m:
            typer.echo(f"  contact force on {m['load']} = {fmt(m['contact_force_N'], 'N')} "
                       f"(weight {m['load_weight_N']:.4g} N), penetration {fmt(m['penetration_m'], 'm')}")
        for warning in m.get("warnings", []):
            typer.echo(f"  warning: {warning}")
        typer.echo(f"  wall time {result.wall_time:.1f} s for {result.state.time:.2f} s simulated; wrote {out}/")
    if result.error:
        raise typer.Exit(3)


experiment_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                             help="The paper's experiments, reproduced and explained.")
app.add_typer(experiment_app, name="experiment")


ROWS_IN_HELP = ("Before running, add this JSON Lines file's rows (written by --export-rows) to the database: a run "
                "continued on another machine or a fresh checkout skips the cases it holds.")
ROWS_OUT_HELP = "After running, write this run's rows to this JSON Lines file (read back by --import-rows)."


def _execute_and_report(cases, out: Path, *, title: str, command: str, executor: str, scheduler: Optional[str],
                        workers: int, retry_failed: bool, paper_tables: bool, report_only: bool = False,
                        batch: int = 0, import_rows: Optional[Path] = None,
                        export_rows: Optional[Path] = None) -> None:
    """Run the cases not yet in OUT/results.sqlite (after adding the rows of `import_rows`), then write the CSV,
    tables and plots for all of them, and this run's rows to `export_rows`."""
    from .experiments import report, runner
    from .experiments.store import ResultStore

    if executor not in ("local", "dask"):
        _fail(f"--executor {executor!r}: choose local or dask")
    if scheduler and executor != "dask":
        _fail("--scheduler needs --executor dask")
    if workers < 1:
        _fail(f"--workers {workers}: need at least 1")
    keys = {c.key for c in cases}
    interrupted = False
    if import_rows is not None and not import_rows.is_file():
        _fail(f"--import-rows {import_rows}: no such file (write one with --export-rows)")
    with ResultStore(out / "results.sqlite") as store:
        typer.echo(f"{title}: {len(keys)} cases; results go to {out}/results.sqlite as each finishes", err=True)
        if import_rows is not None:
            try:
                added, kept, other = store.import_rows(import_rows, keys)
            except ValueError as err:
                _fail(f"--import-rows: {err}")
            typer.echo(f"imported {added} cases from {import_rows} ({kept} already in the database, {other} of other "
                       "runs left out)", err=True)
        try:
            counts = None if report_only else runner.execute(
                cases, store, executor=executor, workers=workers, scheduler=scheduler, state_dir=out / "states",
                retry_failed=retry_failed, batch=batch)
        except KeyboardInterrupt:
            interrupted = True
            counts = None
        except RuntimeError as err:
            _fail(str(err))
        rows = store.rows(keys)
        if export_rows is not None:
            written = store.export_rows(export_rows, keys)
            typer.echo(f"exported {written} of {len(keys)} cases to {export_rows}", err=True)
        if paper_tables:  # the same protocol run earlier with another solver into this folder: side by side
            solvers = {c.solver for c in cases}
            rows += [r for r in store.rows() if r["info"].get("solver") not in solvers
                     and r["tags"].get("role") in ("protocol", "load-growth")]
    files = report.write_report(rows, out, title=title, state_dir=out / "states", paper_tables=paper_tables,
                                command=command)
    if counts is not None:
        typer.echo(f"ran {counts['ran']} cases ({counts['failed']} failed), skipped {counts['skipped']} already in "
                   f"the database", err=True)
    typer.echo(f"wrote {', '.join(str(p) for p in files.values())}")
    if report_only:
        typer.echo(f"report from the {len(rows)} of {len(keys)} cases already in the database; nothing run", err=True)
    if interrupted:
        typer.echo(f"interrupted: {len(rows)} of {len(keys)} cases are saved; rerun the same command to run the rest",
                   err=True)
        raise typer.Exit(130)


@experiment_app.command("paper")
def experiment_paper(
    quick: bool = typer.Option(False, help="A representative subset (about a minute on 2 cores); CI runs it."),
    joint: str = typer.Option("both", help="SJ, CJ or both."),
    solver: str = typer.Option("native", help=f"Solver: {SOLVERS_TEXT}. physx at its default settings is the "
                               "published values' engine."),
    out: Path = typer.Option(Path("results/paper"), help="Output folder (the database in it makes reruns resume)."),
    executor: str = typer.Option("local", help="local (this machine) or dask (a dask.distributed cluster)."),
    scheduler: Optional[str] = typer.Option(None,
                                            help="Dask scheduler address, tcp://HOST:PORT; default: a local cluster."),
    workers: int = typer.Option(1, help="Parallel cases: local processes, or local Dask workers."),
    dt: Optional[float] = typer.Option(None,
                                       help="Time step [s]; default 0.05 on native and fast (backward Euler: its rest "
                                            "state does not depend on it where it is unique), the original's 0.01 "
                                            "on physx and mujoco. By default fast runs the cases whose cube is "
                                            "narrower than the node spacing, where friction sets the rest state, "
                                            "at a tenth of it."),
    relax: bool = typer.Option(False, help="Dynamic relaxation: a case not at rest after 10 s goes on with a drag "
                                           "of 2/s on every node and the cube (zero at rest) and, on fast, 2 "
                                           "substeps of 10 CG iterations, until D_mean stops moving; the protocol "
                                           "in minutes on fast (docs/experiments.md)."),
    load_growth: bool = typer.Option(True,
                                     help="Also rerun one grid with each effect switched off (why K_eq grows with "
                                          "load)."),
    retry_failed: bool = typer.Option(False, help="Rerun cases recorded as failed."),
    report_only: bool = typer.Option(False, help="Run nothing: rewrite the CSV, tables and plots from the database."),
    batch: int = typer.Option(0, min=0, help="fast solver: cases of one grid per launch, up to this many (0: one case "
                                             "per launch)."),
    import_rows: Optional[Path] = typer.Option(None, help=ROWS_IN_HELP),
    export_rows: Optional[Path] = typer.Option(None, help=ROWS_OUT_HELP),
) -> None:
    """The paper's Section 4 protocol: Tables 2-5 beside the published values, plots, and the load-growth analysis."""
    from .experiments import paper
    from .simulation import SOLVERS

    if solver not in SOLVERS:
        _fail(f"--solver {solver!r} is not available; choose one of: {', '.join(SOLVERS)}")
    if batch and solver != "fast":
        _fail(f"--batch {batch}: batches run on the fast solver; add --solver fast")
    joints = {"both": ["SJ", "CJ"], "sj": ["SJ"], "cj": ["CJ"]}.get(joint.lower())
    if joints is None:
        _fail(f"--joint {joint!r}: choose SJ, CJ or both")
    wedged = paper.wedged_divisor(solver) if dt is None else 1.0  # a step the user names is run as named
    if dt is None:
        dt = paper.DEFAULT_DT_S if solver in ("native", "fast") else None  # None: the presets' 0.01 s
    try:
        cases = paper.protocol_cases(joints, quick=quick, dt=dt, relax=relax, wedged_divisor=wedged)
        if load_growth:
            cases += paper.load_growth_cases(joints, quick=quick, dt=dt, relax=relax)
    except SpringmeshError as err:
        _fail(str(err))
    cases = [c.with_solver(solver) for c in cases]
    command = ("springmesh experiment paper" + (" --quick" if quick else "")
               + (f" --joint {joint}" if joint != "both" else "")
               + (f" --solver {solver}" if solver != "native" else "") + (" --relax" if relax else "")
               + (f" --batch {batch}" if batch else "")
               + (f" --workers {workers}" if workers > 1 else "") + (" --executor dask" if executor == "dask" else ""))
    _execute_and_report(cases, out, title="The paper's protocol" + (" (quick subset)" if quick else ""),
                        command=command, executor=executor, scheduler=scheduler, workers=workers,
                        retry_failed=retry_failed, paper_tables=True, report_only=report_only, batch=batch,
                        import_rows=import_rows, export_rows=export_rows)


@experiment_app.command("pads")
def experiment_pads(
    cells: int = typer.Option(10, min=2, help="Cells per side of each layer (the original's scenes: 20)."),
    solver: str = typer.Option("fast", help="Solver: native or fast (both rest where the other does)."),
    variants: str = typer.Option(",".join(("V1", "V2", "V3-SJ", "V3-CJ")), help="Pad structures, comma-separated."),
    tests: str = typer.Option("press-sphere,press-punch,shear", help="Tests, comma-separated."),
    hold: float = typer.Option(10.0, min=0.1, help="Longest simulated hold of each depth or offset [s]."),
    out: Path = typer.Option(Path("results/pads"), help="Output folder (the database in it makes reruns resume)."),
    report_only: bool = typer.Option(False, help="Run nothing: rewrite the report from the database."),
) -> None:
    """The paper's two pad claims on one pad built as V1, V2 and V3: pressed by a sphere and a punch, and sheared;
    a report whose verdicts are computed from the numbers (docs/experiments.md)."""
    from .experiments import pads
    from .experiments.store import ResultStore

    if solver not in ("native", "fast"):
        _fail(f"--solver {solver!r}: the pads experiment runs on native or fast")
    try:
        todo = pads.cases(cells, solver, [v.strip() for v in variants.split(",") if v.strip()],
                          [t.strip() for t in tests.split(",") if t.strip()], hold=hold)
    except SpringmeshError as err:
        _fail(str(err))
    command = f"springmesh experiment pads --cells {cells}" + (f" --solver {solver}" if solver != "fast" else "")
    out.mkdir(parents=True, exist_ok=True)
    interrupted = False
    with ResultStore(out / "pads.sqlite") as store:
        keys = {c.key for c in todo}
        typer.echo(f"pads: {len(todo)} cases; results go to {out}/pads.sqlite as each finishes", err=True)
        if not report_only:
            try:
                counts = pads.run(todo, store, progress=lambda label: typer.echo(f"  {label} ...", err=True))
                typer.echo(f"ran {counts['ran']} cases ({counts['failed']} failed), skipped {counts['skipped']} "
                           "already in the database", err=True)
            except KeyboardInterrupt:
                interrupted = True
        rows = store.rows(keys)
    (out / "report.md").write_text(pads.markdown(rows, command=command))
    pads.write_csv(rows, out / "pads.csv")
    pads.plot(rows, out / "pads.png")
    typer.echo("\n".join(f"- {s_}" for s_ in pads.findings(rows)))
    typer.echo(f"wrote {out / 'report.md'}, {out / 'pads.csv'}, {out / 'pads.png'}")
    if interrupted:
        typer.echo(f"interrupted: {len(rows)} of {len(keys)} cases are saved; rerun the same command to run the rest",
                   err=True)
        raise typer.Exit(130)


@app.command()
def sweep(
    file: Path = typer.Argument(..., help="A sweep TOML file: base scene, overrides, axes (see docs/experiments.md, "
                                "'Sweep files')."),
    out: Optional[Path] = typer.Option(None, help="Output folder; default results/<sweep name>."),
    executor: str = typer.Option("local", help="local or dask."),
    scheduler: Optional[str] = typer.Option(None,
                                            help="Dask scheduler address, tcp://HOST:PORT; default: a local cluster."),
    workers: int = typer.Option(1, help="Parallel cases: local processes, or local Dask workers."),
    retry_failed: bool = typer.Option(False, help="Rerun cases recorded as failed."),
    dry_run: bool = typer.Option(False, help="List the cases and exit."),
    report_only: bool = typer.Option(False, help="Run nothing: rewrite the CSV and table from the database."),
    batch: Optional[int] = typer.Option(None, min=0,
                                        help="fast solver: cases of one mesh shape per launch; default: the sweep "
                                             "file's batch."),
    import_rows: Optional[Path] = typer.Option(None, help=ROWS_IN_HELP),
    export_rows: Optional[Path] = typer.Option(None, help=ROWS_OUT_HELP),
) -> None:
    """Run every case of a parameter sweep; finished cases are kept and skipped on a rerun."""
    from .experiments.sweep import load_sweep

    try:
        sw = load_sweep(file)
        cases = sw.cases()
    except SpringmeshError as err:
        _fail(str(err))
    if dry_run:
        for c in cases:
            typer.echo(f"{c.key}  {c.label}")
        typer.echo(f"{len(cases)} cases")
        return
    _execute_and_report(cases, out or Path("results") / sw.spec.name, title=f"Sweep {sw.spec.name}",
                        command=f"springmesh sweep {file}", executor=executor, scheduler=scheduler,
                        workers=workers, retry_failed=retry_failed, paper_tables=False, report_only=report_only,
                        batch=sw.spec.batch if batch is None else batch, import_rows=import_rows,
                        export_rows=export_rows)


def _parse_cells(text: str) -> tuple[int, int]:
    try:
        x, z = (int(v) for v in text.lower().split("x"))
    except ValueError:
        _fail(f"--cells {text!r}: write it as XxZ, e.g. 6x7")
    if x < 1 or z < 1:
        _fail(f"--cells {text!r}: both counts must be at least 1")
    return x, z


@app.command()
def topology(
    kind: str = typer.Argument(..., help="grid or beehive"),
    cells: str = typer.Option(..., help="x_cells x z_cells, e.g. 6x7"),
    spacing: float = typer.Option(1.0, min=1e-9, help="Node spacing [m]."),
    connectivity: int = typer.Option(8, help="Grid only: 4 or 8 links per node."),
    layers: int = typer.Option(1, min=1, help="Number of stacked layers."),
    layer_links: str = typer.Option("vertical", help="vertical or x-brace."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Count nodes and links of a lattice (the paper's Table 1)."""
    from .topology import beehive, grid, stack

    x, z = _parse_cells(cells)
    if kind not in ("grid", "beehive"):
        _fail(f"topology {kind!r}: choose grid or beehive")
    if connectivity not in (4, 8):
        _fail(f"--connectivity {connectivity}: choose 4 or 8")
    if layer_links not in ("vertical", "x-brace"):
        _fail(f"--layer-links {layer_links!r}: choose vertical or x-brace")
    try:
        base = grid(x, z, spacing, connectivity=connectivity) if kind == "grid" else beehive(x, z, spacing)
        topo = stack(base, layers, spacing, links=layer_links) if layers > 1 else base
    except ValueError as err:
        _fail(str(err))
    counts = topo.counts()
    if json_out:
        typer.echo(json.dumps(counts))
    else:
        typer.echo(f"{kind} {x}x{z} cells, {counts['layers']} layer(s): {counts['nodes']} nodes, {counts['links']} "
                   f"links "
                   f"({', '.join(f'{k} {v}' for k, v in counts['links_by_kind'].items())}), "
                   f"at most {counts['max_links_per_node']} links per node")


@app.command()
def scenes(name: Optional[str] = typer.Argument(None, help="Print this preset's TOML (to copy and edit).")) -> None:
    """List the preset scenes shipped with springmesh, or print one."""
    from .scene import list_presets, preset_text

    if name:
        try:
            typer.echo(preset_text(name), nl=False)
        except SpringmeshError as err:
            _fail(str(err))
        return
    for preset, desc in list_presets().items():
        typer.echo(f"{preset:20s} {desc}")


@app.command()
def calibrate(
    lattice: str = typer.Option("grid", help="grid, beehive or layers (a pad of stacked grid layers)."),
    youngs_modulus: float = typer.Option(..., "--E", "--youngs-modulus", help="Young's modulus E [Pa]."),
    nu: float = typer.Option(..., "--nu", "--poisson-ratio", help="Poisson ratio."),
    thickness: Optional[float] = typer.Option(None, help="Sheet thickness t [m] (required for grid and beehive)."),
    density: float = typer.Option(..., help="Density rho [kg/m^3]."),
    spacing: float = typer.Option(..., help="Node spacing [m] (layers: also the layer gap)."),
    law: str = typer.Option("distance", help=f"Link law: {', '.join(law_names())}."),
    layers: int = typer.Option(3, min=2, help="layers: how many layers the pad has."),
    damping_ratio: float = typer.Option(0.05, help="Damping ratio zeta at --damping-frequency."),
    damping_frequency: Optional[float] = typer.Option(None, help="[Hz]; default: the lattice's highest frequency."),
    bending: bool = typer.Option(True, help="Sheets: hinges for the bending stiffness D."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Link constants, node masses and effective moduli of a lattice made of a material."""
    import numpy as np

    from .materials import Material
    from .materials import calibrate as calibrate_material
    from .topology import LinkKind, beehive, grid, stack

    if lattice not in ("grid", "beehive", "layers"):
        _fail(f"--lattice {lattice!r}: choose grid, beehive or layers")
    if not spacing > 0:
        _fail(f"--spacing {spacing}: must be positive [m]")
    try:
        material = Material(youngs_modulus, nu, thickness, density, damping_ratio, damping_frequency, bending)
        if lattice == "grid":
            topo = grid(8, 8, spacing)
        elif lattice == "beehive":
            topo = beehive(9, 16, spacing)
        else:
            topo = stack(grid(8, 8, spacing), layers, spacing, links="x-brace")
        cal = calibrate_material(topo, material, law=law)
    except SpringmeshError as err:
        _fail(str(err))
    interior = ~topo.perimeter[topo.edges].any(axis=1)
    if topo.layer_count > 1:  # in-layer links of the top and bottom faces are boundary links too
        lay = topo.layer[topo.edges]
        inner = ((lay > 0) & (lay < topo.layer_count - 1)).all(axis=1)
        interior &= (lay[:, 0] != lay[:, 1]) | inner
    per_kind = {}
    for k in LinkKind:
        sel = interior & (topo.edge_kind == k)
        if np.any(sel):
            per_kind[k.name.lower()] = {"stiffness_N_per_m": float(np.median(cal.link_stiffness[sel])),
                                        "damping_N_s_per_m": float(np.median(cal.link_damping[sel]))}
    inner_layer = (topo.layer > 0) & (topo.layer < topo.layer_count - 1) if topo.layer_count > 1 else True
    inner_nodes = ~topo.perimeter & inner_layer
    out = {
        "lattice": lattice, "law": law, "spacing_m": spacing,
        "material": {"E_Pa": youngs_modulus, "nu": nu, "thickness_m": thickness, "density_kg_per_m3": density,
                     "damping_ratio": damping_ratio, "damping_frequency_Hz": damping_frequency},
        "interior_links": per_kind,
        "boundary_links": "links on the boundary get the share of the cells they belong to (half on a sheet's edge)",
        "interior_node_mass_kg": float(np.median(cal.node_mass[inner_nodes])),
        "area_term_per_triangle": bool(cal.area_nodes.size), "volume_term_per_tet": bool(cal.volume_nodes.size),
        "hinge_stiffness_N_m_per_rad2": float(np.max(cal.hinge_stiffness)) if cal.hinge_stiffness.size else None,
        "rayleigh_beta_s": cal.rayleigh_beta,
        "predicted": {k: v for k, v in cal.predicted.items() if k != "tensor_voigt"},
        "notes": list(cal.notes),
    }
    if json_out:
        typer.echo(json.dumps(clean(out)))
        return
    p = cal.predicted
    typer.echo(f"{lattice} lattice, {law} links, spacing {spacing:g} m, from E = {youngs_modulus:g} Pa, nu = {nu:g}"
               + (f", t = {thickness:g} m" if thickness else "") + f", rho = {density:g} kg/m^3")
    for kind, vals in per_kind.items():
        typer.echo(f"  {kind:9s} links: k = {vals['stiffness_N_per_m']:.6g} N/m, c = {vals['damping_N_s_per_m']:.4g} N "
                   f"s/m (interior; "
                   "boundary links get their cells' share)")
    typer.echo(f"  node mass {out['interior_node_mass_kg']:.6g} kg (interior), Rayleigh beta = {cal.rayleigh_beta:.4g} "
               f"s")
    if cal.area_nodes.size or cal.volume_nodes.size:
        typer.echo("  area/volume term: yes (sets the Poisson ratio)")
    unit = "N/m" if topo.layer_count == 1 else "Pa"
    moduli_keys = [k for k in ("E_x", "E_y", "E_z", "E_45") if k in p]
    typer.echo("  predicted: " + ", ".join(f"{k} = {p[k]:.6g} {unit}" for k in moduli_keys)
               + ", " + ", ".join(f"{k} = {p[k]:.4f}" for k in ("nu_xz", "nu_xy") if k in p)
               + f", anisotropy {p['anisotropy']:+.1e}")
    if "bending" in p:
        b = p["bending"]
        typer.echo(f"  bending: D = {b['D']:.6g} N m target, D_x = {b['D_x']:.6g}, D_z = {b['D_z']:.6g}, "
                   f"anisotropy {b['bending_anisotropy']:+.1e}, hinge k_theta up to "
                   f"{out['hinge_stiffness_N_m_per_rad2']:.4g} N m/rad^2")
    typer.echo(f"  explicit integration would need dt < {p['critical_dt_explicit_s']:.3g} s (the native solver is "
               f"implicit)")
    for note in cal.notes:
        typer.echo(f"  note: {note}")


@app.command()
def validate(
    quick: bool = typer.Option(False, "--quick", help="Smaller meshes and fewer loads (about a minute on 2 cores)."),
    out: Path = typer.Option(Path("results/validation"), help="Output folder."),
) -> None:
    """Check calibrated materials against closed-form mechanics; write validation.md, CSV, JSON and figures."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from .experiments.runner import cpu_model, git_commit
    from .validation import run_all
    from .validation.report import write_report

    with Progress(TextColumn("{task.description:40s}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("validation", total=1)

        def progress(label, done, total):
            bar.update(task, description=label, completed=done, total=total)

        v = run_all(quick=quick, progress=progress)
    command = "springmesh validate" + (" --quick" if quick else "")
    machine = f"{cpu_model()} (git {git_commit()})"
    files = write_report(v, out, command=command, machine=machine)
    for c in v.checks:
        mark = "ok  " if c.passed else "FAIL"
        typer.echo(f"{mark} {c.case:24s} {c.quantity:44s} {c.measured:12.6g} vs {c.reference:12.6g} ({c.error:+.2%}, "
                   f"tol {c.tolerance:.2g})")
    typer.echo(f"{sum(c.passed for c in v.checks)} of {len(v.checks)} checks pass; wrote "
               f"{', '.join(str(f) for f in files[:1])} and {len(files) - 1} more in {out}/")
    if not v.passed:
        raise typer.Exit(1)


@app.command()
def agreement(
    out: Path = typer.Option(Path("results/agreement"), help="Output folder for agreement.md."),
    physx_iterations: str = typer.Option("6,30,100", help="PGS position iterations to run PhysX at, comma-separated; "
                                         "the largest is judged, the others shown for reference."),
) -> None:
    """Small scenes for every link law, turning nodes included, on native and every installed engine: static D_mean
    side by side, a pass column, exit code 1 where an engine that models a case disagrees with native."""
    from .experiments.runner import cpu_model, git_commit
    from .validation import agreement as ag

    try:
        its = tuple(int(v) for v in physx_iterations.split(","))
    except ValueError:
        _fail(f"--physx-iterations {physx_iterations!r}: write counts separated by commas, e.g. 6,30")
    solvers = ag.installed_solvers()
    rows = ag.run(solvers, physx_iterations=its)
    table = ag.markdown(rows)
    out.mkdir(parents=True, exist_ok=True)
    bad = ag.failures(rows)
    judged = [r for r in rows if r.passed is not None]
    verdict = (f"{len(judged) - len(bad)} of {len(judged)} judged rows agree within {ag.TOLERANCE:.0%} of native"
               + (f"; disagreeing: {', '.join(f'{r.case} on {r.solver} ({r.setting})' for r in bad)}" if bad else ""))
    head = (f"`springmesh agreement` on {cpu_model()} (git {git_commit()}); engines installed: "
            f"{', '.join(solvers) or 'none'}. {verdict}.\n\n")
    cases = "\n".join(f"- `{c.name}`: {c.meaning}." for c in ag.CASES)
    (out / "agreement.md").write_text(head + table + "\nCases:\n\n" + cases + "\n")
    typer.echo(table, nl=False)
    typer.echo(verdict)
    typer.echo(f"wrote {out / 'agreement.md'}")
    if bad:
        raise typer.Exit(1)


def _recording(source: str, duration: Optional[float], every: int, solver: str = "native"):
    """A recording file, or a scene / preset run now and recorded."""
    from .viewer.recording import Recording

    if source.endswith(".npz"):
        return Recording.load(source)
    from . import build, load_scene, simulator

    model = build(load_scene(source))
    rec = Recording.for_model(model)
    sim = simulator(model, solver=solver)
    rec.add(model, sim.state())
    bar = _LazyProgress(f"{model.provenance.name} (recording, {solver})", enabled=True)
    try:
        result = sim.run(duration, progress=bar, record_every=every, on_record=lambda st: rec.add(model, st))
    finally:
        bar.close()
    if result.error:
        typer.echo(f"warning: the run stopped early: {result.error}", err=True)
    return rec


@app.command()
def render(
    source: str = typer.Argument(...,
                                 help="A recording (.npz from `run --record`), or a scene/preset to run and record."),
    out: Path = typer.Option(..., help="FILE.png (last frame), FILE.gif or FILE.mp4 (animation)."),
    fps: int = typer.Option(20, min=1, help="Animation frames per second."),
    duration: Optional[float] = typer.Option(None, min=0.0, help="For a scene: the longest simulated time [s]."),
    record_every: int = typer.Option(5, min=1, help="For a scene: steps between frames."),
    solver: str = typer.Option("native", help="For a scene: the solver that runs it (see `springmesh run --help`)."),
) -> None:
    """Pictures and animations, headless, height-coloured like the viewer."""
    from .simulation import SOLVERS
    from .viewer.render import render as render_recording

    if solver not in SOLVERS:
        _fail(f"--solver {solver!r} is not available; choose one of: {', '.join(SOLVERS)}")
    try:
        rec = _recording(source, duration, record_every, solver)
        path = render_recording(rec, out, fps=fps)
    except SpringmeshError as err:
        _fail(str(err))
    typer.echo(f"wrote {path} ({rec.frame_count} frames recorded, t = {rec.times[0]:.3g}..{rec.times[-1]:.3g} s)")


@app.command("export-mesh")
def export_mesh(
    source: str = typer.Argument(..., help="A recording (.npz), or a scene/preset to run and record."),
    out: Path = typer.Argument(..., help="FILE.obj, FILE.ply or FILE.vtk."),
    frame: int = typer.Option(-1, help="Frame index (-1: the last)."),
    all_frames: bool = typer.Option(False, "--all-frames", help="Every frame, as FILE_0000.ext, FILE_0001.ext, ..."),
    duration: Optional[float] = typer.Option(None, min=0.0, help="For a scene: the longest simulated time [s]."),
) -> None:
    """The sheet's triangle mesh at one frame or every frame (OBJ, PLY, VTK with the height as point data)."""
    from .viewer.export import export

    try:
        rec = _recording(source, duration, 5)
        files = export(rec, out, frame=None if all_frames else frame)
    except SpringmeshError as err:
        _fail(str(err))
    typer.echo(f"wrote {len(files)} file(s): {files[0]}" + (f" .. {files[-1]}" if len(files) > 1 else ""))


@app.command()
def view(
    scene: str = typer.Argument(..., help="A scene TOML file, or a preset name."),
    host: str = typer.Option("127.0.0.1", help="Address to listen on (127.0.0.1: this machine only)."),
    port: int = typer.Option(8080, help="Port of the web viewer."),
    solver: str = typer.Option("native", help=f"Solver that runs the view: {SOLVERS_TEXT}."),
) -> None:
    """A live 3D view in the browser: play, pause, step, reset, the original's parameters, a D_mean chart."""
    from .simulation import SOLVERS
    from .viewer.web import Viewer

    if solver not in SOLVERS:
        _fail(f"--solver {solver!r} is not available; choose one of: {', '.join(SOLVERS)}")
    try:
        viewer = Viewer.for_scene(scene, host=host, port=port, solver=solver)
    except SpringmeshError as err:
        _fail(str(err))
    typer.echo(f"springmesh viewer on http://{host}:{viewer.port} (Ctrl-C to stop)")
    viewer.serve_forever()


@app.command()
def replay(
    recording: Path = typer.Argument(..., help="A recording (.npz from `run --record`)."),
    host: str = typer.Option("127.0.0.1", help="Address to listen on."),
    port: int = typer.Option(8080, help="Port of the web viewer."),
) -> None:
    """Play a saved run in the web viewer."""
    from .viewer.recording import Recording
    from .viewer.web import Viewer

    try:
        viewer = Viewer.for_recording(Recording.load(recording), host=host, port=port)
    except SpringmeshError as err:
        _fail(str(err))
    typer.echo(f"springmesh replay on http://{host}:{viewer.port} (Ctrl-C to stop)")
    viewer.serve_forever()


@app.command()
def indent(
    scene: str = typer.Argument(..., help="A scene TOML file, or a preset name."),
    indenter: str = typer.Option("sphere", help="sphere, or punch (a flat square punch)."),
    size: float = typer.Option(..., help="Sphere radius, or the punch's half-width [m]."),
    depths: str = typer.Option(..., help="Increasing depths from first touch, comma-separated [m]."),
    centre: Optional[str] = typer.Option(None, help="x,z of the indenter's axis [m]; default the mesh's middle."),
    unload: bool = typer.Option(True, help="Unload back through the same depths after the deepest."),
    solver: str = typer.Option("native", help=f"Solver: {SOLVERS_TEXT}."),
    static: bool = typer.Option(False, "--static", help="Solve each depth for its static equilibrium (native "
                                "solver, frictionless contact) instead of holding it until at rest."),
    out: Optional[Path] = typer.Option(None, help="Output folder; default results/indent-<scene name>."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as one JSON object on stdout."),
) -> None:
    """Press a rigid sphere or flat punch into a sheet or pad, depth by depth, each held until at rest (or solved
    statically with --static).

    Writes indent.csv (phase, depth, force, contact radius, settled), indent.png (F against d; with Hertz's
    F = 4/3 E* R^(1/2) d^(3/2) beside it for a sphere on a [material] scene) and summary.json.
    """
    from . import load_scene
    from .experiments import indent as ind
    from .simulation import SOLVERS

    if solver not in SOLVERS:
        _fail(f"--solver {solver!r} is not available; choose one of: {', '.join(SOLVERS)}")
    if static and solver != "native":
        _fail(f"--static solves on the native solver: drop --solver {solver} or --static")
    try:
        values = [float(v) for v in depths.split(",") if v.strip()]
        axis = tuple(float(v) for v in centre.split(",")) if centre else None
    except ValueError:
        _fail(f"--depths {depths!r} / --centre {centre!r}: give comma-separated numbers in metres")
    if axis is not None and len(axis) != 2:
        _fail(f"--centre {centre!r}: give x,z [m]")
    try:
        sc = load_scene(scene)
        shape = ind.Indenter(indenter, size, axis)
        bar = _LazyProgress(f"{sc.name}: indenting", enabled=not json_out)
        try:
            points = ind.indent(sc, shape, values, solver=solver, unload=unload, static=static,
                                progress=lambda k, n: bar(float(k), float(n)))
        finally:
            bar.close()
    except SpringmeshError as err:
        _fail(str(err))
    out = out or Path("results") / f"indent-{sc.name}"
    out.mkdir(parents=True, exist_ok=True)
    ind.write_csv(points, out / "indent.csv")
    reference = None
    if sc.material is not None and indenter == "sphere":
        d = [p.depth_m for p in points if p.phase == "load"]
        reference = ("Hertz", d, ind.hertz_force(d, size, sc.material.youngs_modulus, sc.material.poisson_ratio))
    ind.plot(points, out / "indent.png", title=f"{sc.name}: {indenter} {size:g} m on {solver}", reference=reference)
    summary = clean({"scene": sc.name, "indenter": indenter, "size_m": size, "solver": solver, "static": static,
                     "points": [p.__dict__ for p in points], "csv": str(out / "indent.csv"),
                     "plot": str(out / "indent.png")})
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if json_out:
        typer.echo(json.dumps(summary))
        return
    typer.echo(f"{sc.name}: {indenter} of {size:g} m on {solver}")
    for p in points:
        mark = "" if p.settled else ("  (not converged)" if static else "  (not settled)")
        typer.echo(f"  {p.phase:6s} d = {_num(p.depth_m)} m   F = {_num(p.force_N)} N   "
                   f"contact radius {_num(p.contact_radius_m)} m{mark}")
    typer.echo(f"wrote {out}/")


@app.command("fit")
def fit_command(
    scene: str = typer.Argument(..., help="A scene TOML file, or a preset name."),
    data: Path = typer.Option(..., help="CSV of x, y[, sigma] after a `# key = value` header naming the protocol "
                                        "(docs/fitting.md)."),
    fit: str = typer.Option(..., "--fit", help="Scene fields to fit, comma-separated, each key or key:lower:upper "
                                               "(default bounds 0.1x to 10x the scene's value)."),
    solver: str = typer.Option("native", help=f"Solver: {SOLVERS_TEXT}."),
    out: Optional[Path] = typer.Option(None, help="Output folder; default results/fit-<scene name>."),
    executor: str = typer.Option("local", help="local, or dask: a response curve's runs that cannot share a "
                                               "fast batch run as cases on a Dask cluster."),
    scheduler: Optional[str] = typer.Option(None,
                                            help="Dask scheduler address, tcp://HOST:PORT; default: a local cluster."),
    workers: int = typer.Option(1, min=1, help="Local Dask workers (with --executor dask and no --scheduler)."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as one JSON object on stdout."),
) -> None:
    """Fit scene fields to a measured curve by least squares; report values, uncertainties and correlations.

    Every evaluation is stored in fit.sqlite as it finishes, so the same command resumes a killed fit; writes
    fit.json and fit.png (data against the fitted curve).
    """
    from . import load_scene
    from .experiments import fit as fitting
    from .simulation import SOLVERS

    if solver not in SOLVERS:
        _fail(f"--solver {solver!r} is not available; choose one of: {', '.join(SOLVERS)}")
    try:
        sc = load_scene(scene)
        measured = fitting.read_data(data)
        out = out or Path("results") / f"fit-{sc.name}"
        bar = _LazyProgress(f"{sc.name}: fitting", enabled=not json_out)
        try:
            result = fitting.fit(sc, measured, [p.strip() for p in fit.split(",") if p.strip()], solver=solver,
                                 out=out, progress=lambda runs: bar(float(runs), float(runs)), executor=executor,
                                 workers=workers, scheduler=scheduler)
        finally:
            bar.close()
    except SpringmeshError as err:
        _fail(str(err))
    labels = ("depth [m]", "force [N]") if measured.protocol == "indentation" else \
        (", ".join(measured.x_fields), measured.options["y_metric"])
    fitting.plot(result, out / "fit.png", xlabel=labels[0], ylabel=labels[1], title=f"{sc.name}: {data.name}")
    summary = clean({"scene": sc.name, "data": str(data), "solver": solver, **result.summary(),
                     "plot": str(out / "fit.png")})
    (out / "fit.json").write_text(json.dumps(summary, indent=2) + "\n")
    if json_out:
        typer.echo(json.dumps(summary))
        return
    typer.echo(f"{sc.name}: {len(result.x)} points of {data.name}, {result.runs} runs on {solver}")
    for p, v, u in zip(result.parameters, result.values, result.uncertainty):
        typer.echo(f"  {p} = {_num(v)} +/- {_num(u, '.2g')}")
    typer.echo(f"  reduced chi-square {_num(result.chi2_reduced, '.3g')}")
    for a, b, r in result.inseparable():
        typer.echo(f"  warning: {a} and {b} cannot be told apart by this data (correlation {r:+.3f})")
    for p in result.undetermined():
        typer.echo(f"  warning: this data does not determine {p} (its standard error reaches its value)")
    if result.unsettled:
        typer.echo(f"  warning: at x = {', '.join(_num(x) for x in result.unsettled)} the fitted curve's runs ended "
                   "without settling: their values are not rest values; raise simulation.duration")
    typer.echo(f"wrote {out}/")


@app.command()
def bench(
    peers: bool = typer.Option(False, "--peers",
                               help="Also PhysX (rigid bodies + joints, the original's way), MuJoCo (bodies + tendons) "
                                    "and Newton (particles + springs: semi-implicit and VBD), where installed, timed "
                                    "chunk by chunk in turn with the others."),
    sizes: str = typer.Option("", help="Grid sizes in cells per side, comma-separated; default 10,20,50 (--precision: "
                                       "20)."),
    device: str = typer.Option("cpu",
                               help="Device of the fast solver: cpu, cuda or auto (cuda falls back to the CPU with a "
                                    "warning)."),
    laws: str = typer.Option("SJ",
                             help="Link laws, comma-separated: SJ (anchor, the paper's Table 2 sheet), CJ "
                                  "(configurable, Table 4)."),
    solvers: str = typer.Option("",
                                help="Solvers, comma-separated: native, fast (its cg scheme), fast-jacobi, physx, "
                                     "mujoco, newton-semi, newton-xpbd, newton-vbd. Default: native,fast,fast-jacobi "
                                     "(--peers adds the installed engines and Newton); with --precision every "
                                     "installed one."),
    precision: bool = typer.Option(False, "--precision",
                                   help="Work-precision instead: each solver swept over its accuracy knob, error of "
                                        "the cube's landing against a converged reference beside the wall time; "
                                        "writes precision.csv, precision.md and precision.png (docs/performance.md)."),
    cases: str = typer.Option("distance,SJ,CJ",
                              help="With --precision: cases, comma-separated: distance (rest-length springs, point "
                                   "nodes), SJ, CJ."),
    duration: float = typer.Option(2.0, min=0.02, help="With --precision: simulated seconds per run [s]."),
    quick: bool = typer.Option(False, "--quick", help="With --precision: only each solver's default and the next "
                                                      "finer setting."),
    statics: bool = typer.Option(False, "--statics", help="With --precision: also each solver's time to an answer "
                                                          "(its defaults until settled) against native's rest state."),
    batch: int = typer.Option(0, min=0,
                              help="Also run this many copies of each scene in one fast-solver launch (--device)."),
    steps: int = typer.Option(50, min=1, help="Timed steps per run."),
    warmup: int = typer.Option(100, min=0, help="Steps before timing (the cube lands)."),
    out: Path = typer.Option(Path("results/bench"), help="Output folder: bench.csv, bench.png, bench.md."),
) -> None:
    """Wall time per simulated second and node-steps per second of the paper's sheets: native, fast and (--peers) the
    engines."""
    from .benchmarks import bench as b

    try:
        n = [int(v) for v in (sizes or ("20" if precision else "10,20,50")).split(",")]
    except ValueError:
        _fail(f"--sizes {sizes!r}: write cell counts separated by commas, e.g. 10,20,50")
    if any(v < 1 for v in n):
        _fail(f"--sizes {sizes!r}: every size must be at least 1")
    if precision:
        _bench_precision(n, solvers, cases, duration, quick, device, out, statics)
        return
    try:
        law_list = [v.strip().upper() for v in laws.split(",") if v.strip()]
        from .simulation import SOLVERS

        chosen = [v.strip() for v in (solvers or "native,fast,fast-jacobi").split(",") if v.strip()]
        bad = [v for v in chosen if v not in SOLVERS and v not in b.PEERS and v != "fast-jacobi"]
        if bad:
            _fail(f"--solvers {solvers!r}: {', '.join(bad)} unknown; choose from {', '.join(SOLVERS)}")
        if peers:
            chosen += [v for v in b.installed_peers() if v not in chosen]
        rows = b.run(n, peers=peers, steps=steps, warmup=warmup, device=device, out=out, laws=law_list, solvers=chosen,
                     batch=batch,
                     progress=lambda label: typer.echo(f"  {label} ...", err=True))
    except SpringmeshError as err:
        _fail(str(err))
    b.plot(rows, out / "bench.png")
    table = b.markdown(rows)
    head = f"`springmesh bench` on {rows[0]['machine']} (git {rows[0]['git_commit']})"
    (out / "bench.md").write_text(head + "\n\n" + table)
    typer.echo(table, nl=False)
    typer.echo(f"wrote {out / 'bench.csv'}, {out / 'bench.png'}, {out / 'bench.md'}")


def _bench_precision(sizes: list[int], solvers: str, cases: str, duration: float, quick: bool, device: str,
                     out: Path, statics: bool = False) -> None:
    from .benchmarks import precision as wp_

    case_list = [v.strip() for v in cases.split(",") if v.strip()]
    bad = [c for c in case_list if c not in wp_.CASES]
    if bad or not case_list:
        _fail(f"--cases {cases!r}: choose from {', '.join(wp_.CASES)}")
    chosen = [v.strip() for v in solvers.split(",") if v.strip()] or wp_.available_solvers()
    bad = [v for v in chosen if v not in wp_.SOLVERS]
    if bad:
        _fail(f"--solvers {solvers!r}: {', '.join(bad)} unknown for --precision; choose from {', '.join(wp_.SOLVERS)}")
    missing = [v for v in chosen if v not in wp_.available_solvers()]
    if missing:
        _fail(f"--solvers: {', '.join(missing)} not installed (pip install 'springmesh[engines]')")
    rows: list[dict] = []
    try:
        for n in sizes:  # precision.csv is rewritten as each case finishes: a killed run keeps what it measured
            rows += wp_.run(case_list, n, solvers=chosen, duration=duration, quick=quick, device=device, out=out,
                            keep=rows, progress=lambda label: typer.echo(f"  {label} ...", err=True))
    except SpringmeshError as err:
        _fail(str(err))
    wp_.plot(rows, out / "precision.png")
    table = wp_.markdown(rows)
    if statics:
        srows: list[dict] = []
        try:
            for n in sizes:
                srows += wp_.statics([c for c in case_list if c != "distance"] or case_list, n, solvers=chosen,
                                     device=device, progress=lambda label: typer.echo(f"  {label} ...", err=True),
                                     out=out, keep=srows)
        except SpringmeshError as err:
            _fail(str(err))
        table += "\n" + wp_.statics_markdown(srows)
    head = (f"`springmesh bench --precision` on {rows[0]['machine']} (git {rows[0]['git_commit']}), "
            f"{duration:g} s per run")
    (out / "precision.md").write_text(head + "\n\n" + table)
    typer.echo(table, nl=False)
    typer.echo(f"wrote {out / 'precision.csv'}, {out / 'precision.png'}, {out / 'precision.md'}"
               + (f", {out / 'statics.csv'}" if statics else ""))


@app.command("export-mjcf")
def export_mjcf(
    scene: str = typer.Argument(..., help="A scene TOML file, or a preset name."),
    out: Path = typer.Argument(..., help="The MJCF file to write (.xml)."),
) -> None:
    """Compile a scene to a MuJoCo MJCF file: nodes as bodies, links as spatial tendons."""
    from . import build, load_scene
    from .solvers.mujoco import to_mjcf

    try:
        model = build(load_scene(scene))
        xml = to_mjcf(model)
    except SpringmeshError as err:
        _fail(str(err))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(xml)
    typer.echo(f"wrote {out}: {model.node_count} node bodies, {model.link_count} links as tendons, "
               f"{model.body_count} bodies")


@app.command()
def grasp(
    scene: str = typer.Argument("robotiq-cloth",
                                help="A cloth scene (TOML file or preset) the MuJoCo backend compiles, gravity along "
                                     "-z."),
    out: Optional[Path] = typer.Option(None, help="Output folder; default results/grasp-<scene name>."),
    target: Optional[str] = typer.Option(None,
                                         help="Grasp point x,y,z [m]; default 15 mm above the middle of the "
                                              "lowest row."),
    lift: float = typer.Option(0.1, min=0.0, help="How far the gripper lifts [m]."),
    hold: float = typer.Option(5.5, min=0.0, help="How long it holds at the top [s]."),
) -> None:
    """A Robotiq 2F-85 on MuJoCo grasps the cloth's edge and lifts it; every step's finger-pad forces to grasp.csv."""
    import numpy as np

    from . import build, load_scene
    from .grasping import robotiq

    try:
        model = build(load_scene(scene))
        try:
            tgt = robotiq.default_target(model) if target is None else tuple(float(v) for v in target.split(","))
        except ValueError:
            tgt = ()
        if len(tgt) != 3:
            _fail(f"--target {target!r}: give three numbers x,y,z [m], such as --target 0,0,0.115")
        plan = robotiq.GraspPlan(target=tgt, lift=lift, hold=hold)
        bar = _LazyProgress(f"{model.provenance.name} [mujoco + Robotiq 2F-85]", enabled=True)
        try:
            res = robotiq.run(model, plan, progress=bar)
        finally:
            bar.close()
    except SpringmeshError as err:
        _fail(str(err))
    out = out or Path("results") / f"grasp-{model.provenance.name}"
    out.mkdir(parents=True, exist_ok=True)
    csv_path = res.write_csv(out / "grasp.csv")
    held = res.held_for >= hold - 1e-6
    rows = np.asarray(res.rows)
    top = rows[rows[:, 0] >= plan.lift_start + plan.lift_time]
    summary = {
        "scene": model.provenance.name, "scene_hash": model.provenance.scene_hash,
        "gripper": "Robotiq 2F-85 (MuJoCo Menagerie)",
        "model_file": str(robotiq.robotiq_2f85_xml()), "target_m": list(tgt), "lift_m": lift, "hold_s": hold,
        "held": held, "held_after_lift_start_s": res.held_for, "lift_reached_m": res.lift_reached,
        "mean_normal_N_at_top": {"left": float(top[:, 3].mean()), "right": float(top[:,
            5].mean())} if len(top) else None,
        "mean_friction_N_at_top": {"left": float(top[:, 4].mean()), "right": float(top[:,
            6].mean())} if len(top) else None,
        "wall_time_s": res.wall_time, "csv": str(csv_path), "springmesh": __version__,
    }
    robotiq.picture(model, res, out / "grasp.png",
                    title=f"{model.provenance.name}: Robotiq 2F-85 on MuJoCo, t = {plan.duration:.1f} s")
    (out / "summary.json").write_text(json.dumps(clean(summary), indent=2) + "\n")
    typer.echo(f"{model.provenance.name}: {model.node_count} nodes on MuJoCo with a Robotiq 2F-85")
    typer.echo(("held" if held else "NOT held") + f" for {res.held_for:.2f} s after the lift started "
               f"(lift {lift:g} m in {plan.lift_time:g} s, then {hold:g} s at the top); the grasped nodes rose "
               f"{res.lift_reached:.3f} m")
    if len(top):
        typer.echo(f"at the top, mean normal / friction force: left {top[:, 3].mean():.2f} / {top[:, 4].mean():.2f} N, "
                   f"right {top[:, 5].mean():.2f} / {top[:, 6].mean():.2f} N")
    typer.echo(f"wall time {res.wall_time:.1f} s for {plan.duration:.1f} s simulated; wrote {out}/ (grasp.csv, "
               f"summary.json, grasp.png)")
    if not held:
        raise typer.Exit(1)


@app.command()
def version() -> None:
    """Print the version."""
    typer.echo(__version__)


def main() -> None:
    try:
        app()
    except SpringmeshError as err:  # anything the commands did not turn into a message
        typer.echo(f"error: {err}", err=True)
        sys.exit(2)
