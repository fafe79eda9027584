// vgt viewer: draws the data block #vgt-data (written by vgt.viz.viewer) with three.js
// (vendored as the global VGT_THREE, see vendor/README.md). Nothing is loaded from the
// network. Left drag orbits, right drag (or shift + drag) pans, the wheel zooms,
// double-click resets the view; Play and the slider drive the time.
(function () {
  "use strict";
  const T = window.VGT_THREE;
  const data = JSON.parse(document.getElementById("vgt-data").textContent);
  const $ = (id) => document.getElementById(id);
  const wrap = $("wrap"), slider = $("slider"), button = $("play"), label = $("time"), info = $("info");

  // ------------------------------------------------------------ decoded arrays
  function f32(b64) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Float32Array(bytes.buffer);
  }
  function u8(b64) {
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return bytes;
  }
  const times = data.times;                 // F
  const nFrames = times.length;
  const nPoints = data.n_points;            // truss nodes per frame
  const framePts = f32(data.points_b64);    // F * nPoints * 3
  const edges = data.edges;                 // m x 2 point indices
  const kinds = data.kinds;                 // m indices into kind_names
  const duration = times[nFrames - 1];
  const scale = data.scale;

  // ------------------------------------------------------------ renderer, scene, camera
  let renderer;
  try {
    renderer = new T.WebGLRenderer({ canvas: $("view"), antialias: true, preserveDrawingBuffer: true });
  } catch (err) {
    wrap.innerHTML = '<p class="nogl">This viewer needs WebGL, which this browser does not provide.</p>';
    return;
  }
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.outputColorSpace = T.SRGBColorSpace;
  renderer.setClearColor(0xf4f5f7, 1);

  const scene = new T.Scene();
  const camera = new T.PerspectiveCamera(35, 1, scale * 1e-3, scale * 50);
  camera.up.set(0, 0, 1);  // the world z axis points up on screen
  scene.add(camera);
  scene.add(new T.HemisphereLight(0xffffff, 0x8d8d8d, 1.6));
  const key = new T.DirectionalLight(0xffffff, 2.2);
  key.position.set(0.4, 0.6, 1);   // in camera space: from above, right, behind the viewer
  camera.add(key);
  camera.add(key.target);

  const center = new T.Vector3(...data.center);
  const controls = new T.OrbitControls(camera, renderer.domElement);
  controls.enableDamping = false;
  controls.screenSpacePanning = true;
  function resetCamera() {
    const dir = new T.Vector3(0.55, -1.35, 0.75).normalize();
    camera.position.copy(center).addScaledVector(dir, scale * 1.7);
    controls.target.copy(center);
    controls.update();
  }

  // ------------------------------------------------------------ static things
  const unitZ = new T.Vector3(0, 1, 0);  // three's cylinders and capsules run along y
  const tmpM = new T.Matrix4(), tmpQ = new T.Quaternion(), tmpA = new T.Vector3(),
    tmpB = new T.Vector3(), tmpC = new T.Vector3(), tmpD = new T.Vector3(), tmpS = new T.Vector3();

  const obstacleMat = new T.MeshStandardMaterial({
    color: 0xc0392b, roughness: 0.55, metalness: 0.0, transparent: true, opacity: 0.72,
    depthWrite: false,
  });
  const obstacles = new T.Group();
  for (const ob of data.obstacles) {
    let mesh;
    if (ob.type === "sphere") {
      mesh = new T.Mesh(new T.SphereGeometry(ob.radius, 48, 32), obstacleMat);
      mesh.position.set(...ob.center);
    } else if (ob.type === "capsule") {
      tmpA.set(...ob.a); tmpB.set(...ob.b);
      tmpD.subVectors(tmpB, tmpA);
      const len = tmpD.length();
      mesh = new T.Mesh(new T.CapsuleGeometry(ob.radius, len, 12, 32), obstacleMat);
      mesh.position.addVectors(tmpA, tmpB).multiplyScalar(0.5);
      if (len > 0) mesh.quaternion.setFromUnitVectors(unitZ, tmpD.normalize());
    } else if (ob.type === "box") {
      const h = ob.half_extents, R = ob.rotation;
      mesh = new T.Mesh(new T.BoxGeometry(2 * h[0], 2 * h[1], 2 * h[2]), obstacleMat);
      tmpM.set(R[0][0], R[0][1], R[0][2], ob.center[0],
               R[1][0], R[1][1], R[1][2], ob.center[1],
               R[2][0], R[2][1], R[2][2], ob.center[2],
               0, 0, 0, 1);
      mesh.matrixAutoUpdate = false;
      mesh.matrix.copy(tmpM);
    } else {
      continue;
    }
    mesh.renderOrder = 2;
    obstacles.add(mesh);
  }
  scene.add(obstacles);

  // a polyline as shaded tubes (WebGL lines are one pixel wide); dashed: every other piece
  const tubeGeo = new T.CylinderGeometry(1, 1, 1, 10, 1, false);
  function setSegment(mesh, k, a, b, r) {
    tmpD.subVectors(b, a);
    const len = tmpD.length();
    tmpQ.setFromUnitVectors(unitZ, len > 0 ? tmpD.divideScalar(len) : unitZ);
    tmpS.set(r, Math.max(len, 1e-9), r);
    mesh.setMatrixAt(k, tmpM.compose(tmpC.addVectors(a, b).multiplyScalar(0.5), tmpQ, tmpS));
  }
  function tube(pts, color, r, dash) {
    const pieces = [];
    let count = 0;
    for (let i = 0; i + 1 < pts.length; i++) {
      const a = new T.Vector3(...pts[i]), b = new T.Vector3(...pts[i + 1]);
      const n = dash ? Math.max(1, Math.round(a.distanceTo(b) / dash)) : 1;
      for (let k = 0; k < n; k++, count++) {
        if (!dash || count % 2 === 0) pieces.push([a.clone().lerp(b, k / n), a.clone().lerp(b, (k + 1) / n)]);
      }
    }
    const mesh = new T.InstancedMesh(tubeGeo, new T.MeshStandardMaterial({ color, roughness: 0.5 }),
      Math.max(pieces.length, 1));
    mesh.count = pieces.length;
    pieces.forEach(([a, b], k) => setSegment(mesh, k, a, b, r));
    mesh.computeBoundingSphere();
    scene.add(mesh);
    return mesh;
  }
  const pathRadius = Math.max(0.6 * data.member_radius, 0.0012 * scale);
  if (data.reference_path && data.reference_path.length > 1)
    tube(data.reference_path, 0x6c3483, pathRadius, scale * 0.015);
  if (data.tip_path.length > 1) tube(data.tip_path, 0x0e8a74, pathRadius, 0);

  if (data.target) {
    const m = new T.Mesh(new T.SphereGeometry(scale * 0.008, 20, 14),
      new T.MeshStandardMaterial({ color: 0x8e44ad, roughness: 0.4 }));
    m.position.set(...data.target);
    scene.add(m);
    const s = scale * 0.03, t = data.target;
    const g = new T.BufferGeometry();
    g.setAttribute("position", new T.Float32BufferAttribute([
      t[0] - s, t[1], t[2], t[0] + s, t[1], t[2], t[0], t[1] - s, t[2], t[0], t[1] + s, t[2],
      t[0], t[1], t[2] - s, t[0], t[1], t[2] + s], 3));
    scene.add(new T.LineSegments(g, new T.LineBasicMaterial({ color: 0x8e44ad })));
  }

  // workspace map: one shaded dot per target, coloured by status
  if (data.workspace) {
    const w = data.workspace;
    const pos = f32(w.points_b64), st = u8(w.status_b64);
    const dot = new T.SphereGeometry(w.dot_radius > 0 ? w.dot_radius : scale * 0.008, 10, 8);
    const mat = new T.MeshStandardMaterial({ roughness: 0.6 });
    const dots = new T.InstancedMesh(dot, mat, st.length);
    const col = new T.Color();
    for (let i = 0; i < st.length; i++) {
      tmpM.makeTranslation(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
      dots.setMatrixAt(i, tmpM);
      dots.setColorAt(i, col.set(w.status_colors[st[i]]));
    }
    scene.add(dots);
  }

  // ground grid in the plane z = lowest point, and the world axes at the origin
  const grid = new T.GridHelper(scale * 2, 20, 0xb8bcc4, 0xdadde2);
  grid.rotation.x = Math.PI / 2;
  grid.position.set(center.x, center.y, data.floor);
  scene.add(grid);
  const axes = new T.AxesHelper(scale * 0.12);
  scene.add(axes);

  // ------------------------------------------------------------ the truss: one instance per member
  const radius = data.member_radius;
  const memberGeo = new T.CylinderGeometry(1, 1, 1, 14, 1, false);
  const memberMat = new T.MeshStandardMaterial({ roughness: 0.45, metalness: 0.15 });
  const members = new T.InstancedMesh(memberGeo, memberMat, edges.length);
  members.instanceMatrix.setUsage(T.DynamicDrawUsage);
  const col = new T.Color();
  for (let k = 0; k < edges.length; k++) members.setColorAt(k, col.set(data.kind_colors[kinds[k]]));
  scene.add(members);
  const jointGeo = new T.SphereGeometry(1, 14, 10);
  const joints = new T.InstancedMesh(jointGeo,
    new T.MeshStandardMaterial({ color: 0x4d5656, roughness: 0.5 }), nPoints);
  joints.instanceMatrix.setUsage(T.DynamicDrawUsage);
  scene.add(joints);

  function placeTruss(f) {
    const off = f * nPoints * 3;
    for (let k = 0; k < edges.length; k++) {
      const i = off + 3 * edges[k][0], j = off + 3 * edges[k][1];
      tmpA.set(framePts[i], framePts[i + 1], framePts[i + 2]);
      tmpB.set(framePts[j], framePts[j + 1], framePts[j + 2]);
      setSegment(members, k, tmpA, tmpB, radius * (kinds[k] === data.actuator_kind ? 1.45 : 1));
    }
    members.instanceMatrix.needsUpdate = true;
    members.computeBoundingSphere();
    tmpQ.identity();
    tmpS.setScalar(radius * 1.7);
    for (let p = 0; p < nPoints; p++) {
      const i = off + 3 * p;
      tmpA.set(framePts[i], framePts[i + 1], framePts[i + 2]);
      joints.setMatrixAt(p, tmpM.compose(tmpA, tmpQ, tmpS));
    }
    joints.instanceMatrix.needsUpdate = true;
    joints.computeBoundingSphere();
  }

  // ------------------------------------------------------------ legend
  const swatch = (c, name, extra) =>
    `<div><span class="sw" style="background:${c}"></span>${name}${extra ? ` <em>${extra}</em>` : ""}</div>`;
  const rows = data.kind_names.map((k, i) => swatch(data.kind_colors[i], k));
  if (data.obstacles.length) rows.push(swatch("#c0392b", "obstacle"));
  if (data.target) rows.push(swatch("#8e44ad", "target"));
  if (data.tip_path.length > 1) rows.push(swatch("#0e8a74", "tip path"));
  if (data.reference_path && data.reference_path.length > 1) rows.push(swatch("#6c3483", "path to follow (dashed)"));
  if (data.workspace) {
    const w = data.workspace;
    w.status_names.forEach((s, i) => rows.push(swatch(w.status_colors[i], s, w.counts[i])));
  }
  $("legend").innerHTML = `<div class="mode">${data.mode}</div>` + rows.join("");

  // ------------------------------------------------------------ time and drawing
  let current = 0, playing = false, drawCount = 0, shown = -1, dirty = true;
  function frameIndex(t) {
    let lo = 0, hi = nFrames - 1;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (times[mid] <= t) lo = mid; else hi = mid - 1; }
    return lo;
  }
  function showFrame(i) {
    if (i !== shown) { placeTruss(i); shown = i; }
    slider.value = String(duration > 0 ? Math.round(1000 * current / duration) : 0);
    label.textContent = `t = ${current.toFixed(2)} s / ${duration.toFixed(2)} s`;
    const c = data.clearance[i], tip = data.tip[i];
    let text = `frame ${i + 1}/${nFrames}\ntip (${tip.map((v) => v.toFixed(1)).join(", ")})`;
    if (c !== null) text += `\nclearance ${c.toFixed(2)}`;
    if (data.workspace) text += `\n${data.workspace.n} targets`;
    info.textContent = text;
    info.classList.toggle("bad", c !== null && c < data.required_clearance);
  }
  function resize() {
    const w = Math.max(1, wrap.clientWidth), h = Math.max(1, wrap.clientHeight);
    renderer.setSize(w, h, true);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    dirty = true;
  }
  function draw() {
    showFrame(frameIndex(current));
    renderer.render(scene, camera);
    drawCount++;
    dirty = false;
  }

  // ------------------------------------------------------------ playback
  let last = null;
  function tick(now) {
    if (playing) {
      if (last !== null) current += (now - last) / 1000;
      last = now;
      if (current >= duration) { current = duration; setPlaying(false); }
      dirty = true;
    }
    if (dirty) draw();
    requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    if (on && current >= duration) current = 0;
    playing = on && duration > 0;
    last = null;
    button.textContent = playing ? "Pause" : "Play";
    button.disabled = slider.disabled = duration <= 0;
  }
  function setTime(t) { current = Math.min(Math.max(t, 0), duration); draw(); }
  button.addEventListener("click", () => { setPlaying(!playing); dirty = true; });
  slider.addEventListener("input", () => { setPlaying(false); setTime(duration * Number(slider.value) / 1000); });
  controls.addEventListener("change", () => { dirty = true; });
  renderer.domElement.addEventListener("dblclick", () => { resetCamera(); dirty = true; });
  window.addEventListener("resize", resize);

  window.vgtViewer = {
    setTime, draw, play: () => setPlaying(true), pause: () => setPlaying(false),
    get time() { return current; }, get playing() { return playing; },
    get draws() { return drawCount; }, duration, frames: nFrames, mode: data.mode,
    members: edges.length, obstacles: obstacles.children.length,
    get triangles() { return renderer.info.render.triangles; },
    get camera() { return { position: camera.position.toArray(), target: controls.target.toArray() }; },
  };
  resize();
  resetCamera();
  setPlaying(false);
  draw();
  requestAnimationFrame(tick);
  if (data.autoplay && duration > 0) setPlaying(true);
})();
