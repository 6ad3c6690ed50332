"""The results page: server-rendered HTML with a little JavaScript (no build step).

`/` submits a problem (pasted or uploaded) and lists past jobs; `/jobs/{id}` shows a job's
status while it runs, then its mode table, constraints with their margins, plots and
downloads. With a token, the page asks for it once and keeps it in a same-site cookie.
"""

from __future__ import annotations

import json
from html import escape

from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse
from starlette.exceptions import HTTPException

from mountopt.service.jobspec import COMMANDS

_STYLE = """
body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:72em;color:#222;padding:0 1em}
h1{font-size:1.4em;margin-bottom:.2em} h2{font-size:1.1em;margin-top:1.6em}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap} th{background:#f2f2f2}
tr.fail td{background:#fde8e8} tr.ok td.flag{color:#176f2c} tr.fail td.flag{color:#a31515}
textarea{width:100%;height:16em;font-family:monospace;font-size:.85em}
.status{font-weight:bold} .err{color:#a31515;white-space:pre-wrap}
img{max-width:48%;border:1px solid #ddd;margin:.3em} .muted{color:#666;font-size:.85em}
nav a{margin-right:1em}
"""


def install(app: FastAPI, store, settings, authorised) -> None:
    from mountopt.service.app import _iso, job_view, output_files

    def allowed(request: Request) -> bool:
        try:
            authorised(request)
            return True
        except HTTPException:
            return False

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def index(request: Request):
        if not allowed(request):
            return HTMLResponse(_page("mountopt: sign in", _TOKEN_FORM), 401)
        jobs = store.list(limit=50)
        rows = "".join(
            f"<tr><td><a href='/jobs/{j.id}'>{j.id[:12]}</a></td><td>{escape(j.command)}</td>"
            f"<td class='status'>{j.status}</td><td>{_iso(j.created)[:19]}</td>"
            f"<td>{'' if j.exit_code is None else j.exit_code}</td></tr>" for j in jobs)
        table = (f"<table id='jobs'><tr><th>job</th><th>command</th><th>status</th>"
                 f"<th>created (UTC)</th><th>exit</th></tr>{rows}</table>" if jobs else
                 "<p class='muted'>No jobs yet.</p>")
        options = "".join(f"<option{' selected' if c == 'check' else ''}>{c}</option>"
                          for c in COMMANDS)
        body = f"""
<h2>Submit a problem</h2>
<form id="submit-form">
 <p><label>Command <select id="command">{options}</select></label>
 <label>Options <input id="options" size="40" placeholder="--max-iter 200"></label>
 <label>Upload <input type="file" id="file" accept=".yaml,.yml,.json"></label></p>
 <textarea id="problem" placeholder="paste a problem file (YAML), or upload one"></textarea>
 <p><button id="submit" type="submit">Submit</button> <span id="error" class="err"></span></p>
</form>
<h2>Past jobs</h2>{table}
<script>{_SUBMIT_JS}</script>"""
        return HTMLResponse(_page("mountopt", body))

    @app.get("/jobs/{job_id}", response_class=HTMLResponse, include_in_schema=False)
    def job_page(request: Request, job_id: str):
        if not allowed(request):
            return HTMLResponse(_page("mountopt: sign in", _TOKEN_FORM), 401)
        job = store.get(job_id)
        if job is None:
            return HTMLResponse(_page("mountopt: no such job",
                                      f"<p class='err'>No job {escape(job_id[:80])}.</p>"), 404)
        view = job_view(job, store)
        payload = _payload(store, job)
        files = output_files(store, job)
        return HTMLResponse(_page(f"mountopt: {job.command} job", _job_body(view, payload,
                                                                            files)))


def _payload(store, job) -> dict | None:
    path = store.run_dir(job.id) / "stdout.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _job_body(view: dict, payload: dict | None, files: dict) -> str:
    jid = view["id"]
    running = view["status"] in ("queued", "running")
    progress = view["progress"] or {}
    prog = (f"{progress.get('phase', '')} {progress.get('done', 0)}"
            f"{'/' + str(progress['total']) if progress.get('total') else ''}"
            if progress else "")
    head = f"""
<p>Job <code>{jid}</code>: <b>{escape(view['command'])}</b> {escape(' '.join(view['options']))}
 &nbsp; status <span id="status" class="status">{view['status']}</span>
 <span id="progress" class="muted">{escape(prog)}</span></p>
<p class="muted">created {view['created']} · started {view['started'] or '-'} · finished
 {view['finished'] or '-'} · attempts {view['attempts']}</p>"""
    if running:
        return head + f"<script>{_POLL_JS % json.dumps(jid)}</script>"
    parts = [head]
    if view["exit_code"] is not None:
        parts.append(f"<p>exit code <b id='exit-code'>{view['exit_code']}</b></p>")
    if view["message"]:
        parts.append(f"<p id='message' class='err'>{escape(view['message'])}</p>")
    downloads = [f"<a href='/v1/jobs/{jid}/result' download='result.json'>result.json</a>"]
    downloads += [f"<a href='/v1/jobs/{jid}/files/{escape(n)}' download>{escape(n)}</a>"
                  for n in files if n.endswith((".yaml", ".md", ".csv", ".json"))]
    plots = [n for n in files if n.endswith(".png")]
    if payload:
        parts.append(_summary(payload))
        parts.append(f"<h2>Downloads</h2><nav id='downloads'>{''.join(downloads)}</nav>")
        modes = payload.get("modes") or payload.get("modes_optimum")
        if modes:
            title = "Modes at the optimum" if "modes_optimum" in payload else "Modes"
            parts.append(f"<h2>{title}</h2>{_modes_table(modes)}")
    if plots:
        parts.append("<h2>Plots</h2>" + "".join(
            f"<img src='/v1/jobs/{jid}/files/{escape(n)}' alt='{escape(n)}'>" for n in plots))
    if payload and payload.get("constraints"):
        parts.append(f"<h2>Constraints</h2>{_constraints_table(payload['constraints'])}")
    return "".join(parts)


def _summary(payload: dict) -> str:
    keys = ("status", "verified", "objective", "objective_start", "design_feasible",
            "max_violation", "recommended_scale", "message")
    rows = "".join(f"<tr><th>{k}</th><td>{escape(_fmt(payload[k]))}</td></tr>"
                   for k in keys if k in payload and payload[k] not in ("", None))
    return f"<table id='summary'>{rows}</table>" if rows else ""


def _modes_table(modes: list) -> str:
    rows = "".join(
        f"<tr><td class='num'>{m.get('number', '')}</td>"
        f"<td class='num'>{_fmt(m.get('frequency_hz'))}</td><td>{escape(str(m.get('name')))}"
        f"</td><td>{escape(str(m.get('dominant_dof')))}</td>"
        f"<td class='num'>{_fmt(m.get('decoupling_percent'))}</td></tr>" for m in modes)
    return ("<table id='modes'><tr><th>mode</th><th>f (Hz)</th><th>name</th>"
            f"<th>dominant DOF</th><th>KEF %</th></tr>{rows}</table>")


def _constraints_table(constraints: list) -> str:
    rows = "".join(
        f"<tr class='{'ok' if c.get('satisfied') else 'fail'}'><td>{escape(str(c['name']))}"
        f"</td><td class='num'>{_fmt(c.get('value'))}</td><td class='num'>"
        f"{_fmt(c.get('limit'))}</td><td class='num'>{_fmt(c.get('margin'))}</td>"
        f"<td>{escape(str(c.get('unit', '')))}</td><td class='flag'>"
        f"{'met' if c.get('satisfied') else 'violated'}</td></tr>" for c in constraints)
    return ("<table id='constraints'><tr><th>constraint</th><th>value</th><th>limit</th>"
            f"<th>margin</th><th>unit</th><th></th></tr>{rows}</table>")


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "" if v is None else str(v)


def _page(title: str, body: str) -> str:
    return f"""<!doctype html><html lang="en"><head><meta charset="utf-8">
<title>{escape(title)}</title><style>{_STYLE}</style></head><body>
<h1><a href="/" style="color:inherit;text-decoration:none">mountopt</a></h1>
<p class="muted">engine-mount system design · <a href="/docs">API docs</a></p>{body}
</body></html>"""


_SUBMIT_JS = """
document.getElementById('submit-form').addEventListener('submit', async (ev) => {
  ev.preventDefault();
  const err = document.getElementById('error'); err.textContent = '';
  const file = document.getElementById('file').files[0];
  const problem = file ? await file.text() : document.getElementById('problem').value;
  const opts = document.getElementById('options').value.trim();
  const body = {problem, command: document.getElementById('command').value,
                options: opts ? opts.split(/\\s+/) : []};
  const r = await fetch('/v1/jobs', {method: 'POST', body: JSON.stringify(body),
                                     headers: {'Content-Type': 'application/json'}});
  const data = await r.json().catch(() => ({detail: r.statusText}));
  if (r.status === 202 || r.status === 200) { location.href = '/jobs/' + data.id; }
  else { err.textContent = r.status + ': ' + data.detail; }
});
"""

_POLL_JS = """
const id = %s;
async function poll() {
  const r = await fetch('/v1/jobs/' + id + '?wait=2');
  if (r.ok) {
    const j = await r.json();
    document.getElementById('status').textContent = j.status;
    const p = j.progress;
    document.getElementById('progress').textContent =
      p ? (p.phase + ' ' + p.done + (p.total ? '/' + p.total : '')) : '';
    if (['succeeded', 'failed', 'cancelled'].includes(j.status)) { location.reload(); return; }
  }
  setTimeout(poll, r.ok ? 0 : 1000);
}
setTimeout(poll, 0);
"""

_TOKEN_FORM = """
<p>This server needs its token.</p>
<form id="token-form"><input id="token" type="password" size="40">
<button type="submit">Sign in</button></form>
<script>
document.getElementById('token-form').addEventListener('submit', (ev) => {
  ev.preventDefault();
  document.cookie = 'mountopt_token=' + encodeURIComponent(document.getElementById('token').value)
    + '; path=/; SameSite=Strict';
  location.reload();
});
</script>"""
