// flexirob drawing pad. Shows the work cell in the chosen drawing plane (GET /api/scene, plane
// metres a = −y right, b = up/far), previews each stroke (POST /api/preview) and executes it
// (POST /api/stroke). Plane, depth and speed live on the server (/api/settings): every pad shows
// the same. Live state (hand, trail of the executing arm, its contacts) comes from GET /api/pad.
// Polls back off while the server is away and resynchronise when it is back.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const canvas = $("pad"), ctx = canvas.getContext("2d");
  const msg = $("msg"), modePill = $("mode"), banner = $("banner");
  if (new URLSearchParams(location.search).has("embedded")) document.body.classList.add("embedded");

  // Colours (the 3D view's): obstacles grey, areas blue/green/…, interpolation area grey-blue.
  const C = {
    outside: "#d5d9de", outOfReach: "rgba(110,120,130,0.22)", reach: "#ffffff", reachLine: "#9aa5b1",
    table: "#c8b48c", tableTop: "#efe6d2",
    obstacleSection: "#78788a", obstacleSilhouette: "#c8c8d0", base: "#4d4d55",
    areas: [[52, 152, 219], [46, 204, 113], [155, 89, 182], [241, 196, 15], [230, 126, 34]],
    interp: [149, 165, 166], stroke: "#e67e22", clear: "#1e8449", colliding: "#e74c3c", unreachable: "#7f8c8d",
    approach: "#5d6d7e",  // the approach from the hand to the stroke's start (dashed), when clear
    trail: "#2c3e50", hand: "#f1c40f",
  };
  const tint = (rgb, k) => `rgb(${rgb.map((c) => Math.round(255 - (255 - c) * k)).join(",")})`;

  let scene = null;        // GET /api/scene
  let settings = null;     // the server's drawing settings
  let live = null;         // GET /api/pad
  let server = null;       // server boot id (a new one = the server restarted)
  let strokes = [];        // finished strokes of the pending path: {pts: [[a, b] m], uv, plane, offset}
  let current = null, activePointer = null;
  let join = false;
  let zoomReach = false;   // false: fit the work cell; true: the whole reach of the plane
  let preview = null;      // POST /api/preview answer for the pending path
  let previewSeq = 0;
  let strokesRev = 0;      // +1 whenever the pending path or the settings change: older previews are stale
  let sentId = null;       // id of the trajectory this pad started
  let trail = { id: null, pts: [], hits: [] };
  let failures = 0;
  let msgTimer = null;

  // ------------------------------------------------------------------ geometry
  let view = null;  // {a0, b1, s, ox, oy}: px = ox + (a − a0) s, py = oy + (b1 − b) s
  function layout() {
    if (!scene) return;
    const cw = canvas.clientWidth, ch = canvas.clientHeight, m = 8;
    const [wa0, wa1, wb0, wb1] = scene.window;
    let [a0, a1, b0, b1] = zoomReach ? scene.window : scene.view;
    const aspect = (cw - 2 * m) / Math.max(1, ch - 2 * m);
    // Grow the view to the canvas' aspect (show more of the plane), within the window.
    let w = a1 - a0, h = b1 - b0;
    if (w / h < aspect) { const nw = Math.min(wa1 - wa0, h * aspect); a0 -= (nw - w) / 2; a1 = a0 + nw; w = nw; }
    else { const nh = Math.min(wb1 - wb0, w / aspect); b0 -= (nh - h) / 2; b1 = b0 + nh; h = nh; }
    if (a0 < wa0) { a1 += wa0 - a0; a0 = wa0; } if (a1 > wa1) { a0 -= a1 - wa1; a1 = wa1; }
    if (b0 < wb0) { b1 += wb0 - b0; b0 = wb0; } if (b1 > wb1) { b0 -= b1 - wb1; b1 = wb1; }
    const s = Math.min((cw - 2 * m) / w, (ch - 2 * m) / h);
    view = { a0, b1, s, ox: (cw - w * s) / 2, oy: (ch - h * s) / 2, w, h };
  }
  const toPx = (a, b) => [view.ox + (a - view.a0) * view.s, view.oy + (view.b1 - b) * view.s];
  function fromEvent(ev) {
    const r = canvas.getBoundingClientRect();
    const [wa0, wa1, wb0, wb1] = scene.window;
    const a = view.a0 + (ev.clientX - r.left - view.ox) / view.s, b = view.b1 - (ev.clientY - r.top - view.oy) / view.s;
    return [Math.min(wa1, Math.max(wa0, a)), Math.min(wb1, Math.max(wb0, b))];
  }
  function toUV(p) {
    const [wa0, wa1, wb0, wb1] = scene.window;
    return [Math.min(1, Math.max(0, (p[0] - wa0) / (wa1 - wa0))), Math.min(1, Math.max(0, (p[1] - wb0) / (wb1 - wb0)))];
  }

  // ------------------------------------------------------------------ drawing
  function resize() {
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(canvas.clientWidth * dpr);
    canvas.height = Math.round(canvas.clientHeight * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    layout();
    draw();
  }
  function polyPath(poly) {
    ctx.beginPath();
    poly.forEach((p, i) => { const q = toPx(p[0], p[1]); if (i) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
    ctx.closePath();
  }
  function fillPoly(poly, fill, line, dash) {
    if (!poly || poly.length < 3) return;
    polyPath(poly);
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (line) { ctx.strokeStyle = line; ctx.lineWidth = 1.5; ctx.setLineDash(dash || []); ctx.stroke(); ctx.setLineDash([]); }
  }
  function label(text, a, b, color, align) {
    const [x, y] = toPx(a, b);
    ctx.font = "13px system-ui, sans-serif"; ctx.fillStyle = color || "#333"; ctx.textAlign = align || "left";
    ctx.fillText(text, x, y);
  }
  function line(pts, color, width, dash) {
    if (pts.length < 2) return;
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.lineCap = "round"; ctx.lineJoin = "round"; ctx.setLineDash(dash || []);
    ctx.beginPath();
    pts.forEach((p, i) => { const q = toPx(p[0], p[1]); if (i) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
    ctx.stroke(); ctx.setLineDash([]);
  }
  function draw() {
    const cw = canvas.clientWidth, ch = canvas.clientHeight;
    ctx.fillStyle = C.outside; ctx.fillRect(0, 0, cw, ch);
    if (!scene || !view) return;
    const [wa0, wa1, wb0, wb1] = scene.window;
    const [x0, y0] = toPx(wa0, wb1), [x1, y1] = toPx(wa1, wb0);
    ctx.fillStyle = C.reach; ctx.fillRect(x0, y0, x1 - x0, y1 - y0);
    const horizontal = settings && settings.plane === "horizontal";
    if (horizontal) fillPoly(scene.table, C.tableTop);  // the table top, seen from above
    // The reach disc: where the hand can be on this plane; outside it is shaded.
    const [ra, rb, rr] = scene.reach;
    {
      const [cx, cy] = toPx(ra, rb);
      ctx.save(); ctx.beginPath(); ctx.rect(x0, y0, x1 - x0, y1 - y0); ctx.clip();
      ctx.beginPath(); ctx.rect(x0, y0, x1 - x0, y1 - y0);
      if (rr > 0) ctx.arc(cx, cy, rr * view.s, 0, 2 * Math.PI, true);
      ctx.fillStyle = C.outOfReach; ctx.fill("evenodd");
      if (rr > 0) {
        ctx.beginPath(); ctx.arc(cx, cy, rr * view.s, 0, 2 * Math.PI);
        ctx.strokeStyle = C.reachLine; ctx.lineWidth = 1.5; ctx.setLineDash([6, 4]); ctx.stroke(); ctx.setLineDash([]);
      }
      ctx.restore();
      if (rr > 0) label("edge of reach", ra, rb + rr + 0.01, C.reachLine, "center");
    }
    if (!horizontal) fillPoly(scene.table, C.table);
    // Areas: their section by the plane filled, otherwise their outline (behind/in front).
    let k = 0;
    scene.areas.forEach((ar) => {
      const rgb = ar.kind === "interpolation" ? C.interp : C.areas[k++ % C.areas.length];
      if (ar.section) fillPoly(ar.section, tint(rgb, 0.35), tint(rgb, 1));
      else fillPoly(ar.silhouette, null, tint(rgb, 1), [5, 4]);
      const top = ar.silhouette.reduce((m, p) => (p[1] > m[1] || (p[1] === m[1] && p[0] < m[0]) ? p : m));
      label(ar.name, Math.min(...ar.silhouette.map((p) => p[0])), top[1] + 0.01, tint(rgb, 1));
    });
    // Obstacles: silhouette (what lies in front of or behind the plane) light, section dark.
    scene.obstacles.forEach((o) => {
      fillPoly(o.silhouette, C.obstacleSilhouette, C.obstacleSection, [4, 3]);
      if (o.section) fillPoly(o.section, C.obstacleSection, "#44444f");
      const top = o.silhouette.reduce((m, p) => (p[1] > m[1] ? p : m));
      label(o.name, top[0], top[1] + 0.012, "#44444f", "center");
    });
    fillPoly(scene.base, C.base);
    label("robot", scene.shoulder[0], scene.shoulder[1] + (settings && settings.plane === "vertical" ? 0.03 : 0.09), C.base, "center");
    // Left / right as the user sees them (standing behind the robot).
    const L = scene.labels;
    ctx.font = "bold 14px system-ui, sans-serif"; ctx.fillStyle = "#2c3e50";
    ctx.textAlign = "left"; ctx.fillText("◀ " + L.left, 10, 20);
    ctx.textAlign = "right"; ctx.fillText(L.right + " ▶", cw - 10, 20);
    ctx.textAlign = "center"; ctx.fillText("▲ " + L.up, cw / 2, 40);
    ctx.textAlign = "left"; ctx.fillText("▼ " + L.down, 10, ch - 10);
    // The executing (or last) trajectory's measured hand, colliding stretches red.
    if (trail.pts.length > 1) {
      line(trail.pts, C.trail, 4);
      trail.hits.forEach(([i0, i1]) => line(trail.pts.slice(Math.max(0, i0 - 1), i1 + 1), C.colliding, 6));
    }
    // The pending path: previewed (clear / colliding / unreachable per segment) or just drawn.
    // The approach from the hand to the stroke's start is its own stretch: dashed, slate when
    // clear, and labelled, so contact on it is not taken for contact on the stroke.
    if (preview) {
      const P = preview.points;
      for (let i = 0; i + 1 < P.length; i++) {
        // Contact shows over "cannot follow": both stop the robot, contact says why.
        const onApproach = i < preview.approach;
        const col = preview.colliding[i] ? C.colliding : preview.unreachable[i] ? C.unreachable : onApproach ? C.approach : C.clear;
        line([P[i], P[i + 1]], col, preview.colliding[i] ? 6 : 4, onApproach ? [8, 6] : null);
      }
      const ap = (preview.stretches || []).find((s) => s.kind === "approach");
      if (ap && P.length > 1) {
        const m = [(P[0][0] + P[1][0]) / 2, (P[0][1] + P[1][1]) / 2];
        label(ap.colliding ? "approach · contact" : "approach", m[0], m[1] + 0.03, ap.colliding ? C.colliding : C.approach, "center");
      }
    } else {
      // Strokes drawn on the other plane kind are not shown here (the preview shows the whole path).
      const here = strokes.filter((s) => settings && s.plane === settings.plane).map((s) => s.pts);
      here.forEach((s) => line(s, C.stroke, 4));
      // Until the preview answers: the approach the robot will take from the hand.
      if (here.length && live && live.hand && strokes[0].plane === (settings && settings.plane)) line([live.hand, here[0][0]], C.approach, 2, [8, 6]);
      for (let i = 1; i < here.length; i++) line([here[i - 1][here[i - 1].length - 1], here[i][0]], C.stroke, 2, [4, 4]);
    }
    if (current) line(current, C.stroke, 4);
    // The hand, with how far it is in front of / behind the plane.
    if (live && live.hand && settings) {
      const [x, y] = toPx(live.hand[0], live.hand[1]);
      ctx.beginPath(); ctx.arc(x, y, 9, 0, 2 * Math.PI); ctx.fillStyle = C.hand; ctx.fill();
      ctx.strokeStyle = live.colliding ? C.colliding : "#333"; ctx.lineWidth = live.colliding ? 4 : 2; ctx.stroke();
      const dd = (live.hand[2] - settings.offset) * 100;
      const where = Math.abs(dd) < 1 ? "on the plane" : `${Math.abs(dd).toFixed(0)} cm ${dd > 0 ? (settings.plane === "vertical" ? "farther" : "above") : (settings.plane === "vertical" ? "nearer" : "below")}`;
      ctx.font = "12px system-ui, sans-serif"; ctx.fillStyle = "#333"; ctx.textAlign = "left";
      ctx.fillText("hand · " + where, x + 12, y + 4);
    }
  }

  // ------------------------------------------------------------------ messages and controls
  function say(text, kind, ms) {
    msg.textContent = text; msg.className = kind || "";
    clearTimeout(msgTimer);
    if (ms) msgTimer = setTimeout(() => { msg.textContent = ""; msg.className = ""; }, ms);
  }
  function showSettings() {
    if (!settings) return;
    document.querySelectorAll("[data-plane]").forEach((b) => b.classList.toggle("on", b.dataset.plane === settings.plane));
    const axis = settings.plane === "vertical" ? "x" : "z";
    $("offset").innerHTML = `${axis} = ${settings.offset.toFixed(2)} m<br><small>${settings.plane === "vertical" ? "depth" : "height"}</small>`;
    $("speed").innerHTML = `${settings.speed.toFixed(2)} m/s<br><small>speed</small>`;
    const [olo, ohi] = settings.limits.offset[settings.plane], [slo, shi] = settings.limits.speed;
    $("off-minus").disabled = settings.offset <= olo + 1e-9; $("off-plus").disabled = settings.offset >= ohi - 1e-9;
    $("spd-minus").disabled = settings.speed <= slo + 1e-9; $("spd-plus").disabled = settings.speed >= shi - 1e-9;
    $("join").textContent = join ? "Join: on" : "Join: off";
    $("join").setAttribute("aria-pressed", String(join));
    $("legend").innerHTML = `<i style="background:${C.clear}"></i>clear<i style="background:${C.colliding}"></i>contact` +
      `<i style="background:${C.approach}"></i>approach from the hand (dashed)` +
      `<i style="background:${C.unreachable}"></i>out of reach / inexact<i style="background:${C.obstacleSection}"></i>obstacle cut` +
      `<i style="background:${C.obstacleSilhouette}"></i>obstacle off the plane · dashed outline: not on this plane`;
  }
  function updateSend() {
    $("send").disabled = !(preview && preview.executable && strokes.length) || !!(live && live.executing);
  }
  async function postJSON(url, body) {
    const r = await fetch(url, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
    let j; try { j = await r.json(); } catch (e) { j = { ok: false, error: `HTTP ${r.status}` }; }
    return j;
  }
  async function changeSettings(change) {
    const j = await postJSON("/api/settings", change).catch((e) => ({ ok: false, error: "the robot server does not answer" }));
    if (!j.ok) { say(j.error, "error", 6000); return; }
    applySettings(j, true);
  }
  function applySettings(s, mine) {
    const changed = !settings || s.version !== settings.version;
    settings = s; showSettings();
    if (changed) {
      // Each pending stroke keeps the plane and depth it was drawn on: preview the path again,
      // projected onto the plane now shown.
      if (strokes.length && !mine) say("The drawing settings were changed on another pad or in the 3D view.", "warn", 5000);
      preview = null; strokesRev++; updateSend();
      loadScene().then(() => { if (strokes.length) schedulePreview(); });
    }
  }
  function step(kind, dir) {
    if (!settings) return;
    if (kind === "offset") {
      const [lo, hi] = settings.limits.offset[settings.plane];
      changeSettings({ offset: Math.round(Math.min(hi, Math.max(lo, settings.offset + dir * 0.02)) * 1000) / 1000 });
    } else {
      const [lo, hi] = settings.limits.speed;
      const v = settings.speed + dir * (settings.speed < 0.1 - 1e-9 || (dir < 0 && settings.speed <= 0.1 + 1e-9) ? 0.01 : 0.05);
      changeSettings({ speed: Math.round(Math.min(hi, Math.max(lo, v)) * 100) / 100 });
    }
  }
  document.querySelectorAll("[data-plane]").forEach((b) => b.addEventListener("click", () => changeSettings({ plane: b.dataset.plane })));
  $("off-minus").addEventListener("click", () => step("offset", -1));
  $("off-plus").addEventListener("click", () => step("offset", +1));
  $("spd-minus").addEventListener("click", () => step("speed", -1));
  $("spd-plus").addEventListener("click", () => step("speed", +1));
  $("join").addEventListener("click", () => { join = !join; showSettings(); say(join ? "Join on: the next strokes are added to this path (dashed links); change the depth between strokes for a 3D path." : "Join off: each stroke is a path of its own.", "", 4000); });
  $("zoom").addEventListener("click", () => { zoomReach = !zoomReach; $("zoom").textContent = zoomReach ? "View: reach" : "View: cell"; layout(); draw(); });
  $("undo").addEventListener("click", () => { strokes.pop(); strokesRev++; preview = null; draw(); if (strokes.length) requestPreview(); updateSend(); say(""); });
  $("clear").addEventListener("click", () => { strokes = []; strokesRev++; preview = null; draw(); updateSend(); say(""); });
  $("stop").addEventListener("click", async () => {
    const j = await postJSON("/api/stop", {}).catch(() => ({ ok: false, error: "the robot server does not answer" }));
    say(j.ok ? "Stopped." : j.error, j.ok ? "ok" : "error", 4000);
  });

  // ------------------------------------------------------------------ strokes
  canvas.addEventListener("pointerdown", (ev) => {
    if (activePointer !== null || !scene) return;
    activePointer = ev.pointerId;
    canvas.setPointerCapture(ev.pointerId);
    if (!join) { strokes = []; }
    strokesRev++;
    preview = null; updateSend();
    current = [fromEvent(ev)];
    draw();
    ev.preventDefault();
  });
  canvas.addEventListener("pointermove", (ev) => {
    if (ev.pointerId !== activePointer || !current) return;
    const evs = ev.getCoalescedEvents ? ev.getCoalescedEvents() : [];
    (evs.length ? evs : [ev]).forEach((e) => current.push(fromEvent(e)));
    draw();
    ev.preventDefault();
  });
  function endStroke(ev) {
    if (ev.pointerId !== activePointer) return;
    activePointer = null;
    strokesRev++;
    if (current && current.length >= 2) {
      strokes.push({ pts: current, uv: current.map(toUV), plane: settings.plane, offset: settings.offset });
    }
    current = null;
    draw();
    if (strokes.length) requestPreview();
  }
  canvas.addEventListener("pointerup", endStroke);
  canvas.addEventListener("pointercancel", endStroke);
  canvas.addEventListener("touchmove", (ev) => ev.preventDefault(), { passive: false });

  function pendingSegments() {
    // One segment per stroke, on its own plane and depth; thinned if there are too many points.
    const total = strokes.reduce((n, s) => n + s.uv.length, 0), k = Math.ceil(total / 5000);
    return strokes.map((s) => ({
      plane: s.plane, offset: s.offset,
      points: k > 1 ? s.uv.filter((_, i) => i % k === 0 || i === s.uv.length - 1) : s.uv,
    }));
  }
  // One preview in flight per pad, and none for settings that are still changing (taps on −/+):
  // a preview costs the server a second or more of CPU.
  let previewTimer = null, previewBusy = false, previewAgain = false;
  function schedulePreview() {
    clearTimeout(previewTimer);
    previewTimer = setTimeout(() => { if (previewBusy) previewAgain = true; else requestPreview(); }, 700);
  }
  async function requestPreview() {
    if (previewBusy) { previewAgain = true; return; }
    previewBusy = true;
    try { await previewOnce(); } finally { previewBusy = false; }
    if (previewAgain) { previewAgain = false; if (strokes.length) requestPreview(); }
  }
  async function previewOnce() {
    const seq = ++previewSeq, rev = strokesRev;
    say("Checking the path (preview)…");
    const j = await postJSON("/api/preview", { segments: pendingSegments() })
      .catch(() => ({ ok: false, error: "the robot server does not answer" }));
    if (seq !== previewSeq || rev !== strokesRev) { previewAgain = true; return; }  // the path changed meanwhile
    if (!j.ok) { preview = null; updateSend(); draw(); say(j.error, "error"); return; }
    preview = j; draw(); updateSend();
    const pct = (x) => `${Math.round(100 * x)} %`;
    const grey = j.unreachable_fraction > 0;
    // Each stretch has its own verdict and its own share of the contact time.
    const st = Object.fromEntries((j.stretches || []).map((x) => [x.kind, x]));
    const ap = st.approach, sk = st.stroke;
    const pairs = (x) => x.collision_pairs.map((p) => p.replace("|", "–")).join(", ");
    const where = [ap && ap.colliding ? `on the approach from the hand (dashed) ${pct(ap.colliding_fraction)}` : null,
      sk && sk.colliding ? `on the stroke ${pct(sk.colliding_fraction)}` : null].filter(Boolean).join(" and ");
    const contact = j.colliding_fraction > 0 ? `contact in red ${where || pct(j.colliding_fraction)} of the time` : "";
    if (!j.executable && j.out_of_reach) say(`Preview: a stretch is out of reach (grey, ${pct(j.unreachable_fraction)} of the path): the robot would refuse it. Draw it closer to the base or higher.`, "error");
    else if (!j.executable) say(`Preview: the arm cannot follow this path (it would be ${Math.round(j.max_error_mm)} mm off; the robot stops at ${Math.round(j.abort_error_mm)} mm). Draw it slower or away from the grey stretch.`, "error");
    else if (grey && contact) say(`Preview: ${contact}; grey stretches are followed less exactly (up to ${Math.round(j.max_error_mm)} mm off). Execute anyway or draw again.`, "warn");
    else if (grey) say(`Preview: grey stretches are followed less exactly (up to ${Math.round(j.max_error_mm)} mm off), no contact. Execute anyway or draw again.`, "warn");
    else if (ap && ap.colliding && sk && !sk.colliding) say(`Preview: the stroke is clear; the approach from the hand to its start (dashed) touches, ${pct(ap.colliding_fraction)} of the time (${pairs(ap)}). Start the stroke at the hand (yellow dot), or execute anyway.`, "warn");
    else if (contact) say(`Preview: ${contact} (${j.collision_pairs.map((p) => p.replace("|", "–")).join(", ")}). Execute anyway or draw again.`, "warn");
    else say(`Preview: clear (${ap ? `approach ${ap.length_m.toFixed(2)} m + stroke ${sk.length_m.toFixed(2)} m` : `${j.length_m.toFixed(2)} m`}, ${j.duration_s.toFixed(1)} s). Press Execute.`, "ok");
  }
  $("send").addEventListener("click", async () => {
    if (!strokes.length) { say("Draw a stroke first.", "error", 4000); return; }
    $("send").disabled = true;
    say("Sending…");
    const j = await postJSON("/api/stroke", { segments: pendingSegments() })
      .catch(() => ({ ok: false, error: "the robot server does not answer" }));
    if (!j.ok) { say(j.error, "error"); updateSend(); return; }
    sentId = j.id; strokes = []; strokesRev++; preview = null; draw();
    say(j.message + " …", "ok");
  });

  // ------------------------------------------------------------------ server state
  async function loadScene() {
    try {
      const r = await fetch("/api/scene", { cache: "no-store" });
      scene = await r.json();
      server = scene.server;
      if (!settings || scene.settings.version >= settings.version) { settings = scene.settings; showSettings(); }
      layout(); draw();
    } catch (e) { /* the poll loop reports the connection */ }
  }
  function finished(t) {
    const pct = (x) => (x == null ? "–" : `${Math.round(100 * x)} %`);
    // With contact, where it was: on the approach from the hand or on the stroke.
    const split = (s) => (s && (t.predicted_colliding_fraction || t.actual_colliding_fraction) ? ` (approach ${pct(s.approach)}, stroke ${pct(s.stroke)})` : "");
    const cmp = t.predicted_colliding_fraction == null ? "" : ` Contact: predicted ${pct(t.predicted_colliding_fraction)}${split(t.predicted_stretches)}, actual ${pct(t.actual_colliding_fraction)}${split(t.actual_stretches)} of the time.`;
    const err = t.error_mean_mm == null ? "" : `, error ${t.error_mean_mm.toFixed(1)} mm mean`;
    say(`${t.label}: ${t.stop_reason}${err}; ${t.collided ? "collided" : "no collision"}.${cmp}`, t.collided || !t.completed ? "warn" : "ok");
  }
  async function poll() {
    let delay = 500;
    try {
      const since = live && live.trajectory && trail.id === live.trajectory.id ? trail.pts.length : 0;
      const r = await fetch(`/api/pad?since=${since}`, { cache: "no-store" });
      if (!r.ok) throw new Error(`HTTP ${r.status}`);
      const s = await r.json();
      if (failures) { banner.hidden = true; say("Reconnected to the robot server.", "ok", 3000); }
      failures = 0;
      if (s.server !== server) { server = s.server; settings = null; trail = { id: null, pts: [], hits: [] }; }
      live = s;
      applySettings(s.settings, false);
      const t = s.trajectory;
      if (t) {
        // A new trajectory starts a new trail; its points are appended only where they continue it
        // (else the next poll asks from the start).
        if (t.id !== trail.id) trail = { id: t.id, pts: [], hits: [] };
        if (t.trail_start === trail.pts.length) trail.pts.push(...t.trail);
        trail.hits = t.hits;
        if (t.id === sentId && t.done) { finished(t); sentId = null; }
        else if (t.id === sentId && t.executing) say(`Executing ${t.label}…`);
      }
      modePill.textContent = s.mode.replace("_", " ") + (s.trained ? "" : " · not trained") + ` · scene ${s.scene}`;
      modePill.dataset.mode = s.mode;
      updateSend(); draw();
      if (s.executing) delay = 200;
    } catch (e) {
      failures += 1;
      banner.hidden = false;
      banner.textContent = `Reconnecting to the robot server… (attempt ${failures})`;
      modePill.textContent = "offline"; modePill.dataset.mode = "offline";
      delay = Math.min(2000, 250 * 2 ** Math.min(failures, 3));
    }
    setTimeout(poll, delay);
  }
  window.pad = { toPx: (a, b) => (view ? toPx(a, b) : null), colors: C, state: () => ({ scene, settings, live, preview, strokes, trail }) };
  window.addEventListener("resize", resize);
  // The bar and the message line change height (wrapping): keep the canvas' backing store in step.
  if (window.ResizeObserver) new ResizeObserver(() => resize()).observe(canvas);
  resize();
  loadScene().then(resize);
  poll();
})();
