// afe-lab's live charts in the browser (served by the lab itself, never fetched).
//
// The lab sends this once per browser tab, with uPlot (the chart library viser's own
// uPlot component uses), in viser's RunJavascriptMessage, the message viser itself uses
// to send plotly.js.  Then, per frame, one short message for all of a student's charts:
// the plot rows that are new since the last frame and the newest row (afe_lab.server.
// live_charts).  The charts keep the last `window` seconds themselves, so a frame costs
// the server one small message instead of every chart's whole window.
//
//   afeLabCharts.define(token, {window, slack, columns, charts: [{key, title, height, series:
//       [{label, stroke, width, dash, col, scale}]}]})    col -1: the wall's position
//   afeLabCharts.feed(token, nCharts, reset, packed, wall)
//       packed: base64 of float32 (little-endian) rows, columns.length numbers each:
//       the rows new since the last feed, then the newest row (shown until the next
//       feed replaces it); wall: a number or null
//   afeLabCharts.drop(token)
//
// A chart is drawn into the placeholder `<div data-afe-chart="token/key">` of a viser
// HTML element, found by a MutationObserver whenever viser's page (re)creates it.
// `uPlot` and `AFE_CHART_CSS` are defined by the code the lab puts around this file.
(function (uPlot, css) {
  "use strict";
  const states = {};

  function injectCss() {
    if (document.getElementById("afe-lab-chart-css")) return;
    const style = document.createElement("style");
    style.id = "afe-lab-chart-css";
    style.textContent = css;
    document.head.appendChild(style);
  }

  function colors() {
    const dark = document.documentElement.getAttribute("data-mantine-color-scheme") === "dark";
    // viser's uPlot component's axis and grid colours (Mantine's gray 7 / gray 2)
    return dark ? { text: "#adb5bd", grid: "rgba(255, 255, 255, 0.03)" }
      : { text: "#495057", grid: "#e9ecef" };
  }

  function finite(v) {
    return Number.isFinite(v) ? v : null; // uPlot draws null as a gap
  }

  function chartData(state, chart) {
    const rows = state.tail ? state.rows.concat([state.tail]) : state.rows;
    let n = rows.length;
    const x = new Array(Math.max(n, 2));
    const out = [x];
    for (let i = 0; i < n; i++) x[i] = rows[i][0];
    const cols = chart.series.map((s) => s.col);
    const scales = chart.series.map((s) => s.scale);
    for (let k = 0; k < cols.length; k++) {
      const y = new Array(x.length);
      const c = cols[k];
      const scale = scales[k];
      for (let i = 0; i < n; i++) {
        y[i] = c < 0 ? finite(state.wall) : finite(rows[i][c] * scale);
      }
      out.push(y);
    }
    if (n === 1) { // uPlot wants two points: the one again, a millisecond later
      x[1] = x[0] + 1e-3;
      for (let k = 1; k < out.length; k++) out[k][1] = out[k][0];
    } else if (n === 0) {
      x[0] = 0; x[1] = 1e-3;
      for (let k = 1; k < out.length; k++) { out[k][0] = null; out[k][1] = null; }
    }
    return out;
  }

  function mount(state, chart, el) {
    const c = colors();
    const box = document.createElement("div");
    box.className = "uplot-container afe-chart-box";
    el.replaceChildren(box);
    const series = [{ label: "t [s]" }].concat(chart.series.map((s) => {
      const d = { label: s.label, stroke: s.stroke, width: s.width, points: { show: false } };
      if (s.dash) d.dash = s.dash;
      return d;
    }));
    const axis = (extra) => Object.assign(
      { stroke: c.text, grid: { stroke: c.grid, show: true }, ticks: { stroke: c.text } }, extra);
    const opts = {
      width: Math.max(100, box.clientWidth || el.clientWidth || 400),
      height: chart.height,
      title: chart.title,
      series: series,
      scales: { x: { time: false } },
      axes: [axis({ label: "t [s]", size: 32, labelSize: 14 }), axis({ size: 52 })],
      legend: { show: true, live: false },
      cursor: { show: false },
      padding: [0, 24, 0, 0],
    };
    const u = new uPlot(opts, chartData(state, chart), box);
    const ro = new ResizeObserver(() => {
      const w = box.clientWidth;
      if (w > 0 && Math.abs(w - u.width) > 1) u.setSize({ width: w, height: chart.height });
    });
    ro.observe(box);
    el.__afeChart = true;
    return { el: el, u: u, ro: ro, chart: chart };
  }

  function unmount(plot) {
    plot.ro.disconnect();
    plot.u.destroy();
  }

  function scan() {
    for (const token of Object.keys(states)) {
      const state = states[token];
      for (const key of Object.keys(state.plots)) {
        if (!state.plots[key].el.isConnected) {
          unmount(state.plots[key]);
          delete state.plots[key];
        }
      }
    }
    for (const el of document.querySelectorAll("[data-afe-chart]")) {
      if (el.__afeChart) continue;
      const [token, key] = el.getAttribute("data-afe-chart").split("/");
      const state = states[token];
      if (!state || state.plots[key]) continue;
      const chart = state.charts[key];
      if (chart) state.plots[key] = mount(state, chart, el);
    }
  }

  function redraw(state) {
    state.frame = 0;
    for (const key of Object.keys(state.plots)) {
      const plot = state.plots[key];
      plot.u.setData(chartData(state, plot.chart));
    }
    state.drawn += 1;
  }

  const api = {
    define(token, spec) {
      if (states[token]) api.drop(token);
      const charts = {};
      for (const chart of spec.charts) charts[chart.key] = chart;
      states[token] = { window: spec.window + spec.slack, width: spec.columns.length, charts: charts,
        order: spec.charts.map((c) => c.key), rows: [], tail: null, wall: null,
        plots: {}, frame: 0, feeds: 0, drawn: 0 };
      injectCss();
      scan();
    },

    feed(token, nCharts, reset, packed, wall) {
      const state = states[token];
      if (!state) return;
      const m = state.width;
      const text = atob(packed);
      const bytes = new Uint8Array(text.length);
      for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
      const values = new Float32Array(bytes.buffer);
      const n = Math.floor(values.length / m);
      if (reset) state.rows = [];
      for (let r = 0; r + 1 < n; r++) state.rows.push(values.subarray(r * m, (r + 1) * m));
      const tail = n ? values.subarray((n - 1) * m, n * m) : null;
      state.tail = tail;
      state.wall = wall;
      const newest = tail ? tail[0] : (state.rows.length ? state.rows[state.rows.length - 1][0] : 0);
      const first = newest - state.window;
      let drop = 0;
      while (drop < state.rows.length && state.rows[drop][0] < first) drop++;
      if (drop) state.rows.splice(0, drop);
      state.feeds += 1;
      // one redraw per animation frame (none while the tab is hidden)
      if (!state.frame) state.frame = requestAnimationFrame(() => redraw(state));
    },

    drop(token) {
      const state = states[token];
      if (!state) return;
      if (state.frame) cancelAnimationFrame(state.frame);
      for (const key of Object.keys(state.plots)) unmount(state.plots[key]);
      delete states[token];
    },

    // for tests and the curious: what a chart shows now, and the counts so far
    data(token, key) {
      const state = states[token];
      if (!state || !state.charts[key]) return null;
      return chartData(state, state.charts[key]);
    },
    mounted(token) {
      const state = states[token];
      return state ? Object.keys(state.plots) : [];
    },
    counts(token) {
      const state = states[token];
      return state ? { feeds: state.feeds, drawn: state.drawn, rows: state.rows.length } : null;
    },
  };

  new MutationObserver((mutations) => {
    for (const m of mutations) {
      if (m.addedNodes.length || m.removedNodes.length) { scan(); return; }
    }
  }).observe(document.body, { childList: true, subtree: true });
  window.afeLabCharts = api;
})(uPlot, AFE_CHART_CSS);
