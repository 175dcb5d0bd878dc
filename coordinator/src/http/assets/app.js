// The kestrel dashboard: pages fed by server-sent events, no build step, no library.
"use strict";

const $ = (id) => document.getElementById(id);

function fmtNumber(v) {
  if (v >= 1e9) return (v / 1e9).toFixed(2) + " G";
  if (v >= 1e6) return (v / 1e6).toFixed(2) + " M";
  if (v >= 1e3) return (v / 1e3).toFixed(1) + " k";
  return String(Math.round(v));
}

function fmtSeconds(s) {
  if (s === null || s === undefined) return "–";
  if (s < 60) return s.toFixed(1) + " s";
  if (s < 3600) return Math.floor(s / 60) + " min " + Math.round(s % 60) + " s";
  return Math.floor(s / 3600) + " h " + Math.round((s % 3600) / 60) + " min";
}

function post(url) {
  return fetch(url, { method: "POST", credentials: "same-origin" }).then(async (r) => {
    if (!r.ok) alert(await r.text());
  });
}

// An EventSource whose messages go to `render`, with the connection shown in #live.
function follow(url, render) {
  const live = $("live");
  const es = new EventSource(url);
  es.onopen = () => { live.textContent = "live"; };
  es.onerror = () => { live.textContent = "reconnecting…"; };
  es.onmessage = (e) => render(JSON.parse(e.data));
  return es;
}

// A table row per key, updated in place so buttons keep working while events arrive.
function syncRows(tbody, items, key, build, update) {
  const seen = new Set();
  let before = null;
  for (let i = items.length - 1; i >= 0; i--) {
    const item = items[i];
    const id = "row-" + key(item);
    seen.add(id);
    let tr = document.getElementById(id);
    if (!tr) {
      tr = build(item);
      tr.id = id;
    }
    update(tr, item);
    tbody.insertBefore(tr, before);
    before = tr;
  }
  for (const tr of Array.from(tbody.rows)) if (!seen.has(tr.id)) tr.remove();
}

function cells(tr, n) {
  for (let i = 0; i < n; i++) tr.insertCell();
  return tr;
}

const LIVE_STATES = ["queued", "running"];

function jobRow(job) {
  const tr = cells(document.createElement("tr"), 10);
  tr.dataset.job = job.id;
  const a = document.createElement("a");
  a.href = "/jobs/" + encodeURIComponent(job.id);
  a.textContent = job.id;
  tr.cells[0].appendChild(a);
  tr.cells[3].innerHTML = '<span class="bar"><span></span></span> <span class="pct"></span>';
  for (const i of [4, 5, 6, 7]) tr.cells[i].className = "num";
  // Priority: the number and a step down or up.
  tr.cells[7].innerHTML = '<span class="priority"></span> ';
  for (const [label, step, cls] of [["−", -1, "priority-down"], ["+", 1, "priority-up"]]) {
    const b = document.createElement("button");
    b.textContent = label;
    b.className = cls;
    b.onclick = () => post("/api/jobs/" + encodeURIComponent(tr.job.id) + "/priority?value=" + (tr.job.priority + step));
    tr.cells[7].appendChild(b);
  }
  const act = document.createElement("button");
  act.className = "action";
  act.onclick = () => {
    const j = tr.job;
    if (LIVE_STATES.includes(j.state)) post("/api/jobs/" + encodeURIComponent(j.id) + "/cancel");
    else post("/api/jobs/" + encodeURIComponent(j.id) + "/delete");
  };
  tr.cells[9].appendChild(act);
  return tr;
}

function progressOf(job) {
  return job.samples_total > 0 ? job.samples_done / job.samples_total : 0;
}

function updateJobRow(tr, job) {
  tr.job = job;
  tr.dataset.state = job.state;
  tr.cells[1].textContent = job.scene;
  tr.cells[2].textContent = job.state;
  tr.cells[2].className = "state state-" + job.state;
  const p = progressOf(job);
  tr.cells[3].dataset.progress = p.toFixed(4);
  tr.cells[3].querySelector(".bar span").style.width = (100 * p).toFixed(1) + "%";
  tr.cells[3].querySelector(".pct").textContent = (100 * p).toFixed(1) + "% (" + job.units_done + "/" + job.units_total + " units)";
  tr.cells[4].textContent = fmtNumber(job.samples_done) + " / " + fmtNumber(job.samples_total);
  tr.cells[5].textContent = fmtNumber(job.samples_per_second);
  tr.cells[6].textContent = fmtSeconds(job.eta_seconds);
  tr.cells[7].querySelector(".priority").textContent = job.priority;
  for (const b of tr.cells[7].querySelectorAll("button")) b.disabled = !LIVE_STATES.includes(job.state);
  tr.cells[8].textContent = job.adaptive ? job.estimated_error.toFixed(4) + " (" + job.rounds + ")" : (job.error || "");
  const act = tr.cells[9].querySelector("button");
  act.textContent = LIVE_STATES.includes(job.state) ? "cancel" : "delete";
  act.disabled = job.state === "finishing";
}

function workerRow(w) {
  const tr = cells(document.createElement("tr"), 8);
  tr.dataset.worker = w.id;
  for (const i of [3, 4, 5]) tr.cells[i].className = "num";
  const drain = document.createElement("button");
  drain.textContent = "drain";
  drain.onclick = () => post("/api/workers/" + encodeURIComponent(w.id) + "/drain");
  tr.cells[7].appendChild(drain);
  return tr;
}

function updateWorkerRow(tr, w) {
  tr.dataset.state = w.state;
  tr.cells[0].textContent = w.id;
  tr.cells[1].textContent = w.name;
  tr.cells[2].textContent = w.state;
  tr.cells[2].className = "state state-" + w.state;
  tr.cells[3].textContent = w.threads;
  tr.cells[4].textContent = fmtNumber(w.samples_per_second);
  tr.cells[5].textContent = w.units_done;
  tr.cells[6].textContent = fmtSeconds(w.seconds_since_heartbeat) + " ago";
  tr.cells[7].querySelector("button").disabled = w.state === "draining" || w.state === "lost";
}

function farmPage() {
  follow("/api/events", (farm) => {
    $("jobs-count").textContent = "(" + farm.jobs.length + " of " + farm.jobs_total + ")";
    syncRows($("jobs").tBodies[0], farm.jobs, (j) => j.id, jobRow, updateJobRow);
    syncRows($("workers").tBodies[0], farm.workers, (w) => w.id, workerRow, updateWorkerRow);
  });
}

function jobPage() {
  const id = decodeURIComponent(location.pathname.split("/")[2] || "");
  const base = "/api/jobs/" + encodeURIComponent(id);
  $("job-id").textContent = id;
  document.title = "kestrel " + id;
  const img = $("preview"), canvas = $("tiles"), exposure = $("exposure");
  let view = null, shownVersion = null;

  function loadPreview() {
    if (!view || view.preview_version === null) return;
    shownVersion = view.preview_version;
    img.src = base + "/preview.png?ev=" + exposure.value + "&v=" + shownVersion;
  }

  function drawTiles() {
    canvas.width = img.clientWidth;
    canvas.height = img.clientHeight;
    const g = canvas.getContext("2d");
    g.clearRect(0, 0, canvas.width, canvas.height);
    if (!view || !$("show-tiles").checked || !img.naturalWidth) return;
    const s = img.clientWidth / view.width;
    g.strokeStyle = "#ffcc00";
    g.lineWidth = 1.5;
    for (const [x, y, w, h] of view.leased_tiles) g.strokeRect(x * s + 0.5, y * s + 0.5, w * s - 1, h * s - 1);
    canvas.dataset.tiles = String(view.leased_tiles.length);
  }

  function drawErrorPlot(history) {
    const svg = $("error-plot");
    const W = svg.width.baseVal.value, H = svg.height.baseVal.value, pad = 40;
    const pts = history.filter(([, e]) => e > 0);
    svg.innerHTML = "";
    if (pts.length === 0) return;
    const tMax = Math.max(...pts.map(([t]) => t), 1e-3);
    const lo = Math.log10(Math.min(...pts.map(([, e]) => e))) - 0.1;
    const hi = Math.log10(Math.max(...pts.map(([, e]) => e))) + 0.1;
    const x = (t) => pad + (W - 2 * pad) * (t / tMax);
    const y = (e) => H - pad - (H - 2 * pad) * ((Math.log10(e) - lo) / Math.max(hi - lo, 1e-6));
    const ns = "http://www.w3.org/2000/svg";
    const line = document.createElementNS(ns, "polyline");
    line.setAttribute("points", pts.map(([t, e]) => x(t) + "," + y(e)).join(" "));
    line.setAttribute("fill", "none");
    line.setAttribute("stroke", "#2f7ed8");
    line.setAttribute("stroke-width", "2");
    svg.appendChild(line);
    const label = (tx, px, py, anchor) => {
      const el = document.createElementNS(ns, "text");
      el.setAttribute("x", px); el.setAttribute("y", py); el.setAttribute("font-size", "11");
      el.setAttribute("text-anchor", anchor || "start");
      el.textContent = tx;
      svg.appendChild(el);
    };
    label("relative error (log)", 4, 14);
    label(Math.pow(10, hi).toPrecision(2), 4, pad);
    label(Math.pow(10, lo).toPrecision(2), 4, H - pad);
    label("0 s", pad, H - pad + 16, "middle");
    label(tMax.toFixed(1) + " s", W - pad, H - pad + 16, "middle");
  }

  img.onload = drawTiles;
  window.addEventListener("resize", drawTiles);
  $("show-tiles").onchange = drawTiles;
  exposure.oninput = () => { $("exposure-value").textContent = exposure.value; loadPreview(); };
  $("cancel").onclick = () => post(base + "/cancel");
  const setPriority = (d) => view && post(base + "/priority?value=" + (view.job.priority + d));
  $("priority-up").onclick = () => setPriority(1);
  $("priority-down").onclick = () => setPriority(-1);

  follow(base + "/events", (v) => {
    view = v;
    const j = v.job;
    $("job-state").textContent = j.state;
    $("job-state").className = "state-" + j.state;
    const p = progressOf(j);
    $("job-progress").textContent = (100 * p).toFixed(1) + "% · " + fmtNumber(j.samples_done) + " / " +
      fmtNumber(j.samples_total) + " samples · " + j.units_done + "/" + j.units_total + " units";
    $("job-progress").dataset.progress = p.toFixed(4);
    $("job-rate").textContent = fmtNumber(j.samples_per_second);
    $("job-eta").textContent = fmtSeconds(j.eta_seconds);
    $("job-priority").textContent = j.priority;
    $("cancel").disabled = !LIVE_STATES.includes(j.state);
    $("preview-note").textContent = v.preview_version === null
      ? "No partial has arrived since the dashboard started: the image appears with the next one."
      : v.width + " × " + v.height + " pixels, " + v.preview_version + " partials merged";
    if (v.preview_version !== null && v.preview_version !== shownVersion) loadPreview();
    else drawTiles();
    if (j.adaptive) {
      $("error-section").hidden = false;
      drawErrorPlot(v.error_history);
    }
  });
}

if (document.body.dataset.page === "job") jobPage();
else farmPage();
