// Time plots (uPlot) and the top view (a 2D canvas) of the web view.
// Data come from app.js as plain arrays; nothing here talks to the server.

const uPlot = window.uPlot;

const COLORS = {
  axis: "#7d8796",
  grid: "#2c3440",
  path: "#5fb3f0",
  ref: "#f0a35f",
  jump: "#f0605f",
  h: "#d17be8",
  v2: "#5fd38d",
  thrust: "#e8c547",
  text: "#d8dee9",
};

function axis(extra = {}) {
  return {
    stroke: COLORS.axis,
    grid: { stroke: COLORS.grid, width: 1 },
    ticks: { stroke: COLORS.grid, width: 1 },
    font: "11px system-ui, sans-serif",
    ...extra,
  };
}

// Vertical dashed lines at the jumps of h (eq. 13), labelled at the top.
function jumpMarkers(getJumps) {
  return {
    hooks: {
      draw: [
        (u) => {
          const jumps = getJumps();
          if (!jumps.length) return;
          const { left, top, width, height } = u.bbox;
          const ctx = u.ctx;
          const px = window.devicePixelRatio || 1;
          ctx.save();
          ctx.strokeStyle = COLORS.jump;
          ctx.fillStyle = COLORS.jump;
          ctx.lineWidth = 1.5 * px;
          ctx.setLineDash([5 * px, 4 * px]);
          ctx.font = `${11 * px}px system-ui, sans-serif`;
          ctx.textAlign = "left"; // uPlot leaves its axes' alignment on the context
          ctx.textBaseline = "alphabetic";
          for (const t of jumps) {
            const x = u.valToPos(t, "x", true);
            if (!(x >= left - 1 && x <= left + width + 1)) continue;
            const xc = Math.min(Math.max(x, left + ctx.lineWidth), left + width);
            ctx.beginPath();
            ctx.moveTo(xc, top);
            ctx.lineTo(xc, top + height);
            ctx.stroke();
            const label = "jump";
            const w = ctx.measureText(label).width;
            ctx.fillStyle = "rgba(27, 33, 42, 0.85)";
            ctx.fillRect(xc + 3 * px, top + 4 * px, w + 4 * px, 14 * px);
            ctx.fillStyle = COLORS.jump;
            ctx.fillText(label, xc + 5 * px, top + 15 * px);
          }
          ctx.restore();
        },
      ],
    },
  };
}

// Tick labels of a log axis: plain numbers in the middle, powers of ten at the ends.
function logValues(u, splits) {
  return splits.map((v) => {
    if (v === null || v === undefined) return "";
    return v >= 1e4 || v < 1e-3 ? `1e${Math.round(Math.log10(v))}` : String(Number(v.toPrecision(3)));
  });
}

// Grey bands where the controller was disarmed, behind the curves.
function disarmedBands(getSpans) {
  return {
    hooks: {
      drawAxes: [
        (u) => {
          const spans = getSpans();
          if (!spans.length) return;
          const { left, top, width, height } = u.bbox;
          const ctx = u.ctx;
          ctx.save();
          ctx.fillStyle = "rgba(125, 135, 150, 0.16)";
          for (const [t0, t1] of spans) {
            const x0 = Math.max(left, u.valToPos(t0, "x", true));
            const x1 = Math.min(left + width, u.valToPos(t1, "x", true));
            if (x1 > x0) ctx.fillRect(x0, top, x1 - x0, height);
          }
          ctx.restore();
        },
      ],
    },
  };
}

function positiveOrNull(values) {
  return values.map((v) => (v === null || v === undefined || !(v > 0) ? null : v));
}

class TimePlot {
  constructor(el, series, scales, axes, getJumps, getSpans) {
    this.el = el;
    const opts = {
      width: Math.max(100, el.clientWidth),
      height: Math.max(80, el.clientHeight),
      legend: { show: false },
      cursor: { sync: { key: "hytrack-t" }, drag: { x: true, y: false } },
      scales: {
        x: {
          time: false,
          // From the first jump (a jump at t = 0 stays on the plot) to the latest sample.
          range: (u, min, max) => {
            const jumps = getJumps();
            const lo = jumps.length ? Math.min(min, ...jumps) : min;
            return lo === max ? [lo, lo + 1] : [lo, max];
          },
        },
        ...scales,
      },
      axes: [axis({ label: "t [s]", labelSize: 16, labelFont: "11px system-ui, sans-serif" }), ...axes],
      series: [{ label: "t [s]" }, ...series],
      plugins: [disarmedBands(getSpans), jumpMarkers(getJumps)],
    };
    this.u = new uPlot(opts, [[], ...series.map(() => [])], el);
    new ResizeObserver(() => this.resize()).observe(el);
  }

  resize() {
    const w = Math.max(100, this.el.clientWidth);
    const h = Math.max(80, this.el.clientHeight);
    if (w !== this.u.width || h !== this.u.height) this.u.setSize({ width: w, height: h });
  }

  setData(data) {
    this.u.setData(data);
  }

  get points() {
    return this.u.data[0].length;
  }
}

export class TimePlots {
  constructor(getJumps, getSpans) {
    const logY = { distr: 3, log: 10 };
    this.pos = new TimePlot(
      document.getElementById("plot-pos"),
      [{ label: "‖p − pd‖ [m]", stroke: COLORS.path, width: 1.5 }],
      { y: logY },
      [axis({ size: 58, values: logValues })],
      getJumps,
      getSpans,
    );
    this.w = new TimePlot(
      document.getElementById("plot-w"),
      [{ label: "‖ω − ω0‖ [rad/s]", stroke: COLORS.ref, width: 1.5 }],
      { y: logY },
      [axis({ size: 58, values: logValues })],
      getJumps,
      getSpans,
    );
    this.hv = new TimePlot(
      document.getElementById("plot-hv"),
      [
        { label: "V2", stroke: COLORS.v2, width: 1.5, scale: "v2" },
        {
          label: "h",
          stroke: COLORS.h,
          width: 2,
          scale: "h",
          paths: uPlot.paths.stepped({ align: 1 }),
        },
      ],
      { v2: logY, h: { range: [-1.4, 1.4] } },
      [
        axis({ scale: "v2", size: 58, stroke: COLORS.v2, values: logValues }),
        axis({
          scale: "h",
          side: 1,
          size: 36,
          stroke: COLORS.h,
          grid: { show: false },
          splits: () => [-1, 1],
          values: (u, splits) => splits.map((v) => (v > 0 ? "+1" : "−1")),
        }),
      ],
      getJumps,
      getSpans,
    );
    this.thrust = new TimePlot(
      document.getElementById("plot-thrust"),
      [{ label: "thrust", stroke: COLORS.thrust, width: 1.5 }],
      { y: { range: (u, min, max) => [Math.min(0, min), Math.max(max * 1.1, 0.05)] } },
      [axis({ size: 58 })],
      getJumps,
      getSpans,
    );
  }

  setData(s) {
    // the largest value over the tracker steps of each sample: a peak between samples stays
    this.pos.setData([s.t, positiveOrNull(s.posMax)]);
    this.w.setData([s.t, positiveOrNull(s.wMax)]);
    this.hv.setData([s.t, positiveOrNull(s.V2), s.h]);
    this.thrust.setData([s.t, s.thrust]);
  }

  points() {
    return {
      pos: this.pos.points,
      w: this.w.points,
      hv: this.hv.points,
      thrust: this.thrust.points,
    };
  }
}

function niceStep(span, target) {
  const raw = span / Math.max(1, target);
  const mag = 10 ** Math.floor(Math.log10(raw));
  for (const m of [1, 2, 5, 10]) if (raw <= m * mag) return m * mag;
  return 10 * mag;
}

// The x-y plane seen from above, equal scales, x east to the right, y north up.
export class TopView {
  constructor(canvas) {
    this.canvas = canvas;
    this.p = [];
    this.pd = [];
    new ResizeObserver(() => this.draw()).observe(canvas);
  }

  setData(p, pd) {
    this.p = p;
    this.pd = pd;
    this.draw();
  }

  draw() {
    const c = this.canvas;
    const px = window.devicePixelRatio || 1;
    const W = Math.max(50, c.clientWidth);
    const H = Math.max(50, c.clientHeight);
    if (c.width !== Math.round(W * px) || c.height !== Math.round(H * px)) {
      c.width = Math.round(W * px);
      c.height = Math.round(H * px);
    }
    const ctx = c.getContext("2d");
    ctx.setTransform(px, 0, 0, px, 0, 0);
    ctx.clearRect(0, 0, W, H);
    const pts = this.p.concat(this.pd).filter((q) => q);
    if (!pts.length) {
      ctx.fillStyle = COLORS.axis;
      ctx.font = "12px system-ui, sans-serif";
      ctx.fillText("no position yet", 12, 20);
      return;
    }
    let [x0, x1, y0, y1] = [Infinity, -Infinity, Infinity, -Infinity];
    for (const q of pts) {
      x0 = Math.min(x0, q[0]);
      x1 = Math.max(x1, q[0]);
      y0 = Math.min(y0, q[1]);
      y1 = Math.max(y1, q[1]);
    }
    const pad = 0.1 * Math.max(x1 - x0, y1 - y0, 0.5);
    x0 -= pad;
    x1 += pad;
    y0 -= pad;
    y1 += pad;
    const m = { l: 44, r: 10, t: 8, b: 24 };
    const scale = Math.min((W - m.l - m.r) / (x1 - x0), (H - m.t - m.b) / (y1 - y0));
    const cx = (x0 + x1) / 2;
    const cy = (y0 + y1) / 2;
    const ox = m.l + (W - m.l - m.r) / 2;
    const oy = m.t + (H - m.t - m.b) / 2;
    const X = (x) => ox + (x - cx) * scale;
    const Y = (y) => oy - (y - cy) * scale;
    // grid and labels
    const vx0 = cx - (ox - m.l) / scale;
    const vx1 = cx + (W - m.r - ox) / scale;
    const vy0 = cy - (H - m.b - oy) / scale;
    const vy1 = cy + (oy - m.t) / scale;
    const step = niceStep(Math.max(vx1 - vx0, vy1 - vy0), 8);
    const digits = Math.max(0, -Math.floor(Math.log10(step)));
    ctx.lineWidth = 1;
    ctx.font = "11px system-ui, sans-serif";
    ctx.fillStyle = COLORS.axis;
    ctx.strokeStyle = COLORS.grid;
    ctx.textAlign = "center";
    for (let x = Math.ceil(vx0 / step) * step; x <= vx1; x += step) {
      ctx.beginPath();
      ctx.moveTo(X(x), m.t);
      ctx.lineTo(X(x), H - m.b);
      ctx.stroke();
      ctx.fillText(x.toFixed(digits), X(x), H - m.b + 14);
    }
    ctx.textAlign = "right";
    for (let y = Math.ceil(vy0 / step) * step; y <= vy1; y += step) {
      ctx.beginPath();
      ctx.moveTo(m.l, Y(y));
      ctx.lineTo(W - m.r, Y(y));
      ctx.stroke();
      ctx.fillText(y.toFixed(digits), m.l - 5, Y(y) + 4);
    }
    ctx.textAlign = "left";
    ctx.fillText("x →", W - m.r - 26, H - m.b - 4);
    ctx.fillText("y ↑", m.l + 4, m.t + 12);
    const line = (points, color, dash) => {
      ctx.strokeStyle = color;
      ctx.lineWidth = 1.8;
      ctx.setLineDash(dash);
      ctx.beginPath();
      let pen = false;
      for (const q of points) {
        if (!q) {
          pen = false;
          continue;
        }
        if (pen) ctx.lineTo(X(q[0]), Y(q[1]));
        else ctx.moveTo(X(q[0]), Y(q[1]));
        pen = true;
      }
      ctx.stroke();
      ctx.setLineDash([]);
    };
    line(this.p, COLORS.path, []);
    line(this.pd, COLORS.ref, [6, 4]); // on top: once converged the path lies under it
    const dot = (q, color) => {
      if (!q) return;
      ctx.fillStyle = color;
      ctx.beginPath();
      ctx.arc(X(q[0]), Y(q[1]), 4.5, 0, 2 * Math.PI);
      ctx.fill();
    };
    const last = (a) => {
      for (let i = a.length - 1; i >= 0; i--) if (a[i]) return a[i];
      return null;
    };
    dot(last(this.pd), COLORS.ref);
    dot(last(this.p), COLORS.path);
  }
}
