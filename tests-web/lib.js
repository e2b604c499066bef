// Helpers shared by the viewer's browser tests and its benchmark: start
// `tvr serve`, launch headless Chromium, wait for frames, digest pixels.
'use strict';
const { spawn } = require('node:child_process');
const fs = require('node:fs');
const os = require('node:os');
const path = require('node:path');
const { chromium } = require('playwright-core');

const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const CHROMIUM_ARGS = [
  '--headless',
  '--no-sandbox',
  '--disable-gpu',
  '--disable-quic',
  '--no-first-run',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
];

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// Starts `tvr serve SCENE --port 0 ARGS…`; resolves with { url, base,
// proc, stderr() } once it printed its URL.
function startServer(tvr, scene, args = [], timeoutMs = 120000) {
  return new Promise((resolve, reject) => {
    const proc = spawn(tvr, ['serve', scene, '--port', '0', ...args], {
      stdio: ['ignore', 'pipe', 'pipe'],
    });
    let out = '';
    let err = '';
    const timer = setTimeout(() => {
      proc.kill('SIGKILL');
      reject(new Error(`tvr serve printed no URL in ${timeoutMs} ms; stderr: ${err}`));
    }, timeoutMs);
    proc.stderr.on('data', (d) => {
      err += d;
    });
    proc.stdout.on('data', (d) => {
      out += d;
      const line = out.split('\n').find((l) => l.startsWith('http://'));
      if (line) {
        clearTimeout(timer);
        const url = line.trim();
        resolve({ url, base: url.replace(/\/\?token=.*$/, ''), proc, stdout: () => out, stderr: () => err });
      }
    });
    proc.on('exit', (code) => {
      clearTimeout(timer);
      reject(new Error(`tvr serve exited with ${code}; stderr: ${err}`));
    });
  });
}

async function launch(opts = {}) {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'tvr-chromium-'));
  const context = await chromium.launchPersistentContext(dir, {
    executablePath: CHROMIUM,
    args: CHROMIUM_ARGS,
    viewport: { width: 1120, height: 800 },
    acceptDownloads: true,
    ...opts,
  });
  const page = context.pages()[0] || (await context.newPage());
  return {
    context,
    page,
    close: async () => {
      await context.close();
      fs.rmSync(dir, { recursive: true, force: true });
    },
  };
}

// Waits for a full-quality frame that shows the page's latest input.
async function waitFull(page, timeout = 30000) {
  await page.waitForFunction(
    () => {
      const t = window.tvr;
      return t && t.shown && t.shown.quality === 'full' && t.shown.input >= t.lastInput.seq;
    },
    null,
    { timeout, polling: 20 }
  );
  return page.evaluate(() => window.tvr.shown);
}

// The frame in #view, 64 × 64, RGB, as plain numbers.
function digest(page) {
  return page.evaluate(() => {
    const img = document.getElementById('view');
    const c = document.createElement('canvas');
    c.width = 64;
    c.height = 64;
    const ctx = c.getContext('2d');
    ctx.drawImage(img, 0, 0, 64, 64);
    const d = ctx.getImageData(0, 0, 64, 64).data;
    const out = [];
    for (let i = 0; i < d.length; i += 4) out.push(d[i], d[i + 1], d[i + 2]);
    return out;
  });
}

// Mean absolute difference of two digests, 0–255.
function diff(a, b) {
  let s = 0;
  for (let i = 0; i < a.length; i++) s += Math.abs(a[i] - b[i]);
  return s / a.length;
}

const mean = (a) => a.reduce((s, x) => s + x, 0) / a.length;

module.exports = { startServer, launch, waitFull, digest, diff, mean, sleep, CHROMIUM };
