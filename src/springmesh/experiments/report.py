"""From stored rows to what a reader looks at: a tidy CSV, Markdown tables beside the published
values, and PNG plots. Everything here reads the ResultStore's rows; nothing reruns a case."""

from __future__ import annotations

import csv
import io
import json
import math
import statistics
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from . import paper
from .runner import VERSION_KEYS

SCALAR = (int, float, bool, str, type(None))


def records(rows: list[dict]) -> list[dict[str, Any]]:
    """Stored rows -> flat dicts, one per case: key, status, tags, params, scalar metrics, info."""
    out = []
    for r in rows:
        rec: dict[str, Any] = {"key": r["key"], "status": r["status"], "error": r["error"] or ""}
        rec.update({k: v for k, v in r["tags"].items() if isinstance(v, SCALAR)})
        for k, v in r["params"].items():
            rec[f"param:{k}"] = json.dumps(v) if isinstance(v, (list, dict)) else v
        rec.update({k: v for k, v in r["metrics"].items() if isinstance(v, SCALAR)})
        info = r["info"]
        for k in ("solver", "dt_s", *VERSION_KEYS, "machine", "git_commit"):
            rec[k] = info.get(k)
        if "relaxed_from_s" in info:
            rec["relaxed_from_s"] = info["relaxed_from_s"]
        rec["scene_name"] = r["scene"].get("name")
        rec["finished_at"] = datetime.fromtimestamp(r["finished_at"], timezone.utc).isoformat(timespec="seconds")
        out.append(rec)
    return out


def write_csv(recs: list[dict], path: Path) -> Path:
    """One row per case; columns are the union of every record's keys, first-seen order."""
    cols: list[str] = []
    for r in recs:
        cols += [k for k in r if k not in cols]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in recs:
            w.writerow({k: ("" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v)
                        for k, v in r.items()})
    return path


# ------------------------------------------------------------------------------------------------
# selection helpers


def fell_through(r) -> bool:
    """A cube that ends carrying less than half its weight on the sheet went through it (or off it): its
    D_mean and K_eq describe no rest state of a loaded sheet (the CJ sheet without its soft limit under 20 kg)."""
    w = r.get("load_weight_N")
    return r.get("load") == "cube" and bool(w) and (r.get("contact_force_N") or 0.0) < 0.5 * w


def _ok(r) -> bool:
    return (r["status"] == "ok" and r.get("d_mean_m") is not None and math.isfinite(r["d_mean_m"])
            and not fell_through(r))


def _find(recs, **want) -> dict | None:
    for r in recs:
        if all(r.get(k) == v for k, v in want.items()):
            return r
    return None


def _protocol(recs, joint):
    return [r for r in recs if r.get("joint") == joint and r.get("variant") == "original" and "cells" in r]


def _fmt(x, nd=3):
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def _rel(ours, pub):
    return (ours - pub) / pub if pub else float("nan")


# ------------------------------------------------------------------------------------------------
# tables


def protocol_table(recs: list[dict], joint: str) -> str:
    """Tables 2 (SJ) and 4 (CJ) in the paper's layout: grid rows, cube columns; ours, published, difference."""
    table = "Table 2" if joint == "SJ" else "Table 4"
    pub = {(p.grid, p.cube_m): p for p in paper.published_cases() if p.joint == joint}
    typo_cells = {(p.grid, p.cube_m) for p in paper.published_cases() if p.joint == joint
                  and abs(p.load_kg * 9.81 / p.d_mean_m - p.k_eq) > 0.02 * p.k_eq}
    rows = _protocol(recs, joint)
    lines = [
        f"**{table} ({joint}, 10 kg load).** Each cell: ours / published (relative difference). "
        "D_mean as a magnitude [m], K_eq = m g / |D_mean| [N/m]. † not settled within the run; "
        "‡ published value inconsistent with its own D_mean (see notes); — not run.",
        "",
        "| Grid (cells) | Param. | " + " | ".join(f"Cube-{e:g}" for e in paper.CUBES_M) + " |",
        "|---|---|" + "---|" * len(paper.CUBES_M),
    ]
    for n in paper.GRIDS:
        grid = f"{n}x{n}"
        cells_d, cells_k = [], []
        for e in paper.CUBES_M:
            r = _find(rows, grid=grid, cube_m=e, load_kg=10.0)
            p = pub.get((grid, e))
            if r is None or not _ok(r):
                why = "failed" if r is not None else "—"
                cells_d.append(why if p is None else f"{why} / {p.d_mean_m:.3f}")
                cells_k.append(why if p is None else f"{why} / {p.k_eq:.1f}")
                continue
            mark = "" if r.get("settled") else "†"
            d, k = abs(r["d_mean_m"]), r["k_eq_N_per_m"]
            if p is None:
                cells_d.append(f"{d:.3f}{mark}")
                cells_k.append(f"{k:.1f}{mark}")
                continue
            t = "‡" if (grid, e) in typo_cells else ""
            cells_d.append(f"{d:.3f}{mark} / {p.d_mean_m:.3f} ({_rel(d, p.d_mean_m):+.0%})")
            cells_k.append(f"{k:.1f}{mark} / {p.k_eq:.1f}{t} ({_rel(k, p.k_eq):+.0%})")
        lines.append(f"| {grid} | D_mean [m] | " + " | ".join(cells_d) + " |")
        lines.append("|  | K_eq [N/m] | " + " | ".join(cells_k) + " |")
    return "\n".join(lines)


def load_summary(recs: list[dict], joint: str) -> list[dict]:
    """Tables 3/5: per load, the mean D_mean and mean K_eq over grids 10..50 and the four cubes."""
    rows = [r for r in _protocol(recs, joint) if r["cells"] >= 10 and _ok(r)]
    out = []
    base = None
    for load in paper.LOADS_KG:
        sel = [r for r in rows if r["load_kg"] == load and r["cube_m"] in paper.CUBES_M]
        if not sel:
            out.append({"load_kg": load, "cases": 0})
            continue
        k = statistics.fmean(r["k_eq_N_per_m"] for r in sel)
        d = statistics.fmean(abs(r["d_mean_m"]) for r in sel)
        base = k if load == paper.LOADS_KG[0] else base
        out.append({
            "load_kg": load, "cases": len(sel), "of": (len(paper.GRIDS) - 1) * len(paper.CUBES_M),
            "d_mean_m": d, "k_mean": k, "delta_percent": 100 * (k / base - 1) if base else None,
            "grids": sorted({r["cells"] for r in sel}),
        })
    return out


def load_table(recs: list[dict], joint: str) -> str:
    table = "Table 3" if joint == "SJ" else "Table 5"
    pub = {p["load_kg"]: p for p in paper.published_load_summary() if p["joint"] == joint}
    lines = [
        f"**{table} ({joint}): K_eq against load.** Means over the grids 10x10..50x50 and the four cube sizes, "
        "as the paper's; ours / published (relative difference). `cases` says how many of the 16 cases per load "
        "the mean covers (a partial mean is not comparable with the published one).",
        "",
        "| Load [kg] | Fc [N] | D_mean [m] | K_mean [N/m] | Δ vs 1 kg | cases |",
        "|---|---|---|---|---|---|",
    ]
    for s in load_summary(recs, joint):
        p = pub.get(s["load_kg"])
        fc = s["load_kg"] * 9.81
        if not s["cases"]:
            lines.append(f"| {s['load_kg']:g} | {fc:.2f} | — / {p['d_mean_m']:.3f} | — / {p['k_mean']:.2f} | "
                         f"— / {p['delta_percent']:.0f}% | 0 |")
            continue
        lines.append(
            f"| {s['load_kg']:g} | {fc:.2f} | {s['d_mean_m']:.3f} / {p['d_mean_m']:.3f} "
            f"({_rel(s['d_mean_m'], p['d_mean_m']):+.0%}) "
            f"| {s['k_mean']:.1f} / {p['k_mean']:.1f} ({_rel(s['k_mean'], p['k_mean']):+.0%}) "
            f"| {'—' if s['delta_percent'] is None else format(s['delta_percent'], '+.0f') + '%'} / "
            f"{p['delta_percent']:+.0f}% "
            f"| {s['cases']}/{s['of']} "
            f"(grids {', '.join(str(g) for g in s['grids'])}) |"
        )
    return "\n".join(lines)


def _growth_grid(recs, joint) -> int | None:
    """The grid every variant of `joint` is compared on: the one with a load series (two loads or more,
    1 m cube) in the most variants, the finest on a tie."""
    series: dict[int, set] = {}
    for r in recs:
        if r.get("joint") == joint and r.get("cube_m") == 1.0 and _ok(r) and "cells" in r:
            series.setdefault((r["cells"], r.get("variant")), set()).add(r["load_kg"])
    score: dict[int, int] = {}
    for (cells, _), loads in series.items():
        if len(loads) >= 2:
            score[cells] = score.get(cells, 0) + 1
    return max(score, key=lambda c: (score[c], c)) if score else None


def _growth(loads, k) -> tuple[float, str]:
    """K_eq growth over the paper's 1 -> 10 kg where both were run, else smallest -> largest load."""
    kk = dict(zip(loads, k))
    lo, hi = (1.0, 10.0) if 1.0 in kk and 10.0 in kk else (loads[0], loads[-1])
    return kk[hi] / kk[lo] - 1, f"{lo:g}->{hi:g} kg"


def load_growth(recs: list[dict]) -> dict[tuple[str, str], dict]:
    """(joint, variant) -> {"cells", "loads", "force", "d", "k", "k_1mm", "fit"} for the 1 m cube series."""
    out = {}
    for v in paper.VARIANTS:
        for joint in v.joints:
            sel = [r for r in recs if r.get("joint") == joint and r.get("variant") == v.name and r.get("cube_m") == 1.0
                   and _ok(r)]
            if not sel:
                continue
            by_grid: dict[int, list] = {}
            for r in sel:
                by_grid.setdefault(r["cells"], []).append(r)
            cells = _growth_grid(recs, joint)
            if cells not in by_grid or len({r["load_kg"] for r in by_grid[cells]}) < 2:
                continue
            rs = sorted({r["load_kg"]: r for r in by_grid[cells]}.values(), key=lambda r: r["load_kg"])
            fell = sorted(r["load_kg"] for r in recs if r.get("joint") == joint and r.get("variant") == v.name
                          and r.get("cube_m") == 1.0 and r.get("cells") == cells and r["status"] == "ok"
                          and fell_through(r))
            force = [r["load_kg"] * 9.81 for r in rs]
            d = [abs(r["d_mean_m"]) for r in rs]
            out[(joint, v.name)] = {
                "cells": cells, "loads": [r["load_kg"] for r in rs], "force": force, "d": d,
                "k": [r["k_eq_N_per_m"] for r in rs], "k_1mm": [r.get("k_eq_1mm_N_per_m") for r in rs],
                "settled": [bool(r.get("settled")) for r in rs], "fit": paper.power_fit(force, d),
                "meaning": v.meaning, "fell": fell,
            }
    return out


def load_growth_table(recs: list[dict]) -> str:
    series = load_growth(recs)
    if not series:
        return "_No load-growth cases in this run._"
    loads = sorted({x for s in series.values() for x in s["loads"] + s["fell"]})
    lines = [
        "**Why K_eq grows with load.** K_eq = F / |D_mean| for the 1 m cube (or its weight as a point load) on one "
        "grid, one effect switched off per row. Growth: K_eq at 10 kg over K_eq at 1 kg (else largest over smallest "
        "load). "
        "Fits to F(d): exponent p of F = a d^p (1: linear spring, 3: membrane), and K, d0 of F = K (d - d0) "
        "(a linear spring behind a dead zone d0).",
        "",
        "| Joint | Variant | Grid | " + " | ".join(f"{x:g} kg" for x in loads) + " | growth | p | K [N/m] | d0 [m] |",
        "|---|---|---|" + "---|" * (len(loads) + 4),
    ]
    for (joint, name), s in series.items():
        ks = dict(zip(s["loads"], s["k"]))
        flags = dict(zip(s["loads"], s["settled"]))
        cells = [("fell through" if x in s["fell"]
                  else "—" if x not in ks else f"{ks[x]:.1f}" + ("" if flags[x] else "†"))
                 for x in loads]
        growth, span = _growth(s["loads"], s["k"])
        f = s["fit"]
        lines.append(
            f"| {joint} | {name} | {s['cells']}x{s['cells']} | " + " | ".join(cells)
            + f" | {growth:+.0%} ({span}) | {_fmt(f.get('exponent_p'), 2)} | {_fmt(f.get('affine_K_N_per_m'), 1)} "
            f"| {_fmt(f.get('affine_d0_m'), 3)} |"
        )
    # the chart script's 1 mm threshold, from the original rows (no rerun needed: both D_mean are recorded)
    for joint in paper.JOINTS:
        s = series.get((joint, "original"))
        if s and all(k is not None for k in s["k_1mm"]):
            cells = [("—" if x not in s["loads"] else f"{dict(zip(s['loads'], s['k_1mm']))[x]:.1f}") for x in loads]
            growth, span = _growth(s["loads"], s["k_1mm"])
            lines.append(f"| {joint} | original, 1 mm threshold in D_mean | {s['cells']}x{s['cells']} | "
                         + " | ".join(cells) + f" | {growth:+.0%} ({span}) | | | |")
    if any(s["fell"] for s in series.values()):
        lines.append("")
        lines.append("_fell through_: the cube ended carrying less than half its weight on the sheet (it went "
                     "through); no K_eq, and the fits leave it out.")
    lines += ["", "Variants:", ""]
    lines += [f"- `{v.name}`: {v.meaning}." for v in paper.VARIANTS if any(k[1] == v.name for k in series)]
    return "\n".join(lines)


def _ratio_by_grid(recs, joint) -> dict[int, float]:
    """Median over cubes of published D_mean / our |D_mean| (10 kg), per grid: > 1 means ours is stiffer."""
    pub = {(p.grid, p.cube_m): p for p in paper.published_cases() if p.joint == joint}
    out = {}
    for n in paper.GRIDS:
        ratios = []
        for e in paper.CUBES_M:
            r = _find(_protocol(recs, joint), grid=f"{n}x{n}", cube_m=e, load_kg=10.0)
            if r is not None and _ok(r) and (f"{n}x{n}", e) in pub:
                ratios.append(pub[(f"{n}x{n}", e)].d_mean_m / abs(r["d_mean_m"]))
        if ratios:
            out[n] = statistics.median(ratios)
    return out


AGREE = 0.03
"""Published D_mean / ours within this of 1 reads as agreement (the PhysX backend's bound on the published rows)."""
SMALL_GROWTH = 0.05
"""K_eq growth over the load range below this reads as small."""


def _compare(ratios: dict[int, float]) -> tuple[str, str]:
    """(published / ours per grid) -> (verdict: "stiffer", "softer", "agrees" or "mixed", the numbers as text)."""
    values = list(ratios.values())
    text = ", ".join(f"{n}x{n} {v:.2f}" for n, v in ratios.items())
    if all(abs(v - 1) <= AGREE for v in values):
        return "agrees", text
    if all(v > 1 for v in values):
        return "stiffer", text
    if all(v < 1 for v in values):
        return "softer", text
    return "mixed", text


def explanations(recs: list[dict]) -> str:
    """How the run's D_mean compares with the published values, each sentence chosen by this run's numbers;
    the causes named are unity-original.md section 9's, cited with the command that measures them."""
    solver = _solver(recs)
    lines = ["## How ours compares with the published values", ""]
    for joint in paper.JOINTS:
        ratios = _ratio_by_grid(recs, joint)
        if not ratios:
            continue
        verdict, text = _compare(ratios)
        low, high = min(ratios.values()), max(ratios.values())
        widest = max(ratios, key=lambda n: abs(math.log(ratios[n])))
        head = f"- **{joint} on {solver}: "
        numbers = f"(published D_mean / ours, median over cubes: {text})"
        if verdict == "agrees":
            lines.append(head + f"ours agrees with the published values within {AGREE:.0%}** {numbers}.")
            continue
        if verdict == "mixed":
            lines.append(head + f"ours is stiffer on some grids and softer on others** {numbers}.")
        else:
            lo, hi = (low, high) if verdict == "stiffer" else (1 / high, 1 / low)  # how many times, >= 1
            size = f"{lo:.2f}x" if f"{lo:.2f}" == f"{hi:.2f}" else f"{lo:.2f}-{hi:.2f}x"
            lines.append(head + f"ours is {verdict}** by {size} {numbers}; the gap is widest on the "
                         f"{widest}x{widest} grid.")
        if solver == "physx":
            lines.append("  These rows ran on PhysX, the published values' engine, so the gap is one of set-up "
                         "(scene values, solver settings, freeze semantics) rather than of a converged solve.")
        elif verdict == "stiffer":
            lines.append("  A converged solve holds the frozen perimeter fixed, while PhysX at the original's 6/1 PGS "
                         "iterations lets a locked node's mass give way under every joint impulse, which makes the "
                         "published sheet softer (unity-original.md section 9); `springmesh experiment paper --solver "
                         "physx` into the same folder puts the PhysX rows beside these.")
        else:
            lines.append("  The perimeter effect of section 9 would make the published sheet the softer one, so it "
                         "does not explain this gap.")
    lines += [f"- **Published typo:** {t}; Table 3's mean needs the corrected value." for t in paper.typos()]
    return "\n".join(lines)


def growth_findings(recs: list[dict]) -> str:
    """What the load-growth variants show, each conclusion chosen by the run's numbers."""
    s = load_growth(recs)
    out = []

    def growth(key):
        v = s.get(key)
        return None if v is None else _growth(v["loads"], v["k"])[0]

    g0, g1 = growth(("SJ", "original")), growth(("SJ", "no-dead-zone"))
    if g0 is not None and g1 is not None:
        if abs(g1) <= 0.5 * abs(g0):
            cause = (f"so the 0.025 m SpringJoint tolerance accounts for {1 - abs(g1) / abs(g0):.0%} of the growth "
                     "(past the dead zone the anchor law is a zero-length spring, linear in the displacement)")
        else:
            cause = "so the dead zone accounts for less than half of the growth"
        out.append(f"- SJ: K_eq grows {g0:+.0%} over the load range with the dead zone and {g1:+.0%} without it, "
                   f"{cause}.")
    gp = growth(("SJ", "point-load-no-dead-zone"))
    if gp is not None:
        size = "small" if abs(gp) < SMALL_GROWTH else "not small"
        out.append(f"- SJ without the dead zone and with a point load: {gp:+.0%}, which is {size} (under "
                   f"{SMALL_GROWTH:.0%} reads as small); what is left is the lattice's geometric nonlinearity.")
    for joint in paper.JOINTS:
        gm = growth((joint, "membrane"))
        if gm is not None:
            p = s[(joint, "membrane")]["fit"].get("exponent_p")
            g_unity = growth((joint, "original"))
            compare = "" if g_unity is None else (
                f"; the Unity links grow {g_unity:+.0%}, " + ("less" if abs(g_unity) < abs(gm) else "as much or more"))
            out.append(f"- {joint} membrane contrast (distance law, no pre-tension): F ~ d^{p:.2f} (a membrane's "
                       f"theory: 3) and K_eq grows {gm:+.0%}{compare}.")
    gc, gl = growth(("CJ", "original")), None
    if ("CJ", "no-limit") in s and ("CJ", "original") in s:
        lim, orig = s[("CJ", "no-limit")], s[("CJ", "original")]
        common = [x for x in lim["loads"] if x in orig["loads"]]
        if len(common) >= 2:
            ko, kl = dict(zip(orig["loads"], orig["k"])), dict(zip(lim["loads"], lim["k"]))
            lo, hi = common[0], common[-1]
            with_limit, without = ko[hi] / ko[lo] - 1, kl[hi] / kl[lo] - 1
            role = "the soft limit adds to it" if with_limit > without + 0.01 else "the soft limit adds nothing to it"
            gl = (f"; over {lo:g}->{hi:g} kg, {with_limit:+.0%} with the soft linear limit and {without:+.0%} "
                  f"without: {role}")
    if gc is not None:
        out.append(f"- CJ: K_eq grows {gc:+.0%}" + (gl or "") + " (the CJ drives have no dead zone).")
    for (joint, name), v in s.items():
        if v["fell"]:
            out.append(f"- {joint} {name}: under {', '.join(f'{x:g}' for x in v['fell'])} kg the cube went through "
                       "the sheet" + (" (no soft limit holds the links' stretch)" if name == "no-limit" else "") + ".")
    s0 = s.get(("SJ", "original"))
    if s0 and all(k is not None for k in s0["k_1mm"]):
        g = _growth(s0["loads"], s0["k_1mm"])[0]
        g0 = _growth(s0["loads"], s0["k"])[0]
        effect = "little difference here" if abs(g - g0) < 0.05 else f"a difference of {abs(g - g0) * 100:.0f} points"
        out.append(f"- The chart script's 1 mm threshold (nodes that moved less are left out of D_mean): SJ growth "
                   f"{g:+.0%} with it, {g0:+.0%} with the paper's definition, {effect}.")
    return "\n".join(out)


def _ref_key(r) -> tuple | None:
    if r.get("role") not in ("protocol", "load-growth") or "cells" not in r:
        return None
    return paper.reference_key(r["joint"], r.get("variant", "original"), r["cells"], r["load_kg"], r["cube_m"])


def reference_csv(recs: list[dict], *, command: str = "") -> str:
    """A native run's answers in the form of the packaged reference (paper.native_reference reads it back): one
    line per finished case with a rest state (a cube that went through the sheet has none)."""
    lines = ["# The paper protocol's answers on the native solver: D_mean as a magnitude [m], settled 1 when the run",
             "# passed its settle test (0: the value at the end of its duration)."]
    machines = sorted({str(r.get("machine")) for r in recs})
    lines.append(f"# source: {f'`{command}`, ' if command else ''}git {_commits([{'info': r} for r in recs])}, "
                 f"machine {', '.join(machines)}.")
    lines.append("# joint,variant,cells,load_kg,cube_m,d_mean_m,settled")
    for r in recs:
        if r.get("solver") == "native" and _ref_key(r) is not None and _ok(r):
            lines.append(f"{r['joint']},{r.get('variant', 'original')},{r['cells']},{r['load_kg']:g},{r['cube_m']:g},"
                         f"{abs(r['d_mean_m']):.6g},{int(bool(r.get('settled')))}")
    return "\n".join(lines) + "\n"


def elapsed(recs: list[dict]) -> tuple[float, float]:
    """(wall seconds from the first case's start to the last one's end, the cases' own wall seconds summed, a batch's
    once). A database filled in several sittings counts the pauses between them in the first figure."""
    spans = set()
    for r in recs:
        end, wall = r.get("finished_at"), r.get("wall_time_s")
        if end and wall is not None and math.isfinite(wall):
            t1 = datetime.fromisoformat(end).timestamp() if isinstance(end, str) else float(end)
            spans.add((round(t1 - wall, 1), round(wall, 1)))  # the cases of one batch share one span
    if not spans:
        return float("nan"), float("nan")
    start = min(t0 for t0, _ in spans)
    stop = max(t0 + w for t0, w in spans)
    return stop - start, sum(w for _, w in spans)


def _count(n: int) -> str:
    return f"{n} {'has' if n == 1 else 'have'}"


def relaxation_note(recs: list[dict]) -> str:
    """How the rest states of cases run under --relax were reached, counted from the rows ("" if none were)."""
    relaxed = [r for r in recs if (r.get("relax_drag_per_s") or 0) > 0]
    if not relaxed:
        return ""
    drags = ", ".join(f"{d:g}" for d in sorted({float(r["relax_drag_per_s"]) for r in relaxed}))
    after = ", ".join(f"{a:g}" for a in sorted({float(r["relax_after_s"]) for r in relaxed}))
    went_on = sum(r.get("relaxed_from_s") is not None for r in relaxed)
    fast = " or ".join(sorted({str(r["relax_fast"]) for r in relaxed if r.get("relax_fast")})) or "its own settings"
    return (f"{len(relaxed)} of {len(recs)} cases ran under dynamic relaxation (`--relax`): {went_on} of them, not "
            f"at rest after {after} s, went on from their state with a drag of {drags}/s on every node and the cube "
            f"(zero at rest) and, on the fast solver, {fast}, until D_mean and the cube's height stopped moving; "
            f"{len(relaxed) - went_on} settled before. D_mean is a rest state of the model; a relaxed case's settle "
            "time is the relaxation's, not the material's.")


def reference_comparison(recs: list[dict], reference: tuple[dict, list[str]] | None = None) -> str:
    """Each case's |D_mean| against the stored native answer (paper.native_reference): how many agree
    within paper.REFERENCE_TOLERANCE, the largest differences, and the run's wall time."""
    answers, notes = paper.native_reference() if reference is None else reference
    tol = paper.REFERENCE_TOLERANCE
    solver = _solver(recs)
    lines = ["## Against the stored native answers", ""]
    pairs, missing = [], []
    for r in recs:
        key = _ref_key(r)
        if key is None:
            continue
        ref = answers.get(key)
        if ref is None:
            missing.append(r)
        elif _ok(r):
            pairs.append((r, ref, abs(r["d_mean_m"]) / ref.d_mean_m - 1))
        else:
            pairs.append((r, ref, float("nan")))
    if not pairs:
        lines.append(f"_No stored native answer matches these cases: nothing to compare ({paper.REFERENCE_FILE} "
                     f"holds {len(answers)})._")
        return "\n".join(lines)
    diffs = [d for _, _, d in pairs if math.isfinite(d)]
    within = sum(abs(d) <= tol for d in diffs)
    lines.append(f"{within} of {len(pairs)} cases on {solver} are within {tol:.1%} of the stored native |D_mean|"
                 + (f"; {_count(len(pairs) - len(diffs))} no rest state to compare" if len(diffs) < len(pairs) else "")
                 + (f"; {_count(len(missing))} no stored answer" if missing else "") + ".")
    if diffs:
        worst = max(pairs, key=lambda p: abs(p[2]) if math.isfinite(p[2]) else -1.0)
        lines[-1] += (f" Median difference {statistics.median(abs(d) for d in diffs):.2%}, largest "
                      f"{worst[2]:+.2%} ({worst[0].get('title', worst[0].get('key'))}).")
    span, summed = elapsed([r for r, _, _ in pairs])
    if math.isfinite(span):
        lines.append(f"Wall time: {span / 60:.1f} min from the first case's start to the last one's end, "
                     f"{summed / 60:.1f} min of case time summed.")
    if notes:
        stepped = sum(ref.dt_s is not None for _, ref, _ in pairs)
        lines.append("The stored answers' " + " ".join(notes) + f" They are native rest states at its protocol step "
                     f"(dt = {paper.DEFAULT_DT_S:g} s unless the command says otherwise)"
                     + (f", but for {stepped} of the {len(pairs)} compared here, converged in the step" if stepped
                        else "") + ". Where friction holds nodes wherever the path left them (light loads on coarse "
                     "grids), a rest state moves with the step, so a difference there can be the stored answer's "
                     f"where it is not converged in the step ({paper.STEP_REFERENCE_FILE} holds those that are).")
    outside = sorted((p for p in pairs if not (abs(p[2]) <= tol)), key=lambda p: -abs(p[2]) if math.isfinite(p[2])
                     else -math.inf)
    if outside:
        lines += ["", f"Cases outside {tol:.1%} (D_mean as a magnitude; † the native run did not settle, and its "
                  "value is the one at the end of its duration):", "",
                  "| case | D_mean [m] | native's [m] | native's step [s] | difference | settled |",
                  "|---|---|---|---|---|---|"]
        for r, ref, d in outside:
            ours = _fmt(abs(r["d_mean_m"]) if _ok(r) else None, 4)
            diff = f"{d:+.2%}" if math.isfinite(d) else ("fell through" if fell_through(r) else r["status"])
            mark = "" if ref.settled else "†"
            step = f"{ref.dt_s:g} (converged)" if ref.dt_s is not None else "protocol's"
            lines.append(f"| {r.get('title', r.get('key'))} | {ours} | {ref.d_mean_m:.4f}{mark} | {step} | {diff} | "
                         f"{'yes' if r.get('settled') else 'no'} |")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------
# plots


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _solver(recs) -> str:
    names = sorted({r.get("solver") or "native" for r in recs})
    return "+".join(names) if names else "native"


def plot_resolution(recs, path: Path) -> Path:
    """K_eq against grid resolution per cube size, SJ and CJ, ours (solid) beside published (dashed)."""
    plt = _plt()
    solver = _solver(recs)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=False)
    for ax, joint in zip(axes, paper.JOINTS):
        pub = [p for p in paper.published_cases() if p.joint == joint]
        for i, e in enumerate(paper.CUBES_M):
            color = f"C{i}"
            pts = [(r["cells"], r["k_eq_N_per_m"]) for r in _protocol(recs, joint)
                   if r["load_kg"] == 10.0 and r["cube_m"] == e and _ok(r)]
            pts.sort()
            if pts:
                ax.plot(*zip(*pts), "o-", color=color, label=f"cube {e:g} m, {solver}")
            pp = sorted((int(p.grid.split("x")[0]), p.k_eq) for p in pub if p.cube_m == e)
            ax.plot(*zip(*pp), "s--", color=color, alpha=0.5, mfc="none", label=f"cube {e:g} m, published")
        ax.set_xscale("log")
        ax.minorticks_off()
        ax.set_xticks(paper.GRIDS, [f"{n}x{n}" for n in paper.GRIDS])
        ax.set_xlabel("grid (cells over 20 m)")
        ax.set_ylabel("K_eq [N/m]")
        ax.set_title(f"{joint}, 10 kg")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_load(recs, path: Path) -> Path:
    """Left: K_eq against load (protocol means and published); right: force-deflection of the load-growth reruns."""
    plt = _plt()
    import numpy as np

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    solver = _solver(recs)
    pub = paper.published_load_summary()
    for i, joint in enumerate(paper.JOINTS):
        s = [x for x in load_summary(recs, joint) if x["cases"]]
        if s:
            ax.plot([x["load_kg"] for x in s], [x["k_mean"] for x in s], "o-", color=f"C{i}",
                    label=f"{joint} {solver} (mean of {min(x['cases'] for x in s)}+ cases)")
        p = [x for x in pub if x["joint"] == joint]
        ax.plot([x["load_kg"] for x in p], [x["k_mean"] for x in p], "s--", color=f"C{i}", mfc="none", alpha=0.6,
                label=f"{joint} published")
    ax.set_xlabel("load [kg]")
    ax.set_ylabel("mean K_eq [N/m]")
    ax.set_title("K_eq against load (Tables 3 and 5)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    series = load_growth(recs)
    for i, ((joint, name), s) in enumerate(series.items()):
        bx.loglog(s["d"], s["force"], "o-", color=f"C{i}",
                  label=f"{joint} {name} (p = {s['fit'].get('exponent_p', float('nan')):.2f})")
    if series:
        d = np.array([min(min(s["d"]) for s in series.values()), max(max(s["d"]) for s in series.values())])
        f0 = min(min(s["force"]) for s in series.values())
        bx.loglog(d, f0 * d / d[0], "k:", lw=1, label="slope 1 (linear)")
        bx.loglog(d, f0 * (d / d[0]) ** 3, "k--", lw=1, label="slope 3 (membrane)")
    bx.set_xlabel("|D_mean| [m]")
    bx.set_ylabel("load F [N]")
    bx.set_title("force-deflection, 1 m cube or point load")
    bx.grid(alpha=0.3, which="both")
    bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_profiles(recs, path: Path) -> Path:
    """Vertical displacement along the centre line, one panel per joint: the finest grid run, every cube at 10 kg."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.0), sharey=True)
    for ax, joint in zip(axes, paper.JOINTS):
        rows = [r for r in _protocol(recs, joint) if _ok(r) and r["load_kg"] == 10.0 and r.get("_profile")]
        if not rows:
            ax.set_title(f"{joint}: no case run")
            continue
        cubes: dict[int, int] = {}
        for r in rows:
            cubes[r["cells"]] = cubes.get(r["cells"], 0) + 1
        cells = max(cubes, key=lambda c: (cubes[c], c))
        for i, r in enumerate(sorted((r for r in rows if r["cells"] == cells), key=lambda r: r["cube_m"])):
            x, dy = r["_profile"]
            ax.plot(x, dy, "o-", ms=3, color=f"C{i}", label=f"cube {r['cube_m']:g} m")
        ax.set_title(f"{joint}, {cells}x{cells} cells, 10 kg: centre line")
        ax.set_xlabel("x [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("vertical displacement [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def picture(rows: list[dict], state_dir: Path, path: Path) -> Path | None:
    """Height-coloured picture of the finest SJ (else CJ) 10 kg, 1 m protocol case with a saved state."""
    from ..build import build
    from ..scene import scene_from_dict
    from ..state import State
    from ..viewer.picture import sheet_picture

    best = None
    for r in rows:
        t = r["tags"]
        f = state_dir / f"{r['key']}.npz"
        if (r["status"] == "ok" and t.get("variant") == "original" and t.get("load_kg") == 10.0
                and t.get("cube_m") == 1.0 and f.is_file()):
            rank = (t.get("joint") == "SJ", t.get("cells", 0))
            if best is None or rank > best[0]:
                best = (rank, r, f)
    if best is None:
        return None
    _, r, f = best
    model = build(scene_from_dict(r["scene"]))
    d = r["metrics"]["d_mean_m"]
    return sheet_picture(model, State.load(f), path,
                         title=f"{r['tags']['joint']} {r['tags']['grid']} cells, 10 kg 1 m cube: D_mean {d:.3f} m")


# ------------------------------------------------------------------------------------------------


def _counted(rows, key: str, unit: str = "") -> str:
    """The values of the rows' info[key]: one, or each with its count, the commonest first (a resumed run records
    the commit it ran at; the wedged cases of the protocol run at a shorter step)."""
    from collections import Counter

    counts = Counter(str((r.get("info") or {}).get(key)) for r in rows)
    if len(counts) <= 1:
        return next(iter(counts), "None") + unit
    return ", ".join(f"{c}{unit} ({n} case{'s' if n != 1 else ''})" for c, n in counts.most_common())


def _commits(rows) -> str:
    """The git commits the rows were run at (_counted)."""
    return _counted(rows, "git_commit")


def write_report(rows: list[dict], out: Path, *, title: str, state_dir: Path | None = None,
                 paper_tables: bool = True, command: str = "") -> dict[str, Path]:
    """Write results.csv, report.md and the plots into `out`; returns what was written."""
    out.mkdir(parents=True, exist_ok=True)
    recs = records(rows)
    for rec, row in zip(recs, rows):
        if "profile_x_m" in row["metrics"]:
            rec["_profile"] = (row["metrics"]["profile_x_m"], row["metrics"]["profile_dy_m"])
    files = {"csv": write_csv([{k: v for k, v in r.items() if not k.startswith("_")} for r in recs],
                              out / "results.csv")}
    # plots and analyses use the first solver's rows; tables show every solver's
    primary = [r for r in recs if r.get("solver") == recs[0].get("solver")] if recs else recs
    ok = [r for r in recs if r["status"] == "ok"]
    failed = [r for r in recs if r["status"] != "ok"]
    unsettled = [r for r in ok if not r.get("settled")]
    info = rows[0]["info"] if rows else {}
    md = io.StringIO()
    w = lambda s="": md.write(s + "\n")  # noqa: E731
    w(f"# {title}")
    w()
    if command:
        w(f"Produced by `{command}`.")
    w(f"{len(recs)} cases: {len(ok)} finished ({len(unsettled)} of them not settled), {len(failed)} failed. "
      f"Solver {_counted(rows, 'solver')}, dt {_counted(rows, 'dt_s', ' s')}; springmesh {info.get('springmesh')}, "
      f"git {_commits(rows)}; machine: {info.get('machine')}. "
      f"Grids are read as {paper.GRID_MEANING} (a 20x20 grid has 21x21 nodes).")
    note = relaxation_note(recs)
    if note:
        w()
        w(note)
    w()
    if paper_tables and any(r.get("role") in ("protocol", "load-growth") for r in recs):
        files["resolution"] = plot_resolution(primary, out / "k_eq_vs_resolution.png")
        files["load"] = plot_load(primary, out / "k_eq_vs_load.png")
        files["profiles"] = plot_profiles(primary, out / "profiles.png")
        if state_dir is not None:
            pic = picture(rows, state_dir, out / "sheet.png")
            if pic is not None:
                files["picture"] = pic
        solvers = list(dict.fromkeys(r.get("solver") for r in recs))
        for joint in paper.JOINTS:
            for solver in solvers:
                mine = [r for r in recs if r.get("solver") == solver]
                if _protocol(mine, joint):
                    if len(solvers) > 1:
                        w(f"### {joint}, solver `{solver}`")
                        w()
                    w(protocol_table(mine, joint))
                    w()
                    w(load_table(mine, joint))
                    w()
        if "physx" not in solvers:
            w("_No PhysX rows: the PhysX backend (the original's method, the target of the published values) "
              "is not part of this run. Its rows appear here when `--solver physx` runs into the same folder._")
            w()
        w(reference_comparison(primary))
        w()
        if primary and primary[0].get("solver") == "native":
            (out / "native-reference.csv").write_text(reference_csv(primary, command=command))
            files["reference"] = out / "native-reference.csv"
        w("![K_eq against resolution](k_eq_vs_resolution.png)")
        w()
        w(explanations(primary))
        w()
        w("## Why K_eq grows with load")
        w()
        w(load_growth_table(primary))
        w()
        w(growth_findings(primary))
        w()
        w("![K_eq against load, and force-deflection](k_eq_vs_load.png)")
        w()
        w("![Deformation along the centre line](profiles.png)")
        w()
        if "picture" in files:
            w("![A deformed sheet](sheet.png)")
            w()
    else:
        w(case_table(recs))
        w()
    if failed:
        w("## Failed cases")
        w()
        for r in failed:
            w(f"- `{r['key']}` {r.get('scene_name')}: {r['error']}")
        w()
    (out / "report.md").write_text(md.getvalue())
    files["report"] = out / "report.md"
    return files


def case_table(recs: list[dict]) -> str:
    """A sweep's table: one row per case, the swept values and the main metrics."""
    params = [k for k in dict.fromkeys(k for r in recs for k in r if k.startswith("param:"))]
    head = [p.removeprefix("param:") for p in params] + ["status", "settled", "D_mean [m]", "K_eq [N/m]",
                                                         "D_max [m]", "settle [s]", "wall [s]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in recs:
        vals = [str(r.get(p, "")) for p in params]
        vals += [r["status"], "yes" if r.get("settled") else "no", _fmt(r.get("d_mean_m"), 4),
                 _fmt(r.get("k_eq_N_per_m"), 2), _fmt(r.get("d_max_m"), 4), _fmt(r.get("settle_time_s"), 2),
                 _fmt(r.get("wall_time_s"), 1)]
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines)
