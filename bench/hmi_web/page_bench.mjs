// The operators' page over a long run, in Debian's chromium (headless, puppeteer-core): the
// time from a profile's arrival at the bridge to its drawing on the page (p50/p99/max), and the
// browser's memory (JS heap; proportional set size of the page's renderer and of every chromium
// process) every 10 s. Run by page_bench.sh; prints one JSON document.
//   node page_bench.mjs URL MINUTES SCREENSHOT.png
import puppeteer from 'puppeteer-core';
import { readFileSync, readdirSync } from 'node:fs';

const [url, minutes, screenshot] = process.argv.slice(2);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// PSS (kB) of a process, from /proc/PID/smaps_rollup; 0 if gone.
function pss(pid) {
  try {
    const m = /^Pss:\s+(\d+) kB/m.exec(readFileSync('/proc/' + pid + '/smaps_rollup', 'utf8'));
    return m ? Number(m[1]) : 0;
  } catch { return 0; }
}
// Every process under `root` (chromium's browser process), with its command line.
function tree(root) {
  const parent = new Map();
  for (const d of readdirSync('/proc')) {
    if (!/^\d+$/.test(d)) continue;
    try {
      const stat = readFileSync('/proc/' + d + '/stat', 'utf8');
      parent.set(Number(d), Number(stat.slice(stat.lastIndexOf(')') + 2).split(' ')[1]));
    } catch { /* gone */ }
  }
  const out = [root];
  for (let i = 0; i < out.length; ++i) for (const [p, pp] of parent) if (pp === out[i]) out.push(p);
  return out.map((pid) => {
    let cmd = '';
    try { cmd = readFileSync('/proc/' + pid + '/cmdline', 'utf8'); } catch { /* gone */ }
    return { pid, renderer: cmd.includes('--type=renderer') };
  });
}

const browser = await puppeteer.launch({
  executablePath: process.env.FLATSIGHT_CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage', '--no-first-run', '--disable-extensions',
         '--enable-precise-memory-info'],
});
const page = await browser.newPage();
await page.setViewport({ width: 1600, height: 1100 });
const errors = [];
page.on('pageerror', (e) => errors.push(String(e)));
await page.goto(url, { waitUntil: 'load' });
const cdp = await page.createCDPSession();
await cdp.send('Performance.enable');
const samples = [];
const t0 = Date.now();
const end = t0 + Number(minutes) * 60000;
let shot = false;
while (Date.now() < end) {
  await sleep(10000);
  const m = Object.fromEntries((await cdp.send('Performance.getMetrics')).metrics.map((x) => [x.name, x.value]));
  const procs = tree(browser.process().pid);
  const renderers = procs.filter((p) => p.renderer).map((p) => pss(p.pid));
  samples.push({
    t_s: Math.round((Date.now() - t0) / 1000),
    js_heap_used_mb: m.JSHeapUsedSize / 1e6, js_heap_total_mb: m.JSHeapTotalSize / 1e6, dom_nodes: m.Nodes,
    renderer_pss_mb: Math.max(0, ...renderers) / 1024, chromium_pss_mb: procs.reduce((s, p) => s + pss(p.pid), 0) / 1024,
    rows: await page.evaluate(() => window.flatsight.rows.length),
  });
  if (!shot && screenshot && Date.now() - t0 > 45000) {
    await page.screenshot({ path: screenshot, fullPage: true });
    shot = true;
  }
}
const lat = await page.evaluate(() => window.flatsight.stats.drawn.map((d) => d.latency_ms));
const reconnects = await page.evaluate(() => window.flatsight.stats.reconnects);
await browser.close();
const sorted = [...lat].sort((a, b) => a - b);
const q = (f) => (sorted.length ? sorted[Math.min(sorted.length - 1, Math.floor(f * (sorted.length - 1) + 0.5))] : null);
const max = (k) => Math.max(...samples.map((s) => s[k]));
console.log(JSON.stringify({
  url, minutes: Number(minutes), chromium: 'Debian chromium, headless',
  draw_latency_ms: { profiles: lat.length, note: 'kept: the last 1000 to 2000 profiles', p50: q(0.5), p99: q(0.99), max: sorted[sorted.length - 1] ?? null },
  memory_mb: { js_heap_used_max: max('js_heap_used_mb'), renderer_pss_max: max('renderer_pss_mb'), chromium_pss_max: max('chromium_pss_mb'),
               renderer_pss_first: samples[0]?.renderer_pss_mb, renderer_pss_last: samples[samples.length - 1]?.renderer_pss_mb },
  reconnects, page_errors: errors, samples,
}, null, 1));
