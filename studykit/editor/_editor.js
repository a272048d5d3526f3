// studykit shot editor front end (anywidget ESM; no build step).
// Python owns the shot: every user action is sent as one message ({action, ...}); the page
// redraws from the synced traits map / state / plans / preview. A plan whose version differs
// from the shot's version is drawn as stale (grey, dashed).

const SVG = "http://www.w3.org/2000/svg";
const COLORS = { ours: "#ff7f0e", ang: "#1f77b4", lookat: "#2ca02c", "ours-cf": "#9467bd" };

function s(tag, attrs = {}, parent = null) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}
function h(tag, attrs = {}, parent = null, text = null) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v; else e.setAttribute(k, v);
  }
  if (text !== null) e.textContent = text;
  if (parent) parent.appendChild(e);
  return e;
}

function render({ model, el }) {
  el.classList.add("sk-editor");
  el.tabIndex = 0;
  // Lumino (JupyterLab) leaves keys alone inside an element that asks for it
  el.dataset.lmSuppressShortcuts = "true";
  el.addEventListener("pointerdown", (ev) => {
    if (!["INPUT", "SELECT", "BUTTON"].includes(ev.target.tagName)) el.focus({ preventScroll: true });
  });
  let editCounter = 0;
  const pending = new Map();   // edit_id -> time of the action (ms), for the latency record
  const latencies = [];
  let addMode = false;
  let drag = null;

  const send = (msg, isEdit = true) => {
    if (isEdit) {
      msg.edit_id = `e${++editCounter}`;
      pending.set(msg.edit_id, performance.now());
      el.dataset.lastEditId = msg.edit_id;
    }
    model.send(msg);
  };

  // ---------------------------------------------------------------- layout
  const bar = h("div", { class: "sk-bar" }, el);
  const btn = (label, title, fn) => { const b = h("button", { title, "data-act": label }, bar, label); b.onclick = fn; return b; };
  const bAdd = btn("Add", "click on the map to add a keyframe after the selected one", () => { addMode = !addMode; bAdd.classList.toggle("on", addMode); });
  btn("Delete", "delete the selected keyframe (Delete key)", () => sel() !== null && send({ action: "delete", index: sel() }));
  btn("Undo", "undo (Ctrl+Z)", () => send({ action: "undo" }));
  btn("Redo", "redo (Ctrl+Y)", () => send({ action: "redo" }));
  const savePath = h("input", { type: "text", value: "shot.session.json", size: 18, title: "session file to write" }, bar);
  btn("Save", "save the shot as a session file", () => send({ action: "save", path: savePath.value }, false));
  const fmt = h("select", { title: "export format" }, bar);
  const expPath = h("input", { type: "text", value: "shot.csv", size: 12, title: "export file (suffix picks the format when Auto)" }, bar);
  btn("Export", "export the ours plan", () => send({ action: "export", path: expPath.value, format: fmt.value }, false));
  const status = h("span", { class: "sk-status" }, bar);

  const main = h("div", { class: "sk-main" }, el);
  const left = h("div", { class: "sk-left" }, main);
  const right = h("div", { class: "sk-right" }, main);

  const map = s("svg", { class: "sk-map" }, left);
  const mapImg = s("image", { x: 0, y: 0, preserveAspectRatio: "none" }, map);
  const gTargets = s("g", {}, map);
  const gPaths = s("g", {}, map);
  const gScrub = s("g", {}, map);
  const gKfs = s("g", {}, map);
  const tracesSvg = s("svg", { class: "sk-traces", viewBox: "0 0 560 150" }, left);
  const legend = h("div", { class: "sk-legend" }, left);

  const pv = h("div", { class: "sk-preview" }, right);
  const pvImg = h("img", { alt: "camera preview" }, pv);
  const pvSvg = s("svg", { class: "sk-preview-overlay", viewBox: "0 0 320 180", preserveAspectRatio: "none" }, pv);
  const pvLabel = h("div", { class: "sk-preview-label" }, right);
  const scrubRow = h("div", { class: "sk-row" }, right);
  h("span", {}, scrubRow, "t");
  const scrub = h("input", { type: "range", min: 0, max: 1, step: 0.05, value: 0, class: "sk-scrub" }, scrubRow);
  const scrubVal = h("span", { class: "sk-num" }, scrubRow, "0.0 s");
  const pvRow = h("div", { class: "sk-row" }, right);
  h("button", { "data-act": "from_preview", title: "the selected keyframe takes the preview camera" }, pvRow, "Keyframe \u2190 preview").onclick =
    () => sel() !== null && send({ action: "from_preview", index: sel() });
  h("button", { "data-act": "add_from_preview", title: "add a keyframe at the scrubbed camera" }, pvRow, "Add at preview").onclick =
    () => send({ action: "add_from_preview" });

  const kfPanel = h("div", { class: "sk-kfpanel" }, right);
  const slider = (label, min, max, step, act) => {
    const row = h("div", { class: "sk-row" }, kfPanel);
    h("span", { class: "sk-lab" }, row, label);
    const inp = h("input", { type: "range", min, max, step, "data-field": label }, row);
    const val = h("span", { class: "sk-num" }, row, "");
    inp.oninput = () => { val.textContent = Number(inp.value).toFixed(1); };
    inp.onchange = () => sel() !== null && act(Number(inp.value));
    return { inp, val };
  };
  const upS = slider("up m", 0, 300, 0.5, (v) => send({ action: "move", index: sel(), up_m: v }));
  const yawS = slider("yaw \u00b0", -180, 180, 1, (v) => send({ action: "heading", index: sel(), yaw_deg: v }));
  const pitchS = slider("pitch \u00b0", -90, 30, 1, (v) => send({ action: "heading", index: sel(), pitch_deg: v }));
  const list = h("div", { class: "sk-list" }, right);

  // ---------------------------------------------------------------- geometry
  const M = () => model.get("map");
  const toPx = (north, east) => {
    const m = M(); const [e0, e1, n0, n1] = m.extent;
    return [(east - e0) / (e1 - e0) * m.width, (n1 - north) / (n1 - n0) * m.height];
  };
  const toWorld = (x, y) => {
    const m = M(); const [e0, e1, n0, n1] = m.extent;
    return [n1 - y / m.height * (n1 - n0), e0 + x / m.width * (e1 - e0)];
  };
  const mapPoint = (ev) => {
    const pt = map.createSVGPoint(); pt.x = ev.clientX; pt.y = ev.clientY;
    const q = pt.matrixTransform(map.getScreenCTM().inverse());
    return [q.x, q.y];
  };
  const metresPerPx = () => { const m = M(); return (m.extent[1] - m.extent[0]) / m.width; };
  const sel = () => model.get("state").selected ?? null;
  const arrowLen = 26;

  // ---------------------------------------------------------------- drawing
  function drawMap() {
    const m = M();
    map.setAttribute("viewBox", `0 0 ${m.width} ${m.height}`);
    mapImg.setAttribute("href", m.src);
    mapImg.setAttribute("width", m.width);
    mapImg.setAttribute("height", m.height);
    el.dataset.mapExtent = JSON.stringify(m.extent);
  }

  function drawKeyframes() {
    const st = model.get("state");
    const plans = model.get("plans") || {};
    const warns = (plans.version === st.version ? plans.warnings : []) || [];
    gKfs.replaceChildren(); gTargets.replaceChildren();
    const seen = new Set();
    st.keyframes.forEach((kf, i) => {
      if (kf.target) {
        const key = `${kf.target.north},${kf.target.east}`;
        if (!seen.has(key)) {
          seen.add(key);
          const [tx, ty] = toPx(kf.target.north, kf.target.east);
          s("circle", { cx: tx, cy: ty, r: Math.max(3, kf.target.radius / metresPerPx()), class: "sk-target" }, gTargets);
        }
      }
      const [x, y] = toPx(kf.north, kf.east);
      const yaw = kf.yaw_deg * Math.PI / 180;
      const ax = x + arrowLen * Math.sin(yaw), ay = y - arrowLen * Math.cos(yaw);
      const g = s("g", { class: "sk-kf" + (i === st.selected ? " sel" : ""), "data-index": i }, gKfs);
      s("line", { x1: x, y1: y, x2: ax, y2: ay, class: "sk-arrow" }, g);
      const tip = s("circle", { cx: ax, cy: ay, r: 4, class: "sk-tip", "data-index": i }, g);
      const dot = s("circle", { cx: x, cy: y, r: 7, class: "sk-dot", "data-index": i }, g);
      const t = s("text", { x: x + 9, y: y - 8, class: "sk-label" }, g); t.textContent = `k${i}`;
      const mine = warns.filter((w) => w.keyframe === i);
      if (mine.length) {
        const b = s("text", { x: x - 4, y: y + 20, class: "sk-warn-badge" }, g); b.textContent = "\u26a0";
        s("title", {}, b).textContent = mine.map((w) => `${w.source}: ${w.message}`).join("\n");
      }
      dot.addEventListener("pointerdown", (ev) => startDrag(ev, i, "move", x, y));
      tip.addEventListener("pointerdown", (ev) => startDrag(ev, i, "heading", x, y));
    });
    drawList(st, warns);
    const k = st.selected;
    if (k !== null && k !== undefined && st.keyframes[k]) {
      const kf = st.keyframes[k];
      upS.inp.min = st.min_up_m; upS.inp.value = kf.up; upS.val.textContent = kf.up.toFixed(1);
      yawS.inp.value = kf.yaw_deg; yawS.val.textContent = kf.yaw_deg.toFixed(1);
      pitchS.inp.min = st.pitch_range_deg[0]; pitchS.inp.max = st.pitch_range_deg[1];
      pitchS.inp.value = kf.pitch_deg; pitchS.val.textContent = kf.pitch_deg.toFixed(1);
    }
    el.dataset.stateVersion = st.version;
    el.dataset.keyframes = JSON.stringify(st.keyframes.map((kf) => [kf.north, kf.east, kf.up]));
    el.dataset.shot = JSON.stringify(st.keyframes);
    el.dataset.selected = st.selected ?? "";
  }

  function drawList(st, warns) {
    list.replaceChildren();
    const shotWarns = warns.filter((w) => w.keyframe === null);
    st.keyframes.forEach((kf, i) => {
      const row = h("div", { class: "sk-item" + (i === st.selected ? " sel" : ""), "data-index": i }, list);
      const name = h("span", { class: "sk-name" }, row,
        `k${i}  N ${kf.north.toFixed(1)}  E ${kf.east.toFixed(1)}  up ${kf.up.toFixed(1)} m` + (kf.target ? "" : "  (no target)"));
      name.onclick = () => send({ action: "select", index: i }, false);
      const up = h("button", { title: "earlier in the shot" }, row, "\u25b2");
      up.onclick = () => i > 0 && send({ action: "reorder", index: i, to: i - 1 });
      const dn = h("button", { title: "later in the shot" }, row, "\u25bc");
      dn.onclick = () => i < st.keyframes.length - 1 && send({ action: "reorder", index: i, to: i + 1 });
      const del = h("button", { title: "delete" }, row, "\u2715");
      del.onclick = () => send({ action: "delete", index: i });
      for (const w of warns.filter((w) => w.keyframe === i)) h("div", { class: "sk-warning" }, row, `\u26a0 ${w.source}: ${w.message}`);
    });
    for (const w of shotWarns) h("div", { class: "sk-warning" }, list, `\u26a0 ${w.source}: ${w.message}`);
  }

  function drawPaths() {
    const st = model.get("state");
    const plans = model.get("plans") || {};
    const stale = plans.version !== st.version;
    gPaths.replaceChildren();
    legend.replaceChildren();
    const methods = plans.methods || {};
    let duration = 0;
    Object.entries(methods).forEach(([m, p], j) => {
      const item = h("span", { class: "sk-legend-item" }, legend);
      h("span", { class: "sk-swatch", style: `background:${COLORS[m] || "#888"}` }, item);
      item.append(` ${m}: ${p.status}` + (p.status === "ok" ? ` (${(p.seconds * 1000).toFixed(0)} ms, ${p.duration_s.toFixed(1)} s)` : "") +
        (p.error ? ` \u2014 ${p.error}` : ""));
      if (p.status !== "ok") return;
      duration = Math.max(duration, p.duration_s);
      const pts = p.path.east.map((e, k) => toPx(p.path.north[k], e).map((v) => v.toFixed(1)).join(",")).join(" ");
      s("polyline", { points: pts, class: "sk-path" + (stale ? " stale" : ""), "data-method": m,
        stroke: stale ? "#999" : (COLORS[m] || "#888"), "stroke-dasharray": j > 0 || stale ? "6 4" : "none" }, gPaths);
    });
    if (duration > 0) { scrub.max = duration.toFixed(2); }
    drawTraces(methods, stale);
    el.dataset.planVersion = plans.version;
    el.dataset.planStatus = Object.entries(methods).map(([m, p]) => `${m}:${p.status}`).join(",");
    const ours = methods.ours;
    el.dataset.oursPath = ours && ours.status === "ok" ? JSON.stringify(ours.path.east.map((e, k) => [ours.path.north[k], e])) : "";
    // latency: from the user's action to this path on screen (next frame)
    const id = plans.edit_id;
    if (!stale && id && pending.has(id) && ours && ours.status !== "planning") {
      const t0 = pending.get(id); pending.delete(id);
      requestAnimationFrame(() => {
        latencies.push({ edit_id: id, ms: performance.now() - t0, status: ours.status });
        el.dataset.latencies = JSON.stringify(latencies);
      });
    }
    drawScrubMarker();
  }

  function drawTraces(methods, stale) {
    tracesSvg.replaceChildren();
    const W = 560, panels = [["framing error \u00b0", "framing_deg", null], ["target visible", "visible", 1], ["up m", "up", null]];
    const ph = 42, gap = 8, x0 = 84, x1 = W - 6;
    let tmax = 0;
    for (const p of Object.values(methods)) if (p.traces) tmax = Math.max(tmax, p.traces.t[p.traces.t.length - 1] || 0);
    if (tmax <= 0) { const t = s("text", { x: 8, y: 20, class: "sk-axis" }, tracesSvg); t.textContent = "traces appear when a plan is ready"; return; }
    panels.forEach(([label, key, fixedMax], k) => {
      const y0 = 4 + k * (ph + gap);
      let lo = Infinity, hi = -Infinity;
      for (const p of Object.values(methods)) {
        const v = p.traces && p.traces[key]; if (!v) continue;
        for (const x of v) if (x !== null) { lo = Math.min(lo, x); hi = Math.max(hi, x); }
      }
      if (!isFinite(lo)) return;
      if (key !== "up") lo = 0;
      if (key === "framing_deg") hi = Math.max(hi, 1);  // a flat line near 0° is not a wiggle
      if (fixedMax !== null) hi = fixedMax;
      if (hi - lo < 1e-6) hi = lo + 1;
      s("rect", { x: x0, y: y0, width: x1 - x0, height: ph, class: "sk-panel" }, tracesSvg);
      const t = s("text", { x: 4, y: y0 + ph / 2 + 4, class: "sk-axis" }, tracesSvg); t.textContent = label;
      const tt = s("text", { x: x0 - 4, y: y0 + 9, class: "sk-axis end" }, tracesSvg); tt.textContent = hi.toFixed(key === "visible" ? 1 : 0);
      Object.entries(methods).forEach(([m, p], j) => {
        const v = p.traces && p.traces[key]; if (!v) return;
        const pts = p.traces.t.map((ti, n) => v[n] === null ? null :
          `${(x0 + ti / tmax * (x1 - x0)).toFixed(1)},${(y0 + ph - (v[n] - lo) / (hi - lo) * ph).toFixed(1)}`).filter((q) => q).join(" ");
        s("polyline", { points: pts, class: "sk-trace" + (stale ? " stale" : ""), stroke: stale ? "#999" : (COLORS[m] || "#888"),
          "stroke-dasharray": j > 0 ? "4 3" : "none", "data-method": m, "data-key": key }, tracesSvg);
      });
    });
    const xs = x0 + Number(scrub.value) / tmax * (x1 - x0);
    s("line", { x1: xs, x2: xs, y1: 2, y2: 150, class: "sk-cursor" }, tracesSvg);
    const tl = s("text", { x: x1, y: 148, class: "sk-axis end" }, tracesSvg); tl.textContent = `${tmax.toFixed(1)} s`;
  }

  function drawScrubMarker() {
    gScrub.replaceChildren();
    const pvw = model.get("preview") || {};
    const ours = ((model.get("plans") || {}).methods || {}).ours;
    if (pvw.t_s === null || pvw.t_s === undefined || !ours || ours.status !== "ok") return;
    const ts = ours.path.t; let k = 0;
    while (k < ts.length - 1 && ts[k + 1] < pvw.t_s) k++;
    const [x, y] = toPx(ours.path.north[k], ours.path.east[k]);
    s("circle", { cx: x, cy: y, r: 5, class: "sk-cam" }, gScrub);
  }

  function drawPreview() {
    const p = model.get("preview") || {};
    if (p.src) pvImg.src = p.src;
    pvSvg.replaceChildren();
    const st = model.get("state");
    let label = "";
    if (p.keyframe !== null && p.keyframe !== undefined) {
      label = `keyframe k${p.keyframe} \u2014 drag on the picture to box its target`;
      const kf = st.keyframes[p.keyframe];
      if (kf && kf.box) {
        const [u0, v0, u1, v1] = kf.box;
        s("rect", { x: (u0 + 1) * 160, y: (1 - v1) * 90, width: (u1 - u0) * 160, height: (v1 - v0) * 90, class: "sk-box-drawn" }, pvSvg);
      }
    } else if (p.t_s !== null && p.t_s !== undefined) {
      label = `${p.method} at t = ${p.t_s.toFixed(2)} s`;
    }
    pvLabel.textContent = label;
    el.dataset.previewVersion = p.version;
    el.dataset.previewKeyframe = p.keyframe ?? "";
    el.dataset.previewSrcLength = p.src ? p.src.length : 0;
    el.dataset.previewHash = p.src ? String(hash(p.src)) : "";
    drawScrubMarker();
  }
  const hash = (str) => { let x = 0; for (let k = 0; k < str.length; k += 7) x = (x * 31 + str.charCodeAt(k)) | 0; return x; };

  // ---------------------------------------------------------------- interaction
  function startDrag(ev, i, kind, x, y) {
    ev.stopPropagation(); ev.preventDefault();
    el.focus({ preventScroll: true });
    if (sel() !== i) send({ action: "select", index: i }, false);
    drag = { i, kind, x, y, moved: false, target: ev.target };
    ev.target.setPointerCapture(ev.pointerId);
  }
  map.addEventListener("pointermove", (ev) => {
    if (!drag) return;
    const [px, py] = mapPoint(ev);
    drag.moved = drag.moved || Math.hypot(px - drag.x, py - drag.y) > 2;
    const g = gKfs.querySelector(`g[data-index="${drag.i}"]`);
    if (!g) return;
    if (drag.kind === "move") {
      g.setAttribute("transform", `translate(${px - drag.x},${py - drag.y})`);
      drag.px = px; drag.py = py;
    } else {
      const line = g.querySelector("line"), tip = g.querySelector(".sk-tip");
      const yaw = Math.atan2(px - drag.x, -(py - drag.y));
      const ax = drag.x + arrowLen * Math.sin(yaw), ay = drag.y - arrowLen * Math.cos(yaw);
      line.setAttribute("x2", ax); line.setAttribute("y2", ay); tip.setAttribute("cx", ax); tip.setAttribute("cy", ay);
      drag.yaw = yaw * 180 / Math.PI;
    }
  });
  const endDrag = () => {
    if (!drag) return;
    const d = drag; drag = null;
    if (!d.moved) return;
    if (d.kind === "move") {
      const [north, east] = toWorld(d.px, d.py);
      send({ action: "move", index: d.i, north_m: north, east_m: east });
    } else {
      send({ action: "heading", index: d.i, yaw_deg: d.yaw });
    }
  };
  map.addEventListener("pointerup", endDrag);
  map.addEventListener("pointercancel", endDrag);
  map.addEventListener("click", (ev) => {
    if (!addMode || ev.target.closest(".sk-kf")) return;
    const [x, y] = mapPoint(ev);
    const [north, east] = toWorld(x, y);
    const k = sel();
    send({ action: "add", north_m: north, east_m: east, at: k === null ? null : k + 1 });
    addMode = false; bAdd.classList.remove("on");
  });

  let box = null;
  const pvPoint = (ev) => { const r = pvImg.getBoundingClientRect(); return [(ev.clientX - r.left) / r.width, (ev.clientY - r.top) / r.height]; };
  pvSvg.addEventListener("pointerdown", (ev) => {
    const p = model.get("preview") || {};
    if (p.keyframe === null || p.keyframe === undefined) return;
    ev.preventDefault();
    const [fx, fy] = pvPoint(ev);
    box = { k: p.keyframe, fx, fy, gx: fx, gy: fy, rect: s("rect", { class: "sk-box-new" }, pvSvg) };
    pvSvg.setPointerCapture(ev.pointerId);
  });
  pvSvg.addEventListener("pointermove", (ev) => {
    if (!box) return;
    [box.gx, box.gy] = pvPoint(ev);
    const x = Math.min(box.fx, box.gx) * 320, y = Math.min(box.fy, box.gy) * 180;
    box.rect.setAttribute("x", x); box.rect.setAttribute("y", y);
    box.rect.setAttribute("width", Math.abs(box.gx - box.fx) * 320); box.rect.setAttribute("height", Math.abs(box.gy - box.fy) * 180);
  });
  pvSvg.addEventListener("pointerup", () => {
    if (!box) return;
    const b = box; box = null;
    const clamp = (v) => Math.max(-1, Math.min(1, v));
    const u0 = clamp(2 * Math.min(b.fx, b.gx) - 1), u1 = clamp(2 * Math.max(b.fx, b.gx) - 1);
    const v0 = clamp(1 - 2 * Math.max(b.fy, b.gy)), v1 = clamp(1 - 2 * Math.min(b.fy, b.gy));
    if (u1 - u0 < 0.02 || v1 - v0 < 0.02) { b.rect.remove(); return; }
    send({ action: "box", index: b.k, box: [u0, v0, u1, v1] });
  });

  let scrubTimer = null;
  scrub.addEventListener("input", () => {
    scrubVal.textContent = `${Number(scrub.value).toFixed(1)} s`;
    if (scrubTimer) return;
    scrubTimer = setTimeout(() => { scrubTimer = null; send({ action: "scrub", t_s: Number(scrub.value) }, false); }, 80);
  });

  el.addEventListener("keydown", (ev) => {
    const st = model.get("state");
    const k = sel();
    const step = (ev.shiftKey ? 10 : 1) * (st.nudge_m || 1);
    const nudge = { ArrowUp: [step, 0, 0], ArrowDown: [-step, 0, 0], ArrowRight: [0, step, 0], ArrowLeft: [0, -step, 0],
      PageUp: [0, 0, step], PageDown: [0, 0, -step] }[ev.key];
    let handled = true;
    if ((ev.ctrlKey || ev.metaKey) && ev.key.toLowerCase() === "z") send({ action: ev.shiftKey ? "redo" : "undo" });
    else if ((ev.ctrlKey || ev.metaKey) && ev.key.toLowerCase() === "y") send({ action: "redo" });
    else if (ev.target.tagName === "INPUT" && ev.target.type === "text") handled = false;
    else if (nudge && k !== null) send({ action: "nudge", index: k, d_north_m: nudge[0], d_east_m: nudge[1], d_up_m: nudge[2] });
    else if ((ev.key === "Delete" || ev.key === "Backspace") && k !== null) send({ action: "delete", index: k });
    else if (ev.key === "[" && k !== null) send({ action: "heading", index: k, yaw_deg: st.keyframes[k].yaw_deg - 5 });
    else if (ev.key === "]" && k !== null) send({ action: "heading", index: k, yaw_deg: st.keyframes[k].yaw_deg + 5 });
    else if (ev.key === "Tab" && st.keyframes.length) send({ action: "select", index: ((k ?? -1) + (ev.shiftKey ? -1 : 1) + st.keyframes.length) % st.keyframes.length }, false);
    else handled = false;
    // JupyterLab would move between cells on the arrow keys
    if (handled) { ev.preventDefault(); ev.stopPropagation(); }
  });

  const fillFormats = () => {
    fmt.replaceChildren();
    h("option", { value: "" }, fmt, "Auto");
    for (const f of model.get("export_formats") || []) h("option", { value: f }, fmt, f);
  };

  model.on("change:map", () => { drawMap(); drawKeyframes(); drawPaths(); });
  model.on("change:state", () => { drawKeyframes(); drawPaths(); });
  model.on("change:plans", () => { drawPaths(); drawKeyframes(); });
  model.on("change:preview", drawPreview);
  model.on("change:status", () => { status.textContent = model.get("status"); el.dataset.status = model.get("status"); });
  fillFormats(); drawMap(); drawKeyframes(); drawPaths(); drawPreview();
  status.textContent = model.get("status");
}

export default { render };
