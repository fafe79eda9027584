// vgt viewer: a small hand-written canvas renderer (perspective, painter's sort).
// Data comes from the JSON block #vgt-data written by vgt.viz.viewer; nothing is
// loaded from the network. Drag to orbit, wheel to zoom, double-click to reset.
(function () {
  "use strict";
  const data = JSON.parse(document.getElementById("vgt-data").textContent);
  const canvas = document.getElementById("view");
  const ctx = canvas.getContext("2d");
  const slider = document.getElementById("slider");
  const button = document.getElementById("play");
  const label = document.getElementById("time");
  const info = document.getElementById("info");

  const KIND_COLORS = data.kind_colors;
  const frames = data.frames;          // F x m x 6 (x0 y0 z0 x1 y1 z1)
  const times = data.times;            // F
  const duration = times[times.length - 1];
  const kinds = data.kinds;            // m indices into data.kind_names
  const nFrames = frames.length;

  // ------------------------------------------------------------ legend
  const legend = document.getElementById("legend");
  const rows = data.kind_names.map(
    (k, i) => `<div><span style="background:${KIND_COLORS[i]}"></span>${k}</div>`);
  if (data.obstacles.length) rows.push('<div><span style="background:#c0392b"></span>obstacle</div>');
  if (data.target) rows.push('<div><span style="background:#8e44ad"></span>target</div>');
  if (data.tip_path.length > 1) rows.push('<div><span style="background:#16a085"></span>tip path</div>');
  legend.innerHTML = rows.join("");

  // ------------------------------------------------------------ vector helpers
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
  const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => Math.sqrt(dot(a, a));
  const unit = (a) => mul(a, 1 / (norm(a) || 1));
  const perp = (u) => unit(cross(u, Math.abs(u[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0]));

  // ------------------------------------------------------------ static geometry (world)
  const OB_LINE = "rgba(192,57,43,0.55)";
  const OB_FILL = "rgba(192,57,43,0.10)";
  const statics = [];  // {kind: "line"|"poly"|"disc", ...}
  function ring(c, e1, e2, r, n, from, to) {
    const pts = [];
    for (let i = 0; i <= n; i++) {
      const a = from + (to - from) * i / n;
      pts.push(add(c, add(mul(e1, r * Math.cos(a)), mul(e2, r * Math.sin(a)))));
    }
    return pts;
  }
  function polyline(pts, color, width) {
    for (let i = 0; i + 1 < pts.length; i++) statics.push({ kind: "line", a: pts[i], b: pts[i + 1], color, width });
  }
  for (const ob of data.obstacles) {
    if (ob.type === "sphere") {
      const c = ob.center, r = ob.radius;
      statics.push({ kind: "disc", c, r, fill: OB_FILL });
      for (let k = 1; k < 6; k++) {
        const lat = -Math.PI / 2 + Math.PI * k / 6;
        polyline(ring(add(c, [0, 0, r * Math.sin(lat)]), [1, 0, 0], [0, 1, 0], r * Math.cos(lat), 36, 0, 2 * Math.PI), OB_LINE, 1);
      }
      for (let k = 0; k < 6; k++) {
        const lon = Math.PI * k / 6;
        polyline(ring(c, [Math.cos(lon), Math.sin(lon), 0], [0, 0, 1], r, 36, 0, 2 * Math.PI), OB_LINE, 1);
      }
    } else if (ob.type === "capsule") {
      const a = ob.a, b = ob.b, r = ob.radius;
      const axis = sub(b, a), len = norm(axis);
      const u = len > 0 ? mul(axis, 1 / len) : [0, 0, 1];
      const e1 = perp(u), e2 = cross(u, e1);
      statics.push({ kind: "disc", c: a, r, fill: OB_FILL });
      statics.push({ kind: "disc", c: b, r, fill: OB_FILL });
      for (let k = 0; k <= 4; k++) polyline(ring(add(a, mul(axis, k / 4)), e1, e2, r, 36, 0, 2 * Math.PI), OB_LINE, 1);
      for (let k = 0; k < 8; k++) {
        const ang = Math.PI * k / 4;
        const d = add(mul(e1, Math.cos(ang)), mul(e2, Math.sin(ang)));
        polyline([add(a, mul(d, r)), add(b, mul(d, r))], OB_LINE, 1);
        polyline(ring(b, d, u, r, 12, 0, Math.PI / 2), OB_LINE, 1);
        polyline(ring(a, d, mul(u, -1), r, 12, 0, Math.PI / 2), OB_LINE, 1);
      }
    } else if (ob.type === "box") {
      const R = ob.rotation, h = ob.half_extents, c = ob.center;
      const corner = (sx, sy, sz) => {
        const l = [sx * h[0], sy * h[1], sz * h[2]];
        return add(c, [dot(R[0], l), dot(R[1], l), dot(R[2], l)]);
      };
      const P = [];
      for (const sx of [-1, 1]) for (const sy of [-1, 1]) for (const sz of [-1, 1]) P.push(corner(sx, sy, sz));
      const faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]];
      for (const f of faces) {
        statics.push({ kind: "poly", pts: f.map((i) => P[i]), fill: OB_FILL });
        polyline([...f.map((i) => P[i]), P[f[0]]], OB_LINE, 1);
      }
    }
  }
  if (data.tip_path.length > 1) polyline(data.tip_path, "#16a085", 2);
  if (data.target) {
    const t = data.target, s = data.scale * 0.03;
    polyline([add(t, [-s, 0, 0]), add(t, [s, 0, 0])], "#8e44ad", 2.5);
    polyline([add(t, [0, -s, 0]), add(t, [0, s, 0])], "#8e44ad", 2.5);
    polyline([add(t, [0, 0, -s]), add(t, [0, 0, s])], "#8e44ad", 2.5);
    statics.push({ kind: "dot", c: t, r: 5, fill: "#8e44ad" });
  }
  const axLen = data.scale * 0.12;
  polyline([[0, 0, 0], [axLen, 0, 0]], "#e74c3c", 2);
  polyline([[0, 0, 0], [0, axLen, 0]], "#27ae60", 2);
  polyline([[0, 0, 0], [0, 0, axLen]], "#2980b9", 2);

  // ------------------------------------------------------------ camera
  const cam = { yaw: 0, pitch: 0, dist: 1, center: data.center };
  function resetCamera() {
    cam.yaw = -1.1; cam.pitch = 0.45; cam.dist = data.scale * 1.35; cam.center = data.center.slice();
  }
  resetCamera();
  let W = 1, H = 1, focal = 1;
  let basis = null;
  function updateBasis() {
    const cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
    const back = [cp * Math.cos(cam.yaw), cp * Math.sin(cam.yaw), sp];
    const eye = add(cam.center, mul(back, cam.dist));
    const fwd = mul(back, -1);
    const right = unit(cross(fwd, [0, 0, 1]));
    const up = cross(right, fwd);
    basis = { eye, fwd, right, up };
  }
  function project(p) {
    const r = sub(p, basis.eye);
    const z = Math.max(dot(r, basis.fwd), 1e-6 * cam.dist);
    return [W / 2 + focal * dot(r, basis.right) / z, H / 2 - focal * dot(r, basis.up) / z, z];
  }

  // ------------------------------------------------------------ drawing
  let current = 0;   // time (s)
  let playing = false;
  let drawCount = 0;
  function frameIndex(t) {
    let lo = 0, hi = nFrames - 1;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (times[mid] <= t) lo = mid; else hi = mid - 1; }
    return lo;
  }
  function resize() {
    const dpr = window.devicePixelRatio || 1;
    const rect = canvas.getBoundingClientRect();
    W = Math.max(1, rect.width); H = Math.max(1, rect.height);
    canvas.width = Math.round(W * dpr); canvas.height = Math.round(H * dpr);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    focal = 0.9 * Math.min(W, H);
  }
  function draw() {
    updateBasis();
    ctx.fillStyle = "#f7f7f5";
    ctx.fillRect(0, 0, W, H);
    const items = [];
    for (const s of statics) {
      if (s.kind === "line") {
        const a = project(s.a), b = project(s.b);
        items.push({ z: 0.5 * (a[2] + b[2]), a, b, color: s.color, width: s.width, kind: "line" });
      } else if (s.kind === "poly") {
        const pts = s.pts.map(project);
        items.push({ z: pts.reduce((acc, p) => acc + p[2], 0) / pts.length, pts, fill: s.fill, kind: "poly" });
      } else {
        const c = project(s.c);
        const r = s.kind === "disc" ? focal * s.r / c[2] : s.r;
        items.push({ z: c[2] + (s.kind === "disc" ? s.r : 0), c, r, fill: s.fill, kind: "disc" });
      }
    }
    const i = frameIndex(current);
    const fr = frames[i];
    for (let k = 0; k < fr.length; k++) {
      const m = fr[k];
      const a = project([m[0], m[1], m[2]]), b = project([m[3], m[4], m[5]]);
      items.push({ z: 0.5 * (a[2] + b[2]), a, b, color: KIND_COLORS[kinds[k]], width: kinds[k] === 2 ? 3 : 2, kind: "line" });
    }
    items.sort((p, q) => q.z - p.z);
    ctx.lineCap = "round";
    for (const it of items) {
      if (it.kind === "line") {
        ctx.strokeStyle = it.color; ctx.lineWidth = it.width;
        ctx.beginPath(); ctx.moveTo(it.a[0], it.a[1]); ctx.lineTo(it.b[0], it.b[1]); ctx.stroke();
      } else if (it.kind === "poly") {
        ctx.fillStyle = it.fill; ctx.beginPath();
        it.pts.forEach((p, j) => (j ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1])));
        ctx.closePath(); ctx.fill();
      } else {
        ctx.fillStyle = it.fill; ctx.beginPath(); ctx.arc(it.c[0], it.c[1], Math.max(it.r, 0.5), 0, 2 * Math.PI); ctx.fill();
      }
    }
    slider.value = String(duration > 0 ? Math.round(1000 * current / duration) : 0);
    label.textContent = `t = ${current.toFixed(2)} s / ${duration.toFixed(2)} s`;
    const c = data.clearance[i];
    const tip = data.tip[i];
    info.textContent = `frame ${i + 1}/${nFrames}\ntip (${tip.map((v) => v.toFixed(1)).join(", ")})` +
      (c === null ? "" : `\nclearance ${c.toFixed(2)}`);
    drawCount++;
  }

  // ------------------------------------------------------------ playback
  let last = null;
  function tick(now) {
    if (playing) {
      if (last !== null) current += (now - last) / 1000;
      last = now;
      if (current >= duration) { current = duration; setPlaying(false); }
      draw();
    }
    requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    if (on && current >= duration) current = 0;
    playing = on && duration > 0; last = null;
    button.textContent = playing ? "Pause" : "Play";
  }
  function setTime(t) { current = Math.min(Math.max(t, 0), duration); draw(); }
  button.addEventListener("click", () => { setPlaying(!playing); draw(); });
  slider.addEventListener("input", () => { setPlaying(false); setTime(duration * Number(slider.value) / 1000); });

  // ------------------------------------------------------------ orbit and zoom
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); canvas.style.cursor = "grabbing"; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    cam.yaw -= 0.008 * (e.clientX - drag[0]);
    cam.pitch = Math.max(-1.5, Math.min(1.5, cam.pitch + 0.008 * (e.clientY - drag[1])));
    drag = [e.clientX, e.clientY];
    draw();
  });
  const endDrag = () => { drag = null; canvas.style.cursor = "grab"; };
  canvas.addEventListener("pointerup", endDrag);
  canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("wheel", (e) => { e.preventDefault(); cam.dist *= Math.exp(0.001 * e.deltaY); draw(); }, { passive: false });
  canvas.addEventListener("dblclick", () => { resetCamera(); draw(); });
  window.addEventListener("resize", () => { resize(); draw(); });

  window.vgtViewer = {
    setTime, play: () => setPlaying(true), pause: () => setPlaying(false),
    get time() { return current; }, get playing() { return playing; },
    get draws() { return drawCount; }, duration, frames: nFrames,
  };
  resize();
  draw();
  requestAnimationFrame(tick);
  if (data.autoplay && duration > 0) setPlaying(true);
})();
