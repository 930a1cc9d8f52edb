"use strict";
// The sPoA explorer: heatmaps of one report's scenarios and side-by-side replays of the MG and MMDP
// agents. Every number shown comes from the embedded data (written by evaluation/explorer.py);
// the script only draws and counts healthy trees of the replayed frames.
(function () {
  const DATA = JSON.parse(document.getElementById("data").textContent);
  const PAL = DATA.palette;
  const SVGNS = "http://www.w3.org/2000/svg";
  const SIDES = [
    ["mg", "MG (self-interested)"],
    ["mmdp", "MMDP (cooperative)"],
  ];
  const METRICS = ["BA", "d_agents", "d_SR", "TOF", "TOF_SR"];
  const $ = (id) => document.getElementById(id);
  const st = { sc: null, cell: null, map: "spoa", sel: -1, t: 0, tmax: 0, timer: null, episode: 0, eps: {} };

  function num(v) {
    if (v === null || v === undefined) return NaN;
    if (v === "inf") return Infinity;
    if (v === "-inf") return -Infinity;
    return Number(v);
  }
  function fmt(v, digits) {
    const x = num(v);
    if (Number.isNaN(x)) return "n/a";
    if (!Number.isFinite(x)) return x > 0 ? "inf" : "-inf";
    return x.toFixed(digits === undefined ? 4 : digits);
  }
  function rampColour(ramp, v, lo, hi) {
    const c = PAL.ramps[ramp];
    let f = hi > lo ? (v - lo) / (hi - lo) : 0.5;
    f = Math.min(1, Math.max(0, f));
    return c[Math.round(f * (c.length - 1))];
  }
  function bytes(b64) {
    const bin = atob(b64);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  function uint16(b64) {
    const b = bytes(b64);
    const view = new DataView(b.buffer);
    const out = new Uint16Array(b.length / 2);
    for (let i = 0; i < out.length; i++) out[i] = view.getUint16(2 * i, true);
    return out;
  }
  function el(tag, attrs, ns) {
    const e = ns ? document.createElementNS(ns, tag) : document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    return e;
  }

  // ---- scenario, maps, Table 3 ---------------------------------------------------------------
  function setScenario(k) {
    pause();
    st.sc = DATA.scenarios[k];
    const n = st.sc.n;
    st.cell = new Int32Array(n * n).fill(-1);
    st.sc.states.x.forEach((x, i) => { st.cell[st.sc.states.y[i] * n + x] = i; });
    if (!st.sc.maps.some((m) => m.key === st.map)) st.map = "spoa";
    drawMapButtons();
    drawTable3();
    drawHeatmap();
    let best = 0;
    st.sc.states.spoa.forEach((v, i) => {
      const a = num(v), b = num(st.sc.states.spoa[best]);
      if (Number.isFinite(a) && (!Number.isFinite(b) || a > b)) best = i;
    });
    select(best, false);
  }

  function drawMapButtons() {
    const box = $("maps");
    box.replaceChildren();
    for (const m of st.sc.maps) {
      const b = el("button", { type: "button", id: "map-" + m.key, "aria-pressed": String(m.key === st.map) });
      b.textContent = m.key === "spoa" ? "sPoA" : m.key === "v_mg" ? "V_MG" : m.key === "v_mmdp" ? "V_MMDP"
        : m.key === "gap" ? "optimality gap" : "Nash gap";
      b.title = m.label;
      b.addEventListener("click", () => { st.map = m.key; drawMapButtons(); drawHeatmap(); });
      box.appendChild(b);
    }
  }

  function drawTable3() {
    const t = $("table3");
    t.replaceChildren();
    for (const [k, v] of Object.entries(st.sc.table3)) {
      const tr = el("tr");
      const th = el("th");
      th.textContent = k;
      const td = el("td", { id: "t3-" + k });
      td.textContent = typeof v === "number" && !Number.isInteger(v) ? fmt(v) : v === null ? "n/a" : String(v);
      tr.append(th, td);
      t.appendChild(tr);
    }
  }

  function star(cx, cy, r) {
    const pts = [];
    for (let i = 0; i < 10; i++) {
      const a = -Math.PI / 2 + (i * Math.PI) / 5;
      const rr = i % 2 ? r * 0.45 : r;
      pts.push((cx + rr * Math.cos(a)).toFixed(3) + "," + (cy + rr * Math.sin(a)).toFixed(3));
    }
    return pts.join(" ");
  }

  function drawHeatmap() {
    const sc = st.sc, n = sc.n, S = sc.states;
    const map = sc.maps.find((m) => m.key === st.map);
    const svg = $("heatmap");
    svg.replaceChildren();
    svg.setAttribute("viewBox", `-1 -1 ${n + 1.2} ${n + 1.2}`);
    const defs = el("defs", {}, SVGNS);
    const pat = el("pattern", { id: "hatch", width: "0.25", height: "0.25", patternUnits: "userSpaceOnUse",
      patternTransform: "rotate(45)" }, SVGNS);
    pat.appendChild(el("rect", { width: "0.25", height: "0.25", fill: "#fff" }, SVGNS));
    pat.appendChild(el("line", { x1: "0", y1: "0", x2: "0", y2: "0.25", stroke: "#000", "stroke-width": "0.08" }, SVGNS));
    defs.appendChild(pat);
    svg.appendChild(defs);
    for (let k = 0; k < n; k += 2) {
      const tx = el("text", { x: k + 0.5, y: -0.3, "font-size": "0.45", "text-anchor": "middle", fill: "#555" }, SVGNS);
      tx.textContent = k;
      const ty = el("text", { x: -0.3, y: k + 0.65, "font-size": "0.45", "text-anchor": "end", fill: "#555" }, SVGNS);
      ty.textContent = k;
      svg.append(tx, ty);
    }
    const lo = num(map.vmin), hi = num(map.vmax);
    S.x.forEach((x, i) => {
      const y = S.y[i], v = num(map.values[i]);
      const fill = Number.isNaN(v) ? "#d9d9d9" : !Number.isFinite(v) ? "url(#hatch)" : rampColour(map.ramp, v, lo, hi);
      const r = el("rect", { x, y, width: 1, height: 1, fill, class: "cell", "data-x": x, "data-y": y, "data-i": i,
        role: "gridcell", "aria-label": `fire at (${x}, ${y}): ${map.key} ${fmt(v)}` }, SVGNS);
      r.addEventListener("click", () => { select(i, true); });
      r.addEventListener("mousemove", (ev) => showTip(ev, i));
      r.addEventListener("mouseleave", hideTip);
      svg.appendChild(r);
    });
    for (const reg of sc.regions) {
      svg.appendChild(el("rect", { x: reg.x[0], y: reg.y[0], width: reg.x[1] - reg.x[0] + 1, height: reg.y[1] - reg.y[0] + 1,
        fill: "none", stroke: reg.colour, "stroke-width": "0.16", "pointer-events": "none" }, SVGNS));
    }
    S.x.forEach((x, i) => {
      const y = S.y[i];
      if (S.critical[i]) {
        svg.appendChild(el("polygon", { points: star(x + 0.5, y + 0.5, 0.38), fill: PAL.critical, stroke: "#000",
          "stroke-width": "0.05", "pointer-events": "none", class: "crit" }, SVGNS));
      }
      if (S.below_one[i]) {
        svg.appendChild(el("circle", { cx: x + 0.5, cy: y + 0.5, r: 0.36, fill: "none", stroke: PAL.below_one,
          "stroke-width": "0.1", "pointer-events": "none", class: "below" }, SVGNS));
      }
    });
    for (const a of sc.agents) {
      const [x, y] = a.start;
      svg.appendChild(el("polygon", { points: `${x + 0.5},${y + 0.18} ${x + 0.85},${y + 0.8} ${x + 0.15},${y + 0.8}`,
        fill: a.colour, stroke: "#000", "stroke-width": "0.05", "pointer-events": "none" }, SVGNS));
    }
    const sel = el("g", { id: "sel-rect", "pointer-events": "none" }, SVGNS);
    sel.appendChild(el("rect", { class: "sel", width: 1, height: 1, stroke: "#000" }, SVGNS));
    sel.appendChild(el("rect", { class: "sel sel-in", x: 0.1, y: 0.1, width: 0.8, height: 0.8, stroke: "#fff" }, SVGNS));
    svg.appendChild(sel);
    placeSelection();
    const leg = $("legend");
    leg.replaceChildren();
    const bar = el("div", { class: "bar" });
    bar.style.background = `linear-gradient(to right, ${PAL.ramps[map.ramp].join(", ")})`;
    const a = el("span"), b = el("span"), c = el("span");
    a.textContent = fmt(lo, 3);
    b.textContent = fmt(hi, 3);
    c.textContent = map.label;
    leg.append(c, a, bar, b);
  }

  function placeSelection() {
    const r = $("sel-rect");
    if (!r || st.sel < 0) return;
    r.setAttribute("transform", `translate(${st.sc.states.x[st.sel]} ${st.sc.states.y[st.sel]})`);
  }

  function showTip(ev, i) {
    const S = st.sc.states, tip = $("tooltip"), box = $("heatmap-box").getBoundingClientRect();
    let text = `fire (${S.x[i]}, ${S.y[i]})\nsPoA ${fmt(S.spoa[i])}  CI [${fmt(S.ci_low[i])}, ${fmt(S.ci_high[i])}]` +
      `\nV_MG ${fmt(S.v_mg[i])}\nV_MMDP ${fmt(S.v_mmdp[i])}`;
    const map = st.sc.maps.find((m) => m.key === st.map);
    if (map.key === "gap" || map.key === "nash") text += `\n${map.key === "gap" ? "optimality gap" : "Nash gap"} ${fmt(map.values[i])}`;
    tip.textContent = text;
    tip.hidden = false;
    const x = ev.clientX - box.left + 14, y = ev.clientY - box.top + 14;
    tip.style.left = Math.max(0, Math.min(x, box.width - tip.offsetWidth)) + "px";
    tip.style.top = y + "px";
  }
  function hideTip() { $("tooltip").hidden = true; }

  // ---- selection and replays -------------------------------------------------------------------
  function select(i, play) {
    pause();
    st.sel = i;
    placeSelection();
    const S = st.sc.states;
    $("sel-title").textContent = `${st.sc.name}: fire at (${S.x[i]}, ${S.y[i]})`;
    $("sel-spoa").textContent = fmt(S.spoa[i]);
    $("sel-ci").textContent = `[${fmt(S.ci_low[i])}, ${fmt(S.ci_high[i])}]`;
    $("sel-vmg").textContent = fmt(S.v_mg[i]);
    $("sel-vmmdp").textContent = fmt(S.v_mmdp[i]);
    const pair = st.sc.replays[i];
    const count = Math.min(pair.mg.episodes.length, pair.mmdp.episodes.length);
    const epSel = $("episode");
    epSel.replaceChildren();
    for (let e = 0; e < count; e++) {
      const o = el("option", { value: e });
      o.textContent = String(e + 1);
      epSel.appendChild(o);
    }
    $("ep-label").hidden = count < 2;
    loadEpisode(0);
    if (play) start();
  }

  function loadEpisode(e) {
    st.episode = e;
    const n = st.sc.n, pair = st.sc.replays[st.sel];
    st.eps = {};
    st.tmax = 0;
    for (const [side] of SIDES) {
      const ep = pair[side].episodes[e];
      const off = uint16(ep.off), code = uint16(ep.code), pos = bytes(ep.pos);
      const frames = [], healthy = [];
      let grid = new Uint8Array(n * n);
      for (let t = 0; t <= ep.L; t++) {
        grid = grid.slice();
        for (let k = off[t]; k < off[t + 1]; k++) grid[Math.floor(code[k] / 3)] = code[k] % 3;
        frames.push(grid);
        let h = 0;
        for (let c = 0; c < grid.length; c++) if (grid[c] === 0) h++;
        healthy.push(h);
      }
      st.eps[side] = { ep, frames, healthy, pos, run: pair[side].run };
      st.tmax = Math.max(st.tmax, ep.L);
    }
    buildPanels();
    $("scrubber").max = st.tmax;
    $("step-max").textContent = st.tmax;
    show(0);
  }

  function buildPanels() {
    const box = $("episodes");
    box.replaceChildren();
    const na = st.sc.n_agents;
    for (const [side, title] of SIDES) {
      const d = st.eps[side];
      const div = el("div", { class: "episode", id: side + "-panel" });
      const h = el("h3");
      h.textContent = `${title}: ${d.run}`;
      const cv = el("canvas", { id: side + "-canvas", role: "img", "aria-label": `${title}, replay` });
      const tile = 22;
      cv.width = (st.sc.n + 2) * tile;
      cv.height = (st.sc.n + 2) * tile;
      const status = el("p", { class: "status" });
      status.innerHTML = `step <b id="${side}-t"></b> of <span id="${side}-length"></span> &middot; healthy trees left ` +
        `<b id="${side}-healthy"></b><br>social return <b id="${side}-return"></b> (discounted, &gamma; = ${st.sc.gamma}) ` +
        `&middot; burnt at the end <span id="${side}-burnt"></span>`;
      const tbl = el("table", { id: side + "-metrics", "aria-label": "behaviour metrics of this episode" });
      const head = el("tr");
      head.appendChild(el("th")).textContent = "agent";
      for (const m of METRICS) head.appendChild(el("th")).textContent = m;
      tbl.appendChild(head);
      for (let a = 0; a < na; a++) {
        const tr = el("tr");
        const th = el("th");
        const sw = el("span");
        sw.textContent = "\u25CF ";
        sw.style.color = st.sc.agents[a].colour;
        th.append(sw, document.createTextNode(String(a)));
        tr.appendChild(th);
        for (const m of METRICS) {
          const td = el("td", { id: `${side}-${m}-${a}` });
          td.textContent = fmt(d.ep.metrics[m][a], 3);
          tr.appendChild(td);
        }
        tbl.appendChild(tr);
      }
      div.append(h, cv, status, tbl);
      box.appendChild(div);
      $(side + "-length").textContent = d.ep.L;
      $(side + "-return").textContent = fmt(d.ep.ret);
      $(side + "-burnt").textContent = d.ep.burnt;
    }
  }

  function drawFrame(side, t) {
    const d = st.eps[side], n = st.sc.n, cv = $(side + "-canvas"), g = cv.getContext("2d");
    const tile = cv.width / (n + 2), grid = d.frames[t], na = st.sc.n_agents;
    g.fillStyle = PAL.wall;
    g.fillRect(0, 0, cv.width, cv.height);
    for (let y = 0; y < n; y++) {
      for (let x = 0; x < n; x++) {
        g.fillStyle = PAL.trees[grid[y * n + x]];
        g.fillRect((x + 1) * tile, (y + 1) * tile, tile, tile);
      }
    }
    g.strokeStyle = "rgba(0, 0, 0, 0.35)";
    g.lineWidth = 1;
    g.beginPath();
    for (let k = 1; k <= n + 1; k++) {
      g.moveTo(k * tile, tile); g.lineTo(k * tile, (n + 1) * tile);
      g.moveTo(tile, k * tile); g.lineTo((n + 1) * tile, k * tile);
    }
    g.stroke();
    g.lineWidth = 3;
    for (const r of st.sc.regions) {
      g.strokeStyle = r.colour;
      g.strokeRect((r.x[0] + 1) * tile + 1.5, (r.y[0] + 1) * tile + 1.5,
        (r.x[1] - r.x[0] + 1) * tile - 3, (r.y[1] - r.y[0] + 1) * tile - 3);
    }
    for (let a = 0; a < na; a++) {
      const x = d.pos[(t * na + a) * 2], y = d.pos[(t * na + a) * 2 + 1];
      const cx = (x + 1.5) * tile, cy = (y + 1.5) * tile;
      g.fillStyle = "#fff";
      g.beginPath(); g.arc(cx, cy, 0.42 * tile, 0, 2 * Math.PI); g.fill();
      g.fillStyle = st.sc.agents[a].colour;
      g.beginPath(); g.arc(cx, cy, 0.32 * tile, 0, 2 * Math.PI); g.fill();
    }
  }

  function show(t) {
    st.t = Math.max(0, Math.min(st.tmax, t));
    for (const [side] of SIDES) {
      const d = st.eps[side], k = Math.min(st.t, d.ep.L);
      drawFrame(side, k);
      $(side + "-t").textContent = k + (st.t > d.ep.L ? " (ended)" : "");
      $(side + "-healthy").textContent = d.healthy[k];
    }
    $("step").textContent = st.t;
    $("scrubber").value = st.t;
  }

  // ---- playback ----------------------------------------------------------------------------------
  function start() {
    if (st.sel < 0) return;
    pause();
    if (st.t >= st.tmax) show(0);
    const fps = Number($("speed").value);
    st.timer = setInterval(() => {
      if (st.t >= st.tmax) { pause(); return; }
      show(st.t + 1);
    }, 1000 / fps);
    $("btn-play").setAttribute("aria-pressed", "true");
  }
  function pause() {
    if (st.timer !== null) clearInterval(st.timer);
    st.timer = null;
    $("btn-play").setAttribute("aria-pressed", "false");
  }
  function toggle() { if (st.timer === null) start(); else pause(); }
  function step(dt) { pause(); show(st.t + dt); }

  function move(dx, dy) {
    const n = st.sc.n, S = st.sc.states;
    let x = st.sel < 0 ? S.x[0] : S.x[st.sel], y = st.sel < 0 ? S.y[0] : S.y[st.sel];
    for (;;) {
      x += dx; y += dy;
      if (x < 0 || y < 0 || x >= n || y >= n) return;
      const i = st.cell[y * n + x];
      if (i >= 0) { select(i, false); return; }
    }
  }

  // ---- wiring --------------------------------------------------------------------------------------
  ["healthy", "on fire", "burnt"].forEach((name, k) => {
    const sw = el("span", { class: "swatch" });
    sw.style.background = PAL.trees[k];
    $("tree-legend").append(sw, document.createTextNode(` ${name} `));
  });
  const scSel = $("scenario");
  DATA.scenarios.forEach((s, k) => {
    const o = el("option", { value: k });
    o.textContent = s.name;
    scSel.appendChild(o);
  });
  scSel.addEventListener("change", () => setScenario(Number(scSel.value)));
  $("btn-play").addEventListener("click", start);
  $("btn-pause").addEventListener("click", pause);
  $("btn-back").addEventListener("click", () => step(-1));
  $("btn-fwd").addEventListener("click", () => step(1));
  $("btn-first").addEventListener("click", () => step(-st.t));
  $("scrubber").addEventListener("input", (e) => { pause(); show(Number(e.target.value)); });
  $("episode").addEventListener("change", (e) => { pause(); loadEpisode(Number(e.target.value)); });
  $("speed").addEventListener("change", () => { if (st.timer !== null) start(); });
  document.addEventListener("keydown", (e) => {
    const tag = e.target.tagName;
    if (tag === "INPUT" || tag === "SELECT" || tag === "TEXTAREA") return;
    const onButton = tag === "BUTTON";
    const arrows = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] };
    if (e.key in arrows) { e.preventDefault(); move(...arrows[e.key]); }
    else if (e.key === "Enter" && !onButton) { e.preventDefault(); start(); }
    else if (e.key === " " && !onButton) { e.preventDefault(); toggle(); }
    else if (e.key === ",") step(-1);
    else if (e.key === ".") step(1);
    else if (e.key === "Home") { e.preventDefault(); step(-st.t); }
    else if (e.key === "End") { e.preventDefault(); step(st.tmax - st.t); }
  });
  if (DATA.scenarios.length) setScenario(0);
})();
