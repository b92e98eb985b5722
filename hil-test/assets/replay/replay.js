// The 3D replay of one scenario run: the arm's URDF collision primitives at the measured
// link poses (computed by the harness from the plant's URDF chain), the table, pedestal and
// obstacles, the reference and measured tool paths, contacts and the smallest clearance.
//
// Query parameters (for links and for the browser test): t=SECONDS shows that time paused,
// view=front|side|top|iso, eye=x,y,z and target=x,y,z (world, m) and fov=DEG set the camera,
// size=WxH the view's size in pixels, speed=FACTOR the playback rate, play=1 starts playing, full=1 gives the whole window to the
// view (the page's stylesheet reads it from the body's class).
"use strict";

(function () {
  const errors = [];
  const statusEl = document.getElementById("replay-status");
  function report(kind, text) {
    errors.push(kind + ": " + text);
    publish();
  }
  window.addEventListener("error", (e) => report("error", e.message));
  window.addEventListener("unhandledrejection", (e) => report("rejection", String(e.reason)));
  const consoleError = console.error.bind(console);
  console.error = (...args) => {
    report("console", args.map(String).join(" "));
    consoleError(...args);
  };

  // Colours the browser test classifies pixels by: keep them distinct.
  const COLOURS = {
    background: 0xf4f6f8,
    arm: 0xe07b00,
    base: 0x8a8a8a,
    table: 0xc9bfae,
    pedestal: 0x6f6f6f,
    obstacle: 0x4f7cc4,
    part: 0x3aa655,
    contact: 0xff00ff,
    clearance: 0x00a86b,
    reference: 0x333333,
    measured: 0x1f77b4,
  };
  const VIEWS = {
    front: { eye: [1.25, 0.0, 0.25], target: [0.15, 0.0, 0.15] },
    side: { eye: [0.15, -1.2, 0.25], target: [0.15, 0.0, 0.15] },
    top: { eye: [0.1501, 0.0, 1.4], target: [0.15, 0.0, 0.0] },
    iso: { eye: [0.62, -0.62, 0.5], target: [0.12, 0.0, 0.12] },
  };

  const data = JSON.parse(document.getElementById("replay-data").textContent);
  const params = new URLSearchParams(window.location.search);
  const frames = data.frames;
  const n = frames.t.length;

  if (params.get("full") === "1") document.body.classList.add("full");
  const host = document.getElementById("replay-view");
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setClearColor(COLOURS.background);
  host.appendChild(renderer.domElement);

  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(Number(params.get("fov")) || 40, 1, 0.01, 20);
  camera.up.set(0, 0, 1);
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.addEventListener("change", render);

  scene.add(new THREE.AmbientLight(0xffffff, 1.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(0.6, -0.8, 1.5);
  scene.add(sun);

  function material(colour) {
    return new THREE.MeshLambertMaterial({ color: colour });
  }
  function meshOf(shape, colour) {
    let g;
    if (shape.type === "box") {
      const h = shape.half_extents;
      g = new THREE.BoxGeometry(2 * h[0], 2 * h[1], 2 * h[2]);
    } else if (shape.type === "cylinder") {
      g = new THREE.CylinderGeometry(shape.radius, shape.radius, 2 * shape.half_height, 32);
      // three's cylinders stand along y; URDF's and the plant's along z.
      g.rotateX(Math.PI / 2);
    } else {
      g = new THREE.SphereGeometry(shape.radius, 24, 16);
    }
    return new THREE.Mesh(g, material(colour));
  }
  function place(object, p, q) {
    object.position.set(p[0], p[1], p[2]);
    object.quaternion.set(q[0], q[1], q[2], q[3]);
  }

  // The environment, world frame (table top at z = 0).
  const env = data.environment;
  if (env.table) {
    const t = env.table;
    const top = meshOf(
      { type: "box", half_extents: [t.half_extents[0], t.half_extents[1], t.thickness / 2] },
      COLOURS.table,
    );
    top.position.set(t.centre[0], t.centre[1], -t.thickness / 2);
    scene.add(top);
  }
  if (env.pedestal_height > 0) {
    const p = meshOf(
      { type: "cylinder", radius: env.pedestal_radius, half_height: env.pedestal_height / 2 },
      COLOURS.pedestal,
    );
    p.position.set(0, 0, env.pedestal_height / 2);
    scene.add(p);
  }
  for (const o of env.obstacles) {
    const m = meshOf(o.shape, COLOURS.obstacle);
    place(m, o.position, o.quaternion);
    scene.add(m);
  }
  const grid = new THREE.GridHelper(1.0, 20, 0xb0b0b0, 0xd8d8d8);
  grid.rotateX(Math.PI / 2);
  grid.position.z = env.table ? 0.0005 : -0.0005;
  scene.add(grid);

  // The arm: one group per link, its primitives at their URDF origins.
  const links = data.links.map((l) => {
    const group = new THREE.Group();
    for (const s of l.shapes) {
      const colour = l.name === "base_link" ? COLOURS.base
        : l.name.startsWith("part/") ? COLOURS.part : COLOURS.arm;
      const m = meshOf(s.shape, colour);
      place(m, s.position, s.quaternion);
      group.add(m);
    }
    scene.add(group);
    return group;
  });

  function lineOf(points, mat) {
    const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.Float32BufferAttribute(points.flat(), 3));
    const line = new THREE.Line(g, mat);
    line.computeLineDistances();
    return line;
  }
  if (data.paths.reference.length > 1) {
    scene.add(
      lineOf(
        data.paths.reference,
        new THREE.LineDashedMaterial({ color: COLOURS.reference, dashSize: 0.006, gapSize: 0.004 }),
      ),
    );
  }
  if (data.paths.measured.length > 1) {
    scene.add(lineOf(data.paths.measured, new THREE.LineBasicMaterial({ color: COLOURS.measured })));
  }

  // Markers: contacts of the frame shown, the frame's closest points, and the run's smallest
  // clearance from the moment it happened.
  // Drawn over everything: a contact point lies where two bodies overlap, inside both.
  const markerMaterial = new THREE.MeshBasicMaterial({ color: COLOURS.contact, depthTest: false });
  const markerGeometry = new THREE.SphereGeometry(0.008, 16, 12);
  const contactGroup = new THREE.Group();
  scene.add(contactGroup);
  const clearanceMaterial = new THREE.LineBasicMaterial({ color: COLOURS.clearance });
  const clearanceLine = lineOf([[0, 0, 0], [0, 0, 0]], clearanceMaterial);
  clearanceLine.visible = false;
  scene.add(clearanceLine);
  const minMarker = new THREE.Mesh(
    new THREE.SphereGeometry(0.006, 16, 12),
    new THREE.MeshBasicMaterial({ color: COLOURS.clearance, depthTest: false }),
  );
  minMarker.renderOrder = 1;
  minMarker.visible = false;
  scene.add(minMarker);
  if (data.min_clearance) {
    const p = data.min_clearance.points[0];
    minMarker.position.set(p[0], p[1], p[2]);
  }

  const hud = {
    time: document.getElementById("hud-time"),
    state: document.getElementById("hud-state"),
    error: document.getElementById("hud-error"),
    clearance: document.getElementById("hud-clearance"),
    contacts: document.getElementById("hud-contacts"),
  };
  const scrub = document.getElementById("replay-scrub");
  scrub.max = String(Math.max(n - 1, 0));

  let frame = 0;
  function frameAt(t) {
    // The last frame at or before t; frame times are rounded to 0.1 ms.
    t += 5e-5;
    let lo = 0;
    let hi = n - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (frames.t[mid] <= t) lo = mid;
      else hi = mid - 1;
    }
    return lo;
  }
  function fmt(v, unit) {
    return v === null || v === undefined ? "–" : v.toFixed(1) + " " + unit;
  }
  function show(i) {
    if (n === 0) return;
    frame = Math.min(Math.max(i, 0), n - 1);
    const poses = frames.poses[frame];
    links.forEach((g, k) => place(g, poses[k].slice(0, 3), poses[k].slice(3, 7)));
    contactGroup.clear();
    for (const p of frames.contacts[frame]) {
      const m = new THREE.Mesh(markerGeometry, markerMaterial);
      m.position.set(p[0], p[1], p[2]);
      m.renderOrder = 2;
      contactGroup.add(m);
    }
    const cp = frames.clearance_points[frame];
    clearanceLine.visible = !!cp;
    if (cp) {
      clearanceLine.geometry.setAttribute(
        "position",
        new THREE.Float32BufferAttribute(cp.flat(), 3),
      );
    }
    const t = frames.t[frame];
    minMarker.visible = !!data.min_clearance && t >= data.min_clearance.t;
    hud.time.textContent = t.toFixed(2) + " s";
    hud.state.textContent = data.states[frames.state[frame]];
    hud.error.textContent = fmt(frames.error_mm[frame], "mm");
    hud.clearance.textContent = fmt(frames.clearance_mm[frame], "mm");
    hud.contacts.textContent = String(frames.contacts[frame].length);
    scrub.value = String(frame);
    render();
    publish();
  }

  // size=WxH fixes the view's size in CSS pixels (screenshots), else it follows the page.
  const fixed = (params.get("size") || "").split("x").map(Number);
  const fixedSize = fixed.length === 2 && fixed.every((v) => v > 0);
  if (fixedSize) {
    host.style.width = fixed[0] + "px";
    host.style.height = fixed[1] + "px";
  }
  function resize() {
    const w = fixedSize ? fixed[0] : host.clientWidth;
    const h = fixedSize ? fixed[1] : host.clientHeight;
    renderer.setSize(w, h, false);
    renderer.domElement.style.width = w + "px";
    renderer.domElement.style.height = h + "px";
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    render();
  }
  function render() {
    renderer.render(scene, camera);
  }
  function setView(eye, target) {
    camera.position.set(eye[0], eye[1], eye[2]);
    controls.target.set(target[0], target[1], target[2]);
    controls.update();
    render();
  }
  function vec(text) {
    const v = text ? text.split(",").map(Number) : null;
    return v && v.length === 3 && v.every(Number.isFinite) ? v : null;
  }

  // Playback: real time times the chosen rate, from the frame shown.
  let playing = false;
  let clockStart = 0;
  let tStart = 0;
  const speedSelect = document.getElementById("replay-speed");
  const playButton = document.getElementById("replay-play");
  function rate() {
    return Number(speedSelect.value) || 1;
  }
  function tick(now) {
    if (!playing) return;
    const t = tStart + ((now - clockStart) / 1000) * rate();
    const i = frameAt(t);
    show(i);
    if (i >= n - 1) {
      setPlaying(false);
      return;
    }
    requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    playing = on && n > 1;
    playButton.textContent = playing ? "Pause" : "Play";
    if (playing) {
      if (frame >= n - 1) frame = 0;
      tStart = frames.t[frame];
      clockStart = performance.now();
      requestAnimationFrame(tick);
    }
  }
  playButton.addEventListener("click", () => setPlaying(!playing));
  speedSelect.addEventListener("change", () => {
    if (playing) setPlaying(true);
  });
  scrub.addEventListener("input", () => {
    setPlaying(false);
    show(Number(scrub.value));
  });
  for (const b of document.querySelectorAll("[data-view]")) {
    b.addEventListener("click", () => {
      const v = VIEWS[b.dataset.view];
      setView(v.eye, v.target);
    });
  }
  window.addEventListener("resize", resize);

  // What the page shows, for the test and for anyone reading the DOM.
  function publish() {
    const status = JSON.stringify({
      frame,
      t: n ? frames.t[frame] : null,
      contacts: n ? frames.contacts[frame].length : 0,
      canvas: [renderer.domElement.clientWidth, renderer.domElement.clientHeight],
      errors,
      ready: document.body.dataset.ready === "1",
    });
    statusEl.textContent = status;
    // Headless browsers log the console: the test reads the page's state from there.
    console.log("replay-status " + status);
  }

  const speed = params.get("speed");
  if (speed) speedSelect.value = speed;
  const preset = VIEWS[params.get("view")] || VIEWS.iso;
  setView(vec(params.get("eye")) || preset.eye, vec(params.get("target")) || preset.target);
  resize();
  const t0 = params.get("t");
  show(t0 === null ? 0 : frameAt(Number(t0)));
  if (params.get("play") === "1") setPlaying(true);
  window.addEventListener("load", () => {
    document.body.dataset.ready = "1";
    resize();
    publish();
  });
})();
