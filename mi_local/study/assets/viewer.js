// mi_local's comparison viewer: one per image pair of the report (see README,
// "The report page"). No library, no request: the float images come from the
// data/KEY.js scripts (window.MI_VIEWER_DATA), written by mi_local/study/viewer.py.
//
// Contract for scripted checks: each viewer is an element [data-viewer=PAIR NAME]
// (data-key=EXPERIMENT.GROUP.PAIR names its data),
// focusable, drawing into the <canvas> elements inside it; key "f" flips A/B while
// it has focus; input[type=range][data-exposure] inside it is the exposure in stops.
// Each canvas carries data-zoom, data-cx, data-cy (the shared view); the viewer gets
// data-ready="1" once drawn, data-error="..." if it could not start.
"use strict";
(function () {
  const DATA = window.MI_VIEWER_DATA || {};
  const EPS = 0.01; // pbrt's relMSE regulariser, as mi_local.metrics.RELMSE_EPS

  // ------------------------------------------------------------ decoding
  const HALF = new Float32Array(65536);
  (function () {
    for (let h = 0; h < 65536; h++) {
      const s = h & 0x8000 ? -1 : 1, e = (h >> 10) & 0x1f, m = h & 0x3ff;
      HALF[h] = e === 0 ? s * m * Math.pow(2, -24)
        : e === 31 ? (m ? NaN : s * Infinity)
        : s * (1 + m / 1024) * Math.pow(2, e - 15);
    }
  })();

  function bytesOf(b64) {
    const bin = atob(b64), out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }

  async function inflate(bytes) {
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return new Uint8Array(await new Response(stream).arrayBuffer());
  }

  async function decode(entry) {
    const raw = await inflate(bytesOf(entry.data));
    const n = raw.length / 2, out = new Float32Array(n);
    for (let i = 0; i < n; i++) out[i] = HALF[raw[i] | (raw[n + i] << 8)];
    const [h, w, c] = entry.shape;
    return { w: w, h: h, c: c || 1, px: out };
  }

  function lut(name) {
    const maps = window.MI_COLORMAPS || {};
    if (!maps[name]) throw new Error("mi_local viewer: colour map " + name + " missing");
    return bytesOf(maps[name]);
  }

  // ------------------------------------------------------------ pixel math
  function channelValue(img, i, ch) { // ch: 0..2 a channel, else the channels' mean
    const c = img.c, p = img.px;
    if (c === 1) return p[i];
    if (ch >= 0 && ch < 3) return p[i * c + ch];
    return (p[i * c] + p[i * c + 1] + p[i * c + 2]) / 3;
  }

  const METRICS = {
    relmse: { label: "relMSE (x-r)\u00b2/(r+0.01)\u00b2", map: "inferno", log: true,
      f: (x, r) => (x - r) * (x - r) / ((r + EPS) * (r + EPS)) },
    abs: { label: "|x - r|", map: "inferno", log: true, f: (x, r) => Math.abs(x - r) },
    signed: { label: "x - r (red: empirical brighter)", map: "RdBu_r", log: false,
      f: (x, r) => x - r },
    flip: { label: "FLIP (HDR, precomputed)", map: "inferno", log: false, f: null },
  };

  // per pixel error of the set under the viewer's metric and channel
  function errorImage(set, metric, ch) {
    const e = set.emp, r = set.ref, n = e.w * e.h, out = new Float32Array(n);
    const m = METRICS[metric];
    if (metric === "flip") { out.set(set.flip.px); return out; }
    for (let i = 0; i < n; i++) {
      if (ch === -1 && e.c > 1) { // RGB: the channels' mean error, as metrics.relmse_map
        let s = 0;
        for (let k = 0; k < e.c; k++) s += m.f(e.px[i * e.c + k], r.px[i * r.c + k]);
        out[i] = s / e.c;
      } else out[i] = m.f(channelValue(e, i, ch), channelValue(r, i, ch));
    }
    return out;
  }

  function percentile(values, q) {
    const v = Array.from(values).filter(Number.isFinite).map(Math.abs).sort((a, b) => a - b);
    return v.length ? v[Math.min(v.length - 1, Math.floor(q * v.length))] : 0;
  }

  function fmt(v) {
    if (!Number.isFinite(v)) return String(v);
    if (v === 0) return "0";
    const a = Math.abs(v);
    return a >= 1e-3 && a < 1e5 ? v.toPrecision(5).replace(/\.?0+$/, "") : v.toExponential(4);
  }

  // ------------------------------------------------------------ one viewer
  class Viewer {
    constructor(root) {
      this.root = root;
      this.key = root.dataset.key || root.dataset.viewer;
      const entry = DATA[this.key];
      if (!entry) throw new Error("mi_local viewer: no data for " + this.key);
      this.entry = entry;
      this.q = (sel) => root.querySelector(sel);
      this.canvases = Array.from(root.querySelectorAll("canvas.panel-canvas"));
      this.titles = Array.from(root.querySelectorAll(".panel-title"));
      this.exposure = this.q("input[data-exposure]");
      this.gamma = this.q("input[data-gamma]");
      this.metricSel = this.q("select[data-metric]");
      this.channelSel = this.q("select[data-channel]");
      this.setSel = this.q("select[data-set]");
      this.scaleEl = this.q("input[data-error-scale]");
      this.readout = this.q(".readout");
      this.legend = this.q("canvas.legend");
      this.view = { zoom: 1, cx: 0.5, cy: 0.5 }; // image-space centre, in [0, 1]
      this.flipped = false;
      this.hover = null; // "emp" | "ref": a tab under the pointer shows that image
      this.cursor = null;
      this.sets = {};
      this.cache = {};
    }

    async start() {
      for (const [name, set] of Object.entries(this.entry.sets)) {
        this.sets[name] = { emp: await decode(set.emp), ref: await decode(set.ref),
          flip: await decode(set.flip) };
      }
      this.maps = { inferno: lut("inferno"), RdBu_r: lut("RdBu_r") };
      this.bind();
      this.update();
      this.root.dataset.ready = "1";
    }

    get set() { return this.sets[this.setSel ? this.setSel.value : "converged"]; }
    get channel() { return this.channelSel ? Number(this.channelSel.value) : -1; }
    get metric() { return this.metricSel ? this.metricSel.value : "relmse"; }

    // which image each panel shows: [A, B, error]
    roles() {
      let a = this.flipped ? "ref" : "emp";
      if (this.hover) a = this.hover;
      return [a, a === "emp" ? "ref" : "emp", "err"];
    }

    bind() {
      const redraw = () => this.update();
      // ranges redraw while they move; menus on "change" (what every way of choosing fires)
      for (const el of [this.exposure, this.gamma]) if (el) el.addEventListener("input", redraw);
      for (const el of [this.channelSel, this.setSel]) if (el) el.addEventListener("change", redraw);
      if (this.metricSel) this.metricSel.addEventListener("change", () => {
        this.autoScale = true; this.update();
      });
      if (this.scaleEl) this.scaleEl.addEventListener("input", () => {
        this.autoScale = false; this.update();
      });
      this.autoScale = true;
      this.root.addEventListener("keydown", (ev) => this.key_(ev));
      for (const tab of this.root.querySelectorAll("[data-show]")) {
        tab.addEventListener("mouseenter", () => { this.hover = tab.dataset.show; this.draw(); });
        tab.addEventListener("mouseleave", () => { this.hover = null; this.draw(); });
        tab.addEventListener("click", () => {
          this.flipped = tab.dataset.show === "ref"; this.hover = null; this.draw();
        });
      }
      const reset = this.q("[data-reset]");
      if (reset) reset.addEventListener("click", () => this.setView(1, 0.5, 0.5));
      for (const cv of this.canvases) this.bindCanvas(cv);
      if (window.ResizeObserver) new ResizeObserver(() => this.draw()).observe(this.canvases[0]);
    }

    key_(ev) {
      if (ev.target.tagName === "SELECT" || ev.ctrlKey || ev.metaKey || ev.altKey) return;
      const k = ev.key;
      if (k === "f" || k === "F") { this.flipped = !this.flipped; this.draw(); }
      else if (k === "+" || k === "=") this.zoomBy(1.5);
      else if (k === "-") this.zoomBy(1 / 1.5);
      else if (k === "0") this.setView(1, 0.5, 0.5);
      else if (k === "e" || k === "E") this.step(this.exposure, k === "e" ? 0.5 : -0.5);
      else if (k === "c") this.cycle(this.channelSel);
      else if (k === "m") this.cycle(this.metricSel);
      else if (k === "t") this.cycle(this.setSel);
      else return;
      ev.preventDefault();
    }

    step(input, by) {
      if (!input) return;
      input.value = String(Number(input.value) + by);
      this.update();
    }

    cycle(sel) {
      if (!sel) return;
      sel.selectedIndex = (sel.selectedIndex + 1) % sel.options.length;
      sel.dispatchEvent(new Event("change"));
    }

    bindCanvas(cv) {
      let drag = null;
      cv.addEventListener("wheel", (ev) => {
        ev.preventDefault();
        const p = this.imagePoint(cv, ev);
        this.zoomBy(Math.pow(1.0015, -ev.deltaY), p);
      }, { passive: false });
      cv.addEventListener("pointerdown", (ev) => {
        this.root.focus({ preventScroll: true });
        drag = { x: ev.clientX, y: ev.clientY, cx: this.view.cx, cy: this.view.cy };
        cv.setPointerCapture(ev.pointerId);
      });
      cv.addEventListener("pointerup", () => { drag = null; });
      cv.addEventListener("pointermove", (ev) => {
        if (drag) {
          const s = this.scale(cv), img = this.set.emp;
          this.setView(this.view.zoom, drag.cx - (ev.clientX - drag.x) / (s * img.w),
            drag.cy - (ev.clientY - drag.y) / (s * img.h));
        }
        this.cursor = this.imagePoint(cv, ev);
        this.showReadout();
      });
      cv.addEventListener("pointerleave", () => { this.cursor = null; this.showReadout(); });
      cv.addEventListener("dblclick", () => this.setView(1, 0.5, 0.5));
    }

    // CSS pixels per image pixel at the current zoom
    scale(cv) {
      const img = this.set.emp;
      return Math.min(cv.clientWidth / img.w, cv.clientHeight / img.h) * this.view.zoom;
    }

    // the image point (fractions of width and height) under a pointer event
    imagePoint(cv, ev) {
      const r = cv.getBoundingClientRect(), s = this.scale(cv), img = this.set.emp;
      return { x: this.view.cx + (ev.clientX - r.left - r.width / 2) / (s * img.w),
        y: this.view.cy + (ev.clientY - r.top - r.height / 2) / (s * img.h) };
    }

    zoomBy(f, p) {
      const v = this.view, z = Math.min(64, Math.max(1, v.zoom * f));
      p = p || { x: v.cx, y: v.cy };
      // keep the point under the cursor in place
      const k = v.zoom / z;
      this.setView(z, p.x + (v.cx - p.x) * k, p.y + (v.cy - p.y) * k);
    }

    setView(zoom, cx, cy) {
      const half = 0.5 / zoom;
      this.view = { zoom: zoom, cx: Math.min(1 - half, Math.max(half, cx)),
        cy: Math.min(1 - half, Math.max(half, cy)) };
      this.draw();
    }

    // recompute the error image and its scale, then draw
    update() {
      const set = this.set, metric = METRICS[this.metric];
      this.cache = {};
      this.err = errorImage(set, this.metric, this.channel);
      if (this.scaleEl) {
        if (this.autoScale) {
          const top = this.metric === "flip" ? 1 : this.metric === "relmse" ? 10
            : percentile(this.err, 0.995) || 1;
          this.scaleEl.value = String(Math.log10(top).toFixed(2));
        }
        this.errMax = Math.pow(10, Number(this.scaleEl.value));
      } else this.errMax = 1;
      this.errMin = metric.log ? this.errMax * 1e-5 : 0;
      const out = this.q("[data-exposure-value]");
      if (out) out.textContent = (Number(this.exposure.value) >= 0 ? "+" : "") +
        Number(this.exposure.value).toFixed(1) + " EV";
      const g = this.q("[data-gamma-value]");
      if (g && this.gamma) g.textContent = Number(this.gamma.value).toFixed(1);
      const lo = this.q("[data-legend-lo]"), hi = this.q("[data-legend-hi]");
      const short = (v) => String(Number(v.toPrecision(2)));
      if (lo) lo.textContent = this.metric === "signed" ? "\u2212" + short(this.errMax)
        : short(this.errMin);
      if (hi) hi.textContent = (this.metric === "signed" ? "+" : "") + short(this.errMax);
      this.drawLegend();
      this.draw();
    }

    errorColor(v, out, o) {
      const m = METRICS[this.metric];
      let t;
      if (!Number.isFinite(v)) { out[o] = 255; out[o + 1] = 0; out[o + 2] = 255; return; }
      if (this.metric === "signed") t = 0.5 + 0.5 * v / this.errMax;
      else if (m.log) t = Math.log10(Math.max(v, this.errMin) / this.errMin) /
        Math.log10(this.errMax / this.errMin);
      else t = v / this.errMax;
      const i = Math.round(Math.min(1, Math.max(0, t)) * 255) * 3, map = this.maps[m.map];
      out[o] = map[i]; out[o + 1] = map[i + 1]; out[o + 2] = map[i + 2];
    }

    // one role's 8-bit RGBA image at native resolution
    rgba(role) {
      const img = this.set.emp, n = img.w * img.h, out = new Uint8ClampedArray(n * 4);
      if (role === "err") {
        for (let i = 0; i < n; i++) { this.errorColor(this.err[i], out, 4 * i); out[4 * i + 3] = 255; }
        return out;
      }
      const src = this.set[role], gain = Math.pow(2, Number(this.exposure.value));
      const inv = 1 / (this.gamma ? Number(this.gamma.value) : 2.2), ch = this.channel;
      for (let i = 0; i < n; i++) {
        for (let k = 0; k < 3; k++) {
          const v = src.c === 1 ? src.px[i] : ch >= 0 ? channelValue(src, i, ch) : src.px[i * src.c + k];
          out[4 * i + k] = Number.isFinite(v) ? 255 * Math.pow(Math.max(0, v * gain), inv) : k === 1 ? 0 : 255;
        }
        out[4 * i + 3] = 255;
      }
      return out;
    }

    // a role's image at native size, cached until the next update()
    source(role) {
      const name = (this.setSel ? this.setSel.value : "converged") + ":" + role;
      if (!this.cache[name]) {
        const img = this.set.emp, src = document.createElement("canvas");
        src.width = img.w; src.height = img.h;
        src.getContext("2d").putImageData(new ImageData(this.rgba(role), img.w, img.h), 0, 0);
        this.cache[name] = src;
      }
      return this.cache[name];
    }

    draw() {
      if (!this.sets || !this.set) return;
      const img = this.set.emp, roles = this.roles(), dpr = window.devicePixelRatio || 1;
      const names = { emp: this.entry.labels.emp, ref: this.entry.labels.ref,
        err: METRICS[this.metric].label };
      const letters = { emp: "A", ref: "B", err: "" };
      this.canvases.forEach((cv, k) => {
        const w = Math.round(cv.clientWidth * dpr), h = Math.round(cv.clientHeight * dpr);
        if (!w || !h) return; // in a closed <details>: drawn when it opens
        if (cv.width !== w || cv.height !== h) { cv.width = w; cv.height = h; }
        const src = this.source(roles[k]);
        const ctx = cv.getContext("2d"), s = this.scale(cv) * dpr;
        ctx.imageSmoothingEnabled = false;
        ctx.fillStyle = "#1b1b1b";
        ctx.fillRect(0, 0, w, h);
        ctx.drawImage(src, w / 2 - this.view.cx * img.w * s, h / 2 - this.view.cy * img.h * s,
          img.w * s, img.h * s);
        cv.dataset.zoom = this.view.zoom.toFixed(4);
        cv.dataset.cx = this.view.cx.toFixed(4);
        cv.dataset.cy = this.view.cy.toFixed(4);
        cv.dataset.role = roles[k];
        if (this.titles[k]) this.titles[k].textContent = (letters[roles[k]] ?
          letters[roles[k]] + ": " : "") + names[roles[k]];
      });
      for (const tab of this.root.querySelectorAll("[data-show]"))
        tab.classList.toggle("on", tab.dataset.show === roles[0]);
      this.showReadout();
    }

    drawLegend() {
      const cv = this.legend;
      if (!cv) return;
      const w = 256, ctx = cv.getContext("2d"), data = new Uint8ClampedArray(w * 4);
      cv.width = w; cv.height = 1;
      const m = METRICS[this.metric];
      for (let i = 0; i < w; i++) {
        const t = i / (w - 1);
        const v = this.metric === "signed" ? (2 * t - 1) * this.errMax : m.log ?
          this.errMin * Math.pow(this.errMax / this.errMin, t) : t * this.errMax;
        this.errorColor(v, data, 4 * i); data[4 * i + 3] = 255;
      }
      ctx.putImageData(new ImageData(data, w, 1), 0, 0);
    }

    showReadout() {
      if (!this.readout) return;
      const p = this.cursor, img = this.set.emp;
      const x = p ? Math.floor(p.x * img.w) : -1, y = p ? Math.floor(p.y * img.h) : -1;
      if (!p || x < 0 || y < 0 || x >= img.w || y >= img.h) {
        this.readout.dataset.x = this.readout.dataset.y = "";
        this.readout.querySelector("[data-px]").textContent = "pixel: move the pointer over an image";
        for (const el of this.readout.querySelectorAll("[data-value]")) el.textContent = "-";
        return;
      }
      const i = y * img.w + x, s = this.set;
      const vals = (im) => im.c === 1 ? [im.px[i]] : Array.from(im.px.slice(i * im.c, i * im.c + im.c));
      this.readout.dataset.x = String(x);
      this.readout.dataset.y = String(y);
      this.readout.querySelector("[data-px]").textContent = "pixel (" + x + ", " + y + ")";
      const text = { emp: vals(s.emp).map(fmt).join(" "), ref: vals(s.ref).map(fmt).join(" "),
        err: fmt(this.err[i]) };
      for (const el of this.readout.querySelectorAll("[data-value]"))
        el.textContent = text[el.dataset.value];
    }
  }

  function startAll() {
    const viewers = [];
    for (const root of document.querySelectorAll("[data-viewer]")) {
      try {
        const v = new Viewer(root);
        viewers.push(v);
        v.start().catch((err) => { root.dataset.error = String(err); console.error(err); });
      } catch (err) {
        root.dataset.error = String(err);
        console.error(err);
      }
    }
    window.MI_VIEWERS = viewers;
    // a viewer drawn while its <details> was closed has no size: draw on opening
    for (const det of document.querySelectorAll("details"))
      det.addEventListener("toggle", () => {
        for (const v of viewers) if (det.open && det.contains(v.root)) v.draw();
      });
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", startAll);
  else startAll();
})();
