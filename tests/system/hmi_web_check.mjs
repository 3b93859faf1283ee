// The operators' page in Debian's chromium, headless, driven by puppeteer-core (installed at test
// time; no browser downloaded). Prints one JSON line with what the page showed; the C++ test
// (hmi_web_test.cpp) compares it with the samples it took from DDS.
//   node hmi_web_check.mjs chain URL TOKEN   live chain: map, numbers, history, reload, actions
//   node hmi_web_check.mjs basic URL         read-only bridge: no buttons, 403; reconnects after a restart
import puppeteer from 'puppeteer-core';
import { createHash } from 'node:crypto';

const [mode, url, token] = process.argv.slice(2);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const log = (...a) => console.error('[hmi_web_check]', ...a);

const browser = await puppeteer.launch({
  executablePath: process.env.FLATSIGHT_CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage', '--no-first-run', '--disable-extensions'],
});
const out = { mode };
const errors = [];     // exceptions in the page's script
const console_errors = [];  // what the page's console reported (the refused actions among them)
async function open(context) {
  const page = await context.newPage();
  await page.setViewport({ width: 1600, height: 1000 });
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') console_errors.push(m.text()); });
  await page.goto(url, { waitUntil: 'load' });
  return page;
}
const mapHash = (page) => page.evaluate(() => document.getElementById('map').toDataURL())
  .then((d) => createHash('sha1').update(d).digest('hex'));
// What the page shows of the latest profile: the texts, and the numbers behind them.
const shown = (page) => page.evaluate(() => {
  const f = window.flatsight;
  if (!f.latest) return null;
  const t = (id) => document.getElementById(id).textContent;
  return {
    strip_id: f.latest.strip_id, interval: Number(t('p-interval')), max: t('p-max'), defect: t('p-defect'),
    steepness: t('p-steep'), flags: t('p-flags'),
    zones: [...document.querySelectorAll('#zones div')].map((d) => d.lastChild.textContent),
    fibres: [...document.querySelectorAll('#fibres div')].map((d) => d.textContent.split(': ')[1]),
    exact: { interval: f.latest.interval, defect: f.latest.defect, max_iunits: f.latest.max_iunits,
             zone_iunits: f.latest.zone_iunits, iunits: f.latest.iunits },
  };
});
const post = (page, action, auth) => page.evaluate(async (action, auth) => {
  const headers = auth ? { Authorization: auth } : {};
  const r = await fetch('/api/recorder/' + action, { method: 'POST', headers });
  return r.status;
}, action, auth);

try {
  if (mode === 'chain') {
    const a = await open(browser.defaultBrowserContext());
    const other = await browser.createBrowserContext();  // a second browser, its own connection
    const b = await open(other);
    for (const p of [a, b]) {
      await p.waitForFunction(() => document.getElementById('link').textContent === 'live', { timeout: 30000, polling: 50 });
    }
    console.log('READY');  // the test starts the camera now
    const t0 = Date.now();
    await a.waitForFunction(() => window.flatsight.latest !== null, { timeout: 90000, polling: 50 });
    // From the first profile drawn on, the live panels (header, map, latest profile) only change
    // texts in place: a node added per profile is garbage the renderer keeps (docs/hmi.md).
    await a.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => setTimeout(() => {
      window.__added = { nodes: 0, profiles_from: window.flatsight.stats.drawn.length };
      const count = (records) => { for (const r of records) window.__added.nodes += r.addedNodes.length; };
      const mo = new MutationObserver(count);
      for (const sel of ['header', '.map-panel', '.profile-panel']) {
        mo.observe(document.querySelector(sel), { childList: true, subtree: true });
      }
      window.__addedObserver = mo;
      resolve();
    }, 0))));
    const profiles = new Map();
    const hashes = new Set();
    let strip = '';
    let listed = false;
    const seen = [];  // what each poll saw (ms after READY, interval shown, map rows): for a failure's report
    const until = Date.now() + 100000;
    while (Date.now() < until && !listed) {
      const s = await shown(a);
      if (s && (seen.length === 0 || seen[seen.length - 1][1] !== s.interval) && seen.length < 200) {
        seen.push([Date.now() - t0, s.interval, await a.evaluate(() => window.flatsight.rows.length)]);
      }
      if (s && !profiles.has(s.interval) && s.interval === s.exact.interval) {
        profiles.set(s.interval, s);
        strip = s.strip_id;
        await sleep(30);  // the map is drawn on the next animation frame
        hashes.add(await mapHash(a));
      }
      if (strip) {
        listed = await a.evaluate((id) => {
          const row = document.querySelector('#history tr[data-strip="' + id + '"]');
          return !!row && row.dataset.complete === 'true';
        }, strip);
      }
      await sleep(80);
    }
    out.strip_id = strip;
    out.profiles = [...profiles.values()];
    out.distinct_maps = hashes.size;
    out.history_listed = listed;
    out.seen = seen;
    out.loop_ms = Date.now() - t0;
    out.reconnects = await a.evaluate(() => window.flatsight.stats.reconnects);
    out.snapshots = await a.evaluate(() => window.flatsight.stats.snapshots);
    out.second_page_profiles = await b.evaluate(() => window.flatsight.stats.drawn.length);
    out.second_page_rows = await b.evaluate(() => window.flatsight.rows.length);
    out.latencies_ms = await a.evaluate(() => window.flatsight.stats.drawn.map((d) => d.latency_ms));
    out.live_nodes_added = await a.evaluate(() => { window.__addedObserver.takeRecords().forEach((r) => { window.__added.nodes += r.addedNodes.length; });
      return { nodes: window.__added.nodes, profiles: window.flatsight.stats.drawn.length - window.__added.profiles_from }; });
    // A reload draws the same map from the bridge's snapshot.
    await sleep(300);
    out.rows_before = await a.evaluate(() => window.flatsight.rows.length);
    const before = await mapHash(a);
    await a.reload({ waitUntil: 'load' });
    await a.waitForFunction((n) => window.flatsight.stats.snapshots >= 1 && window.flatsight.rows.length === n,
                            { timeout: 20000, polling: 50 }, out.rows_before);
    await sleep(300);
    out.rows_after = await a.evaluate(() => window.flatsight.rows.length);
    out.reload_same_map = (await mapHash(a)) === before;
    out.buttons_visible = await a.evaluate(() => !document.getElementById('rec-actions').hidden);
    out.action_without_token = await post(a, 'start', null);
    out.action_wrong_token = await post(a, 'start', 'Bearer not-the-token');
    out.action_with_token = await post(a, 'stop', 'Bearer ' + token);
    await other.close();
  } else if (mode === 'basic') {
    const a = await open(browser.defaultBrowserContext());
    await a.waitForFunction(() => document.getElementById('link').textContent === 'live', { timeout: 20000, polling: 50 });
    out.buttons_visible = await a.evaluate(() => !document.getElementById('rec-actions').hidden);
    out.action_without_token = await post(a, 'start', null);
    out.action_any_token = await post(a, 'start', 'Bearer 12345678');
    console.log('READY');  // the test restarts the bridge now
    await a.waitForFunction(() => document.getElementById('link').textContent === 'reconnecting',
                            { timeout: 20000, polling: 50 });
    out.saw_disconnect = true;
    await a.waitForFunction(() => document.getElementById('link').textContent === 'live' &&
                            window.flatsight.stats.snapshots >= 2, { timeout: 30000, polling: 100 });
    out.reconnected = true;
    out.snapshots = await a.evaluate(() => window.flatsight.stats.snapshots);
  } else {
    throw new Error('unknown mode ' + mode);
  }
} catch (e) {
  out.error = String(e);
}
out.page_errors = errors;
out.console_errors = console_errors;
await browser.close();
console.log(JSON.stringify(out));
