// The operators' page: live events from the bridge (server-sent events on /api/events), the map
// of the strip being rolled, the latest profile, the line's state and the strip history.
'use strict';

const page = {
  actions: false,
  strip: '',        // the strip being shown live
  tail: false,
  widthMm: 0,
  rows: [],         // {interval, start_m, end_m, iunits: [..., null where invalid]}
  latest: null,
  // Draw latency of each profile (ms from the bridge's reception to drawn), for docs/hmi.md.
  stats: { drawn: [], reconnects: 0, snapshots: 0 },
};
window.flatsight = page;

const $ = (id) => document.getElementById(id);
// A text node's text, changed only when it differs.
const setText = (node, text) => { if (node.nodeValue !== text) node.nodeValue = text; };
// An element's text: its one text node changed in place (textContent would replace the node).
const show = (el, text) => {
  const f = el.firstChild;
  if (f && f.nodeType === Node.TEXT_NODE && !f.nextSibling) setText(f, text);
  else el.textContent = text;
};
const fixed = (v, d) => (v === null || v === undefined || !Number.isFinite(v) ? '-' : v.toFixed(d));

// ---- colours and scale: the same as the PNG maps (libs/flatness render_map_png) ----

// 1, 1.5, 2, 2.5, 3, 4, 5, 6, 7.5 x 10^k at or above v.
function niceCeil(v) {
  if (!(v > 0)) return 1;
  const e = Math.pow(10, Math.floor(Math.log10(v)));
  for (const m of [1, 1.5, 2, 2.5, 3, 4, 5, 6, 7.5, 10]) if (m * e >= v * (1 - 1e-12)) return m * e;
  return 10 * e;
}
function niceStep(range, target) {
  const raw = range / Math.max(1, target);
  const e = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 2.5, 5, 10]) if (m * e >= raw) return m * e;
  return 10 * e;
}
// Blue (negative) - white (0) - red (positive); t in [-1, 1]. [r, g, b].
function diverging(t) {
  t = Math.max(-1, Math.min(1, t));
  const a = Math.abs(t);
  const hi = a < 0.75 ? 255 : 255 - ((a - 0.75) / 0.25) * 105;
  const g = a < 0.75 ? 255 * (1 - a / 0.75) : 0;
  return t >= 0 ? [hi, g, g] : [g, g, hi];
}
const GREY = [160, 160, 160];
// A map row's I-units as 32-bit floats, NaN where not valid: half the memory of a JS array, and
// no garbage per value over a long strip.
const packRow = (values) => Float32Array.from(values, (v) => (v === null ? NaN : v));
const invalid = (v) => v === null || v === undefined || Number.isNaN(v);

// The scale of a set of rows: signed if any value is negative; limit the 99th percentile of |I|
// rounded up (a few false points must not wash out the map). The magnitudes go into one buffer
// kept between redraws (no array of boxed numbers per profile).
let magBuf = new Float64Array(0);
function colourScale(rows) {
  let count = 0;
  for (const r of rows) count += r.iunits.length;
  if (magBuf.length < count) magBuf = new Float64Array(Math.max(count, 2 * magBuf.length));
  let lo = 0, hi = 0, n = 0;
  for (const r of rows) for (const v of r.iunits) {
    if (invalid(v)) continue;
    if (v < lo) lo = v;
    if (v > hi) hi = v;
    magBuf[n++] = Math.abs(v);
  }
  let p99 = 0;
  if (n) {
    const mags = magBuf.subarray(0, n).sort();
    p99 = mags[Math.floor((n - 1) * 99 / 100)];
  }
  const limit = niceCeil(Math.max(p99, 1e-3));
  const signed = lo < 0;
  return { signed, limit, cmin: signed ? -limit : 0, hi, clipped: Math.max(-lo, hi) > limit,
           colour: (v) => diverging(v / limit) };
}

// Colours as RGBA words for a canvas's pixel buffer (byte order of the platform), 1024 steps from
// -1 to 1 of the scale's limit: the map's pixels are written from it, no allocation per pixel.
const LITTLE = new Uint8Array(new Uint32Array([1]).buffer)[0] === 1;
const rgba = (c) => (LITTLE ? ((255 << 24) | (c[2] << 16) | (c[1] << 8) | c[0]) >>> 0
                            : ((c[0] << 24) | (c[1] << 16) | (c[2] << 8) | 255) >>> 0);
const STEPS = 1024;
const TABLE = Uint32Array.from({ length: STEPS + 1 }, (_, i) => rgba(diverging(-1 + (2 * i) / STEPS).map(Math.round)));
const GREY_RGBA = rgba(GREY), EMPTY_RGBA = rgba([248, 248, 248]), WHITE_RGBA = rgba([255, 255, 255]);
const tableColour = (v, limit) =>
  TABLE[Math.round((Math.max(-1, Math.min(1, v / limit)) + 1) * STEPS / 2)];

// ---- the map ----

function sizeCanvas(c) {
  const ratio = window.devicePixelRatio || 1;
  const w = Math.round(c.clientWidth * ratio), h = Math.round(c.clientHeight * ratio);
  if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
  const ctx = c.getContext('2d');
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  return { ctx, w: c.clientWidth, h: c.clientHeight, ratio };
}

// Draws `rows` (sorted by position) into canvas `c`: width across, length down, the last
// `windowM` metres (0: all), colour bar in I-units.
function drawMap(c, rows, widthMm, windowM) {
  const { ctx, w, h, ratio } = sizeCanvas(c);
  ctx.fillStyle = '#fff';
  ctx.fillRect(0, 0, w, h);
  const ml = 64, mr = 96, mt = 26, mb = 44;
  const pw = Math.max(10, w - ml - mr), ph = Math.max(10, h - mt - mb);
  ctx.font = '12px "DejaVu Sans", Arial, sans-serif';
  ctx.fillStyle = '#111';
  if (!rows.length) {
    ctx.strokeStyle = '#000';
    ctx.strokeRect(ml - 0.5, mt - 0.5, pw + 1, ph + 1);
    ctx.textAlign = 'center';
    ctx.fillText('waiting for the first profile of a strip', ml + pw / 2, mt + ph / 2);
    return null;
  }
  const last = rows[rows.length - 1];
  let y1 = last.end_m, y0 = rows[0].start_m;
  for (const r of rows) { y0 = Math.min(y0, r.start_m); y1 = Math.max(y1, r.end_m); }
  if (windowM > 0 && y1 - y0 > windowM) y0 = y1 - windowM;
  if (windowM > 0 && y1 - y0 < windowM) y1 = y0 + windowM;  // a strip starts at the top and grows down
  const visible = rows.filter((r) => r.end_m >= y0);
  const sc = colourScale(visible);
  const n = last.iunits.length;
  // Cells: each pixel row shows the profile whose interval centre is nearest (as the PNG).
  const W = Math.round(pw * ratio), H = Math.round(ph * ratio);
  // One pixel buffer per canvas, reused at every redraw, written as 32-bit words; the fibre of
  // each pixel column and the colours of the row being drawn are kept with it.
  if (!c._img || c._img.width !== W || c._img.height !== H) {
    c._img = ctx.createImageData(W, H);
    c._px = new Uint32Array(c._img.data.buffer);
    c._fibreOf = new Uint16Array(W);
    c._fibres = -1;
  }
  const img = c._img, px32 = c._px, fibreOf = c._fibreOf;
  if (c._fibres !== n) {
    for (let px = 0; px < W; ++px) fibreOf[px] = Math.min(n - 1, Math.floor(((px + 0.5) / W) * n));
    c._fibres = n;
    c._rowColours = new Uint32Array(n);
  }
  const rowColours = c._rowColours;
  const centres = visible.map((r) => 0.5 * (r.start_m + r.end_m));
  const measuredTo = last.end_m;
  let k = 0, coloured = -1;
  for (let py = 0; py < H; ++py) {
    const y = y0 + ((py + 0.5) / H) * (y1 - y0);
    const base = py * W;
    if (y > measuredTo) {
      px32.fill(EMPTY_RGBA, base, base + W);
      continue;
    }
    while (k + 1 < visible.length && Math.abs(centres[k + 1] - y) <= Math.abs(centres[k] - y)) ++k;
    if (coloured !== k) {
      const row = visible[k].iunits;
      for (let j = 0; j < n; ++j) {
        const v = j < row.length ? row[j] : NaN;
        rowColours[j] = invalid(v) ? GREY_RGBA : tableColour(v, sc.limit);
      }
      coloured = k;
    }
    for (let px = 0; px < W; ++px) px32[base + px] = rowColours[fibreOf[px]];
  }
  ctx.putImageData(img, Math.round(ml * ratio), Math.round(mt * ratio));
  // The strip's edges: the plot's left and right borders.
  ctx.strokeStyle = '#000';
  ctx.lineWidth = 1;
  ctx.strokeRect(ml - 0.5, mt - 0.5, pw + 1, ph + 1);
  ctx.lineWidth = 3;
  ctx.beginPath(); ctx.moveTo(ml - 1.5, mt); ctx.lineTo(ml - 1.5, mt + ph); ctx.moveTo(ml + pw + 1.5, mt); ctx.lineTo(ml + pw + 1.5, mt + ph); ctx.stroke();
  ctx.lineWidth = 1;
  // Width axis, mm from the left edge.
  const wmm = widthMm > 0 ? widthMm : 1500;
  ctx.textAlign = 'center';
  const xs = niceStep(wmm, 8);
  for (let x = 0; x <= wmm + 1e-9; x += xs) {
    const px = ml + (x / wmm) * pw;
    ctx.beginPath(); ctx.moveTo(px, mt + ph); ctx.lineTo(px, mt + ph + 5); ctx.stroke();
    ctx.fillText(String(Math.round(x)), px, mt + ph + 17);
  }
  ctx.fillText('width (mm from left edge), ' + n + ' fibres', ml + pw / 2, mt + ph + 36);
  ctx.textAlign = 'left';
  ctx.fillText('left edge', ml, mt - 8);
  ctx.textAlign = 'right';
  ctx.fillText('right edge', ml + pw, mt - 8);
  // Length axis, m from the head.
  const ys = niceStep(y1 - y0, 10);
  for (let y = Math.ceil(y0 / ys) * ys; y <= y1 + 1e-9; y += ys) {
    const py = mt + ((y - y0) / (y1 - y0)) * ph;
    ctx.beginPath(); ctx.moveTo(ml - 5, py); ctx.lineTo(ml, py); ctx.stroke();
    ctx.fillText(String(+y.toFixed(1)), ml - 8, py + 4);
  }
  ctx.save();
  ctx.translate(14, mt + ph / 2);
  ctx.rotate(-Math.PI / 2);
  ctx.textAlign = 'center';
  ctx.fillText('length (m from head)', 0, 0);
  ctx.restore();
  // Colour bar: its pixels from the colour table, made once per size and sign and kept with the
  // canvas (a fillStyle string per pixel row is a parsed colour Blink keeps until its collection).
  const bx = ml + pw + 26, bw = 20;
  const BW = Math.max(1, Math.round(bw * ratio)), BH = Math.max(1, Math.round(ph * ratio));
  const barKey = BW + 'x' + BH + (sc.signed ? 's' : 'u');
  if (c._barKey !== barKey) {
    c._bar = ctx.createImageData(BW, BH);
    const bar32 = new Uint32Array(c._bar.data.buffer);
    const lo = sc.signed ? -1 : 0;
    for (let py = 0; py < BH; ++py) {
      const t = 1 - ((py + 0.5) / BH) * (1 - lo);
      bar32.fill(tableColour(t, 1), py * BW, (py + 1) * BW);
    }
    c._barKey = barKey;
  }
  ctx.putImageData(c._bar, Math.round(bx * ratio), Math.round(mt * ratio));
  ctx.strokeRect(bx - 0.5, mt - 0.5, bw + 1, ph + 1);
  ctx.fillStyle = '#111';
  ctx.textAlign = 'left';
  const cs = niceStep(sc.limit - sc.cmin, 8);
  for (let v = sc.cmin; v <= sc.limit + 1e-9; v += cs) {
    const py = mt + ((sc.limit - v) / (sc.limit - sc.cmin)) * ph;
    ctx.beginPath(); ctx.moveTo(bx + bw, py); ctx.lineTo(bx + bw + 4, py); ctx.stroke();
    ctx.fillText(String(+v.toFixed(2)), bx + bw + 6, py + 4);
  }
  ctx.textAlign = 'center';
  ctx.fillText('I-units', bx + bw / 2, mt - 8);
  return sc;
}

// The profile across the strip: I-units per fibre (bars, grey where not valid) and the zones' means.
function drawProfile(p) {
  const c = $('profile');
  const { ctx, w, h, ratio } = sizeCanvas(c);
  ctx.fillStyle = '#fff';
  ctx.fillRect(0, 0, w, h);
  if (!p) return;
  const ml = 48, mr = 8, mt = 10, mb = 22;
  const pw = w - ml - mr, ph = h - mt - mb;
  let lo = 0, hi = 0;
  for (const v of p.iunits) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  for (const v of p.zone_iunits) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  const lim = niceCeil(Math.max(Math.abs(lo), Math.abs(hi), 1e-3));
  const ymin = lo < 0 ? -lim : 0, ymax = lim;
  const Y = (v) => mt + ((ymax - v) / (ymax - ymin)) * ph;
  const n = p.iunits.length;
  const bw = pw / Math.max(1, n);
  // Bars: written into a pixel buffer kept with the canvas, their colours from the colour table
  // (no fillStyle string per bar).
  const PW = Math.max(1, Math.round(pw * ratio)), PH = Math.max(1, Math.round(ph * ratio));
  if (!c._img || c._img.width !== PW || c._img.height !== PH) {
    c._img = ctx.createImageData(PW, PH);
    c._px = new Uint32Array(c._img.data.buffer);
  }
  const px32 = c._px;
  px32.fill(WHITE_RGBA);
  const dev = (y) => Math.max(0, Math.min(PH, Math.round((y - mt) * ratio)));
  for (let j = 0; j < n; ++j) {
    const v = p.iunits[j];
    const xa = Math.round(j * bw * ratio);
    const xb = Math.min(PW, Math.max(xa + 1, Math.round((j * bw + Math.max(1, bw - 0.5)) * ratio)));
    let ya, yb, col;
    if (v === null) {
      ya = 0; yb = PH; col = GREY_RGBA;
    } else {
      const y = Y(v), y0 = Y(0);
      ya = dev(Math.min(y, y0));
      yb = Math.max(ya + 1, dev(Math.min(y, y0) + Math.max(1, Math.abs(y0 - y))));
      col = tableColour(v, lim);
    }
    for (let yy = ya; yy < Math.min(PH, yb); ++yy) px32.fill(col, yy * PW + xa, yy * PW + xb);
  }
  ctx.putImageData(c._img, Math.round(ml * ratio), Math.round(mt * ratio));
  // Zone means as steps.
  const zn = p.zone_iunits.length;
  ctx.strokeStyle = '#1d2a38';
  ctx.lineWidth = 2;
  for (let z = 0; z < zn; ++z) {
    const v = p.zone_iunits[z];
    if (v === null) continue;
    const x0 = ml + (z / zn) * pw, x1 = ml + ((z + 1) / zn) * pw;
    ctx.beginPath(); ctx.moveTo(x0, Y(v)); ctx.lineTo(x1, Y(v)); ctx.stroke();
  }
  ctx.lineWidth = 1;
  ctx.strokeStyle = '#000';
  ctx.strokeRect(ml - 0.5, mt - 0.5, pw + 1, ph + 1);
  ctx.beginPath(); ctx.moveTo(ml, Y(0)); ctx.lineTo(ml + pw, Y(0)); ctx.stroke();
  ctx.fillStyle = '#111';
  ctx.font = '11px "DejaVu Sans", Arial, sans-serif';
  ctx.textAlign = 'right';
  const st = niceStep(ymax - ymin, 5);
  for (let v = ymin; v <= ymax + 1e-9; v += st) ctx.fillText(String(+v.toFixed(1)), ml - 4, Y(v) + 4);
  ctx.textAlign = 'left';
  ctx.fillText('I-units per fibre (bars), zone means (lines); left edge', ml, h - 6);
  ctx.textAlign = 'right';
  ctx.fillText('right edge', ml + pw, h - 6);
}

// ---- live state ----

const DEFECT_WORDS = {
  flat: 'flat', tilt: 'tilt', wavy_edge_left: 'wavy edge, left', wavy_edge_right: 'wavy edge, right',
  wavy_edges_both: 'wavy edges, both', centre_buckle: 'centre buckle', quarter_buckle: 'quarter buckle',
  herringbone_mixed: 'herringbone / mixed', unknown: 'unknown (too few valid fibres)',
};
const defectWords = (d) => DEFECT_WORDS[d] || d;

function widthOf(p) {
  const x = p.fibre_x_mm.filter((v) => v !== null);
  if (x.length >= 2) return (x[x.length - 1] - x[0]) * x.length / (x.length - 1);
  return page.widthMm;
}

let mapPending = false;
function redraw() {
  if (mapPending) return;
  mapPending = true;
  requestAnimationFrame(() => {
    mapPending = false;
    drawMap($('map'), page.rows, page.widthMm, 60);
    const drawnAt = Date.now();
    if (page.latest && page.latest._sent !== undefined && !page.latest._drawn) {
      page.latest._drawn = true;
      const ms = drawnAt - page.latest._sent + page.latest.bridge_us / 1000;
      page.stats.drawn.push({ strip_id: page.latest.strip_id, interval: page.latest.interval, latency_ms: ms });
      if (page.stats.drawn.length > 2000) page.stats.drawn.splice(0, 1000);
    }
    show($('map-title'), page.strip ? page.strip + (page.tail ? ' (tail out)' : '') : '');
  });
}

function showLatest(p) {
  page.latest = p;
  show($('p-interval'), String(p.interval));
  show($('p-range'), fixed(p.start_m, 1) + ' - ' + fixed(p.end_m, 1));
  show($('p-defect'), defectWords(p.defect));
  show($('p-max'), fixed(p.max_iunits, 1));
  show($('p-steep'), fixed(p.max_steepness_pct, 2));
  show($('p-quality'), fixed(p.quality * 100, 0));
  show($('p-coverage'), fixed(p.coverage * 100, 0));
  show($('p-flags'), p.quality_words.length ? p.quality_words.join(', ') : 'good');
  // The zone and fibre cells are made once and their texts updated in place: a new DOM per
  // profile is garbage the renderer keeps over a shift.
  const zones = $('zones');
  if (zones.children.length !== p.zone_iunits.length) {
    zones.replaceChildren();
    p.zone_iunits.forEach((v, z) => {
      const d = document.createElement('div');
      d.dataset.zone = String(z);
      const label = document.createElement('span');
      label.textContent = 'zone ' + (z + 1);
      d.append(label, document.createTextNode(''));
      zones.append(d);
    });
  }
  p.zone_iunits.forEach((v, z) => { zones.children[z].lastChild.nodeValue = fixed(v, 1); });
  const fibres = $('fibres');
  if (fibres.children.length !== p.iunits.length) {
    fibres.replaceChildren();
    p.iunits.forEach((v, j) => {
      const d = document.createElement('div');
      d.dataset.fibre = String(j);
      d.append(document.createTextNode(''));
      fibres.append(d);
    });
  }
  // nodeValue, not textContent: setting textContent makes a new text node each time.
  p.iunits.forEach((v, j) => { fibres.children[j].firstChild.nodeValue = j + ': ' + (v === null ? 'invalid' : v.toFixed(2)); });
  drawProfile(p);
}

function addProfile(p) {
  if (p.strip_id !== page.strip) {
    page.strip = p.strip_id;
    page.rows = [];
    page.tail = false;
  }
  const last = page.rows[page.rows.length - 1];
  if (last && last.interval >= p.interval) return;  // already drawn (from the snapshot)
  // p.row: the I-units rounded as the snapshot's rows are, so that a reload draws the same map.
  page.rows.push({ interval: p.interval, start_m: p.start_m, end_m: p.end_m, iunits: packRow(p.row) });
  if (page.rows.length > 6000) page.rows.splice(0, page.rows.length - 6000);
  page.widthMm = widthOf(p) || page.widthMm;
  p._sent = p.sent_unix_ms;
  showLatest(p);
  show($('strip-id'), p.strip_id);
  show($('position'), fixed(p.end_m, 1));
  redraw();
}

function showState(s) {
  const line = s.line;
  show($('strip-id'), line.strip_id || '-');
  const st = $('strip-state');
  show(st, line.strip_present ? 'rolling' : (line.strip_id ? 'tail out' : 'no strip'));
  st.className = 'tag' + (line.strip_present ? ' rolling' : '');
  show($('position'), line.strip_id ? fixed(line.position_m, 1) : '-');
  show($('speed'), line.speed_mps === null ? '-' : fixed(line.speed_mps * 60, 1));
  show($('profiles'), String(line.profiles));
  // The services' rows are made when their number changes, and their texts updated in place
  // every second (a new table each second is garbage the renderer collects only now and then).
  const body = $('services').tBodies[0];
  if (body.rows.length !== s.services.length) {
    body.replaceChildren();
    for (let i = 0; i < s.services.length; ++i) {
      const tr = document.createElement('tr');
      for (let c = 0; c < 7; ++c) {
        const td = document.createElement('td');
        if (c === 2) {
          const tag = document.createElement('span');
          tag.append(document.createTextNode(''));
          td.append(tag, document.createTextNode(''));
        } else {
          td.append(document.createTextNode(''));
        }
        if (c === 1 || c === 2) td.className = 'text';
        tr.append(td);
      }
      body.append(tr);
    }
  }
  s.services.forEach((h, i) => {
    const cells = body.rows[i].cells;
    const texts = [h.service, h.host + ' (' + h.pid + ')', null, h.rate_per_s === null ? '-' : fixed(h.rate_per_s, 1),
                   fixed(h.processing_p99_us / 1000, 2) + ' ms', fixed(h.latency_p99_us / 1000, 2) + ' ms', String(h.drops)];
    texts.forEach((text, c) => {
      if (c === 2) {
        const tag = cells[2].firstChild;
        const cls = 'tag ' + h.state;
        if (tag.className !== cls) tag.className = cls;
        setText(tag.firstChild, h.state);
        setText(cells[2].lastChild, h.message ? ' ' + h.message : '');
      } else {
        setText(cells[c].firstChild, text);
      }
    });
  });
  const r = s.recorder;
  const tag = $('rec-state');
  // Start only when idle, stop only when recording; neither without a recorder.
  $('rec-start').disabled = !r || r.state !== 'idle';
  $('rec-stop').disabled = !r || r.state !== 'recording';
  if (!r) {
    show(tag, 'not seen');
    tag.className = 'tag';
    show($('rec-detail'), 'no recorder status on flatsight/recorder/status');
  } else {
    show(tag, r.state);
    tag.className = 'tag ' + r.state;
    show($('rec-detail'), (r.file ? r.file + ', ' : '') + r.frames + ' frames, ' +
      (r.bytes / 1e6).toFixed(1) + ' MB, ' + r.dropped + ' dropped' + (r.message ? ' - ' + r.message : ''));
  }
}

function applySnapshot(s) {
  page.stats.snapshots++;
  page.actions = s.config.actions;
  $('rec-actions').hidden = !page.actions;
  const cur = s.current;
  page.strip = cur.strip_id;
  page.tail = cur.tail;
  page.rows = cur.rows.map((r) => ({ interval: r.interval, start_m: r.start_m, end_m: r.end_m, iunits: packRow(r.iunits) }));
  if (s.latest) {
    page.widthMm = widthOf(s.latest) || page.widthMm;
    showLatest(s.latest);
  }
  if (cur.width_mm > 0) page.widthMm = cur.width_mm;  // the tail's mean width, as the live page takes it
  showState(s.state);
  redraw();
}

// ---- events from the bridge; EventSource reconnects by itself after a dropped connection, and
// this restarts it when the bridge refused it (a restart in progress, too many pages) ----

let source = null;
function connect() {
  source = new EventSource('/api/events');
  source.addEventListener('snapshot', (e) => { applySnapshot(JSON.parse(e.data)); setLink(true); });
  source.addEventListener('profile', (e) => addProfile(JSON.parse(e.data)));
  source.addEventListener('state', (e) => showState(JSON.parse(e.data)));
  source.addEventListener('strip', (e) => {
    const ev = JSON.parse(e.data);
    if (ev.kind === 'head_in') {
      page.strip = ev.strip_id; page.rows = []; page.tail = false;
      setTimeout(loadHistory, 1000);  // the new strip appears at the top, being rolled, once archived
    } else if (ev.strip_id === page.strip) {
      page.tail = true;
      if (ev.width_mm > 0) page.widthMm = ev.width_mm;
    }
    redraw();
  });
  source.addEventListener('history', () => loadHistory());
  source.onerror = () => {
    setLink(false);
    if (source.readyState === EventSource.CLOSED) {
      page.stats.reconnects++;
      setTimeout(connect, 3000);
    }
  };
}
function setLink(up) {
  const l = $('link');
  show(l, up ? 'live' : 'reconnecting');
  l.className = 'tag ' + (up ? 'live' : 'down');
  if (up) loadHistory();
}

// ---- history ----

function fmtTime(ms) {
  const d = new Date(ms);
  const pad = (v) => String(v).padStart(2, '0');
  return d.getFullYear() + '-' + pad(d.getMonth() + 1) + '-' + pad(d.getDate()) + ' ' + pad(d.getHours()) + ':' +
    pad(d.getMinutes()) + ':' + pad(d.getSeconds());
}

async function loadHistory() {
  let data;
  try {
    const r = await fetch('/api/strips');
    data = await r.json();
  } catch (err) {
    return;
  }
  show($('history-note'), data.archive ? '' : 'No coil archive configured on the bridge (archive.path).');
  const body = $('history').tBodies[0];
  body.replaceChildren();
  for (const s of data.strips) {
    const tr = document.createElement('tr');
    tr.dataset.strip = s.strip_id;
    tr.dataset.complete = String(s.complete);
    // The strip being rolled is summed up at its tail; until then the live panels show it.
    const rolling = !s.complete && s.strip_id === page.strip && !page.tail;
    const defects = rolling ? '' : s.defects.map((d) => defectWords(d.defect) + ' ' + d.profiles).join(', ');
    const cells = [s.strip_id + (s.complete ? '' : rolling ? ' (being rolled)' : ' (no tail: cut off)'),
                   fmtTime(s.head_unix_ms), rolling ? '-' : fixed(s.length_m, 1), rolling ? '-' : String(s.intervals),
                   rolling ? '-' : fixed(s.mean_abs_iunits, 1), rolling ? '-' : fixed(s.max_iunits, 1), defects];
    cells.forEach((text, i) => {
      const td = document.createElement('td');
      td.textContent = text;
      if (i === 0 || i === 6) td.className = 'text';
      tr.append(td);
    });
    const td = document.createElement('td');
    const open = document.createElement('button');
    open.type = 'button';
    open.textContent = 'map';
    open.addEventListener('click', () => openStrip(s));
    const csv = document.createElement('a');
    csv.href = '/api/strips/' + s.id + '/profiles.csv';
    csv.textContent = 'CSV';
    csv.setAttribute('download', '');
    const png = document.createElement('a');
    png.href = '/api/strips/' + s.id + '/map.png';
    png.textContent = 'PNG';
    png.target = '_blank';
    td.append(open, ' ', csv, ' ', png);
    tr.append(td);
    body.append(tr);
  }
}

async function openStrip(s) {
  const r = await fetch('/api/strips/' + s.id);
  if (!r.ok) return;
  const data = await r.json();
  $('viewer-title').textContent = 'Strip ' + s.strip_id + ': ' + fixed(s.length_m, 1) + ' m, ' + data.rows.length +
    ' profiles, max ' + fixed(s.max_iunits, 1) + ' I-units';
  $('viewer-csv').href = '/api/strips/' + s.id + '/profiles.csv';
  $('viewer-png').href = '/api/strips/' + s.id + '/map.png';
  $('viewer').hidden = false;
  drawMap($('viewer-map'), data.rows, s.width_mm, 0);
}

// ---- recorder actions (only shown when the bridge has a token) ----

async function recorder(action) {
  let token = sessionStorage.getItem('flatsight-token');
  if (!token) {
    token = window.prompt('Token for recorder actions');
    if (!token) return;
  }
  const r = await fetch('/api/recorder/' + action, { method: 'POST', headers: { Authorization: 'Bearer ' + token } });
  const text = await r.text();
  if (r.status === 403) sessionStorage.removeItem('flatsight-token');
  else if (r.ok) sessionStorage.setItem('flatsight-token', token);
  show($('rec-message'), r.ok ? action + ' sent' : 'refused: ' + text.trim());
}

window.addEventListener('DOMContentLoaded', () => {
  $('rec-start').addEventListener('click', () => recorder('start'));
  $('rec-stop').addEventListener('click', () => recorder('stop'));
  $('viewer-close').addEventListener('click', () => { $('viewer').hidden = true; });
  window.addEventListener('resize', () => { redraw(); drawProfile(page.latest); });
  drawMap($('map'), [], 0, 60);
  connect();
});
