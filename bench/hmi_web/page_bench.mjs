// The operators' page over a long run, in Debian's chromium (headless, puppeteer-core): the
// time from a profile's arrival at the bridge to its drawing on the page (p50/p99/max), and the
// browser's memory every 10 s: the proportional set size (PSS, /proc/PID/smaps_rollup) of the
// page's renderer process and of every chromium process, the JS heap, DOM nodes and layout
// objects (DevTools Performance.getMetrics); chromium's own account of the renderer's memory by
// allocator (memory-infra dump) at the start and at the end. Run by page_bench.sh; prints one JSON document.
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
// The page's renderer: the process whose memory-infra dump holds canvases (the page has three;
// chromium's other renderers, about:blank and its omnibox pop-ups, have none).
const bcdp = await browser.target().createCDPSession();
async function memoryDump() {
  const events = [];
  bcdp.on('Tracing.dataCollected', (e) => events.push(...e.value));
  const done = new Promise((r) => bcdp.once('Tracing.tracingComplete', r));
  await bcdp.send('Tracing.start', { traceConfig: { includedCategories: ['disabled-by-default-memory-infra'],
    excludedCategories: ['*'], memoryDumpConfig: { triggers: [] } }, transferMode: 'ReportEvents' });
  await bcdp.send('Tracing.requestMemoryDump', { deterministic: false, levelOfDetail: 'light' });
  await bcdp.send('Tracing.end');
  await done;
  bcdp.removeAllListeners('Tracing.dataCollected');
  // pid -> allocator -> MB, the top-level allocators only.
  const out = {};
  for (const e of events) {
    if (e.ph !== 'v' || !e.args?.dumps?.allocators) continue;
    for (const [name, a] of Object.entries(e.args.dumps.allocators)) {
      if (name.includes('/') || !a.attrs?.size) continue;
      (out[e.pid] ||= {})[name] = parseInt(a.attrs.size.value, 16) / 1048576;
    }
  }
  return out;
}
await sleep(2000);
const dump0 = await memoryDump();
const pagePid = Number(Object.keys(dump0).find((pid) => dump0[pid].canvas > 0));
if (!pagePid) throw new Error('page_bench.mjs: no renderer with canvases in the memory dump');
const samples = [];
const t0 = Date.now();
const end = t0 + Number(minutes) * 60000;
let shot = false;
while (Date.now() < end) {
  await sleep(10000);
  const m = Object.fromEntries((await cdp.send('Performance.getMetrics')).metrics.map((x) => [x.name, x.value]));
  const procs = tree(browser.process().pid);
  samples.push({
    t_s: Math.round((Date.now() - t0) / 1000),
    js_heap_used_mb: m.JSHeapUsedSize / 1e6, js_heap_total_mb: m.JSHeapTotalSize / 1e6, dom_nodes: m.Nodes,
    layout_objects: m.LayoutObjects,
    renderer_pss_mb: pss(pagePid) / 1024, chromium_pss_mb: procs.reduce((s, p) => s + pss(p.pid), 0) / 1024,
    rows: await page.evaluate(() => window.flatsight.rows.length),
  });
  if (!shot && screenshot && Date.now() - t0 > 45000) {
    await page.screenshot({ path: screenshot, fullPage: true });
    shot = true;
  }
}
const dump1 = await memoryDump();
const rendererCount = tree(browser.process().pid).filter((p) => p.renderer).length;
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
  renderer: { pid: pagePid, renderers: rendererCount,
              allocators_mb_start: dump0[pagePid], allocators_mb_end: dump1[pagePid] },
  reconnects, page_errors: errors, samples,
}, null, 1));
