"""The report page: ReportData in, one self-contained HTML string out.

Everything is inline (styles, SVG charts, stills as data: URIs, a dozen lines of script
that make the tables sortable), so the file opens the same from a file manager, an
e-mail attachment or a machine with no network. The only links are relative ones to
the recordings under worst/. Configurations are named by their outages' length (the
key, which fleet.csv names them by, stands beside it in the run's summary and headings);
every signed number and rank says what its sign or order means.
"""

from __future__ import annotations

import base64
from html import escape
from urllib.parse import quote

from ..merge import BASELINE, fleet_tables
from . import charts
from .data import LogScore, ReportData, Worst

HARDEST_LISTED = 20  # logs in the hard-logs table (the scatter has them all)
PASSED_OVER_LISTED = 20  # files passed over in the folders, named on the page (run.json: all)

CSS = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#222;
 max-width:1200px;margin:0 auto;padding:0 1.2em 3em}
h1{font-size:1.6em;margin:.8em 0 .2em}h2{border-bottom:1px solid #ddd;padding-bottom:.2em;
 margin-top:1.8em}h3{font-size:1.05em;margin:1.2em 0 .4em}
table{border-collapse:collapse;margin:.4em 0 1em;font-variant-numeric:tabular-nums}
th,td{padding:.2em .6em;border-bottom:1px solid #eee;text-align:right}
th:first-child,td:first-child{text-align:left}
table.sortable th{cursor:pointer;user-select:none;background:#f6f6f6}
table.sortable th[aria-sort=ascending]::after{content:" \\25B2"}
table.sortable th[aria-sort=descending]::after{content:" \\25BC"}
tr.hold td{color:#777}
dl.meta{display:grid;grid-template-columns:max-content 1fr;gap:.1em 1em;margin:.5em 0}
dl.meta dt{color:#666}dl.meta dd{margin:0}
.charts{display:flex;flex-wrap:wrap;gap:1em;align-items:flex-start}
.charts figure,figure{margin:0}svg{max-width:100%;height:auto}
figcaption,.note{color:#666;font-size:.9em}
.cases{display:grid;grid-template-columns:repeat(auto-fill,minmax(360px,1fr));gap:1em}
.case{border:1px solid #ddd;border-radius:6px;padding:.6em .8em}
.case>b,.case>a{overflow-wrap:anywhere}
.case img{width:100%;border:1px solid #ccc}
.case table{font-size:.9em}
.bad{color:#a40000}code{font-size:.92em}
@media print{body{max-width:none;font-size:10pt;padding:0}
 h2{break-after:avoid}figure,.case,table{break-inside:avoid}
 .case{border-color:#999}a{color:inherit;text-decoration:none}
 table.sortable th{background:none}table.sortable th::after{content:""!important}}
"""

# Click a header to sort by that column (numbers as numbers); sets data-ready on <body>
# once every table is wired, which the browser test looks for.
SCRIPT = """
document.querySelectorAll("table.sortable").forEach(function(t){
 t.querySelectorAll("th").forEach(function(th,i){th.addEventListener("click",function(){
  var up=th.getAttribute("aria-sort")!=="ascending",b=t.tBodies[0];
  t.querySelectorAll("th").forEach(function(h){h.removeAttribute("aria-sort")});
  th.setAttribute("aria-sort",up?"ascending":"descending");
  var key=function(r){var s=r.cells[i].textContent,n=parseFloat(s);return isNaN(n)?s:n};
  Array.from(b.rows).sort(function(x,y){var p=key(x),q=key(y);
   var c=(typeof p===typeof q)?(p<q?-1:p>q?1:0):(typeof p==="number"?-1:1);return up?c:-c})
  .forEach(function(r){b.appendChild(r)})})})});
document.body.setAttribute("data-ready","1");
"""


def _table(header: list[str], body: list[list[str]], classes: list[str] | None = None) -> str:
    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    lines = []
    for index, row in enumerate(body):
        css = f' class="{classes[index]}"' if classes and classes[index] else ""
        lines.append(f"<tr{css}>" + "".join(f"<td>{escape(c)}</td>" for c in row) + "</tr>")
    return (
        f'<table class="sortable"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(lines)}</tbody></table>"
    )


def _fmt(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _header(data: ReportData) -> str:
    run = data.run
    tool = run.get("tool") or {}
    engine = run.get("engine") or {}
    logs = sorted({r["log"] for r in data.rows})
    failed = sorted({r["log"] for r in data.rows if r["status"] != "ok"} - _scored(data))
    configurations = run.get("configurations") or {}
    methods = sorted({m for c in configurations.values() for m in c["config"].get("methods", [])})
    names = charts.labels(data.configurations)
    sweeps = [
        f"{c['sweep']['length_s']:g} s outages every {c['sweep']['every_s']:g} s ({k})"
        if c.get("sweep")
        else f"the --outage windows ({k})"
        for k, c in configurations.items()
    ] or [f"{names[c.key]} ({c.key})" for c in data.configurations]
    engine_text = engine.get("engine", "?")
    if engine.get("workers") is not None:
        engine_text += f", {engine['workers']} workers"
    if engine.get("scheduler"):
        engine_text += f" ({engine['scheduler']})"
    items = [
        ("tool", f"gpsg-viz {tool.get('version', '?')}"),
        ("engine", engine_text),
        ("logs", f"{len(logs)} found, {len(_scored(data))} scored, {len(failed)} not scored"),
        ("outages", ", ".join(f"{names[c.key]}: {c.count}" for c in data.configurations) or "0"),
        ("configurations", "<br>".join(escape(s) for s in sweeps)),
        ("methods", escape(", ".join(methods)) or "-"),
        ("inputs", escape(", ".join(run.get("inputs") or [])) or "-"),
    ]
    meta = "".join(
        f"<dt>{k}</dt><dd>{v if k in ('configurations', 'methods', 'inputs') else escape(v)}</dd>"
        for k, v in items
    )
    return (
        f'<h1>Fleet report</h1><dl class="meta">{meta}</dl>'
        + _failures(data)
        + _passed_over(run.get("passed_over") or [])
    )


def _passed_over(files: list[str]) -> str:
    """The files in the input folders that no reader recognised, named (the first few)."""
    if not files:
        return ""
    shown = "".join(f"<li><code>{escape(f)}</code></li>" for f in files[:PASSED_OVER_LISTED])
    more = len(files) - PASSED_OVER_LISTED
    tail = f"<li>and {more} more (run.json lists them all)</li>" if more > 0 else ""
    return (
        f"<h3>Passed over: {len(files)} file{'s' if len(files) > 1 else ''} of no known log "
        f"format in the input folders</h3><ul>{shown}{tail}</ul>"
    )


def _scored(data: ReportData) -> set[str]:
    return {r["log"] for r in data.rows if r["status"] == "ok"}


def _failures(data: ReportData) -> str:
    if not data.failures:
        return ""
    items = []
    for reason, logs in data.failures:
        shown = ", ".join(escape(log) for log in logs[:3]) + (
            f" and {len(logs) - 3} more" if len(logs) > 3 else ""
        )
        items.append(
            f'<li><span class="bad">{escape(reason)}</span>: {len(logs)} '
            f"log{'s' if len(logs) > 1 else ''} ({shown})</li>"
        )
    return "<h3>Not scored, by reason</h3><ul>" + "".join(items) + "</ul>"


def _methods(data: ReportData) -> str:
    parts = ["<h2>Methods</h2>"]
    tables = {title.split(":")[0].strip("= "): (h, b) for title, h, b in fleet_tables(data.rows)}
    for outages in data.configurations:
        if not outages.end_abs_kmh:
            continue
        header, body = tables.get(outages.key, ([], []))
        title = f"{outages.length_s:g} s outages" if outages.length_s else "the --outage windows"
        parts.append(f"<h3>{escape(title)} <code>{escape(outages.key)}</code></h3>")
        parts.append('<div class="charts"><figure>')
        parts.append(charts.distribution(outages))
        parts.append(
            f"<figcaption>|error| at the end of each of the {outages.count} outages: boxes 25-75 %,"
            " whiskers 5-95 %, line the median, dot the mean, x the worst; hold beside each "
            "method on the same outages.</figcaption></figure><div>"
        )
        classes = ["hold" if row[0] == BASELINE else "" for row in body]
        parts.append(
            _table(header, body, classes)
            + "<p class='note'>km/h, over every log's outages: <i>end</i> the |error| at the "
            "outage's end (mean, worst), <i>err@30s</i> the mean |error| 30 s in, <i>RMSE</i> "
            "over the outage; <i>drift@30s m</i> how far dead reckoning on the method's speed "
            "is off the withheld fixes 30 s in, in metres; <i>hold end mean</i> hold's on the "
            "same logs; <i>beats hold</i> on how many of them the method's mean end error was "
            "below hold's.</p></div></div>"
        )
    if any(c.at_kmh or c.by_s_kmh for c in data.configurations):
        parts.append("<h3>Error against time into the outage</h3><figure>")
        parts.append(charts.error_in_time(data.configurations))
        parts.append(
            "<figcaption>Median (solid) and 90th percentile (dashed) of the |speed error| "
            "at every second into the outage, each outage counted at every second up to its "
            "length (its last epoch standing for its end), so every point is over the same "
            "outages; dots at 10, 30 and 60 s; hold in grey.</figcaption></figure>"
        )
        parts.append(_marks_table(data))
    return "".join(parts)


def _marks_table(data: ReportData) -> str:
    import numpy as np

    marks = sorted(
        {m for c in data.configurations for v in c.at_kmh.values() for m in v},
        key=charts._mark,
    )
    header = ["method", "outages"] + [f"{s} {m}" for m in marks for s in ("median", "p90")]
    body, classes = [], []
    for outages in data.configurations:
        for method in charts.methods_of(outages):
            cells = [f"{method} ({outages.length_s:g} s)" if outages.length_s else method]
            cells.append(str(len(outages.end_abs_kmh.get(method, []))))
            for mark in marks:
                values = outages.at_kmh.get(method, {}).get(mark)
                cells += [
                    _fmt(float(np.median(values)) if values else None),
                    _fmt(float(np.percentile(values, 90)) if values else None),
                ]
            body.append(cells)
            classes.append("hold" if method == BASELINE else "")
    return _table(header, body, classes)


def _hard_logs(scores: list[LogScore], names: dict[str, str]) -> str:
    if not scores:
        return ""
    hardest = sorted(scores, key=lambda s: (-s.best_kmh, s.log, s.configuration))
    body = [
        [s.log, names.get(s.configuration, s.configuration), s.best_method, _fmt(s.best_kmh),
         _fmt(s.hold_kmh), _fmt(s.best_kmh - s.hold_kmh)]
        for s in hardest[:HARDEST_LISTED]
    ]  # fmt: skip
    beaten = sum(s.best_kmh >= s.hold_kmh for s in scores)
    header = ["log", "outages", "best", "best km/h", "hold km/h", "best - hold"]
    return (
        "<h2>Which logs are hard</h2><div class='charts'><figure>"
        + charts.hard_logs(scores, names)
        + f"<figcaption>One dot per log and configuration: its best method's mean |error| at "
        f"the outages' end against hold's. Above the dotted line hold did better than every "
        f"method ({beaten} of {len(scores)}).</figcaption></figure><div>"
        f"<p class='note'>The {min(len(scores), HARDEST_LISTED)} with the largest error left "
        "by their best method (mean |error| at the outages' end, km/h). <i>best - hold</i>: "
        "below 0 the best method beat hold by that much, above 0 hold did better.</p>"
        + _table(header, body)
        + "</div></div>"
    )


def _case(worst: Worst, still: bytes | None, names: dict[str, str]) -> str:
    link = "worst/" + quote(worst.file)
    rows = [
        [p["method"], str(p.get("rank", "")), _fmt(p.get("end_abs_kmh")),
         _fmt(p.get(f"{BASELINE}_end_abs_kmh")), _fmt(p.get("excess_kmh"))]
        for p in worst.picks
    ]  # fmt: skip
    if still is not None:
        picture = (
            f'<img alt="the speed view of {escape(worst.file)}" '
            f'src="data:image/jpeg;base64,{base64.b64encode(still).decode()}">'
        )
    elif worst.end_abs_kmh:
        picture = charts.window(worst)
    else:
        picture = "<p class='note'>no per-outage errors for this window</p>"
    recording = (
        f'<a href="{escape(link)}">{escape(worst.file)}</a>'
        if worst.recorded
        else f"{escape(worst.file)} <span class='bad'>(not recorded)</span>"
    )
    return (
        f'<div class="case"><b>{escape(worst.log)}</b><br>outage from {worst.start_s:g} s, '
        f"{escape(names.get(worst.configuration, worst.configuration))}<br>recording: {recording}"
        + _table(["worst for", "rank", "end km/h", "hold km/h", "excess"], rows)
        + picture
        + "</div>"
    )


def build_page(data: ReportData, stills: dict[str, bytes] | None = None) -> str:
    """The whole page; `stills` maps a worst recording's file name to a JPEG of its speed
    view (a plain chart of the window's errors stands in for any missing)."""
    stills = stills or {}
    names = charts.labels(data.configurations)
    cases = "".join(_case(w, stills.get(w.file), names) for w in data.worst)
    worst = (
        "<h2>Worst cases</h2><p class='note'>Each method's worst outages relative to hold in "
        "the same window: <i>excess</i> is the method's |error| at the outage's end minus "
        "hold's there (km/h; above 0 the method did worse than hold), and <i>rank</i> the "
        "outage's place among that method's worst over the fleet, by excess (1 = its worst, "
        "2 the next). Open a recording in the Rerun viewer "
        "(<code>rerun worst/FILE.rrd</code>).</p>"
        f'<div class="cases">{cases}</div>'
        if data.worst
        else ""
    )
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width,initial-scale=1">'
        f"<title>gpsg-viz fleet report</title><style>{CSS}</style></head><body>"
        + _header(data)
        + _methods(data)
        + _hard_logs(data.logs, names)
        + worst
        + f"<script>{SCRIPT}</script></body></html>\n"
    )
