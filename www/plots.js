// Canvas views: the range–azimuth heatmap as the encoder sees it (angle rows × range columns),
// the same as a ±60° sector in metres (the radar's bird's-eye view), and the map's trajectory
// with the matched place.

// A perceptual dark-blue → yellow ramp (viridis at 9 stops), interpolated into 256 entries.
const STOPS = [
  [68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
  [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37],
];
const RAMP = (() => {
  const out = new Uint8ClampedArray(256 * 3);
  for (let i = 0; i < 256; i++) {
    const t = (i / 255) * (STOPS.length - 1);
    const k = Math.min(STOPS.length - 2, Math.floor(t));
    const f = t - k;
    for (let c = 0; c < 3; c++) out[i * 3 + c] = STOPS[k][c] * (1 - f) + STOPS[k + 1][c] * f;
  }
  return out;
})();

/** Colour indices (0–255) of a heatmap in dB, the top `rangeDb` below its maximum shown. */
function levels(values, rangeDb = 40) {
  let max = 0;
  for (const v of values) if (v > max) max = v;
  const out = new Uint8Array(values.length);
  if (!(max > 0)) return out;
  const scale = 255 / rangeDb;
  for (let i = 0; i < values.length; i++) {
    const db = values[i] > 0 ? 10 * Math.log10(values[i] / max) : -rangeDb;
    out[i] = Math.max(0, Math.min(255, Math.round((db + rangeDb) * scale)));
  }
  return out;
}

/** Draw `heatmap` ([angle][range] row-major) into `canvas`: range to the right, angle down. */
export function drawHeatmap(canvas, heatmap, angleBins, rangeBins) {
  canvas.width = rangeBins;
  canvas.height = angleBins;
  const ctx = canvas.getContext('2d');
  const img = ctx.createImageData(rangeBins, angleBins);
  const lv = levels(heatmap);
  for (let i = 0; i < lv.length; i++) {
    img.data.set(RAMP.subarray(lv[i] * 3, lv[i] * 3 + 3), i * 4);
    img.data[i * 4 + 3] = 255;
  }
  ctx.putImageData(img, 0, 0);
}

/**
 * A ±60° sector view: pixel → heatmap cell lookup, built once per geometry. `axes` is the
 * pipeline's `{ range_m, azimuth_sin }` (bin centres; sin θ increasing).
 */
export class SectorView {
  constructor(canvas, axes, { maxRangeM, pixelsPerM = 12, fovDeg = 60 } = {}) {
    this.canvas = canvas;
    const rMax = Math.min(maxRangeM ?? Infinity, axes.range_m[axes.range_m.length - 1]);
    const half = Math.sin((fovDeg * Math.PI) / 180);
    this.width = Math.max(2, Math.round(2 * rMax * half * pixelsPerM));
    this.height = Math.max(2, Math.round(rMax * pixelsPerM));
    this.rMax = rMax;
    this.pixelsPerM = pixelsPerM;
    this.lookup = new Int32Array(this.width * this.height).fill(-1);
    const dr = axes.range_m.length > 1 ? axes.range_m[1] - axes.range_m[0] : 1;
    const rangeBins = axes.range_m.length;
    const sines = axes.azimuth_sin;
    for (let py = 0; py < this.height; py++) {
      for (let px = 0; px < this.width; px++) {
        const x = (px + 0.5 - this.width / 2) / pixelsPerM; // metres to the right
        const y = (this.height - py - 0.5) / pixelsPerM; // metres ahead
        const r = Math.hypot(x, y);
        const s = x / r;
        if (r > rMax || Math.abs(s) > half) continue;
        const rb = Math.round((r - axes.range_m[0]) / dr);
        const ab = nearest(sines, s);
        if (rb >= 0 && rb < rangeBins) this.lookup[py * this.width + px] = ab * rangeBins + rb;
      }
    }
  }

  draw(heatmap) {
    const { canvas, width, height } = this;
    canvas.width = width;
    canvas.height = height;
    const ctx = canvas.getContext('2d');
    const img = ctx.createImageData(width, height);
    const lv = levels(heatmap);
    for (let i = 0; i < this.lookup.length; i++) {
      const cell = this.lookup[i];
      if (cell < 0) {
        img.data[i * 4 + 3] = 0;
        continue;
      }
      img.data.set(RAMP.subarray(lv[cell] * 3, lv[cell] * 3 + 3), i * 4);
      img.data[i * 4 + 3] = 255;
    }
    ctx.putImageData(img, 0, 0);
    // Range rings every 5 m and the ±60° edges.
    ctx.strokeStyle = 'rgba(255,255,255,0.35)';
    ctx.fillStyle = 'rgba(255,255,255,0.8)';
    ctx.font = '11px sans-serif';
    const cx = width / 2;
    for (let r = 5; r <= this.rMax; r += 5) {
      ctx.beginPath();
      ctx.arc(cx, height, r * this.pixelsPerM, -Math.PI / 2 - Math.PI / 3, -Math.PI / 2 + Math.PI / 3);
      ctx.stroke();
      ctx.fillText(`${r} m`, cx + 3, height - r * this.pixelsPerM + 12);
    }
  }
}

function nearest(sorted, v) {
  let lo = 0;
  let hi = sorted.length - 1;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (sorted[mid] < v) lo = mid; else hi = mid;
  }
  return Math.abs(sorted[lo] - v) <= Math.abs(sorted[hi] - v) ? lo : hi;
}

/**
 * The map's places (grey), the trajectory of the query when its poses are known (blue), the
 * current match (green when within `goodM` of the query's pose, red otherwise, with a line to it).
 */
export function drawTrajectory(canvas, { places = [], query = [], match = null, current = null, goodM = 10 }) {
  const ctx = canvas.getContext('2d');
  const { width, height } = canvas;
  ctx.fillStyle = '#111';
  ctx.fillRect(0, 0, width, height);
  const all = [...places, ...query, ...(match ? [match] : []), ...(current ? [current] : [])];
  if (all.length === 0) {
    ctx.fillStyle = '#888';
    ctx.font = '13px sans-serif';
    ctx.fillText('no map yet', 10, 20);
    return;
  }
  let [x0, x1, y0, y1] = [Infinity, -Infinity, Infinity, -Infinity];
  for (const p of all) {
    x0 = Math.min(x0, p.x_m); x1 = Math.max(x1, p.x_m);
    y0 = Math.min(y0, p.y_m); y1 = Math.max(y1, p.y_m);
  }
  const span = Math.max(x1 - x0, y1 - y0, 1);
  const pad = 20;
  const scale = (Math.min(width, height) - 2 * pad) / span;
  const X = (x) => pad + (x - x0) * scale;
  const Y = (y) => height - pad - (y - y0) * scale;
  ctx.fillStyle = '#999';
  for (const p of places) ctx.fillRect(X(p.x_m) - 2, Y(p.y_m) - 2, 4, 4);
  ctx.font = '11px sans-serif';
  for (const p of places) if (p.sequence && p.label) ctx.fillText(p.label, X(p.x_m) + 4, Y(p.y_m) - 4);
  if (query.length) {
    ctx.strokeStyle = '#4a90e2';
    ctx.beginPath();
    query.forEach((p, i) => (i ? ctx.lineTo(X(p.x_m), Y(p.y_m)) : ctx.moveTo(X(p.x_m), Y(p.y_m))));
    ctx.stroke();
  }
  if (match) {
    const good = !current || Math.hypot(match.x_m - current.x_m, match.y_m - current.y_m) <= goodM;
    ctx.strokeStyle = ctx.fillStyle = good ? '#3c3' : '#e33';
    if (current) {
      ctx.beginPath();
      ctx.moveTo(X(current.x_m), Y(current.y_m));
      ctx.lineTo(X(match.x_m), Y(match.y_m));
      ctx.stroke();
    }
    ctx.beginPath();
    ctx.arc(X(match.x_m), Y(match.y_m), 6, 0, 2 * Math.PI);
    ctx.fill();
  }
  if (current) {
    ctx.fillStyle = '#4a90e2';
    ctx.beginPath();
    ctx.arc(X(current.x_m), Y(current.y_m), 4, 0, 2 * Math.PI);
    ctx.fill();
  }
}
