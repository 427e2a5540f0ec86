// The research page: start training and watch its losses, Q/V over an episode with its key
// events and both cameras at the hovered step, key-step averages, train vs held-out Q
// histograms, and blinded A/B evaluations. Every number comes from a GET endpoint.
import { $, api, image, login, row, setImage, svg } from "./api.js";
import { showDatasets } from "./datasets.js";
import uPlot from "/vendor/uplot/uPlot.esm.js";

// A study's seeds: one count for every model, or (null) the scale's own, more for Table 1's models.
const seedsOf = (seeds) => (seeds === null || seeds === undefined ? "the scale's seeds" : `${seeds} seed(s)`);

const COLORS = ["#c0392b", "#2471a3", "#229954", "#7d3c98", "#d68910", "#17a589"];
const KEY_KINDS = ["missed_grasp", "recovery_open", "successful_grasp"];
const fmt = (s) => (s.mean === null ? "n/a" : `${s.mean.toFixed(3)} ± ${s.se === null ? "n/a" : s.se.toFixed(3)} (n=${s.n})`);
const pct = (p, se) => (p === null ? "n/a" : `${(100 * p).toFixed(1)}% ± ${(100 * se).toFixed(1)}`);
const plots = {};
let watched = null;
let evaluated = null; // the A/B evaluation whose results are shown: they fill in as labels come
let studied = null; // the reproduce job whose stages and claims are shown
let checkpoints = [];

// `series` are labels; `perSeries[i]` adds uPlot options to series i (e.g. its paths).
function plot(id, series, data, { perSeries = [], ...opts } = {}) {
  plots[id]?.destroy();
  const el = $(id);
  el.replaceChildren();
  plots[id] = new uPlot({ width: 720, height: 260, scales: { x: { time: false } }, ...opts, series: [{}, ...series.map(
    (label, i) => ({ label, stroke: COLORS[i % COLORS.length], width: 1.5, ...(perSeries[i] || {}) }))] },
  data, el);
  return plots[id];
}

// --- training -----------------------------------------------------------------------------
async function refreshJobs() {
  const jobs = await api("/jobs");
  $("job-rows").replaceChildren(...jobs.map((job) => {
    const what = job.kind === "train" ? `${job.params.config.algo} on ${job.params.dataset} (${job.params.config.steps} steps)`
      : job.kind === "reproduce" ? `the paper's study, scale ${job.params.scale}, ${seedsOf(job.params.seeds)}`
      : `${job.params.episodes} episodes, checkpoints ${job.params.checkpoint_ids.join(", ")}`;
    const tr = row([job.id, job.kind, what, job.status, "", job.error]);
    tr.dataset.job = job.id;
    const bar = Object.assign(document.createElement("progress"), { max: 1, value: job.progress });
    tr.children[4].append(bar);
    const actions = document.createElement("td");
    if (job.status === "queued" || job.status === "running") {
      const cancel = Object.assign(document.createElement("button"), { textContent: "Cancel" });
      cancel.onclick = () => api(`/jobs/${job.id}/cancel`, { method: "POST" }).then(refreshJobs);
      actions.append(cancel);
    }
    const show = Object.assign(document.createElement("button"), { textContent: job.kind === "train" ? "Losses" : "Results" });
    show.onclick = () => ({ train: watch, evaluate: showEvaluation, reproduce: showStudy })[job.kind](job.id);
    actions.append(show);
    tr.append(actions);
    return tr;
  }));
  if (watched !== null) await showLosses(watched);
  if (evaluated !== null) await showEvaluation(evaluated);
  if (studied !== null) await showStudy(studied);
  if (jobs.some((j) => j.status === "done")) await refreshCheckpoints();
}

async function watch(jobId) {
  watched = jobId;
  $("loss-job").textContent = jobId;
  await showLosses(jobId);
}

async function showLosses(jobId) {
  const job = await api(`/jobs/${jobId}`);
  const metrics = job.metrics || [];
  const keys = metrics.length ? Object.keys(metrics[0]).filter((k) => k.endsWith("loss")) : [];
  if (!keys.length) return;
  plot("loss-plot", keys, [metrics.map((m) => m.step), ...keys.map((k) => metrics.map((m) => m[k]))]);
  $("loss-plot").dataset.points = metrics.length;
}

$("train-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const body = { kind: "train", dataset: $("train-dataset").value, algo: $("train-algo").value,
    preset: $("train-preset").value, steps: Number($("train-steps").value), batch_size: Number($("train-batch").value),
    encoders: $("train-encoders").value };
  try {
    if ($("train-net").value.trim()) body.net = JSON.parse($("train-net").value);
    const job = await api("/jobs", { method: "POST", body: JSON.stringify(body) });
    $("status").textContent = "";
    await watch(job.id);
    await refreshJobs();
  } catch (error) {
    $("status").textContent = `Could not start: ${error.message}`;
  }
});

// --- checkpoints and values ---------------------------------------------------------------
async function refreshCheckpoints() {
  const found = await api("/checkpoints");
  $("values-empty").hidden = found.length > 0;
  $("values-shown").hidden = found.length === 0;
  if (found.length === checkpoints.length) return;
  checkpoints = found;
  const options = () => found.map((c) => new Option(`#${c.id} ${c.algo} on ${c.dataset} v${c.dataset_version} @${c.step}`, c.id));
  $("value-checkpoint").replaceChildren(...options());
  $("eval-checkpoints").replaceChildren(...options());
  $("value-checkpoint").value = found[found.length - 1].id;
  await loadEpisodes();
}

const checkpoint = () => checkpoints.find((c) => String(c.id) === $("value-checkpoint").value);

async function loadEpisodes() {
  const c = checkpoint();
  if (!c) return;
  const episodes = await api(`/research/datasets/${encodeURIComponent(c.dataset)}/episodes?version=${c.dataset_version}&split=${$("value-split").value}`);
  $("value-episode").replaceChildren(...episodes.map((e) => new Option(`episode ${e.id} (${e.protocol}, ${e.num_steps} steps)`, e.id)));
  await Promise.all([showValues(), showHistogram()]);
}

function eventMarkers(events) {
  return (u) => {
    const { ctx, bbox } = u;
    ctx.save();
    events.forEach((e) => {
      const x = u.valToPos(e.step, "x", true);
      ctx.strokeStyle = COLORS[2 + KEY_KINDS.indexOf(e.kind)] || "#888";
      ctx.setLineDash([4, 4]);
      ctx.beginPath(); ctx.moveTo(x, bbox.top); ctx.lineTo(x, bbox.top + bbox.height); ctx.stroke();
      ctx.fillStyle = ctx.strokeStyle;
      ctx.fillText(e.kind, x + 3, bbox.top + 12);
    });
    ctx.restore();
  };
}

async function showFrames(episodeId, step) {
  $("frame-step").textContent = step;
  const c = checkpoint();
  if (c && c.algo !== "bc") $("branch-link").href = `/episodes.html?episode=${episodeId}&step=${step}&checkpoint=${c.id}`;
  $("branch-link").hidden = !c || c.algo === "bc";
  for (const camera of ["wrist", "overhead"]) {
    setImage($(`frame-${camera}`), await image(`/api/episodes/${episodeId}/frames/${step}/${camera}`));
  }
}

async function showValues() {
  const c = checkpoint();
  const episodeId = $("value-episode").value;
  if (!c || !episodeId) return;
  try {
    const values = await api(`/checkpoints/${c.id}/values?episode=${episodeId}`);
    const steps = values.q.map((_, t) => t);
    let shown = -1;
    plot("value-plot", ["Q(s_t, a_t)", "V(s_t)", "G_t (realised return)"], [steps, values.q, values.v, values.g], {
      perSeries: [{}, {}, { stroke: "#111", dash: [6, 4] }],
      hooks: { draw: [eventMarkers(values.key_events)], setCursor: [(u) => {
        const t = u.cursor.idx;
        if (t !== null && t !== undefined && t !== shown) { shown = t; showFrames(episodeId, t); }
      }] } });
    $("value-plot").dataset.steps = values.num_steps;
    $("value-events").textContent = values.key_events.map((e) => `${e.kind} at step ${e.step}`).join(" · ") || "no key events";
    await showFrames(episodeId, 0);
  } catch (error) {
    $("value-events").textContent = error.message;
  }
}

async function showHistogram() {
  const c = checkpoint();
  if (!c || c.algo === "bc") return;
  const h = await api(`/checkpoints/${c.id}/q-histogram?bins=30`);
  const centres = h.edges.slice(0, -1).map((e, i) => (e + h.edges[i + 1]) / 2);
  const stepped = { paths: uPlot.paths.stepped({ align: 0 }) };
  plot("hist-plot", [`train (n=${h.train.n})`, `held-out (n=${h.heldout.n})`], [centres, h.train.density, h.heldout.density],
    { perSeries: [stepped, stepped] });
}

$("value-checkpoint").addEventListener("change", loadEpisodes);
$("value-split").addEventListener("change", loadEpisodes);
$("value-episode").addEventListener("change", showValues);

// Grouped bars, one colour per checkpoint, with +-1 s.e. whiskers: the shape of the paper's
// key-step figure. `series` is [{label, values: [{mean, se, n}] per group}].
function barChart(title, groups, series) {
  const [width, height, left, top, bottom] = [340, 220, 46, 22, 34];
  const ends = series.flatMap((s) => s.values.filter((v) => v.mean !== null)
    .flatMap((v) => [v.mean - (v.se ?? 0), v.mean + (v.se ?? 0)]));
  const [low, high] = [Math.min(0, ...ends), Math.max(0, ...ends)];
  const y = (value) => top + (height - top - bottom) * (high - value) / (high - low || 1);
  const groupWidth = (width - left) / groups.length;
  const barWidth = (groupWidth * 0.8) / Math.max(1, series.length);
  const chart = svg("svg", { width, height, class: "bars", role: "img", "aria-label": title });
  chart.append(svg("text", { x: left, y: 14, "font-size": 12, "font-weight": "bold" }, title));
  [low, 0, high].filter((tick) => tick === 0 || Math.abs(y(tick) - y(0)) > 12).forEach((tick) => {
    chart.append(svg("line", { x1: left, x2: width, y1: y(tick), y2: y(tick), stroke: tick === 0 ? "#555" : "#ddd" }));
    chart.append(svg("text", { x: left - 4, y: y(tick) + 4, "font-size": 10, "text-anchor": "end" }, tick.toFixed(2)));
  });
  groups.forEach((group, g) => {
    const x0 = left + g * groupWidth + groupWidth * 0.1;
    chart.append(svg("text", { x: x0 + groupWidth * 0.4, y: height - 12, "font-size": 10, "text-anchor": "middle" },
      group.replace("_", " ")));
    series.forEach((s, i) => {
      const v = s.values[g];
      if (v.mean === null) return;
      const x = x0 + i * barWidth;
      const bar = svg("rect", { x, width: barWidth - 2, y: Math.min(y(v.mean), y(0)),
        height: Math.abs(y(v.mean) - y(0)), fill: COLORS[i % COLORS.length], "data-mean": v.mean });
      bar.append(svg("title", {}, `${s.label}: ${fmt(v)}`));
      chart.append(bar);
      if (v.se !== null) {
        const mid = x + (barWidth - 2) / 2;
        chart.append(svg("line", { x1: mid, x2: mid, y1: y(v.mean - v.se), y2: y(v.mean + v.se), stroke: "#111" }));
      }
    });
  });
  return chart;
}

// Every checkpoint with a Q, in one request, over one episode set: the held-out vbt episodes
// of the named dataset (default: the first checkpoint's) that hold all three key events.
$("key-refresh").addEventListener("click", async () => {
  const withQ = checkpoints.filter((c) => c.algo !== "bc");
  const query = new URLSearchParams(withQ.map((c) => ["checkpoint", c.id]));
  if ($("key-dataset").value.trim()) query.append("dataset", $("key-dataset").value.trim());
  if ($("key-version").value) query.append("version", $("key-version").value);
  $("key-rows").replaceChildren();
  $("key-plot").replaceChildren();
  let summaries;
  try {
    if (!withQ.length) throw new Error("no checkpoint with a Q yet");
    summaries = await api(`/checkpoints/key-steps?${query}`);
  } catch (error) {
    $("key-set").textContent = error.message;
    return;
  }
  const shared = summaries[0];
  $("key-set").textContent = `n = ${shared.episodes}: the held-out vbt episodes of ${shared.dataset} v${shared.version} `
    + `holding all three key events (${shared.episode_ids.join(", ") || "none"}), the same for every checkpoint`;
  const compared = summaries.map((s) => ({ s, c: withQ.find((c) => c.id === s.checkpoint_id) }));
  const name = (c) => `#${c.id} ${c.algo} on ${c.dataset} v${c.dataset_version}`;
  $("key-rows").replaceChildren(...compared.map(({ c, s }) => row([c.id, `${c.dataset} v${c.dataset_version}`, c.algo,
    s.episodes, ...["q", "v", "g", "gap"].flatMap((head) => KEY_KINDS.map((k) => fmt(s.key_steps[k][head])))])));
  const series = (head) => compared.map(({ c, s }) => ({ label: name(c), values: KEY_KINDS.map((k) => s.key_steps[k][head]) }));
  const legend = compared.map(({ c }, i) => {
    const item = document.createElement("span");
    item.style.color = COLORS[i % COLORS.length];
    item.textContent = `■ ${name(c)}  `;
    return item;
  });
  $("key-plot").replaceChildren(barChart(`mean Q(s, a) at the key step (n=${shared.episodes})`, KEY_KINDS, series("q")),
    barChart(`mean V(s) at the key step (n=${shared.episodes})`, KEY_KINDS, series("v")), document.createElement("br"),
    ...legend);
});

// --- A/B evaluation -----------------------------------------------------------------------
async function showEvaluation(jobId) {
  evaluated = jobId;
  const r = await api(`/evaluations/${jobId}`);
  $("eval-rows").replaceChildren(...r.results.map((p) => row([jobId, p.checkpoint_id, `${p.dataset} v${p.dataset_version}`,
    p.algo, p.seed ?? "n/a", p.step, p.beta ?? "n/a", p.episodes, p.labeled,
    pct(p.success_rate, p.success_se), pct(p.sim_success_rate, p.sim_success_se)])));
}

$("eval-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const ids = [...$("eval-checkpoints").selectedOptions].map((o) => Number(o.value));
  try {
    await api("/jobs", { method: "POST", body: JSON.stringify({ kind: "evaluate", checkpoint_ids: ids,
      episodes: Number($("eval-episodes").value) }) });
    await refreshJobs();
  } catch (error) {
    $("status").textContent = `Could not start: ${error.message}`;
  }
});

// --- the paper's study ---------------------------------------------------------------------
const FIGURE_FILES = ["table1.png", "fig4_values.png", "fig5_key_steps.png", "fig6_histograms.png", "calibration.png"];
let shownFigures = ""; // which figures are on the page, so a refresh does not fetch them again

async function showStudy(jobId) {
  studied = jobId;
  const [job, study] = await Promise.all([api(`/jobs/${jobId}`), api(`/jobs/${jobId}/study`)]);
  const stages = (job.metrics || []).map((s) => `${s.stage} ${(100 * s.share).toFixed(0)}%: ${s.message}`);
  $("study-status").textContent = `Study of job ${jobId} (scale ${study.scale}, ${seedsOf(study.seeds)}), ${job.status}; `
    + `stages done: ${study.done.join(", ") || "none"}. ${stages.at(-1) || ""}${job.error ? ` Error: ${job.error}` : ""}`;
  $("study-claims").replaceChildren(...study.claims.map((c) => {
    const item = document.createElement("li");
    const verdict = c.verdict ?? (c.holds ? "holds" : "does not hold"); // studies from before the three verdicts
    item.className = { holds: "holds", "does not hold": "fails", undetermined: "undetermined" }[verdict];
    item.textContent = `${verdict}: ${c.claim}. Measured: ${c.measured}. Paper: ${c.paper}.`;
    return item;
  }));
  const figures = FIGURE_FILES.filter((name) => study.files.includes(name));
  const key = `${jobId}:${figures.join(",")}`;
  if (key !== shownFigures) {
    shownFigures = key;
    const images = await Promise.all(figures.map(async (name) => {
      const img = Object.assign(document.createElement("img"), { alt: name });
      setImage(img, await image(`/api/jobs/${jobId}/study/${name}`));
      return img;
    }));
    $("study-figures").replaceChildren(...images);
  }
}

$("study-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const seeds = $("study-seeds").value;
  try {
    const job = await api("/jobs", { method: "POST", body: JSON.stringify({ kind: "reproduce",
      scale: $("study-scale").value, ...(seeds ? { seeds: Number(seeds) } : {}) }) });
    await showStudy(job.id);
    await refreshJobs();
  } catch (error) {
    $("status").textContent = `Could not start: ${error.message}`;
  }
});

login(async () => {
  $("research").hidden = false;
  showDatasets().then((datasets) => {
    const names = [...new Set(datasets.map((d) => d.name))];
    $("train-dataset").replaceChildren(...names.map((n) => new Option(`${n} (latest version)`, n)));
    $("datasets-empty").hidden = names.length > 0;
    $("train-form").hidden = names.length === 0;
  }).catch((error) => { $("status").textContent = error.message; });
  await refreshJobs();
  await refreshCheckpoints();
  setInterval(() => refreshJobs().catch((e) => { $("status").textContent = e.message; }), 2000);
});
