"""Markdown tables of the experiments' result files next to the thesis's numbers (for the README).

.venv/bin/python scripts/experiments/summarize.py [--results results]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def f(v: Any, nd: int = 2) -> str:
    return "–" if v is None else f"{v:.{nd}f}"


def ms(d: dict[str, Any] | None, nd: int = 2) -> str:
    if not d or d.get("mean") is None:
        return "–"
    return f"{d['mean']:.{nd}f} ± {d['sd']:.{nd}f}"


def head(doc: dict[str, Any]) -> str:
    miss = f"; missing: {', '.join(m['cell'] for m in doc['missing'])}" if doc["missing"] else ""
    p = doc.get("progress")
    prog = ""
    if p:
        state = "complete" if p["complete"] else "**PARTIAL**"
        load = p.get("load_1m_range")
        sessions = doc.get("sessions") or []
        running = " and one still running" if "--report" in (p.get("stopped") or "") else ""
        prog = f"; {state}: {p['cells_done']}/{p['cells_total']} cells in {len(sessions)} finished session(s)"
        prog += running + (f", load average {load[0]:.1f}–{load[1]:.1f} on 2 cores" if load else "")
        if sessions:
            prog += f" ({sessions[0]['started_utc']} – {sessions[-1]['ended_utc']})"
    return f"`{doc['command']}` — {doc['mode']} mode, {doc['wall_s']:.0f} s wall{prog}{miss}\n"


def fig_4_4(doc: dict[str, Any]) -> str:
    out = [
        head(doc),
        "| task / algorithm | runs (done/planned) × trials | final mean best cost (s) | 90 % band |",
        "| --- | --- | --- | --- |",
    ]
    for k, c in doc["cells"].items():
        if k.count("/") == 1:
            out.append(
                f"| {k} | {c['runs']}/{c.get('runs_planned', c['runs'])} × {c['trials']} | "
                f"{c['final_mean']:.3f} | "
                f"{c['lo'][-1]:.3f}–{c['hi'][-1]:.3f} |"
            )
    return "\n".join(out)


def table_4_3_4_4(doc: dict[str, Any]) -> str:
    th = doc["thesis"]
    out = [
        head(doc),
        "| algorithm | runs | optimised cost, sim (thesis) | success per episode %, sim "
        "| thesis ep. 1 → 10 |",
        "| --- | --- | --- | --- | --- |",
    ]
    for alg, row in doc["table"].items():
        c, v = th["table_4_3"].get(alg, (None, None))
        eps = " / ".join(f"{p:.0f}" for p in row["episode_success_pct"])
        t44 = th["table_4_4"].get(alg)
        out.append(
            f"| {alg} | {row['runs']}/{row.get('runs_planned', row['runs'])} | "
            f"{f(row['optimised_cost_mean'], 3)} ({f(c, 4)}, var {f(v, 4)}) | {eps} | "
            f"{t44[0]} → {t44[-1]} |"
            if t44
            else ""
        )
    return "\n".join(out)


def fig_4_12(doc: dict[str, Any]) -> str:
    out = [
        head(doc),
        "| level | pairs | mean ET | mean LER | mean log10 speedup |",
        "| --- | --- | --- | --- | --- |",
    ]
    for lv, row in doc["levels"].items():
        out.append(
            f"| {lv} | {row['pairs']} | {f(row['ET'])} | {f(row['LER'])} | {f(row['speedup_log10'])} |"
        )
    return "\n".join(out)


def table_4_7(doc: dict[str, Any]) -> str:
    th = doc["thesis"]["rows"]
    out = [
        head(doc),
        "| skill | human normal | human fast | robot expert | robot learned | sim defaults | sim learned |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, row in doc["table"].items():
        t = th.get(name)
        cols = " | ".join(f"{m} ± {s}" for m, s in t) if t else "– | – | – | –"
        sim = " | ".join(
            f"{ms(row[w])} ({100 * row[w]['success_rate']:.0f} %)"
            if row[w]["success_rate"] is not None
            else "–"
            for w in ("defaults", "learned")
        )
        out.append(f"| {name} | {cols} | {sim} |")
    return "\n".join(out)


def table_4_2(doc: dict[str, Any]) -> str:
    out = [
        head(doc),
        "| skill: task | scene | e (mm) | n | success sim (thesis) | time s, sim (thesis) "
        "| torque Nm, sim (thesis) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, r in doc["table"].items():
        t = r["thesis"] or [None] * 6
        e = "–" if r["offset_xy_max"] is None else f"{1000 * r['offset_xy_max']:.0f}"
        th_t = "–" if t[1] is None else f"{t[1]} ± {t[2]}"
        th_q = "–" if t[4] is None else f"{t[4]} ± {t[5]}"
        th_ok = "–" if t[0] is None else f"{t[0]}"
        out.append(
            f"| {label} | {r['scene']} | {e} | {r['n']} | {r['success_pct']:.0f} % ({th_ok} %) | "
            f"{ms(r['time_s'])} ({th_t}) | {ms(r['contact_torque_Nm'])} ({th_q}) |"
        )
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=str(ROOT / "results"))
    args = ap.parse_args()
    for name, fn in (
        ("fig_4_4", fig_4_4),
        ("table_4_3_4_4", table_4_3_4_4),
        ("fig_4_12", fig_4_12),
        ("table_4_7", table_4_7),
        ("table_4_2", table_4_2),
    ):
        p = Path(args.results) / f"{name}.json"
        if p.exists():
            print(f"#### {name}\n\n{fn(json.loads(p.read_text()))}\n")


if __name__ == "__main__":
    main()
