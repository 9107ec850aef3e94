"""Put a native run of the paper's protocol into the README and docs/paper-results.md.

    springmesh experiment paper --workers 2          # writes results/paper/
    python docs/make_paper_results.py [results/paper]

Reads the run's database and report.md, then replaces in README.md the Table 2 and Table 4 blocks and the
sentence that sizes the gap to the published values, and in docs/paper-results.md the native run's
paragraph, tables, comparison and load-growth sections; copies the run's plots into docs/img/. The PhysX
section of the page is left as it is (its own run, `--solver physx`, says where it comes from).
"""

from __future__ import annotations

import math
import re
import shutil
import sys
from pathlib import Path

from springmesh.experiments import paper, report
from springmesh.experiments.store import ResultStore

ROOT = Path(__file__).resolve().parents[1]


def _section(text: str, start: str, stops: tuple[str, ...]) -> str:
    """The text from the line beginning with `start` up to the first line beginning with one of `stops`."""
    i = text.index(start)
    ends = [j for j in (text.find("\n" + s, i) for s in stops) if j >= 0]
    return text[i:min(ends) if ends else len(text)].strip() + "\n"


def _block(text: str, start: str) -> str:
    """A caption line beginning with `start`, a blank line and the table under it."""
    i = text.index(start)
    table = text.index("\n\n", i) + 2
    end = text.find("\n\n", table)
    return text[i:end if end >= 0 else len(text)].strip() + "\n"


def _replace(text: str, old: str, new: str) -> str:
    if old not in text:
        raise SystemExit(f"make_paper_results: the page no longer holds {old[:60]!r}...; update this script")
    return text.replace(old, new, 1)


def _gap(recs: list[dict]) -> str:
    """How far the native rows are from the published ones, from the run's ratios (report._ratio_by_grid)."""
    parts, verdicts = [], set()
    for joint in paper.JOINTS:
        ratios = report._ratio_by_grid(recs, joint)
        if not ratios:
            continue
        verdict, _ = report._compare(ratios)
        verdicts.add(verdict)
        lo, hi = min(ratios, key=ratios.get), max(ratios, key=ratios.get)
        parts.append(f"{joint} {ratios[lo]:.2f}x ({lo}x{lo}) to {ratios[hi]:.2f}x ({hi}x{hi})")
    if verdicts == {"stiffer"}:
        return ("The converged native solver is stiffer than the published values (published D_mean over ours: "
                + "; ".join(parts) + ")" + STIFFER_BECAUSE)
    return "Published D_mean over the converged native solver's: " + "; ".join(parts) + "."


STIFFER_BECAUSE = (": PhysX keeps a locked node's mass in its solve, so the published frozen perimeter gives way,\n"
                   "and 6/1 PGS iterations leave the CJ solve unconverged.")
"""Why the published sheets are softer (unity-original.md section 9): said only where the run finds them so."""


def _is_protocol(r: dict) -> bool:
    """A Tables 2-5 case (the load-growth series shares three of its loads with them: one case, one row)."""
    return (r.get("variant") == "original" and r.get("cells") in paper.GRIDS and r.get("load_kg") in paper.LOADS_KG
            and r.get("cube_m") in paper.CUBES_M)


def _run_paragraph(rows: list[dict], recs: list[dict], command: str) -> str:
    proto = [r for r in recs if _is_protocol(r)]
    growth = [r for r in recs if not _is_protocol(r)]
    unsettled = [r for r in recs if r["status"] == "ok" and not r.get("settled")]
    by = {j: sum(1 for r in unsettled if r.get("joint") == j and _is_protocol(r)) for j in paper.JOINTS}
    span, summed = report.elapsed(recs)
    machines = ", ".join(sorted({str(r.get("machine")) for r in recs}))
    wall = "" if not math.isfinite(span) else (
        f" The cases took {summed / 3600:.1f} hours of case time; {span / 3600:.1f} hours passed from the first "
        "case's start to the last one's end (pauses between sittings included).")
    return (f"The whole protocol on the native solver: `{command}` on the project's 2-core machine ({machines}; "
            f"dt {recs[0].get('dt_s')} s; git {report._commits(rows)}; every row of `results/paper/results.csv` holds "
            f"its versions, CPU and commit), {len(proto)} protocol cases and {len(growth)} load-growth reruns besides "
            "them."
            f"{wall} {len(unsettled)} cases end their run without passing the settle test (†): {by['SJ']} SJ and "
            f"{by['CJ']} CJ protocol cases, {len(unsettled) - by['SJ'] - by['CJ']} of the load-growth reruns. "
            "`springmesh experiment paper --workers 2 --report-only` rewrites the report from the database, and "
            "`python docs/make_paper_results.py` puts it here.\n")


def main(out: Path) -> None:
    text = (out / "report.md").read_text()
    with ResultStore(out / "results.sqlite") as store:
        rows = [r for r in store.rows() if r["info"].get("solver") == "native"]
    recs = report.records(rows)
    if not recs:
        raise SystemExit(f"make_paper_results: no native rows in {out}/results.sqlite")
    command = re.search(r"Produced by `([^`]+)`", text).group(1)
    tables = {n: _block(text, f"**Table {n} (") for n in (2, 3, 4, 5)}
    compare = _section(text, "## How ours compares", ("## ",))
    reference = _section(text, "## Against the stored native answers", ("![", "## "))
    growth = _section(text, "## Why K_eq grows with load", ("![", "## "))
    for name, target in (("k_eq_vs_resolution.png", "paper-k-eq-vs-resolution.png"),
                         ("k_eq_vs_load.png", "paper-k-eq-vs-load.png")):
        shutil.copyfile(out / name, ROOT / "docs" / "img" / target)

    readme = (ROOT / "README.md").read_text()
    readme = _replace(readme, _block(readme, "**Table 2 ("), tables[2])
    readme = _replace(readme, _block(readme, "**Table 4 ("), tables[4])
    # the sentence, with its explanation where the verdict has one; the same script must be able to run again
    start = r"(The converged native solver is stiffer|Published D_mean over the converged)"
    old = re.search(start + r"[\s\S]*?(?:unconverged\.|\)\.)", readme)
    if old is None:
        raise SystemExit("make_paper_results: the README's sentence on the gap is gone; update this script")
    readme = readme.replace(old.group(0), _gap(recs), 1)
    (ROOT / "README.md").write_text(readme)

    page_path = ROOT / "docs" / "paper-results.md"
    page = page_path.read_text()
    start = page.index("The whole protocol on the native solver")
    end = page.index("## On PhysX")
    unsettled_sj = [r for r in recs if _is_protocol(r) and r.get("joint") == "SJ" and r["status"] == "ok"
                    and not r.get("settled")]
    why = ""
    if unsettled_sj:
        why = (f"Why {len(unsettled_sj)} SJ cases end unsettled: a node that sags inside the 0.025 m dead zones of "
               "all its anchors is damped only along the links, so it drifts sideways at about 1e-4 m/s; their "
               "D_mean are near-rest values.\n\n")
    native = (_run_paragraph(rows, recs, command) + "\n" + "\n".join(tables[n] for n in (2, 3, 4, 5)) + "\n"
              + "### How ours compares with the published values\n\n"
              + compare.split("\n", 1)[1].strip() + "\n\n" + why
              + "### " + reference.removeprefix("## ").strip() + "\n\n"
              + "![K_eq against resolution, native (solid) and published (dashed)](img/paper-k-eq-vs-resolution.png)"
              + "\n\n")
    page = page[:start] + native + page[end:]
    start = page.index("**Why K_eq grows with load**")
    picture = "![K_eq against load, and force against deflection](img/paper-k-eq-vs-load.png)\n"
    end = page.index(picture, start) + len(picture)  # what follows the picture is the page's own
    growth_body = growth.split("\n", 1)[1].strip()
    page = (page[:start] + "**Why K_eq grows with load** (the load-growth reruns of the same run). "
            + growth_body.removeprefix("**Why K_eq grows with load.** ") + "\n\n" + picture + page[end:])
    page_path.write_text(page)
    print(f"updated README.md and docs/paper-results.md from {out} ({len(recs)} native cases)")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "results" / "paper")
