// Benchmark of the viewer (not a test): frames per second shown in #view
// during a scripted drag, each frame tagged with its quality, and the time
// from the last input to the full-quality frame.
//
//   node tests-web/bench.js [--scene CFG] [--tvr BIN] [--seconds 5] [--rate 60]
//                           [--trials 3] [--json] [--shot FILE.png]
//                           [-- extra tvr serve flags]
//
// Defaults: the seed's CT head (../shared/data/seed_format/cthead/cthead.cfg)
// at 512 × 512, a 5 s left-drag at 60 input events per second, then 3 stops
// (the 5 s drag's and two 1 s drags') timed to the full-quality frame.
// Needs `cargo build --release -p tvr`, Debian's chromium and
// `npm ci` in tests-web/ (run.sh installs both).
'use strict';
const path = require('node:path');
const { startServer, launch, waitFull, sleep } = require('./lib');

function args() {
  const a = process.argv.slice(2);
  const o = {
    tvr: path.join(__dirname, '..', 'target', 'release', 'tvr'),
    scene: path.join(__dirname, '..', '..', 'shared', 'data', 'seed_format', 'cthead', 'cthead.cfg'),
    seconds: 5,
    rate: 60,
    trials: 3,
    json: false,
    extra: [],
  };
  for (let i = 0; i < a.length; i++) {
    const k = a[i];
    if (k === '--') {
      o.extra = a.slice(i + 1);
      break;
    } else if (k === '--json') o.json = true;
    else if (['--tvr', '--scene', '--shot'].includes(k)) o[k.slice(2)] = a[++i];
    else if (['--seconds', '--rate', '--trials'].includes(k)) o[k.slice(2)] = Number(a[++i]);
    else {
      console.error(`bench.js: unknown argument ${k}`);
      process.exit(2);
    }
  }
  return o;
}

const median = (v) => {
  if (!v.length) return NaN;
  const s = [...v].sort((x, y) => x - y);
  const n = s.length;
  return n % 2 ? s[(n - 1) / 2] : (s[n / 2 - 1] + s[n / 2]) / 2;
};
const avg = (v) => (v.length ? v.reduce((s, x) => s + x, 0) / v.length : NaN);
const f1 = (x) => (Number.isFinite(x) ? x.toFixed(1) : '-');

// Drags on #view for `seconds` at `rate` moves per second (a horizontal
// sweep with a little vertical motion), then releases; returns the page's
// clock at the release's input and the frames seen since the drag began.
async function drag(page, seconds, rate) {
  const b = await page.locator('#view').boundingBox();
  const [cx, cy] = [b.x + b.width / 2, b.y + b.height / 2];
  await page.mouse.move(cx, cy);
  const n0 = await page.evaluate(() => window.tvr.frames.length);
  const s0 = await page.evaluate(() => window.tvr.seq);
  await page.mouse.down();
  const t0 = await page.evaluate(() => performance.now());
  const start = Date.now();
  const count = Math.round(seconds * rate);
  for (let i = 1; i <= count; i++) {
    const due = start + (i * 1000) / rate;
    const wait = due - Date.now();
    if (wait > 0) await sleep(wait);
    const t = i / rate;
    await page.mouse.move(cx + 180 * Math.sin((2 * Math.PI * t) / 2.5), cy + 60 * Math.sin((2 * Math.PI * t) / 1.7));
  }
  const tMoveEnd = await page.evaluate(() => performance.now());
  await page.mouse.up();
  const full = await waitFull(page, 60000);
  return page.evaluate(
    ({ n0, s0, t0, tMoveEnd }) => {
      const t = window.tvr;
      const inputs = new Map(t.inputs.filter((i) => i.seq > s0).map((i) => [i.seq, i.t]));
      const frames = t.frames.slice(n0).map((f) => Object.assign({ latency: f.t - (inputs.get(f.input) ?? NaN) }, f));
      return { t0, tMoveEnd, last: t.lastInput, full: t.shown, frames, inputs: t.seq - s0 };
    },
    { n0, s0, t0, tMoveEnd }
  ).then((r) => Object.assign(r, { fullHeader: full }));
}

(async () => {
  const o = args();
  const server = await startServer(o.tvr, o.scene, ['--width', '512', '--height', '512', ...o.extra]);
  const browser = await launch();
  const { page } = browser;
  try {
    await page.goto(server.url);
    const first = await waitFull(page, 120000);
    // One full frame more, for a warm full-frame time.
    await page.keyboard.press('s');
    await page.keyboard.up('s');
    const warm = await waitFull(page, 60000);

    const trials = [];
    for (let k = 0; k < o.trials; k++) {
      trials.push(await drag(page, k === 0 ? o.seconds : 1, o.rate));
      await sleep(300);
    }
    const main = trials[0];
    const during = main.frames.filter((f) => f.t >= main.t0 && f.t <= main.tMoveEnd);
    const span = (main.tMoveEnd - main.t0) / 1000;
    const prev = during.filter((f) => f.quality === 'preview');
    const full = during.filter((f) => f.quality === 'full');
    const stops = trials.map((r) => r.full.t - r.last.t);
    const rendered = during.length ? during[during.length - 1].frame - during[0].frame + 1 : 0;
    const result = {
      scene: o.scene,
      width: first.width,
      height: first.height,
      full_slices: first.slices,
      full_shadow_res: first.shadow_res,
      ranks: first.ranks,
      full_frame_render_ms: warm.render_ms,
      full_frame_composite_ms: warm.composite_ms,
      full_frame_encode_ms: warm.encode_ms,
      drag_seconds: span,
      input_events: main.inputs,
      input_events_per_second: main.inputs / span,
      frames_shown: during.length,
      fps_shown: during.length / span,
      preview_frames: prev.length,
      full_frames: full.length,
      preview_width: prev[0] ? prev[0].width : null,
      preview_height: prev[0] ? prev[0].height : null,
      preview_slices: prev[0] ? prev[0].slices : null,
      preview_shadow_res: prev[0] ? prev[0].shadow_res : null,
      preview_render_ms_median: median(prev.map((f) => f.render_ms)),
      preview_encode_ms_median: median(prev.map((f) => f.encode_ms)),
      preview_input_to_display_ms_median: median(prev.map((f) => f.latency).filter(Number.isFinite)),
      frames_rendered_during_drag: rendered,
      last_input_to_full_frame_ms: stops,
      last_input_to_full_frame_ms_median: median(stops),
    };
    if (o.shot) await page.screenshot({ path: o.shot });
    if (o.json) {
      console.log(JSON.stringify(result, null, 2));
    } else {
      console.log(`${path.basename(o.scene)}: ${result.width} x ${result.height}, ${result.full_slices} slices, ${result.full_shadow_res}² light buffer, ${result.ranks} rank(s)`);
      console.log(`  full frame (still): render ${f1(result.full_frame_render_ms)} ms, composite ${f1(result.full_frame_composite_ms)} ms, encode ${f1(result.full_frame_encode_ms)} ms (PNG)`);
      console.log(`  drag ${span.toFixed(2)} s, ${result.input_events} input events (${f1(result.input_events_per_second)}/s)`);
      console.log(`  shown in #view during the drag: ${result.frames_shown} frames = ${result.fps_shown.toFixed(2)} fps (${prev.length} preview, ${full.length} full)`);
      console.log(`  preview ${result.preview_width} x ${result.preview_height}, ${result.preview_slices} slices, ${result.preview_shadow_res}² light: render ${f1(result.preview_render_ms_median)} ms, encode ${f1(result.preview_encode_ms_median)} ms (JPEG), input to display ${f1(result.preview_input_to_display_ms_median)} ms (medians)`);
      console.log(`  last input to full-quality frame shown: ${stops.map(f1).join(', ')} ms (median ${f1(result.last_input_to_full_frame_ms_median)})`);
      const tags = during.map((f) => (f.quality === 'preview' ? 'p' : 'F')).join('');
      console.log(`  frame qualities in order (p preview, F full): ${tags}`);
    }
  } finally {
    await browser.close();
    server.proc.kill('SIGTERM');
  }
})().catch((e) => {
  console.error(`bench.js: ${e.stack || e}`);
  process.exit(1);
});
