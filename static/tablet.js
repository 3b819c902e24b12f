// flexirob drawing pad: freehand strokes with mouse, pen or touch (Pointer Events), mapped to
// [0, 1]² of the chosen drawing plane (u right, v up) and sent to POST /api/stroke.
"use strict";
(function () {
  const canvas = document.getElementById("pad");
  const ctx = canvas.getContext("2d");
  const planeSel = document.getElementById("plane");
  const speedIn = document.getElementById("speed");
  const msg = document.getElementById("msg");
  const modePill = document.getElementById("mode");
  if (new URLSearchParams(location.search).has("embedded")) document.body.classList.add("embedded");

  let planes = { vertical: { width: 0.9, height: 0.15 }, horizontal: { width: 0.9, height: 0.15 } };
  let strokes = [];      // finished strokes, each a list of [u, v]
  let current = null;    // the stroke being drawn
  let activePointer = null;

  function area() {      // the drawing rectangle (plane aspect), fitted into the canvas, in CSS px
    const w = canvas.clientWidth, h = canvas.clientHeight, p = planes[planeSel.value] || { width: 1, height: 1 };
    const aspect = p.width / p.height, pad = 12;
    let aw = w - 2 * pad, ah = aw / aspect;
    if (ah > h - 2 * pad) { ah = h - 2 * pad; aw = ah * aspect; }
    return { x: (w - aw) / 2, y: (h - ah) / 2, w: aw, h: ah };
  }
  function toUV(ev) {
    const r = canvas.getBoundingClientRect(), a = area();
    const u = (ev.clientX - r.left - a.x) / a.w, v = 1 - (ev.clientY - r.top - a.y) / a.h;
    return [Math.min(1, Math.max(0, u)), Math.min(1, Math.max(0, v))];
  }
  function toPx(p) { const a = area(); return [a.x + p[0] * a.w, a.y + (1 - p[1]) * a.h]; }

  function resize() {
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(canvas.clientWidth * dpr);
    canvas.height = Math.round(canvas.clientHeight * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    draw();
  }
  function drawStroke(s, color) {
    if (s.length < 1) return;
    ctx.strokeStyle = color; ctx.lineWidth = 3; ctx.lineCap = "round"; ctx.lineJoin = "round";
    ctx.beginPath();
    s.forEach((p, i) => { const q = toPx(p); if (i === 0) ctx.moveTo(q[0], q[1]); else ctx.lineTo(q[0], q[1]); });
    ctx.stroke();
  }
  function draw() {
    const a = area();
    ctx.clearRect(0, 0, canvas.clientWidth, canvas.clientHeight);
    ctx.fillStyle = "#fff"; ctx.fillRect(a.x, a.y, a.w, a.h);
    ctx.strokeStyle = "#f39c12"; ctx.lineWidth = 2; ctx.strokeRect(a.x, a.y, a.w, a.h);
    strokes.forEach((s) => drawStroke(s, "#2c3e50"));
    if (current) drawStroke(current, "#e67e22");
  }
  function say(text, kind) { msg.textContent = text; msg.className = kind || ""; }

  canvas.addEventListener("pointerdown", (ev) => {
    if (activePointer !== null) return;
    activePointer = ev.pointerId;
    canvas.setPointerCapture(ev.pointerId);
    current = [toUV(ev)];
    draw();
    ev.preventDefault();
  });
  canvas.addEventListener("pointermove", (ev) => {
    if (ev.pointerId !== activePointer || !current) return;
    const evs = ev.getCoalescedEvents ? ev.getCoalescedEvents() : [ev];
    (evs.length ? evs : [ev]).forEach((e) => current.push(toUV(e)));
    draw();
    ev.preventDefault();
  });
  function endStroke(ev) {
    if (ev.pointerId !== activePointer) return;
    activePointer = null;
    if (current && current.length >= 2) strokes.push(current);
    current = null;
    draw();
    say(strokes.length ? `${strokes.length} stroke(s) — press Send` : "");
  }
  canvas.addEventListener("pointerup", endStroke);
  canvas.addEventListener("pointercancel", endStroke);

  document.getElementById("undo").addEventListener("click", () => { strokes.pop(); draw(); say(""); });
  document.getElementById("clear").addEventListener("click", () => { strokes = []; draw(); say(""); });
  planeSel.addEventListener("change", () => { strokes = []; draw(); });
  document.getElementById("send").addEventListener("click", async () => {
    const points = [].concat(...strokes);
    if (points.length < 2) { say("Draw a stroke first.", "error"); return; }
    say("Sending…");
    try {
      const r = await fetch("/api/stroke", {
        method: "POST", headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ points: points, plane: planeSel.value, speed: parseFloat(speedIn.value) }),
      });
      const j = await r.json();
      if (j.ok) { say(j.message, "ok"); strokes = []; draw(); } else say(j.error, "error");
    } catch (e) { say("The robot server does not answer: " + e, "error"); }
  });

  async function poll() {
    try {
      const r = await fetch("/api/status", { cache: "no-store" });
      const s = await r.json();
      planes = s.planes || planes;
      const err = s.live_error_mm == null ? "" : ` · ${s.live_error_mm.toFixed(1)} mm`;
      modePill.textContent = s.mode.replace("_", " ") + err + (s.trained ? "" : " · not trained");
      modePill.dataset.mode = s.mode;
    } catch (e) { modePill.textContent = "offline"; }
  }
  window.addEventListener("resize", resize);
  resize();
  poll().then(resize);
  setInterval(poll, 500);
})();
