// Browser tests of the viewer against a running `tvr serve` (started by
// run.sh on a copy of the seed's nucleon): the seed's controls (§4.2.4) and
// the server's safety rules, seen as a person would in headless Chromium.
//
//   TVR_URL=http://127.0.0.1:PORT/?token=… TVR_SCENE_DIR=DIR [TVR_RANKS=N] OUT=DIR \
//     node viewer.test.js
//
// Prints `ok - …` / `FAIL - …` per test, writes OUT/results.json
// ({ passed, failed }) and screenshots into OUT/screenshots/.
'use strict';
const fs = require('node:fs');
const http = require('node:http');
const path = require('node:path');
const { launch, waitFull, digest, diff, sleep } = require('./lib');

const URL_ = process.env.TVR_URL;
const SCENE_DIR = process.env.TVR_SCENE_DIR;
const OUT = process.env.OUT || path.join(__dirname, 'out');
const SHOTS = path.join(OUT, 'screenshots');
const STEM = process.env.TVR_CURVE_STEM || 'Nucleon';
const CHANNELS = ['Red', 'Green', 'Blue', 'Alpha'];

if (!URL_ || !SCENE_DIR) {
  console.error('set TVR_URL and TVR_SCENE_DIR (run.sh does)');
  process.exit(2);
}
fs.mkdirSync(SHOTS, { recursive: true });
const base = URL_.replace(/\/\?token=.*$/, '');
const token = new URL(URL_).searchParams.get('token');

let passed = 0;
let failed = 0;
const results = [];
async function test(name, fn) {
  const t0 = Date.now();
  try {
    await fn();
    passed++;
    results.push({ name, ok: true });
    console.log(`ok - ${name} (${Date.now() - t0} ms)`);
  } catch (e) {
    failed++;
    results.push({ name, ok: false, error: String(e && e.stack ? e.stack : e) });
    console.log(`FAIL - ${name}: ${e && e.stack ? e.stack : e}`);
  }
}
function assert(cond, msg) {
  if (!cond) throw new Error(msg);
}

// Status code of a GET (optionally a WebSocket upgrade) to `url`.
function status(url, upgrade = false) {
  return new Promise((resolve, reject) => {
    const headers = upgrade
      ? {
          Connection: 'Upgrade',
          Upgrade: 'websocket',
          'Sec-WebSocket-Version': '13',
          'Sec-WebSocket-Key': 'dGhlIHNhbXBsZSBub25jZQ==',
        }
      : {};
    const req = http.get(url, { headers }, (res) => {
      res.resume();
      resolve(res.statusCode);
    });
    req.on('upgrade', (res, socket) => {
      socket.destroy();
      resolve(res.statusCode);
    });
    req.on('error', reject);
    req.setTimeout(5000, () => req.destroy(new Error(`no answer from ${url}`)));
  });
}

function readCurve(file) {
  return fs
    .readFileSync(file, 'utf8')
    .split('\n')
    .map((l) => l.split('#')[0].trim())
    .filter((l) => l)
    .map((l) => l.split(/\s+/).map(Number));
}
const curveFile = (c) => path.join(SCENE_DIR, `${STEM}${CHANNELS[c]}.curve`);
const close = (a, b, eps = 1e-6) => Math.abs(a - b) <= eps;

(async () => {
  await test('every HTTP and WebSocket request without the token gets 403', async () => {
    const cases = [
      [`${base}/`, false],
      [`${base}/?token=`, false],
      [`${base}/?token=${'0'.repeat(32)}`, false],
      [`${base}/?token=${token}x`, false],
      [`${base}/app.js`, false],
      [`${base}/style.css?token=wrong`, false],
      [`${base}/nonexistent`, false],
      [`${base}/ws`, true],
      [`${base}/ws?token=${token.slice(1)}`, true],
    ];
    for (const [u, up] of cases) {
      const s = await status(u, up);
      assert(s === 403, `${up ? 'upgrade ' : ''}${u} gave ${s}`);
    }
    assert((await status(URL_)) === 200, 'the page with its token is not 200');
    assert((await status(`${base}/app.js?token=${token}`)) === 200, 'app.js with the token is not 200');
  });

  const browser = await launch();
  const { page } = browser;
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  const shot = (name) => page.screenshot({ path: path.join(SHOTS, `${name}.png`) });
  const curves = () => page.evaluate(() => JSON.parse(JSON.stringify(window.tvr.curves)));
  const view = () => page.evaluate(() => Object.assign({}, window.tvr.view));
  let box = null; // #curves' bounding box
  const M = 10;
  const toPage = async (x, y) => {
    const cw = await page.evaluate(() => [document.getElementById('curves').width, document.getElementById('curves').height]);
    return [box.x + ((M + x * (cw[0] - 2 * M)) * box.width) / cw[0], box.y + ((cw[1] - M - y * (cw[1] - 2 * M)) * box.height) / cw[1]];
  };

  let first = null;
  await test('a frame appears in #view, with the status line', async () => {
    await page.goto(URL_);
    first = await waitFull(page, 60000);
    const size = await page.evaluate(() => {
      const v = document.getElementById('view');
      return [v.naturalWidth, v.naturalHeight, v.dataset.quality];
    });
    assert(size[0] === 512 && size[1] === 512, `#view is ${size[0]} x ${size[1]}`);
    assert(size[2] === 'full', `#view quality ${size[2]}`);
    const d = await digest(page);
    assert(Math.max(...d) > 40, 'the frame is black');
    // Wait for the status to refresh (every 0.5 s) with fps over the last second.
    await sleep(600);
    const s = await page.textContent('#status');
    // (`up +y`: the nucleon's NRRD declares no orientation.)
    for (const w of ['fps', 'slices', 'rank', 'render', 'composite', 'encode', 'up +y']) {
      assert(s.includes(w), `#status "${s}" lacks ${w}`);
    }
    // The backend (auto: the CPU here, lavapipe being software; gpu: the adapter).
    assert(/\b(cpu|gpu: .+)\b/.test(s), `#status "${s}" does not name the backend`);
    assert(/\b128 slices\b/.test(s), `#status "${s}" does not show nucleon's 128 slices`);
    const ranks = Number(process.env.TVR_RANKS || 1);
    const want = ranks === 1 ? '1 rank ' : `${ranks} ranks`;
    assert(s.includes(want) && first.ranks === ranks, `#status "${s}" (frame: ${first.ranks} ranks) does not show ${want}`);
    await shot('01-first-frame');
  });

  await test('a left-drag rotates the camera and changes the picture, previews while dragging', async () => {
    const before = await view();
    const d0 = await digest(page);
    const nFrames = await page.evaluate(() => window.tvr.frames.length);
    const b = await page.locator('#view').boundingBox();
    const [cx, cy] = [b.x + b.width / 2, b.y + b.height / 2];
    await page.mouse.move(cx, cy);
    await page.mouse.down();
    for (let i = 1; i <= 20; i++) {
      await page.mouse.move(cx + 10 * i, cy + 5 * i);
      await sleep(30);
      if (i === 10) {
        // Holding still with the button down is not the end of the input:
        // no full-quality frame starts (it would block the next previews).
        await sleep(300);
        const q = await page.evaluate((n) => window.tvr.frames.slice(n).map((f) => f.quality), nFrames);
        assert(!q.includes('full'), `a full frame came mid-drag: ${q}`);
      }
    }
    await page.mouse.up();
    const f = await waitFull(page);
    const after = await view();
    const expectAz = (((before.azimuth - 0.4 * 200) % 360) + 360) % 360;
    assert(close(after.azimuth, expectAz, 1e-6), `azimuth ${before.azimuth} → ${after.azimuth}, expected ${expectAz}`);
    assert(close(after.elevation, before.elevation + 0.4 * 100, 1e-6), `elevation ${before.elevation} → ${after.elevation}`);
    assert(close(f.azimuth, after.azimuth, 1e-3) && close(f.elevation, after.elevation, 1e-3), `the frame shows az ${f.azimuth} el ${f.elevation}`);
    const dd = diff(d0, await digest(page));
    assert(dd > 1, `the picture barely changed (mean |Δ| ${dd.toFixed(2)})`);
    const during = await page.evaluate((n) => window.tvr.frames.slice(n), nFrames);
    const previews = during.filter((x) => x.quality === 'preview');
    assert(previews.length >= 1, 'no preview frame while dragging');
    const p = previews[0];
    assert(p.width === 256 && p.height === 256 && p.slices === 32, `preview ${p.width}x${p.height}, ${p.slices} slices`);
    assert(p.format === 'jpeg' && f.format === 'png', `formats ${p.format}/${f.format}`);
    await shot('02-after-drag');
  });

  await test('W moves the camera closer and S further, and the picture follows', async () => {
    const d0 = (await view()).distance;
    const p0 = await digest(page);
    await page.keyboard.press('w');
    const fw = await waitFull(page);
    const dw = (await view()).distance;
    assert(dw < d0 && close(fw.distance, dw, 1e-3), `W: distance ${d0} → ${dw} (frame ${fw.distance})`);
    const pw = await digest(page);
    assert(diff(p0, pw) > 1, 'W did not change the picture');
    await shot('03-after-w');
    await page.keyboard.press('s');
    await page.keyboard.press('s');
    const fs_ = await waitFull(page);
    const ds = (await view()).distance;
    assert(ds > dw && ds > d0 && close(fs_.distance, ds, 1e-3), `S: distance ${dw} → ${ds}`);
    assert(diff(pw, await digest(page)) > 1, 'S did not change the picture');
    await shot('04-after-s');
    // Back to about the start for the next tests (the wheel does the same).
    await page.locator('#view').hover();
    await page.mouse.wheel(0, -80);
    const fwh = await waitFull(page);
    assert(fwh.distance < ds, `the wheel did not move closer: ${ds} → ${fwh.distance}`);
  });

  await test('SPACE hides and shows #curves', async () => {
    assert(await page.isVisible('#curves'), '#curves is not visible at first');
    await page.keyboard.press(' ');
    assert(!(await page.isVisible('#curves')), 'SPACE did not hide #curves');
    await shot('05-curves-hidden');
    await page.keyboard.press(' ');
    assert(await page.isVisible('#curves'), 'SPACE did not show #curves again');
    box = await page.locator('#curves').boundingBox();
  });

  const P = [0.45, 0.95];
  let savedPicture = null;
  let savedCurves = null;
  const originalAlpha = fs.readFileSync(curveFile(3), 'utf8');

  await test('a click on the curves adds a point to the active (alpha) curve and the picture changes', async () => {
    await page.keyboard.press('4');
    const c0 = await curves();
    const p0 = await digest(page);
    const [x, y] = await toPage(P[0], P[1]);
    await page.mouse.click(x, y);
    const c1 = await curves();
    assert(c1[3].length === c0[3].length + 1, `alpha has ${c1[3].length} points, was ${c0[3].length}`);
    const added = c1[3].find((p) => close(p[0], P[0], 0.01) && close(p[1], P[1], 0.01));
    assert(added, `no point near ${P} in ${JSON.stringify(c1[3])}`);
    await waitFull(page);
    const dd = diff(p0, await digest(page));
    assert(dd > 2, `the picture barely changed (mean |Δ| ${dd.toFixed(2)})`);
    await shot('06-point-added');
  });

  await test('a click near a point selects it rather than adding one', async () => {
    const c0 = await curves();
    const pt = c0[3].find((p) => close(p[0], P[0], 0.01));
    const [x, y] = await toPage(pt[0], pt[1]);
    await page.mouse.click(x + 3, y + 2);
    const c1 = await curves();
    assert(c1[3].length === c0[3].length, `a point was added: ${c1[3].length} vs ${c0[3].length}`);
    const sel = await page.evaluate(() => window.tvr.selected);
    assert(close(c1[3][sel][0], pt[0]), `selected ${JSON.stringify(c1[3][sel])}, expected ${pt}`);
  });

  await test('P writes the curve files with that point, keeping *.bak', async () => {
    const n0 = await page.evaluate(() => window.tvr.saved);
    await page.keyboard.press('p');
    await page.waitForFunction((n) => window.tvr.saved > n, n0, { timeout: 10000 });
    const alpha = readCurve(curveFile(3));
    assert(alpha.some((p) => close(p[0], P[0], 0.01) && close(p[1], P[1], 0.01)), `${curveFile(3)} lacks ${P}: ${JSON.stringify(alpha)}`);
    const c = await curves();
    for (let k = 0; k < 4; k++) {
      const file = readCurve(curveFile(k));
      assert(JSON.stringify(file) === JSON.stringify(c[k]), `${CHANNELS[k]} file ${JSON.stringify(file)} != page ${JSON.stringify(c[k])}`);
      assert(fs.existsSync(`${curveFile(k)}.bak`), `no ${curveFile(k)}.bak`);
    }
    assert(fs.readFileSync(`${curveFile(3)}.bak`, 'utf8') === originalAlpha, 'the alpha backup is not the previous version');
    const leftovers = fs.readdirSync(SCENE_DIR).filter((f) => f.includes('.tmp-'));
    assert(leftovers.length === 0, `temporary files left: ${leftovers}`);
    savedCurves = c;
    savedPicture = await digest(page);
  });

  await test('after another edit, L restores the saved curves and their picture', async () => {
    // Drag the new point down to 0.1.
    const [x, y] = await toPage(P[0], P[1]);
    const [, y2] = await toPage(P[0], 0.1);
    await page.mouse.move(x, y);
    await page.mouse.down();
    for (let i = 1; i <= 10; i++) {
      await page.mouse.move(x, y + ((y2 - y) * i) / 10);
      await sleep(20);
    }
    await page.mouse.up();
    await waitFull(page);
    const edited = await curves();
    assert(JSON.stringify(edited) !== JSON.stringify(savedCurves), 'the drag did not change the curves');
    assert(edited[3].some((p) => close(p[0], P[0], 0.01) && close(p[1], 0.1, 0.01)), `the point did not move: ${JSON.stringify(edited[3])}`);
    assert(diff(savedPicture, await digest(page)) > 1, 'moving the point did not change the picture');
    await shot('07-point-moved');
    const n0 = await page.evaluate(() => window.tvr.loaded);
    await page.keyboard.press('l');
    await page.waitForFunction((n) => window.tvr.loaded > n, n0, { timeout: 10000 });
    await waitFull(page);
    const restored = await curves();
    assert(JSON.stringify(restored) === JSON.stringify(savedCurves), `L gave ${JSON.stringify(restored)}, saved ${JSON.stringify(savedCurves)}`);
    const dd = diff(savedPicture, await digest(page));
    assert(dd < 0.01, `the restored picture differs from the saved one (mean |Δ| ${dd})`);
    await shot('08-loaded');
  });

  await test('a right click deletes a point', async () => {
    const c0 = await curves();
    const [x, y] = await toPage(P[0], P[1]);
    const p0 = await digest(page);
    await page.mouse.click(x, y, { button: 'right' });
    const c1 = await curves();
    assert(c1[3].length === c0[3].length - 1, `alpha has ${c1[3].length} points, was ${c0[3].length}`);
    assert(!c1[3].some((p) => close(p[0], P[0], 0.01)), `the point is still there: ${JSON.stringify(c1[3])}`);
    await waitFull(page);
    assert(diff(p0, await digest(page)) > 2, 'deleting the point did not change the picture');
    await shot('09-point-deleted');
  });

  await test('keys 1-4 and the buttons choose the active curve', async () => {
    await page.keyboard.press('1');
    assert((await page.evaluate(() => window.tvr.active)) === 0, 'key 1 did not choose red');
    await page.click('#channels button[data-curve="2"]');
    assert((await page.evaluate(() => window.tvr.active)) === 2, 'the Blue button did not choose blue');
    await page.keyboard.press('4');
    assert((await page.evaluate(() => window.tvr.active)) === 3, 'key 4 did not choose alpha');
  });

  await test('the slice-count and light controls re-render with the new settings', async () => {
    await page.locator('#slices').fill('64');
    const f = await waitFull(page);
    assert(f.slices === 64, `frame has ${f.slices} slices`);
    const p0 = await digest(page);
    await page.locator('#light-h').fill('60');
    await waitFull(page);
    const l = (await view()).light;
    assert(l[0] > 0.6, `light ${l} does not point right`);
    assert(diff(p0, await digest(page)) > 0.5, 'moving the light did not change the picture');
    await shot('10-light-moved');
  });

  await test('view up +z turns the picture and R resets the orbit', async () => {
    const p0 = await digest(page);
    await page.selectOption('#up', '+z');
    await waitFull(page);
    assert((await view()).up === '+z', `view up is ${(await view()).up}`);
    assert(diff(p0, await digest(page)) > 0.5, 'view up +z did not change the picture');
    await page.evaluate(() => {
      window.tvr.view.azimuth = 40;
      window.tvr.view.elevation = 20;
    });
    await page.keyboard.press('r');
    await waitFull(page);
    const v = await view();
    assert(v.azimuth === 0 && v.elevation === 0 && v.up === '+z', `after R: ${JSON.stringify(v)}`);
    await shot('11-view-up-z');
    await page.selectOption('#up', '+y');
    await waitFull(page);
  });

  await test('the Save PNG button downloads the frame shown as a 512x512 PNG', async () => {
    const [dl] = await Promise.all([page.waitForEvent('download'), page.click('#save-png')]);
    const file = path.join(OUT, 'saved-frame.png');
    await dl.saveAs(file);
    const b = fs.readFileSync(file);
    assert(b.slice(1, 4).toString() === 'PNG', 'not a PNG');
    assert(b.readUInt32BE(16) === 512 && b.readUInt32BE(20) === 512, `PNG is ${b.readUInt32BE(16)} x ${b.readUInt32BE(20)}`);
    assert(/\.png$/.test(dl.suggestedFilename()), dl.suggestedFilename());
  });

  await test('a huge view gives way to the next one, and alone stays within the work bound, saying so', async () => {
    // What the page's protocol accepts at most: 8192 slices, a 4096² light
    // buffer, scattering 10 (minutes a frame, unbounded).
    const v0 = await view();
    const huge = { slices: 8192, shadow_res: 4096, scattering: 10 };
    const back = { slices: v0.slices, shadow_res: v0.shadow_res, scattering: v0.scattering };
    await page.evaluate((h) => Object.assign(window.tvr.view, h), huge);
    await page.keyboard.press('w');
    await sleep(300);
    await page.evaluate((b) => Object.assign(window.tvr.view, b), back);
    const t0 = Date.now();
    await page.keyboard.press('s');
    const f = await waitFull(page, 30000);
    const dt = Date.now() - t0;
    // One process abandons the frame in flight; under mpirun every frame
    // ends, bounded by the work bound (5 s).
    const ranks = Number(process.env.TVR_RANKS || 1);
    const bound = ranks === 1 ? 2000 : 10000;
    assert(dt < bound, `the next view took ${dt} ms (bound ${bound} ms)`);
    assert(f.slices === v0.slices && f.shadow_res === v0.shadow_res, `frame ${f.slices} slices, ${f.shadow_res}²`);
    // The huge view alone: rendered reduced, within seconds, with a note.
    await page.evaluate((h) => Object.assign(window.tvr.view, h), huge);
    const t1 = Date.now();
    await page.keyboard.press('w');
    const g = await waitFull(page, 60000);
    const dt1 = Date.now() - t1;
    assert(dt1 < 15000, `the huge view took ${dt1} ms`);
    assert(g.shadow_res < 4096 || g.slices < 8192, `rendered at ${g.slices} slices, ${g.shadow_res}²`);
    assert(/8192 slices/.test(g.note || ''), `no note: ${g.note}`);
    await sleep(600);
    const st = await page.textContent('#status');
    assert(st.includes('would take'), `#status "${st}" does not say the frame was reduced`);
    await page.evaluate((b) => Object.assign(window.tvr.view, b), back);
    await page.keyboard.press('s');
    const h = await waitFull(page, 30000);
    assert(!h.note, `a normal view has a note: ${h.note}`);
  });

  await test('malformed and oversized messages are ignored; the viewer goes on', async () => {
    const r = await page.evaluate(async (u) => {
      const ws = new WebSocket(u);
      ws.binaryType = 'arraybuffer';
      const texts = [];
      ws.onmessage = (e) => typeof e.data === 'string' && texts.push(JSON.parse(e.data).type);
      await new Promise((res, rej) => {
        ws.onopen = res;
        ws.onerror = rej;
      });
      for (const m of [
        'garbage',
        '{}',
        '{"type":"view"}',
        '{"type":"save","curves":[[[0,0]]],"path":"/tmp/evil.curve"}',
        '{"type":"load","path":"/etc/passwd"}',
        '{"type":"view","seq":1,"preview":false,"view":{"azimuth":"x"},"curves":[]}',
        JSON.stringify({ type: 'save', curves: [[[0.5, 0], [0.5, 1]], [[0, 0]], [[0, 0]], [[0, 0]]] }),
      ])
        ws.send(m);
      ws.send(new Uint8Array([1, 2, 3]));
      await new Promise((res) => setTimeout(res, 300));
      const closed = new Promise((res) => (ws.onclose = (e) => res(e.code)));
      ws.send('x'.repeat(200 * 1024)); // over the 64 KiB bound: the server drops the connection
      const code = await Promise.race([closed, new Promise((res) => setTimeout(() => res('open'), 5000))]);
      return { texts, code };
    }, `${base.replace('http', 'ws')}/ws?token=${token}`);
    assert(r.texts[0] === 'hello', `no hello: ${r.texts}`);
    assert(r.texts.filter((t) => t === 'error').length >= 6, `expected error replies, got ${r.texts}`);
    assert(r.code !== 'open', 'an oversized message did not end the connection');
    assert(!fs.existsSync('/tmp/evil.curve'), 'a path from the client was written');
    const d0 = (await view()).distance;
    await page.keyboard.press('w');
    const f = await waitFull(page);
    assert(f.distance < d0, 'the viewer stopped answering');
    assert((await status(URL_)) === 200, 'the server stopped answering HTTP');
  });

  await test('reloading the page keeps its own view and gets the shared curves back from the server', async () => {
    const v0 = await view();
    const c0 = await curves();
    await page.reload();
    await waitFull(page);
    const v1 = await view();
    assert(close(v1.azimuth, v0.azimuth, 1e-9) && close(v1.distance, v0.distance, 1e-9), `view ${JSON.stringify(v1)} vs ${JSON.stringify(v0)}`);
    assert(JSON.stringify(await curves()) === JSON.stringify(c0), 'curves differ after reload');
    await shot('11-reloaded');
  });

  await test('a second page is a viewer of its own: its own camera, the curves shared both ways', async () => {
    const other = await browser.context.newPage();
    other.on('pageerror', (e) => errors.push(String(e)));
    await other.goto(URL_);
    await waitFull(other);
    const v0 = await view();
    // The new page starts at the scene's start view, not this page's.
    const ov = await other.evaluate(() => Object.assign({}, window.tvr.view));
    assert(close(ov.azimuth, 0, 1e-9), `the second page started at azimuth ${ov.azimuth}`);
    // It turns its camera: this page keeps its own, and gets no frame of the other's.
    const shown0 = await page.evaluate(() => window.tvr.frames.length);
    await other.evaluate(() => {
      window.tvr.view.azimuth = 200;
    });
    await other.keyboard.press('w');
    const of = await waitFull(other);
    assert(close(of.azimuth, 200, 1e-9), `the second page shows azimuth ${of.azimuth}`);
    await sleep(300);
    const mine = await page.evaluate((n) => window.tvr.frames.slice(n), shown0);
    assert(mine.every((f) => close(f.azimuth, v0.azimuth, 1e-9)), `this page got frames of the other's camera: ${mine.map((f) => f.azimuth)}`);
    // It edits the curves: this page is told, shows them, and its picture changes at its own camera.
    const c0 = await curves();
    const p0 = await digest(page);
    const n0 = await page.evaluate(() => window.tvr.curvesChanged || 0);
    // (The pages share one layout: this page's curve box is the other's.)
    await other.keyboard.press('4');
    const [x, y] = await toPage(P[0], P[1]);
    await other.mouse.click(x, y);
    await page.waitForFunction((n) => (window.tvr.curvesChanged || 0) > n, n0, { timeout: 10000 });
    const c1 = await curves();
    const oc = await other.evaluate(() => JSON.parse(JSON.stringify(window.tvr.curves)));
    assert(JSON.stringify(c1) === JSON.stringify(oc), `the pages' curves differ: ${JSON.stringify(c1[3])} vs ${JSON.stringify(oc[3])}`);
    assert(JSON.stringify(c1) !== JSON.stringify(c0), 'the curves did not change here');
    await page.waitForFunction(() => window.tvr.shown && window.tvr.shown.quality === 'full' && window.tvr.frames.length > 0, null, { timeout: 30000 });
    await sleep(1500);
    const f = await page.evaluate(() => window.tvr.shown);
    assert(close(f.azimuth, v0.azimuth, 1e-9), `this page's frame is at azimuth ${f.azimuth}`);
    const dd = diff(p0, await digest(page));
    assert(dd > 1, `this page's picture did not change with the other's curves (mean |Δ| ${dd.toFixed(2)})`);
    await shot('12-curves-from-another-viewer');
    await other.close();
  });

  await test('no script errors on the page', async () => {
    assert(errors.length === 0, errors.join('\n'));
  });

  await browser.close();
  fs.writeFileSync(path.join(OUT, 'results.json'), JSON.stringify({ passed, failed, results }, null, 2));
  console.log(`${passed} passed, ${failed} failed`);
  process.exit(failed ? 1 : 0);
})().catch((e) => {
  console.log(`FAIL - the test script itself: ${e.stack || e}`);
  fs.writeFileSync(path.join(OUT, 'results.json'), JSON.stringify({ passed, failed: failed + 1, results }, null, 2));
  console.log(`${passed} passed, ${failed + 1} failed`);
  process.exit(1);
});
