// skipsim's 3-D replay: plays back a run's sampled track (orchestrator/skipsim/src/replay.rs writes
// the data into this page). World frame as the simulation's: z up, metres, seconds. The track
// has rows at 60 Hz and at every step while the stone touches the water; the page
// interpolates between rows (positions linearly, rotations by slerp).
(function () {
  'use strict';
  const data = JSON.parse(document.getElementById('replay-data').textContent);
  const T = data.t;
  const n = T.length;
  const t0 = T[0];
  const t1 = T[n - 1];
  const colour = (name) => new THREE.Color(data.colours[name]);

  // --- renderer, camera, lights ---------------------------------------------------------
  const view = document.getElementById('view');
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setSize(window.innerWidth, window.innerHeight);
  view.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = colour('sky');
  const camera = new THREE.PerspectiveCamera(40, window.innerWidth / window.innerHeight, 0.01, 400);
  camera.up.set(0, 0, 1);
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.enableDamping = false;
  const hemi = new THREE.HemisphereLight(0xffffff, 0x9a9a9a, 1.6);
  hemi.position.set(0, 0, 1);
  scene.add(hemi);
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(2, -3, 6);
  scene.add(sun);

  const matte = (name, extra) =>
    new THREE.MeshStandardMaterial(Object.assign({ color: colour(name), roughness: 0.85, metalness: 0 }, extra || {}));

  // --- the static scene: ground, water, table -------------------------------------------
  const zw = data.water.z;
  const shore = data.water.shore_x;
  const far = 200;
  if (shore !== null) {
    const ground = new THREE.Mesh(new THREE.PlaneGeometry(far + shore, 2 * far), matte('ground'));
    ground.position.set((shore - far) / 2, 0, zw - 0.0005);
    scene.add(ground);
  }
  const waterStart = shore === null ? -far : shore;
  const water = new THREE.Mesh(new THREE.PlaneGeometry(far - waterStart, 2 * far),
    matte('water', { roughness: 0.35 }));
  water.position.set((far + waterStart) / 2, 0, zw);
  scene.add(water);
  if (data.table) {
    const s = data.table.size;
    const table = new THREE.Mesh(new THREE.BoxGeometry(s[0], s[1], s[2]), matte('table'));
    table.position.fromArray(data.table.center);
    scene.add(table);
  }

  // --- the stone and its trail -----------------------------------------------------------
  const rockGeom = new THREE.CylinderGeometry(data.rock.radius, data.rock.radius, data.rock.thickness, 48);
  rockGeom.rotateX(Math.PI / 2); // three's cylinder axis is y; the stone's axis is its body z
  const stone = new THREE.Mesh(rockGeom, matte('stone', { roughness: 0.7 }));
  scene.add(stone);
  const P = data.rock.p;
  const Q = data.rock.q;
  const trailGeom = new THREE.BufferGeometry();
  trailGeom.setAttribute('position', new THREE.Float32BufferAttribute(P, 3));
  const trail = new THREE.Line(trailGeom, new THREE.LineBasicMaterial({ color: colour('trail') }));
  trail.frustumCulled = false;
  scene.add(trail);

  // --- contacts with the water: a mark and a ripple at each entry ------------------------
  const contacts = data.events.filter((e) => e.contact !== undefined).map((e) => {
    const i = rowAt(e.t);
    const mark = new THREE.Mesh(new THREE.RingGeometry(0.8 * data.rock.radius, data.rock.radius, 32),
      new THREE.MeshBasicMaterial({ color: 0xffffff, transparent: true, opacity: 0.9 }));
    mark.position.set(P[3 * i], P[3 * i + 1], zw + 0.001);
    const ripple = new THREE.Mesh(new THREE.RingGeometry(0.96, 1.0, 64),
      new THREE.MeshBasicMaterial({ color: 0xffffff, transparent: true, opacity: 0.8 }));
    ripple.position.copy(mark.position);
    scene.add(mark, ripple);
    return { t: e.t, k: e.contact, mark, ripple };
  });

  // --- the planned release: its point and velocity ---------------------------------------
  if (data.release && data.release.p) {
    const rp = new THREE.Vector3().fromArray(data.release.p);
    const rv = new THREE.Vector3().fromArray(data.release.v);
    const dot = new THREE.Mesh(new THREE.SphereGeometry(0.012, 16, 12),
      new THREE.MeshBasicMaterial({ color: 0xffd400 }));
    dot.position.copy(rp);
    // the arrow's length is the distance covered in 0.1 s at the release speed
    const arrow = new THREE.ArrowHelper(rv.clone().normalize(), rp, 0.1 * rv.length(), 0xffd400, 0.04, 0.02);
    scene.add(dot, arrow);
  }

  // --- the arm: a group per link, posed from the track ------------------------------------
  const links = [];
  const pending = [];
  if (data.arm) {
    const loader = new THREE.GLTFLoader();
    const parsed = {};
    const parse = (name) => {
      if (!parsed[name]) {
        const bin = Uint8Array.from(atob(data.meshes[name]), (c) => c.charCodeAt(0));
        parsed[name] = new Promise((ok, fail) => loader.parse(bin.buffer, '', ok, fail));
      }
      return parsed[name];
    };
    for (const link of data.arm.links) {
      const group = new THREE.Group();
      group.name = link.name;
      group.matrixAutoUpdate = true;
      scene.add(group);
      links.push(group);
      for (const v of link.visuals) {
        const holder = new THREE.Group();
        holder.position.fromArray(v.pose, 0);
        holder.quaternion.fromArray(v.pose, 3);
        group.add(holder);
        if (v.mesh) {
          pending.push(parse(v.mesh).then((gltf) => {
            const obj = gltf.scene.clone(true);
            obj.traverse((o) => {
              if (o.isMesh) {
                // without an environment map a metallic surface renders dark
                o.material = o.material.clone();
                o.material.metalness = 0;
              }
            });
            holder.add(obj);
          }));
        } else {
          holder.add(shapeMesh(v.shape, matte(v.colour)));
        }
      }
    }
  }

  function shapeMesh(s, material) {
    let g;
    if (s.box) {
      g = new THREE.BoxGeometry(s.box[0], s.box[1], s.box[2]);
    } else if (s.capsule) {
      g = new THREE.CapsuleGeometry(s.capsule[0], s.capsule[1], 8, 24);
      g.rotateX(Math.PI / 2);
    } else if (s.cylinder) {
      g = new THREE.CylinderGeometry(s.cylinder[0], s.cylinder[0], s.cylinder[1], 24);
      g.rotateX(Math.PI / 2);
    } else {
      g = new THREE.SphereGeometry(s.sphere, 24, 16);
    }
    return new THREE.Mesh(g, material);
  }

  // --- time ------------------------------------------------------------------------------
  /** The last row at or before t. */
  function rowAt(t) {
    let lo = 0;
    let hi = n - 1;
    if (t >= T[hi]) return hi;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (T[mid] <= t) lo = mid; else hi = mid;
    }
    return lo;
  }

  const qa = new THREE.Quaternion();
  const qb = new THREE.Quaternion();
  const va = new THREE.Vector3();
  const vb = new THREE.Vector3();
  function pose(obj, arr, stride, offset, i, a) {
    const j = Math.min(i + 1, n - 1);
    const o1 = i * stride + offset;
    const o2 = j * stride + offset;
    va.fromArray(arr, o1);
    vb.fromArray(arr, o2);
    obj.position.lerpVectors(va, vb, a);
    qa.fromArray(arr, o1 + 3);
    qb.fromArray(arr, o2 + 3);
    obj.quaternion.slerpQuaternions(qa, qb, a);
  }

  const releaseT = data.release ? data.release.t : null;
  /** The phase at row i and time t, as a person names it. */
  function phaseAt(i, t) {
    if (data.sunk && data.sunk[i]) return 'sunk';
    if (releaseT === null || releaseT === undefined || t < releaseT) {
      if (data.phase) return data.phase_names[data.phase[i]] || '?';
      return 'flight';
    }
    let k = 0;
    for (const c of contacts) if (c.t <= t) k = c.k;
    if (k === 0) return 'flight';
    const total = data.total_skips || 0;
    return k <= total ? `skip ${k} of ${total}` : 'last contact';
  }

  let now = t0;
  let playing = false;
  let speed = 1;
  let follow = false;
  const follower = new THREE.Vector3();
  const slider = document.getElementById('time');
  slider.min = t0;
  slider.max = t1;
  const clock = document.getElementById('clock');
  const phaseLabel = document.getElementById('phase');
  document.getElementById('title').textContent =
    `${data.title} (${data.system}${data.arm ? ', ' + data.arm.model : ''}):` +
    ` ${data.total_skips ?? 0} skips` +
    (typeof data.distance_m === 'number' ? `, ${data.distance_m.toFixed(2)} m` : '');

  function show(t) {
    now = Math.min(Math.max(t, t0), t1);
    const i = rowAt(now);
    const j = Math.min(i + 1, n - 1);
    const a = j > i ? (now - T[i]) / (T[j] - T[i]) : 0;
    const before = stone.position.clone();
    stone.position.lerpVectors(va.fromArray(P, 3 * i), vb.fromArray(P, 3 * j), a);
    stone.quaternion.slerpQuaternions(qa.fromArray(Q, 4 * i), qb.fromArray(Q, 4 * j), a);
    trailGeom.setDrawRange(0, i + 1);
    if (data.arm) {
      const L = links.length;
      for (let k = 0; k < L; k++) pose(links[k], data.arm.poses, 7 * L, 7 * k, i, a);
    }
    for (const c of contacts) {
      const age = now - c.t;
      c.mark.visible = age >= 0;
      c.ripple.visible = age >= 0 && age < 2.0;
      if (c.ripple.visible) {
        const r = data.rock.radius + 0.35 * age; // a ripple front at about 0.35 m/s
        c.ripple.scale.set(r, r, 1);
        c.ripple.material.opacity = 0.8 * (1 - age / 2.0);
      }
    }
    if (follow) {
      const d = stone.position.clone().sub(before);
      camera.position.add(d);
      controls.target.add(d);
    }
    slider.value = now;
    clock.textContent = `t = ${now.toFixed(3)} s`;
    phaseLabel.textContent = phaseAt(i, now);
  }

  // --- the camera ------------------------------------------------------------------------
  function resetView() {
    if (data.arm || data.table) {
      // from beside the table, the robot behind it and the water to the right
      camera.position.set(0.75, -2.7, 1.15);
      controls.target.set(0.75, 0.35, 0.3);
    } else {
      const s = stone.position;
      camera.position.set(s.x - 1.0, s.y - 3.0, s.z + 1.2);
      controls.target.set(s.x + 1.5, s.y, s.z);
    }
    controls.update();
  }
  function setFollow(on) {
    follow = on;
    document.getElementById('follow').checked = on;
    if (on) {
      // close beside the stone on the side away from the robot (the throws go along +x
      // from the robot's +y side), a little above and behind it, looking at it
      controls.target.copy(stone.position);
      camera.position.copy(stone.position).add(follower.set(-0.2, 0.6, 0.25));
      controls.update();
    }
  }

  // --- controls --------------------------------------------------------------------------
  const playButton = document.getElementById('play');
  function setPlaying(on) {
    playing = on && now < t1;
    playButton.innerHTML = playing ? '&#10074;&#10074;' : '&#9654;';
  }
  playButton.addEventListener('click', () => setPlaying(!playing));
  slider.addEventListener('input', () => { setPlaying(false); show(parseFloat(slider.value)); });
  const speedSelect = document.getElementById('speed');
  speedSelect.addEventListener('change', () => { speed = parseFloat(speedSelect.value); });
  function stepSpeed(d) {
    const k = Math.min(Math.max(speedSelect.selectedIndex + d, 0), speedSelect.options.length - 1);
    speedSelect.selectedIndex = k;
    speed = parseFloat(speedSelect.value);
  }
  document.getElementById('follow').addEventListener('change', (e) => setFollow(e.target.checked));
  const help = document.getElementById('help');
  document.getElementById('help-button').addEventListener('click', () => { help.hidden = !help.hidden; });
  const eventBar = document.getElementById('events');
  function seek(t) { setPlaying(false); show(t); }
  for (const e of data.events) {
    const b = document.createElement('button');
    b.textContent = e.name;
    b.dataset.event = e.name;
    b.title = `t = ${e.t.toFixed(3)} s`;
    b.addEventListener('click', () => seek(e.t));
    eventBar.appendChild(b);
  }
  function nextEvent(dir, filter) {
    const list = data.events.filter(filter || (() => true));
    const eps = 1e-9;
    const e = dir > 0 ? list.find((x) => x.t > now + eps) : [...list].reverse().find((x) => x.t < now - eps);
    if (e) seek(e.t);
  }
  window.addEventListener('keydown', (e) => {
    if (e.target.tagName === 'SELECT') return;
    const frame = 1 / 60;
    switch (e.key) {
      case ' ': setPlaying(!playing); break;
      case 'ArrowRight': seek(now + (e.shiftKey ? 0.1 : frame)); break;
      case 'ArrowLeft': seek(now - (e.shiftKey ? 0.1 : frame)); break;
      case 'Home': seek(t0); break;
      case 'End': seek(t1); break;
      case '[': stepSpeed(-1); break;
      case ']': stepSpeed(1); break;
      case 'r': case 'R': { const r = data.events.find((x) => x.name === 'release'); if (r) seek(r.t); break; }
      case 'c': case 'C': nextEvent(1, (x) => x.contact !== undefined); break;
      case 'n': case 'N': nextEvent(1); break;
      case 'p': case 'P': nextEvent(-1); break;
      case 'f': case 'F': setFollow(!follow); break;
      case 'v': case 'V': setFollow(false); resetView(); break;
      case '?': help.hidden = !help.hidden; break;
      default: return;
    }
    e.preventDefault();
  });
  window.addEventListener('resize', () => {
    camera.aspect = window.innerWidth / window.innerHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(window.innerWidth, window.innerHeight);
  });

  // --- the loop --------------------------------------------------------------------------
  let last = null;
  function frame(ms) {
    if (playing && last !== null) {
      show(now + speed * (ms - last) / 1000);
      if (now >= t1) setPlaying(false);
    }
    last = ms;
    controls.update();
    renderer.render(scene, camera);
    requestAnimationFrame(frame);
  }

  // what a test (or a curious user in the console) can ask of the page
  const api = {
    ready: false,
    loadMs: null,
    events: data.events,
    time: () => now,
    /** The timestamp (ms) of the last frame drawn: the clock playback advances by. */
    frameMs: () => last,
    phase: () => phaseLabel.textContent,
    playing: () => playing,
    /** The camera's projection times view matrix (column-major, as three.js keeps it). */
    viewProjection: () => {
      camera.updateMatrixWorld();
      return new THREE.Matrix4().multiplyMatrices(camera.projectionMatrix, camera.matrixWorldInverse).elements.slice();
    },
    /** The current link poses ([x, y, z, qx, qy, qz, qw] each) by link name. */
    linkPoses: () => Object.fromEntries(links.map((g) => [g.name, [...g.position.toArray(), ...g.quaternion.toArray()]])),
    /** Resolves after the next frame has been drawn. */
    drawn: () => new Promise((ok) => requestAnimationFrame(() => requestAnimationFrame(ok))),
  };
  window.skipsim = api;

  Promise.all(pending).then(() => {
    show(t0);
    resetView();
    renderer.render(scene, camera);
    api.loadMs = performance.now();
    api.ready = true;
    requestAnimationFrame(frame);
  }, (err) => {
    console.error('replay: a mesh failed to load: ' + err);
  });
})();
