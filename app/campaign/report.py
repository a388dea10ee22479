"""The campaign report: figures from the results file, as JSON and as one HTML page.

:func:`build_report` reads the records (:func:`app.campaign.engine.read_results`) and gives:
the success rate with its 95 % Wilson interval and whether the expectation holds; parts
placed per run; cycle time and picks per hour (median, p95); planning and waiting time;
failures grouped by node and reason, each group with its count, an example message and the
replay commands of its first runs; and the varied values that go with failure (the best
single threshold of each value, then the best pair). :func:`html_page` draws it as a
self-contained page: inline SVG plots, no script, nothing fetched.

Cycle time is the simulated time the robot works per part placed: robot motion at the
run's speed override plus the time the program stood still waiting for plans (at time
scale 0, the planner's real compute time). Picks per hour is 3600 / cycle time.
"""

from __future__ import annotations

import html
import math
from collections import defaultdict
from typing import Any

Z95 = 1.959964
"""Standard normal quantile of a two-sided 95 % interval."""

REPLAYS_PER_GROUP = 3
"""Replay commands listed per failure group (the first runs of the group)."""

MIN_SUPPORT = 5
"""Fewest runs on each side of a threshold for it to be reported as correlating."""


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``(0, 1)`` when ``n`` is 0)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, centre - half), min(1.0, centre + half)


def quantile(values: list[float], q: float) -> float | None:
    """The ``q`` quantile (linear interpolation) of ``values``; None when empty."""
    if not values:
        return None
    v = sorted(values)
    pos = (len(v) - 1) * q
    lo, hi = math.floor(pos), math.ceil(pos)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def _summary(values: list[float]) -> dict[str, Any]:
    r = {"n": len(values), "median": quantile(values, 0.5), "p5": quantile(values, 0.05),
         "p95": quantile(values, 0.95), "min": min(values) if values else None,
         "max": max(values) if values else None,
         "mean": sum(values) / len(values) if values else None}
    return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in r.items()}


def _where(rec: dict[str, Any]) -> tuple[str, str]:
    """(node, reason code) a failed run is grouped by."""
    err = rec.get("error") or {}
    if err:
        node = "/".join(x for x in (err.get("routine"), err.get("node")) if x) or "(run)"
        return node, str(err.get("code") or "failed")
    last = rec.get("last_plan_failure") or {}
    node = "/".join(x for x in (last.get("routine"), last.get("node")) if x) or "(end)"
    return node, "E_PARTS_LEFT"


def _message(rec: dict[str, Any]) -> str:
    err = rec.get("error") or {}
    if err:
        return str(err.get("message") or "")
    return (f"finished with {rec.get('remaining')} of {rec.get('parts')} parts not placed")


def failure_groups(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Failed runs grouped by (node, reason), largest group first."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        if not r.get("ok"):
            groups[_where(r)].append(r)
    out = []
    for (node, code), rs in sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0])):
        rs = sorted(rs, key=lambda r: r["index"])
        out.append({"node": node, "code": code, "count": len(rs),
                    "share": round(len(rs) / len(records), 6),
                    "example": _message(rs[0])[:500],
                    "runs": [r["index"] for r in rs],
                    "replays": [{"index": r["index"], "seed": r.get("seed"),
                                 "command": r.get("replay")} for r in rs[:REPLAYS_PER_GROUP]]})
    return out


def _fmt(name: str, v: float) -> str:
    if "noise_position" in name or name.startswith("margin"):
        return f"{v * 1000:.3g} mm"
    if "noise_angle" in name:
        return f"{math.degrees(v):.3g}°"
    if float(v).is_integer():
        return str(int(v))
    return f"{v:.3g}"


def _splits(records: list[dict[str, Any]], name: str) -> list[tuple[float, list, list]]:
    """Every threshold of value ``name``: (threshold, runs above, runs at or below)."""
    vals = sorted({r["values"][name] for r in records if name in r.get("values", {})})
    if len(vals) < 2:
        return []
    cuts = vals[:-1] if len(vals) <= 40 else \
        sorted({float(quantile(vals, k / 20) or 0.0) for k in range(1, 20)})
    have = [r for r in records if name in r.get("values", {})]
    out = []
    for c in cuts:
        above = [r for r in have if r["values"][name] > c]
        below = [r for r in have if r["values"][name] <= c]
        if len(above) >= MIN_SUPPORT and len(below) >= MIN_SUPPORT:
            out.append((c, above, below))
    return out


def _rate(rs: list[dict[str, Any]]) -> float:
    return sum(1 for r in rs if not r.get("ok")) / len(rs) if rs else 0.0


def correlations(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Varied values that go with failure.

    For each value: the threshold that best separates the failure rate of the runs above
    it from that of the runs at or below it (each side at least :data:`MIN_SUPPORT` runs),
    in the direction where failures are more common. Then, of the best few values, the
    pair of conditions whose runs fail most (at least :data:`MIN_SUPPORT` runs). Each
    finding is a sentence like "fails 40 % when parts.0 > 18 and pose_noise_position > 5
    mm (12 of 30 runs), against 2 % otherwise". Correlation is not cause: a value that
    co-varies with the real one shows too.
    """
    names = sorted({k for r in records for k in r.get("values", {})})
    singles = []
    for name in names:
        best = None
        for c, above, below in _splits(records, name):
            ra, rb = _rate(above), _rate(below)
            side, rest, op = (above, below, ">") if ra >= rb else (below, above, "≤")
            gap = abs(ra - rb)
            if best is None or gap > best["gap"]:
                best = {"value": name, "op": op, "threshold": c, "gap": gap,
                        "rate": _rate(side), "rate_otherwise": _rate(rest),
                        "runs": len(side), "failed": sum(1 for r in side if not r.get("ok"))}
        if best is not None and best["failed"] > 0:
            singles.append(best)
    singles.sort(key=lambda b: -b["gap"])
    for b in singles:
        b["text"] = (f"fails {b['rate']:.0%} when {b['value']} {b['op']} "
                     f"{_fmt(b['value'], b['threshold'])} ({b['failed']} of {b['runs']} runs), "
                     f"against {b['rate_otherwise']:.0%} otherwise")
    pair: dict[str, Any] | None = None
    top = singles[:4]
    for i in range(len(top)):
        for j in range(i + 1, len(top)):
            a, b = top[i], top[j]

            def holds(r: dict[str, Any], c: dict[str, Any]) -> bool:
                v = r.get("values", {}).get(c["value"])
                if v is None:
                    return False
                return v > c["threshold"] if c["op"] == ">" else v <= c["threshold"]

            side = [r for r in records if holds(r, a) and holds(r, b)]
            rest = [r for r in records if not (holds(r, a) and holds(r, b))]
            if len(side) < MIN_SUPPORT or not rest:
                continue
            gap = _rate(side) - _rate(rest)
            if gap > max(a["gap"], b["gap"]) and (pair is None or gap > float(pair["gap"])):
                failed = sum(1 for r in side if not r.get("ok"))
                pair = {"values": [a["value"], b["value"]], "gap": gap, "rate": _rate(side),
                        "rate_otherwise": _rate(rest), "runs": len(side), "failed": failed,
                        "text": (f"fails {_rate(side):.0%} when {a['value']} {a['op']} "
                                 f"{_fmt(a['value'], a['threshold'])} and {b['value']} "
                                 f"{b['op']} {_fmt(b['value'], b['threshold'])} ({failed} of "
                                 f"{len(side)} runs), against {_rate(rest):.0%} otherwise")}
    return {"values": singles, "pair": pair}


def success_by_value(records: list[dict[str, Any]], bins: int = 8) -> dict[str, list[dict]]:
    """Per varied value: success rate in up to ``bins`` equal-width bins (for the plots)."""
    out = {}
    for name in sorted({k for r in records for k in r.get("values", {})}):
        have = [r for r in records if name in r.get("values", {})]
        vals = [r["values"][name] for r in have]
        lo, hi = min(vals), max(vals)
        if hi <= lo:
            continue
        distinct = sorted(set(vals))
        if len(distinct) <= bins:
            edges = [(v, v) for v in distinct]
        else:
            w = (hi - lo) / bins
            edges = [(lo + k * w, lo + (k + 1) * w) for k in range(bins)]
        rows = []
        for k, (a, b) in enumerate(edges):
            inside = [r for r in have if (r["values"][name] == a if a == b else
                                          a <= r["values"][name] < b
                                          or (k == len(edges) - 1 and r["values"][name] == b))]
            if inside:
                rows.append({"low": a, "high": b, "runs": len(inside),
                             "success": sum(1 for r in inside if r.get("ok")) / len(inside)})
        out[name] = rows
    return out


def build_report(campaign: Any, records: list[dict[str, Any]], total: int | None = None
                 ) -> dict[str, Any]:
    """The report of ``campaign`` (a :class:`app.campaign.spec.Campaign`) over ``records``."""
    records = sorted(records, key=lambda r: r["index"])
    n = len(records)
    ok = sum(1 for r in records if r.get("ok"))
    lo, hi = wilson(ok, n)
    exp = campaign.expect
    rate = ok / n if n else 0.0
    cycles = [r["cycle_s"] for r in records if r.get("cycle_s")]
    pph = [r["picks_per_hour"] for r in records if r.get("picks_per_hour")]
    groups = failure_groups(records)
    corr = correlations(records)
    headline = (f"{campaign.name}: {ok} of {n} runs succeeded ({rate:.1%}, 95 % CI "
                f"{lo:.1%}–{hi:.1%}); expectation ≥ {exp.min_success_rate:.0%} "
                f"{'met' if lo >= exp.min_success_rate else 'not shown'}")
    if cycles:
        headline += f"; cycle {quantile(cycles, 0.5):.2f} s/part median"
    if groups:
        g = groups[0]
        headline += f"; most failures: {g['code']} at {g['node']} ({g['count']})"
    return {
        "campaign": campaign.name,
        "description": campaign.description,
        "digest": campaign.digest(),
        "seed": campaign.seed,
        "runs": {"planned": total if total is not None else campaign.runs, "done": n,
                 "succeeded": ok, "failed": n - ok,
                 "retried": sum(1 for r in records if r.get("retried")),
                 "lost": sum(1 for r in records if r.get("status") == "lost")},
        "success": {"rate": round(rate, 6), "ci95": [round(lo, 6), round(hi, 6)],
                    "definition": exp.success},
        "expectation": {"statement": exp.statement, "min_success_rate": exp.min_success_rate,
                        "met": n > 0 and lo >= exp.min_success_rate,
                        "rate_at_least": n > 0 and rate >= exp.min_success_rate},
        "headline": headline,
        "parts_placed": _summary([float(r.get("placed") or 0) for r in records]),
        "parts_left": _summary([float(r.get("remaining") or 0) for r in records]),
        "cycle_s": _summary(cycles),
        "picks_per_hour": _summary(pph),
        "planning_s": _summary([float(r.get("planning_s") or 0) for r in records]),
        "waiting_s": _summary([float(r.get("waiting_s") or 0) for r in records]),
        "wall_s": _summary([float(r.get("wall_s") or 0) for r in records]),
        "failures": groups,
        "correlations": corr,
        "success_by_value": success_by_value(records),
        "cycle_histogram": _histogram(cycles),
    }


def _histogram(values: list[float], bins: int = 20) -> list[dict[str, float]]:
    if not values:
        return []
    lo, hi = min(values), max(values)
    if hi <= lo:
        return [{"low": lo, "high": hi, "count": len(values)}]
    w = (hi - lo) / bins
    counts = [0] * bins
    for v in values:
        counts[min(bins - 1, int((v - lo) / w))] += 1
    return [{"low": lo + k * w, "high": lo + (k + 1) * w, "count": c}
            for k, c in enumerate(counts)]


# -- the page ----------------------------------------------------------------------------------

W, H, PAD = 520, 200, 36


def _bars(rows: list[tuple[str, float]], ymax: float, title: str, fmt: str = "{:.0f}",
          colour: str = "#4a7bd0") -> str:
    """A vertical bar chart as inline SVG."""
    if not rows:
        return ""
    n = len(rows)
    bw = (W - 2 * PAD) / n
    parts = [f'<svg width="{W}" height="{H + 40}" viewBox="0 0 {W} {H + 40}" '
             f'role="img" aria-label="{html.escape(title)}">',
             f'<text x="{PAD}" y="14" font-size="13">{html.escape(title)}</text>',
             f'<line x1="{PAD}" y1="{H}" x2="{W - PAD}" y2="{H}" stroke="#444"/>']
    for k, (label, v) in enumerate(rows):
        h = 0 if ymax <= 0 else (H - 30) * v / ymax
        x = PAD + k * bw
        parts.append(f'<rect x="{x + 1:.1f}" y="{H - h:.1f}" width="{max(1.0, bw - 2):.1f}" '
                     f'height="{h:.1f}" fill="{colour}"><title>{html.escape(label)}: '
                     f'{fmt.format(v)}</title></rect>')
        if n <= 12 or k % max(1, n // 6) == 0:
            parts.append(f'<text x="{x + bw / 2:.1f}" y="{H + 14}" font-size="10" '
                         f'text-anchor="middle">{html.escape(label)}</text>')
        if n <= 12:
            parts.append(f'<text x="{x + bw / 2:.1f}" y="{H - h - 3:.1f}" font-size="10" '
                         f'text-anchor="middle">{fmt.format(v)}</text>')
    parts.append("</svg>")
    return "".join(parts)


def html_page(report: dict[str, Any]) -> str:
    """The report as one self-contained HTML page (inline SVG, no script, no fetch)."""
    e = html.escape
    r = report
    s = r["success"]
    rows = []

    def fig(name: str, d: dict[str, Any], unit: str = "") -> str:
        if not d.get("n"):
            return f"<tr><td>{e(name)}</td><td colspan=4>—</td></tr>"
        f = "{:.3g}".format
        return (f"<tr><td>{e(name)}</td><td>{f(d['median'])}{unit}</td><td>{f(d['p5'])}{unit}"
                f"</td><td>{f(d['p95'])}{unit}</td><td>{f(d['mean'])}{unit}</td></tr>")

    rows.append(fig("parts placed per run", r["parts_placed"]))
    rows.append(fig("parts left per run", r["parts_left"]))
    rows.append(fig("cycle time per part", r["cycle_s"], " s"))
    rows.append(fig("picks per hour", r["picks_per_hour"]))
    rows.append(fig("planning time per run", r["planning_s"], " s"))
    rows.append(fig("waiting time per run", r["waiting_s"], " s"))
    rows.append(fig("wall time per run", r["wall_s"], " s"))
    hist = _bars([(f"{b['low']:.2f}", b["count"]) for b in r["cycle_histogram"]],
                 max((b["count"] for b in r["cycle_histogram"]), default=0),
                 "cycle time per part, s (runs per bin)")
    fails = _bars([(f"{g['code']} @ {g['node']}"[:28], g["count"]) for g in r["failures"]],
                  max((g["count"] for g in r["failures"]), default=0),
                  "failures by node and reason (runs)", colour="#c8493c")
    by_value = "".join(
        _bars([(_fmt(name, row["low"]), row["success"] * 100) for row in table], 100,
              f"success rate (%) against {name}", "{:.0f}", "#3c9a5f")
        for name, table in r["success_by_value"].items())
    groups = "".join(
        f"<tr><td>{e(g['node'])}</td><td>{e(g['code'])}</td><td>{g['count']}</td>"
        f"<td>{e(g['example'])}</td><td>"
        + "<br>".join(f"<code>{e(str(x['command']))}</code>" for x in g["replays"])
        + "</td></tr>" for g in r["failures"])
    corr = r["correlations"]
    findings = "".join(f"<li>{e(c['text'])}</li>" for c in corr["values"][:8])
    if corr.get("pair"):
        findings = f"<li><b>{e(corr['pair']['text'])}</b></li>" + findings
    exp = r["expectation"]
    runs = r["runs"]
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>Campaign {e(r['campaign'])}</title>
<style>
body {{ font: 14px/1.4 sans-serif; margin: 24px; color: #222; max-width: 1100px; }}
table {{ border-collapse: collapse; margin: 8px 0 16px; }}
td, th {{ border: 1px solid #ccc; padding: 3px 8px; text-align: left; vertical-align: top; }}
code {{ font-size: 12px; }} svg {{ margin: 8px 16px 8px 0; }}
.plots {{ display: flex; flex-wrap: wrap; }}
.ok {{ color: #276738; }} .bad {{ color: #a3302a; }}
</style></head><body>
<h1>Campaign {e(r['campaign'])}</h1>
<p>{e(r['description'])}</p>
<p><b>{e(r['headline'])}</b></p>
<p>Expectation: {e(exp['statement'] or '—')} — lower end of the 95 % interval
{s['ci95'][0]:.1%} against {exp['min_success_rate']:.0%}:
<span class="{'ok' if exp['met'] else 'bad'}">{'met' if exp['met'] else 'not shown'}</span>.</p>
<p>Runs: {runs['done']} of {runs['planned']} done, {runs['succeeded']} succeeded,
{runs['failed']} failed, {runs['retried']} retried after a lost worker, {runs['lost']} lost.
Success ({e(s['definition'])}): {s['rate']:.1%} (95 % CI {s['ci95'][0]:.1%}–{s['ci95'][1]:.1%},
Wilson). Campaign seed {r['seed']}, digest {e(r['digest'])}.</p>
<table><tr><th></th><th>median</th><th>p5</th><th>p95</th><th>mean</th></tr>{''.join(rows)}</table>
<div class="plots">{hist}{fails}</div>
<h2>Failures by node and reason</h2>
<table><tr><th>node</th><th>reason</th><th>runs</th><th>example</th><th>replay</th></tr>
{groups or '<tr><td colspan=5>none</td></tr>'}</table>
<h2>What goes with failure</h2>
<ul>{findings or '<li>nothing: no varied value separates failing from succeeding runs</li>'}</ul>
<h2>Success against each varied value</h2>
<div class="plots">{by_value or '<p>nothing varied</p>'}</div>
</body></html>
"""
