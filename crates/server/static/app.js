// translucentvr viewer: the page of `tvr serve`.
//
// The seed's controls (§4.2.4): left-drag rotates the camera, W/S (and the
// wheel) move it closer/further, SPACE shows/hides the transfer curves; a
// click on the curves selects the nearest control point of the active curve
// or adds one, dragging moves it, the right button deletes it; P saves the
// curves into the scene's curve files, L loads the last saved ones.
//
// Every change sends this page's view to the server, with the curves when
// this page has edited them (the curves are shared by every page viewing
// the scene: an edit elsewhere arrives as `curves_changed`, and the server
// renders this page's view with them unasked). The server renders only the
// newest view of each page; `preview: true` while input goes on (reduced
// quality), `false` when it ends (the button or key is released, the wheel
// has been quiet for 150 ms, a slider is let go). Frames arrive as binary messages: a u32
// header length, a JSON header, then a JPEG (preview) or PNG (full) image.
'use strict';
(() => {
  const token = new URLSearchParams(location.search).get('token') || '';
  const $ = (id) => document.getElementById(id);
  const view = $('view');
  const canvas = $('curves');
  const ctx = canvas.getContext('2d');
  const statusEl = $('status');
  const messageEl = $('message');
  const qualityEl = $('quality');
  const COLORS = ['#ff5050', '#50d050', '#5b8cff', '#f0f0f0'];
  const NAMES = ['Red', 'Green', 'Blue', 'Alpha'];
  const PICK_PX = 10; // a click this near a point selects it
  const MIN_GAP = 0.001; // control points keep x strictly increasing
  const MAX_LOG = 20000;

  // State, open to tests and the benchmark.
  const tvr = (window.tvr = {
    connected: false,
    info: null,
    view: null,
    curves: null,
    histogram: null,
    active: 3,
    selected: -1,
    seq: 0,
    lastInput: { seq: 0, t: 0, preview: false },
    inputs: [], // every input sent: { seq, t, preview }
    frames: [], // every frame shown: its header and `t` (performance.now())
    shown: null, // header of the frame shown
    shownBlob: null,
    saved: 0, // saves confirmed
    loaded: 0, // loads answered
    messages: [],
  });

  const clamp = (v, lo, hi) => Math.min(hi, Math.max(lo, v));
  const round4 = (v) => Math.round(v * 10000) / 10000;

  function say(text) {
    messageEl.textContent = text;
    tvr.messages.push(text);
    if (tvr.messages.length > 100) tvr.messages.shift();
  }

  // ---- connection ---------------------------------------------------------
  let ws = null;
  function connect() {
    const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
    ws = new WebSocket(`${proto}//${location.host}/ws?token=${encodeURIComponent(token)}`);
    ws.binaryType = 'arraybuffer';
    ws.onopen = () => {
      tvr.connected = true;
    };
    ws.onclose = () => {
      tvr.connected = false;
      statusEl.textContent = 'disconnected; reconnecting…';
      setTimeout(connect, 1000);
    };
    ws.onmessage = (e) => {
      if (typeof e.data === 'string') onText(JSON.parse(e.data));
      else onFrame(e.data);
    };
  }

  function send(obj) {
    if (ws && ws.readyState === WebSocket.OPEN) {
      ws.send(JSON.stringify(obj));
      return true;
    }
    return false;
  }

  // The curves have changed here since they were last sent.
  let curvesEdited = false;
  const edited = () => {
    curvesEdited = true;
  };

  function sendView(preview) {
    if (!tvr.view) return;
    tvr.seq += 1;
    tvr.lastInput = { seq: tvr.seq, t: performance.now(), preview };
    tvr.inputs.push(tvr.lastInput);
    if (tvr.inputs.length > MAX_LOG) tvr.inputs.splice(0, tvr.inputs.length - MAX_LOG);
    const m = { type: 'view', seq: tvr.seq, preview, view: tvr.view };
    if (curvesEdited) m.curves = tvr.curves;
    if (send(m)) curvesEdited = false;
    remember();
  }

  // This tab's view survives a reload (another tab is another viewer and
  // starts at the scene's start view).
  const viewKey = () => `tvr.view:${tvr.info.scene}:${tvr.info.dims.join('x')}`;
  function remember() {
    try {
      sessionStorage.setItem(viewKey(), JSON.stringify(tvr.view));
    } catch (e) {
      // Storage refused (private mode, quota): a reload starts afresh.
    }
  }
  function recalled() {
    try {
      const v = JSON.parse(sessionStorage.getItem(viewKey()) || 'null');
      return v && typeof v === 'object' && typeof v.azimuth === 'number' ? v : null;
    } catch (e) {
      return null;
    }
  }

  function onText(m) {
    switch (m.type) {
      case 'hello': {
        // After a reconnection or a reload this page keeps its own view.
        tvr.info = m.info;
        const kept = tvr.view || recalled();
        const again = kept !== null;
        tvr.view = again ? Object.assign({}, m.view, kept) : m.view;
        if (tvr.startDistance === undefined) tvr.startDistance = m.view.distance;
        tvr.curves = m.curves;
        curvesEdited = false;
        tvr.histogram = m.histogram;
        tvr.preview = m.preview;
        tvr.selected = -1;
        layout();
        syncControls();
        drawCurves();
        if (again) sendView(false);
        break;
      }
      case 'curves':
        tvr.curves = m.curves;
        tvr.selected = -1;
        tvr.loaded += 1;
        drawCurves();
        edited();
        sendView(false);
        say(m.message);
        break;
      case 'curves_changed':
        tvr.curves = m.curves;
        tvr.selected = -1;
        tvr.curvesChanged = (tvr.curvesChanged || 0) + 1;
        drawCurves();
        say(m.message);
        break;
      case 'saved':
        tvr.saved += 1;
        say(`saved the curves to ${m.files.join(', ')}`);
        break;
      case 'error':
        say(m.message);
        break;
    }
  }

  // ---- frames (newest wins) -----------------------------------------------
  let next = null;
  let decoding = false;
  let shownUrl = null;

  function onFrame(buf) {
    const n = new DataView(buf).getUint32(0, true);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
    const type = header.format === 'png' ? 'image/png' : 'image/jpeg';
    next = { header, blob: new Blob([new Uint8Array(buf, 4 + n)], { type }) };
    if (!decoding) showNext();
  }

  function showNext() {
    if (!next) return;
    const f = next;
    next = null;
    decoding = true;
    const url = URL.createObjectURL(f.blob);
    const img = new Image();
    img.src = url;
    img
      .decode()
      .then(() => {
        view.src = url;
        if (shownUrl) URL.revokeObjectURL(shownUrl);
        shownUrl = url;
        shown(f);
      })
      .catch(() => URL.revokeObjectURL(url))
      .finally(() => {
        decoding = false;
        showNext();
      });
  }

  function shown(f) {
    const h = f.header;
    const rec = Object.assign({ t: performance.now() }, h);
    tvr.frames.push(rec);
    if (tvr.frames.length > MAX_LOG) tvr.frames.splice(0, tvr.frames.length - MAX_LOG);
    tvr.shown = rec;
    tvr.shownBlob = f.blob;
    view.dataset.quality = h.quality;
    view.dataset.frame = h.frame;
    view.dataset.input = h.input;
    qualityEl.textContent = `${h.quality} ${h.width}×${h.height}`;
    updateStatus();
  }

  function fps() {
    const now = performance.now();
    let n = 0;
    for (let i = tvr.frames.length - 1; i >= 0 && now - tvr.frames[i].t <= 1000; i--) n++;
    return n;
  }

  function updateStatus() {
    const h = tvr.shown;
    if (!h) return;
    const ranks = h.ranks === 1 ? '1 rank' : `${h.ranks} ranks`;
    statusEl.textContent =
      `${fps().toFixed(1)} fps · ${h.slices} slices · ${ranks} · ` +
      `render ${h.render_ms.toFixed(1)} ms / composite ${h.composite_ms.toFixed(1)} ms / ` +
      `encode ${h.encode_ms.toFixed(1)} ms · ${h.quality} ${h.width}×${h.height} · ` +
      `${tvr.info.backend} · ${tvr.info.orientation}` +
      (h.note ? ` · ${h.note}` : '');
  }
  setInterval(updateStatus, 500);

  function layout() {
    const { width, height } = tvr.info;
    const s = Math.min(1, 768 / Math.max(width, height));
    const w = Math.round(width * s);
    const h = Math.round(height * s);
    for (const el of [view, $('frame')]) {
      el.style.width = `${w}px`;
      el.style.height = `${h}px`;
    }
    $('left').style.width = `${w}px`;
    document.title = `translucentvr · ${tvr.info.scene}`;
  }

  // ---- camera -------------------------------------------------------------
  let drag = null;
  view.addEventListener('pointerdown', (e) => {
    if (e.button !== 0 || !tvr.view) return;
    drag = { x: e.clientX, y: e.clientY, moved: false };
    view.setPointerCapture(e.pointerId);
    view.classList.add('dragging');
    e.preventDefault();
  });
  view.addEventListener('pointermove', (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x;
    const dy = e.clientY - drag.y;
    if (dx === 0 && dy === 0) return;
    drag.x = e.clientX;
    drag.y = e.clientY;
    drag.moved = true;
    const v = tvr.view;
    v.azimuth = (((v.azimuth - 0.4 * dx) % 360) + 360) % 360;
    v.elevation = clamp(v.elevation + 0.4 * dy, -89.9, 89.9);
    sendView(true);
  });
  const endDrag = () => {
    if (!drag) return;
    const moved = drag.moved;
    drag = null;
    view.classList.remove('dragging');
    if (moved) sendView(false);
  };
  view.addEventListener('pointerup', endDrag);
  view.addEventListener('pointercancel', endDrag);
  view.addEventListener('contextmenu', (e) => e.preventDefault());
  view.addEventListener(
    'wheel',
    (e) => {
      e.preventDefault();
      if (!tvr.view) return;
      zoom(Math.exp(clamp(e.deltaY, -200, 200) * 0.001), true);
    },
    { passive: false }
  );

  // Input without an end event of its own (the wheel) ends when it has
  // been quiet this long.
  const QUIET_MS = 150;
  let quiet = null;
  function zoom(factor, preview) {
    tvr.view.distance = clamp(tvr.view.distance * factor, 0.05, 50);
    sendView(preview);
    clearTimeout(quiet);
    if (preview) quiet = setTimeout(() => sendView(false), QUIET_MS);
  }

  // ---- keys ---------------------------------------------------------------
  document.addEventListener('keydown', (e) => {
    if (e.ctrlKey || e.metaKey || e.altKey || !tvr.view) return;
    switch (e.key) {
      case 'w':
      case 'W':
        zoom(1 / 1.08, e.repeat);
        break;
      case 's':
      case 'S':
        zoom(1.08, e.repeat);
        break;
      case ' ':
        e.preventDefault();
        if (!e.repeat) $('curvebox').classList.toggle('hidden');
        break;
      case 'p':
      case 'P':
        if (!e.repeat) saveCurves();
        break;
      case 'l':
      case 'L':
        if (!e.repeat) loadCurves();
        break;
      case 'r':
      case 'R':
        if (!e.repeat) resetView();
        break;
      case '1':
      case '2':
      case '3':
      case '4':
        setActive(Number(e.key) - 1);
        break;
      default:
        return;
    }
  });
  document.addEventListener('keyup', (e) => {
    if (!tvr.view) return;
    if (e.key === ' ') e.preventDefault();
    // After held keys (repeats were previews), the full-quality frame.
    if ('wWsS'.includes(e.key) && tvr.lastInput.preview) sendView(false);
  });

  function saveCurves() {
    if (send({ type: 'save', curves: tvr.curves })) say('saving the curves…');
  }
  function loadCurves() {
    if (send({ type: 'load' })) say('loading the last saved curves…');
  }

  // ---- curves -------------------------------------------------------------
  const M = 10;
  const CW = canvas.width;
  const CH = canvas.height;
  const toPx = (p) => [M + p[0] * (CW - 2 * M), CH - M - p[1] * (CH - 2 * M)];
  const fromPx = (x, y) => [
    round4(clamp((x - M) / (CW - 2 * M), 0, 1)),
    round4(clamp((CH - M - y) / (CH - 2 * M), 0, 1)),
  ];
  function canvasPos(e) {
    const r = canvas.getBoundingClientRect();
    return [((e.clientX - r.left) * CW) / r.width, ((e.clientY - r.top) * CH) / r.height];
  }
  function nearest(px, py) {
    let best = -1;
    let bd = Infinity;
    tvr.curves[tvr.active].forEach((p, i) => {
      const [x, y] = toPx(p);
      const d = Math.hypot(x - px, y - py);
      if (d < bd) {
        bd = d;
        best = i;
      }
    });
    return { i: best, d: bd };
  }

  // Adds a point at (x, y) keeping x strictly increasing; returns its index,
  // or -1 where no room is left between neighbours.
  function addPoint(x, y) {
    const pts = tvr.curves[tvr.active];
    let i = pts.findIndex((p) => p[0] > x);
    if (i < 0) i = pts.length;
    const lo = i > 0 ? pts[i - 1][0] + MIN_GAP : 0;
    const hi = i < pts.length ? pts[i][0] - MIN_GAP : 1;
    if (lo > hi) return -1;
    pts.splice(i, 0, [round4(clamp(x, lo, hi)), y]);
    return i;
  }

  function movePoint(i, x, y) {
    const pts = tvr.curves[tvr.active];
    const lo = i > 0 ? pts[i - 1][0] + MIN_GAP : 0;
    const hi = i < pts.length - 1 ? pts[i + 1][0] - MIN_GAP : 1;
    pts[i] = [round4(clamp(x, lo, hi)), y];
  }

  let curveDrag = null;
  canvas.addEventListener('pointerdown', (e) => {
    if (!tvr.curves) return;
    e.preventDefault();
    const [px, py] = canvasPos(e);
    const pts = tvr.curves[tvr.active];
    if (e.button === 0) {
      const n = nearest(px, py);
      let changed = false;
      if (n.d <= PICK_PX) {
        tvr.selected = n.i;
      } else {
        const [x, y] = fromPx(px, py);
        const i = addPoint(x, y);
        if (i >= 0) {
          tvr.selected = i;
          changed = true;
          edited();
        } else {
          tvr.selected = n.i;
        }
      }
      curveDrag = { changed };
      canvas.setPointerCapture(e.pointerId);
      drawCurves();
      if (changed) sendView(true);
    } else if (e.button === 2) {
      const n = nearest(px, py);
      const i = n.d <= PICK_PX ? n.i : tvr.selected;
      if (i < 0 || i >= pts.length) return;
      if (pts.length === 1) {
        say('a curve keeps at least one control point');
        return;
      }
      pts.splice(i, 1);
      tvr.selected = -1;
      edited();
      drawCurves();
      sendView(false);
    }
  });
  canvas.addEventListener('pointermove', (e) => {
    if (!curveDrag || tvr.selected < 0) return;
    const [px, py] = canvasPos(e);
    const [x, y] = fromPx(px, py);
    movePoint(tvr.selected, x, y);
    curveDrag.changed = true;
    edited();
    drawCurves();
    sendView(true);
  });
  const endCurveDrag = () => {
    if (!curveDrag) return;
    const changed = curveDrag.changed;
    curveDrag = null;
    if (changed) sendView(false);
  };
  canvas.addEventListener('pointerup', endCurveDrag);
  canvas.addEventListener('pointercancel', endCurveDrag);
  canvas.addEventListener('contextmenu', (e) => e.preventDefault());

  function setActive(c) {
    tvr.active = c;
    tvr.selected = -1;
    document.querySelectorAll('#channels .ch').forEach((b) => {
      b.classList.toggle('active', Number(b.dataset.curve) === c);
    });
    drawCurves();
  }
  document.querySelectorAll('#channels .ch').forEach((b) => {
    b.addEventListener('click', () => {
      setActive(Number(b.dataset.curve));
      b.blur();
    });
  });

  function drawCurves() {
    ctx.fillStyle = '#0d0d10';
    ctx.fillRect(0, 0, CW, CH);
    // The histogram of densities, log scale.
    const hist = tvr.histogram || [];
    const top = Math.log1p(Math.max(1, ...hist));
    ctx.fillStyle = '#34343f';
    const bw = (CW - 2 * M) / Math.max(1, hist.length);
    hist.forEach((c, i) => {
      const h = (Math.log1p(c) / top) * (CH - 2 * M);
      ctx.fillRect(M + i * bw, CH - M - h, Math.max(1, bw), h);
    });
    ctx.strokeStyle = '#25252c';
    ctx.lineWidth = 1;
    for (let k = 0; k <= 4; k++) {
      const x = M + (k / 4) * (CW - 2 * M);
      const y = M + (k / 4) * (CH - 2 * M);
      ctx.beginPath();
      ctx.moveTo(x, M);
      ctx.lineTo(x, CH - M);
      ctx.moveTo(M, y);
      ctx.lineTo(CW - M, y);
      ctx.stroke();
    }
    if (!tvr.curves) return;
    const order = [0, 1, 2, 3].filter((c) => c !== tvr.active).concat([tvr.active]);
    for (const c of order) {
      const pts = tvr.curves[c];
      const active = c === tvr.active;
      ctx.globalAlpha = active ? 1 : 0.55;
      ctx.strokeStyle = COLORS[c];
      ctx.lineWidth = active ? 2 : 1;
      ctx.beginPath();
      const [x0, y0] = toPx([0, pts[0][1]]);
      ctx.moveTo(x0, y0);
      for (const p of pts) ctx.lineTo(...toPx(p));
      ctx.lineTo(...toPx([1, pts[pts.length - 1][1]]));
      ctx.stroke();
      if (active) {
        pts.forEach((p, i) => {
          const [x, y] = toPx(p);
          ctx.beginPath();
          ctx.arc(x, y, i === tvr.selected ? 6 : 4, 0, 2 * Math.PI);
          ctx.fillStyle = i === tvr.selected ? COLORS[c] : '#0d0d10';
          ctx.fill();
          ctx.stroke();
        });
      }
    }
    ctx.globalAlpha = 1;
    ctx.fillStyle = COLORS[tvr.active];
    ctx.font = '12px system-ui, sans-serif';
    ctx.fillText(`${NAMES[tvr.active]} (${tvr.curves[tvr.active].length} points)`, M + 4, M + 12);
  }

  // ---- other settings -----------------------------------------------------
  const deg = (r) => (r * 180) / Math.PI;
  const rad = (d) => (d * Math.PI) / 180;
  function lightAngles(l) {
    const n = Math.hypot(...l) || 1;
    return [deg(Math.atan2(l[0], l[2])), deg(Math.asin(clamp(l[1] / n, -1, 1)))];
  }
  function lightVector(h, v) {
    return [Math.sin(rad(h)) * Math.cos(rad(v)), Math.sin(rad(v)), Math.cos(rad(h)) * Math.cos(rad(v))].map(
      (x) => round4(x)
    );
  }
  const hex = (c) =>
    '#' +
    c
      .map((x) =>
        Math.round(clamp(x, 0, 1) * 255)
          .toString(16)
          .padStart(2, '0')
      )
      .join('');
  const unhex = (s) => [1, 3, 5].map((i) => round4(parseInt(s.slice(i, i + 2), 16) / 255));

  const sliders = {
    'light-h': (x) => (tvr.view.light = lightVector(x, Number($('light-v').value))),
    'light-v': (x) => (tvr.view.light = lightVector(Number($('light-h').value), x)),
    slices: (x) => (tvr.view.slices = Math.round(x)),
    scattering: (x) => (tvr.view.scattering = x),
    ambient: (x) => (tvr.view.ambient = x),
    diffuse: (x) => (tvr.view.diffuse = x),
  };
  function showValue(id) {
    const out = document.querySelector(`output[for="${id}"]`);
    if (out) out.textContent = $(id).value;
  }
  function syncControls() {
    const v = tvr.view;
    const [h, el] = lightAngles(v.light);
    $('light-h').value = Math.round(h);
    $('light-v').value = Math.round(el);
    $('slices').max = Math.max(2048, v.slices * 2);
    $('slices').value = v.slices;
    $('scattering').value = v.scattering;
    $('ambient').value = v.ambient;
    $('diffuse').value = v.diffuse;
    const sel = $('shadow-res');
    if (![...sel.options].some((o) => Number(o.value) === v.shadow_res)) {
      const o = document.createElement('option');
      o.textContent = String(v.shadow_res);
      sel.appendChild(o);
    }
    sel.value = String(v.shadow_res);
    $('up').value = v.up || '+y';
    $('background').value = hex(v.background);
    Object.keys(sliders).forEach(showValue);
    setActive(tvr.active);
  }
  for (const [id, set] of Object.entries(sliders)) {
    const el = $(id);
    el.addEventListener('input', () => {
      set(Number(el.value));
      showValue(id);
      sendView(true);
    });
    el.addEventListener('change', () => sendView(false));
  }
  $('shadow-res').addEventListener('change', (e) => {
    tvr.view.shadow_res = Number(e.target.value);
    sendView(false);
  });
  $('up').addEventListener('change', (e) => {
    tvr.view.up = e.target.value;
    sendView(false);
  });
  // Reset view: the orbit's start (azimuth and elevation 0: the up axis up,
  // looking along the frame's B) at the distance the viewer began with.
  function resetView() {
    tvr.view.azimuth = 0;
    tvr.view.elevation = 0;
    tvr.view.distance = tvr.startDistance;
    sendView(false);
  }
  $('reset-view').addEventListener('click', resetView);
  $('background').addEventListener('input', (e) => {
    tvr.view.background = unhex(e.target.value);
    sendView(true);
  });
  $('background').addEventListener('change', () => sendView(false));

  for (const [id, f] of [
    ['save-curves', saveCurves],
    ['load-curves', loadCurves],
    ['save-png', savePng],
  ]) {
    $(id).addEventListener('click', (e) => {
      f();
      e.currentTarget.blur();
    });
  }

  // Saves the frame shown as PNG: the server's own PNG bytes for a
  // full-quality frame, else the preview redrawn into a canvas.
  function savePng() {
    const h = tvr.shown;
    if (!h) return;
    const name = `translucentvr-az${h.azimuth.toFixed(1)}-el${h.elevation.toFixed(1)}-d${h.distance.toFixed(2)}.png`;
    const download = (blob) => {
      const a = document.createElement('a');
      a.href = URL.createObjectURL(blob);
      a.download = name;
      document.body.appendChild(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(a.href), 10000);
      say(`saved ${name} (${h.quality} frame)`);
    };
    if (h.format === 'png') {
      download(tvr.shownBlob);
      return;
    }
    const c = document.createElement('canvas');
    c.width = view.naturalWidth;
    c.height = view.naturalHeight;
    c.getContext('2d').drawImage(view, 0, 0);
    c.toBlob((b) => b && download(b), 'image/png');
  }

  drawCurves();
  connect();
})();
