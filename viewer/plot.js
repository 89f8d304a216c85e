// SPDX-License-Identifier: MIT
// The figures of `earshot plot` (docs/viewer.md), drawn on 2-D canvases with no library, inlined in the page:
//   fig7_trajectory  the estimate in 3-D (paper Fig. 7): colour by the frame's peak energy, size by time; drag
//                    to rotate, wheel to zoom; the truth path and the microphones when a truth is given
//   fig8_xyz         x, y, z against time (paper Fig. 8), truth overlaid
//   fig8_direction   azimuth, elevation, distance against time, truth overlaid
//   tracks           the tracks' azimuth and elevation against time, one colour per id
//   sector_maps      per height layer, sector (azimuth) x time, the maximum over distance fields
// Array frame: x forward, y left, z up; degrees. The page's state is on window.earshot_plot for tests. With
// location.hash "#png" every figure is also written as a data: URL into #png-export (earshot plot --png reads
// it back through chromium --dump-dom).
(function () {
  'use strict';
  const state = { ready: false, errors: [], counts: {}, figures: {} };
  window.earshot_plot = state;
  window.addEventListener('error', (e) => state.errors.push(String(e.message)));

  const data = JSON.parse(document.getElementById('earshot-plot-data').textContent);
  const png_mode = location.hash === '#png';
  const est = data.estimate, truth = data.truth;
  const ok = (v) => typeof v === 'number' && isFinite(v);
  const W = 960;

  // Blue (low) .. cyan .. green .. yellow .. red (high), v in [0, 1]: HSL hue 240 .. 0, as the live viewer.
  function rgb_of(v) {
    v = Math.min(Math.max(ok(v) ? v : 0, 0), 1);
    const h = (1 - v) * 4;  // sextants of the hue circle, 0 (red) .. 4 (blue)
    const x = 1 - Math.abs((h % 2) - 1);
    let r = 0, g = 0, b = 0;
    if (h < 1) { r = 1; g = x; } else if (h < 2) { r = x; g = 1; } else if (h < 3) { g = 1; b = x; } else { g = x; b = 1; }
    return [Math.round(r * 255), Math.round(g * 255), Math.round(b * 255)];
  }
  const css_of = (v) => { const c = rgb_of(v); return `rgb(${c[0]},${c[1]},${c[2]})`; };
  // One colour per track id (golden-angle hues), stable across figures.
  const id_colour = (id) => `hsl(${Math.round((id * 137.508) % 360)},70%,42%)`;

  function range_of(arrays, pad, fallback) {
    let lo = Infinity, hi = -Infinity;
    for (const a of arrays) for (const v of a) if (ok(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!(hi >= lo)) return fallback.slice();
    if (hi - lo < 1e-9) { lo -= 0.5; hi += 0.5; }
    const p = (hi - lo) * pad;
    return [lo - p, hi + p];
  }
  function ticks(lo, hi, n) {
    const raw = (hi - lo) / Math.max(n, 1);
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return out;
  }
  const fmt = (v) => { const a = Math.abs(v); return a >= 100 || Number.isInteger(v) ? v.toFixed(0) : a >= 10 ? v.toFixed(1) : v.toFixed(2); };

  const holder = document.getElementById('figures');
  function figure(id, title, note, height) {
    const h2 = document.createElement('h2');
    h2.textContent = title;
    holder.appendChild(h2);
    if (note) { const p = document.createElement('p'); p.className = 'note'; p.textContent = note; holder.appendChild(p); }
    const c = document.createElement('canvas');
    c.id = id;
    c.width = W;
    c.height = height;
    holder.appendChild(c);
    const ctx = c.getContext('2d');
    state.figures[id] = { width: W, height, points: 0 };
    return { canvas: c, ctx };
  }
  function clear(ctx) { ctx.fillStyle = '#ffffff'; ctx.fillRect(0, 0, ctx.canvas.width, ctx.canvas.height); }

  // A time-series panel: frame, grid, ticks and labels; returns the mapping of data to pixels.
  function panel(ctx, box, xr, yr, ylabel, xlabel) {
    const X = (v) => box.x + ((v - xr[0]) / (xr[1] - xr[0])) * box.w;
    const Y = (v) => box.y + box.h - ((v - yr[0]) / (yr[1] - yr[0])) * box.h;
    ctx.save();
    ctx.strokeStyle = '#e4e4e4';
    ctx.fillStyle = '#333';
    ctx.font = '11px sans-serif';
    ctx.lineWidth = 1;
    ctx.textAlign = 'right';
    ctx.textBaseline = 'middle';
    for (const v of ticks(yr[0], yr[1], 4)) {
      const y = Math.round(Y(v)) + 0.5;
      ctx.beginPath(); ctx.moveTo(box.x, y); ctx.lineTo(box.x + box.w, y); ctx.stroke();
      ctx.fillText(fmt(v), box.x - 4, y);
    }
    ctx.textAlign = 'center';
    ctx.textBaseline = 'top';
    for (const v of ticks(xr[0], xr[1], 10)) {
      const x = Math.round(X(v)) + 0.5;
      ctx.beginPath(); ctx.moveTo(x, box.y); ctx.lineTo(x, box.y + box.h); ctx.stroke();
      if (xlabel) ctx.fillText(fmt(v), x, box.y + box.h + 3);
    }
    ctx.strokeStyle = '#888';
    ctx.strokeRect(box.x + 0.5, box.y + 0.5, box.w, box.h);
    ctx.save();
    ctx.translate(14, box.y + box.h / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = 'middle';
    ctx.font = '12px sans-serif';
    ctx.fillText(ylabel, 0, 0);
    ctx.restore();
    if (xlabel) { ctx.font = '12px sans-serif'; ctx.fillText(xlabel, box.x + box.w / 2, box.y + box.h + 18); }
    ctx.restore();
    return { X, Y };
  }
  function clip(ctx, box) { ctx.save(); ctx.beginPath(); ctx.rect(box.x, box.y, box.w, box.h); ctx.clip(); }

  // A jump of the truth position between two samples that no change lists (e.g. the last sample of a hop scene).
  const jump = (s, i, k) => Math.hypot(s.x[k] - s.x[i], s.y[k] - s.y[i], s.z[k] - s.z[i]) > 0.25 + 2 * Math.abs(s.t[k] - s.t[i]);
  // A truth line: broken at the source's position changes (hops) and where azimuth wraps around.
  function truth_line(ctx, m, src, key, colour, wrap) {
    const t = src.t, v = src[key];
    const changes = src.changes || [];
    let drawn = 0, ci = 0, prev = null;
    ctx.strokeStyle = colour;
    ctx.lineWidth = 2;
    ctx.beginPath();
    for (let i = 0; i < t.length; ++i) {
      if (!ok(t[i]) || !ok(v[i])) { prev = null; continue; }
      let brk = prev === null;
      while (ci < changes.length && changes[ci] <= t[i]) { if (prev !== null && changes[ci] > t[prev]) brk = true; ++ci; }
      if (wrap && prev !== null && Math.abs(v[i] - v[prev]) > 180) brk = true;
      if (prev !== null && jump(src, prev, i)) brk = true;
      if (brk) ctx.moveTo(m.X(t[i]), m.Y(v[i])); else ctx.lineTo(m.X(t[i]), m.Y(v[i]));
      prev = i;
      ++drawn;
    }
    ctx.stroke();
    return drawn;
  }
  function dots(ctx, m, t, v, colour, r) {
    let n = 0;
    ctx.fillStyle = colour;
    for (let i = 0; i < t.length; ++i) {
      if (!ok(t[i]) || !ok(v[i])) continue;
      ctx.beginPath();
      ctx.arc(m.X(t[i]), m.Y(v[i]), r, 0, 2 * Math.PI);
      ctx.fill();
      ++n;
    }
    return n;
  }
  function legend(ctx, x, y, items) {
    ctx.save();
    ctx.font = '12px sans-serif';
    ctx.textBaseline = 'middle';
    for (const it of items) {
      ctx.fillStyle = it.colour;
      if (it.line) ctx.fillRect(x, y - 1, 18, 3); else { ctx.beginPath(); ctx.arc(x + 9, y, 3.5, 0, 2 * Math.PI); ctx.fill(); }
      ctx.fillStyle = '#222';
      ctx.fillText(it.label, x + 24, y);
      x += 34 + ctx.measureText(it.label).width;
    }
    ctx.restore();
  }

  // Time range of everything drawn against time.
  const all_t = [est.t];
  if (truth) for (const s of truth.sources) all_t.push(s.t);
  for (const tr of data.tracks) all_t.push(tr.t);
  if (data.sector_maps) all_t.push(data.sector_maps.t);
  const t_range = range_of(all_t, 0, [0, 1]);

  // Fig. 8: stacked panels against time.
  function time_figure(id, title, keys) {
    const ph = 150, top = 34, gap = 14, left = 70, right = 20;
    const f = figure(id, title, 'Dots: the estimate (frames with an estimate only). Line: the truth' +
      (truth ? '' : ' (none given: earshot plot --truth T.json)') + '.', top + keys.length * (ph + gap) + 36);
    const ctx = f.ctx;
    clear(ctx);
    legend(ctx, left, 16, [{ colour: '#1f5fbf', label: 'estimate' }].concat(truth ? [{ colour: '#d62728', label: 'truth', line: true }] : []));
    let points = 0, truth_points = 0;
    keys.forEach(([key, label], k) => {
      const box = { x: left, y: top + k * (ph + gap), w: W - left - right, h: ph };
      const series = [est[key]];
      if (truth) for (const s of truth.sources) series.push(s[key]);
      const yr = key === 'azimuth' ? [-180, 180] : key === 'elevation' ? range_of(series, 0.08, [-90, 90]).map((v) => Math.min(Math.max(v, -90), 90))
        : range_of(series, 0.08, [0, 1]);
      const m = panel(ctx, box, t_range, yr, label, k === keys.length - 1 ? 'time (s)' : null);
      clip(ctx, box);
      if (truth) for (const s of truth.sources) truth_points += truth_line(ctx, m, s, key, '#d62728', key === 'azimuth');
      points += dots(ctx, m, est.t, est[key], '#1f5fbf', 2);
      ctx.restore();
    });
    state.figures[id].points = points / keys.length;
    state.figures[id].truth_points = truth_points / keys.length;
    return f;
  }

  // Fig. 7: the estimate's trajectory in 3-D, orthographic, rotatable.
  function trajectory_figure() {
    const H = 640;
    const f = figure('fig7_trajectory', 'Fig. 7: trajectory of the estimate in 3-D',
      'Colour: the frame\'s peak energy (blue low, red high); size: time (small early, large late). ' +
      (truth ? 'Grey line: the truth; black squares: the microphones. ' : '') + 'Drag to rotate, wheel to zoom.', H);
    const c = f.canvas, ctx = f.ctx;
    c.className = 'rotatable';
    const n = est.t.length;
    const en = est.energy.filter(ok);
    const e_lo = en.reduce((a, v) => Math.min(a, v), en.length ? Infinity : 0), e_hi = en.reduce((a, v) => Math.max(a, v), en.length ? -Infinity : 1);
    const t_lo = n ? est.t[0] : 0, t_hi = n ? est.t[n - 1] : 1;
    let extent = 0.3;
    const grow = (x, y, z) => { if (ok(x) && ok(y) && ok(z)) extent = Math.max(extent, Math.abs(x), Math.abs(y), Math.abs(z)); };
    for (let i = 0; i < n; ++i) grow(est.x[i], est.y[i], est.z[i]);
    if (truth) for (const s of truth.sources) for (let i = 0; i < s.t.length; i += 10) grow(s.x[i], s.y[i], s.z[i]);
    const view = { yaw: -2.4, pitch: 0.45, zoom: 1 };
    const cx = (W - 120) / 2, cy = H / 2 + 10;
    function project(x, y, z) {
      const cyw = Math.cos(view.yaw), syw = Math.sin(view.yaw), cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
      const xr = x * cyw - y * syw, yr = x * syw + y * cyw;  // about z
      const depth = yr * cp + z * sp;                           // towards the viewer is smaller
      const up = z * cp - yr * sp;
      const s = (view.zoom * Math.min(W - 120, H) * 0.42) / extent;
      return [cx + xr * s, cy - up * s, depth];
    }
    function line3(a, b, colour, width) {
      const p = project(...a), q = project(...b);
      ctx.strokeStyle = colour; ctx.lineWidth = width || 1;
      ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); ctx.stroke();
    }
    function draw() {
      clear(ctx);
      const L = extent * 1.05, g = ticks(-L, L, 6);
      // floor grid at z = 0, axes and their labels
      for (const v of g) { line3([v, -L, 0], [v, L, 0], '#eeeeee'); line3([-L, v, 0], [L, v, 0], '#eeeeee'); }
      const axes = [[[L, 0, 0], '#c62828', 'x'], [[0, L, 0], '#2e7d32', 'y'], [[0, 0, L], '#1565c0', 'z']];
      ctx.font = '13px sans-serif';
      for (const [end, col, name] of axes) {
        line3([0, 0, 0], end, col, 2);
        const p = project(...end);
        ctx.fillStyle = col; ctx.fillText(name, p[0] + 4, p[1] - 4);
      }
      ctx.fillStyle = '#666';
      ctx.font = '11px sans-serif';
      if (g.length > 1) ctx.fillText(`grid ${fmt(g[1] - g[0])} m`, 12, H - 12);
      if (truth) {
        for (const m of truth.mics) { const p = project(m[0], m[1], m[2]); ctx.fillStyle = '#000'; ctx.fillRect(p[0] - 3, p[1] - 3, 6, 6); }
        ctx.strokeStyle = 'rgba(90,90,90,0.8)';
        ctx.lineWidth = 1.5;
        for (const s of truth.sources) {
          ctx.beginPath();
          let ci = 0, prev = -1;
          for (let i = 0; i < s.t.length; ++i) {
            let brk = prev < 0;
            while (ci < s.changes.length && s.changes[ci] <= s.t[i]) { brk = true; ++ci; }
            if (prev >= 0 && jump(s, prev, i)) brk = true;
            const p = project(s.x[i], s.y[i], s.z[i]);
            if (brk) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]);
            prev = i;
          }
          ctx.stroke();
          for (let i = 0; i < s.t.length; ++i) {  // a ring where each truth position starts
            if (i > 0 && !s.changes.some((c0) => c0 > s.t[i - 1] && c0 <= s.t[i])) continue;
            const p = project(s.x[i], s.y[i], s.z[i]);
            ctx.beginPath(); ctx.arc(p[0], p[1], 7, 0, 2 * Math.PI); ctx.stroke();
          }
        }
      }
      const order = [];
      for (let i = 0; i < n; ++i) if (ok(est.x[i]) && ok(est.y[i]) && ok(est.z[i])) order.push([i, project(est.x[i], est.y[i], est.z[i])]);
      order.sort((a, b) => b[1][2] - a[1][2]);  // far first
      for (const [i, p] of order) {
        const e = ok(est.energy[i]) ? (est.energy[i] - e_lo) / Math.max(e_hi - e_lo, 1e-9) : 0;
        const r = 1.5 + 5 * (t_hi > t_lo ? (est.t[i] - t_lo) / (t_hi - t_lo) : 1);
        ctx.fillStyle = ok(est.energy[i]) ? css_of(e) : '#999';
        ctx.beginPath(); ctx.arc(p[0], p[1], r, 0, 2 * Math.PI); ctx.fill();
      }
      // colour bar (energy) and size key (time)
      const bx = W - 90, by = 60, bh = 260;
      for (let k = 0; k < bh; ++k) { ctx.fillStyle = css_of(1 - k / bh); ctx.fillRect(bx, by + k, 16, 1); }
      ctx.strokeStyle = '#888'; ctx.strokeRect(bx + 0.5, by + 0.5, 16, bh);
      ctx.fillStyle = '#222';
      ctx.font = '11px sans-serif';
      ctx.fillText('peak energy', bx - 10, by - 10);
      ctx.fillText(fmt(e_hi), bx + 20, by + 8);
      ctx.fillText(fmt(e_lo), bx + 20, by + bh);
      ctx.fillText('time', bx, by + bh + 40);
      [0, 0.5, 1].forEach((q, k) => {
        ctx.fillStyle = '#555';
        ctx.beginPath(); ctx.arc(bx + 8, by + bh + 62 + k * 24, 1.5 + 5 * q, 0, 2 * Math.PI); ctx.fill();
        ctx.fillStyle = '#222';
        ctx.fillText(`${fmt(t_lo + q * (t_hi - t_lo))} s`, bx + 22, by + bh + 66 + k * 24);
      });
      state.figures.fig7_trajectory.points = order.length;
      state.figures.fig7_trajectory.view = { yaw: view.yaw, pitch: view.pitch, zoom: view.zoom };
    }
    let drag = null;
    c.addEventListener('pointerdown', (e) => { drag = [e.clientX, e.clientY]; c.setPointerCapture(e.pointerId); });
    c.addEventListener('pointerup', () => { drag = null; });
    c.addEventListener('pointermove', (e) => {
      if (!drag) return;
      view.yaw += (e.clientX - drag[0]) * 0.01;
      view.pitch = Math.min(Math.max(view.pitch + (e.clientY - drag[1]) * 0.01, -1.5), 1.5);
      drag = [e.clientX, e.clientY];
      draw();
    });
    c.addEventListener('wheel', (e) => { e.preventDefault(); view.zoom = Math.min(Math.max(view.zoom * Math.exp(-e.deltaY * 0.001), 0.2), 20); draw(); }, { passive: false });
    draw();
    state.redraw_trajectory = (yaw, pitch) => { view.yaw = yaw; view.pitch = pitch; draw(); return state.figures.fig7_trajectory.points; };
  }

  function tracks_figure() {
    const ph = 200, top = 34, gap = 14, left = 70, right = 20;
    const f = figure('tracks', 'Tracks: azimuth and elevation of each tracked source',
      'One colour per track id' + (truth ? '; grey line: the truth.' : '.') + (data.tracks.length ? '' : ' No tracks in this run (tracker off, or nothing tracked).'),
      top + 2 * (ph + gap) + 36);
    const ctx = f.ctx;
    clear(ctx);
    const items = data.tracks.slice(0, 14).map((tr) => ({ colour: id_colour(tr.id), label: `id ${tr.id}` }));
    if (data.tracks.length > 14) items.push({ colour: '#fff', label: `... ${data.tracks.length - 14} more` });
    legend(ctx, left, 16, items);
    let points = 0;
    [['azimuth', 'azimuth (deg)'], ['elevation', 'elevation (deg)']].forEach(([key, label], k) => {
      const box = { x: left, y: top + k * (ph + gap), w: W - left - right, h: ph };
      const series = data.tracks.map((tr) => tr[key]);
      if (truth) for (const s of truth.sources) series.push(s[key]);
      const yr = key === 'azimuth' ? [-180, 180] : range_of(series, 0.08, [-90, 90]).map((v) => Math.min(Math.max(v, -90), 90));
      const m = panel(ctx, box, t_range, yr, label, k === 1 ? 'time (s)' : null);
      clip(ctx, box);
      if (truth) for (const s of truth.sources) truth_line(ctx, m, s, key, '#9e9e9e', key === 'azimuth');
      for (const tr of data.tracks) points += dots(ctx, m, tr.t, tr[key], id_colour(tr.id), 2);
      ctx.restore();
    });
    state.figures.tracks.points = points / 2;
  }

  function sector_figure() {
    const sm = data.sector_maps;
    const nl = sm.heights.length, S = sm.num_sectors, nf = sm.t.length;
    const ph = 220, top = 24, gap = 14, left = 70, right = 90;
    const f = figure('sector_maps', 'Sector maps over time',
      `Per height layer: ${S} sectors (azimuth, sector 0 centred on 0 degrees, counter-clockwise) x time; colour: the ` +
      'largest value over the distance fields, 0 (blue) to 1 (red).' + (truth ? ' White dots: the truth azimuth while the source sounds.' : ''),
      top + nl * (ph + gap) + 36);
    const ctx = f.ctx;
    clear(ctx);
    const w = 360 / S;
    const hop = nf > 1 ? (sm.t[nf - 1] - sm.t[0]) / (nf - 1) : (data.hop_s || 0.05);
    const xr = [Math.min(t_range[0], sm.t[0] - hop / 2), Math.max(t_range[1], sm.t[nf - 1] + hop / 2)];
    const yr = [-180 - w / 2, 180 - w / 2];
    for (let l = 0; l < nl; ++l) {
      const box = { x: left, y: top + l * (ph + gap), w: W - left - right, h: ph };
      // One image column per frame, one row per sector; row r is centred on azimuth -180 + r w (top row last).
      const img = document.createElement('canvas');
      img.width = Math.max(nf, 1);
      img.height = S;
      const ictx = img.getContext('2d');
      const id = ictx.createImageData(img.width, S);
      for (let k = 0; k < nf; ++k) {
        const col = sm.q8[l][k];
        for (let r = 0; r < S; ++r) {
          const sector = ((r - Math.floor(S / 2)) % S + S) % S;
          const c = rgb_of(col[sector] / 255);
          const o = ((S - 1 - r) * img.width + k) * 4;
          id.data[o] = c[0]; id.data[o + 1] = c[1]; id.data[o + 2] = c[2]; id.data[o + 3] = 255;
        }
      }
      ictx.putImageData(id, 0, 0);
      const m = panel(ctx, box, xr, yr, `azimuth (deg), z = ${fmt(sm.heights[l])} m`, l === nl - 1 ? 'time (s)' : null);
      ctx.imageSmoothingEnabled = false;
      const x0 = m.X(sm.t[0] - hop / 2), x1 = m.X(sm.t[nf - 1] + hop / 2);
      ctx.drawImage(img, x0, box.y, Math.max(x1 - x0, 1), box.h);
      if (truth) {
        clip(ctx, box);
        ctx.fillStyle = '#ffffff';
        for (const s of truth.sources)
          for (let i = 0; i < s.t.length; i += 5) {
            if (!s.active.some((iv) => s.t[i] >= iv[0] && s.t[i] <= iv[1])) continue;
            let a = s.azimuth[i];
            if (a > 180 - w / 2) a -= 360;
            ctx.fillRect(m.X(s.t[i]) - 1, m.Y(a) - 1, 2, 2);
          }
        ctx.restore();
      }
      ctx.strokeStyle = '#888';
      ctx.strokeRect(box.x + 0.5, box.y + 0.5, box.w, box.h);
    }
    const bx = W - 60, by = top + 10, bh = Math.min(200, nl * ph);
    for (let k = 0; k < bh; ++k) { ctx.fillStyle = css_of(1 - k / bh); ctx.fillRect(bx, by + k, 14, 1); }
    ctx.fillStyle = '#222';
    ctx.font = '11px sans-serif';
    ctx.fillText('1', bx + 18, by + 8);
    ctx.fillText('0', bx + 18, by + bh);
    state.figures.sector_maps.points = nf;
    state.figures.sector_maps.layers = nl;
  }

  // Share of pixels that differ from the white background (a blank figure has 0).
  function ink(canvas) {
    const d = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
    let n = 0, all = 0;
    for (let i = 0; i < d.length; i += 16) { ++all; if (d[i] < 250 || d[i + 1] < 250 || d[i + 2] < 250) ++n; }
    return all ? n / all : 0;
  }

  try {
    const summary = document.getElementById('summary');
    const truth_n = truth ? truth.sources.reduce((a, s) => a + s.t.length, 0) : 0;
    summary.textContent = `${data.frames} frames, ${est.t.length} with an estimate, ${data.tracks.length} tracks` +
      (data.sector_maps ? `, sector maps on ${data.sector_maps.t.length} frames` : ', no sector maps (earshot run --sector-maps)') +
      (truth ? `; truth ${data.truth_file}: ${truth.sources.length} sources, ${truth_n} positions` : '; no truth');
    trajectory_figure();
    time_figure('fig8_xyz', 'Fig. 8: position against time (x, y, z)', [['x', 'x (m)'], ['y', 'y (m)'], ['z', 'z (m)']]);
    time_figure('fig8_direction', 'Fig. 8: direction and distance against time',
      [['azimuth', 'azimuth (deg)'], ['elevation', 'elevation (deg)'], ['distance', 'distance (m)']]);
    tracks_figure();
    if (data.sector_maps) sector_figure();
    state.counts = {
      frames: data.frames,
      estimate_points: state.figures.fig7_trajectory.points,
      truth_points: truth_n,
      truth_points_drawn: state.figures.fig8_xyz.truth_points || 0,
      track_points: state.figures.tracks.points,
      tracks: data.tracks.length,
      sector_map_frames: data.sector_maps ? data.sector_maps.t.length : 0,
    };
    for (const id of Object.keys(state.figures)) state.figures[id].ink = ink(document.getElementById(id));
    if (png_mode) {
      const out = [];
      for (const id of Object.keys(state.figures)) out.push(`EARSHOT_PNG ${id} ${document.getElementById(id).toDataURL('image/png')}`);
      out.push('EARSHOT_PNG_DONE');
      document.getElementById('png-export').textContent = out.join('\n');
    }
  } catch (e) {
    state.errors.push(String(e && e.stack ? e.stack : e));
    throw e;
  } finally {
    state.ready = true;
  }
})();
