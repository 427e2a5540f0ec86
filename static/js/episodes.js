// The episode browser: filter the episodes one may see, open one, scrub it step by step with
// both cameras large and a timeline of its key events, gripper toggles, lift fraction and
// reward; with a checkpoint chosen, its Q and V run along the same timeline. Arrow keys step,
// space plays at the control rate (10 Hz). Labelers never get here: the API refuses them.
import { $, api, apiPage, image, login, row, svg } from "./api.js";

const CONTROL_HZ = 10;
const W = 800, H = 140, PAD = 10;
let me = null;
let shown = null; // {episode, steps, label, values}
let step = 0;
let timer = null;
let loading = 0; // frame requests for the step shown, so fast scrubbing shows the last one asked
const frames = new Map(); // "episode/step/camera" -> a promise of its object URL: each frame fetched once

function frame(episodeId, index, camera) {
  const key = `${episodeId}/${index}/${camera}`;
  if (!frames.has(key)) frames.set(key, image(`/api/episodes/${episodeId}/frames/${index}/${camera}`));
  return frames.get(key);
}

async function showList() {
  const query = new URLSearchParams();
  for (const [id, key] of [["f-protocol", "protocol"], ["f-status", "status"], ["f-success", "success"], ["f-label", "label"],
    ["f-operator", "operator"], ["f-dataset", "dataset"], ["f-event", "key_event"], ["f-flag", "flag"]]) {
    if ($(id).value.trim()) query.set(key, $(id).value.trim());
  }
  query.set("limit", "500");
  const { items, total } = await apiPage(`/episodes?${query}`);
  $("count").textContent = `${total} episode(s) match${items.length < total ? `; the first ${items.length} shown` : ""}.`;
  $("episode-rows").replaceChildren(...items.map((e) => {
    const tr = row([e.id, e.miss_mode ? `${e.protocol} (${e.miss_mode})` : e.protocol, e.status, e.num_steps, e.success,
      e.operator, e.key_events.map((k) => `${k.kind}@${k.step}`).join(", "),
      e.flags.filter((f) => !f.dismissed).map((f) => f.name).join(", ")]);
    tr.dataset.id = e.id;
    tr.onclick = () => openEpisode(e.id).catch((error) => { $("status").textContent = error.message; });
    return tr;
  }));
}

async function openEpisode(id) {
  stop();
  const detail = await api(`/episodes/${id}/steps`);
  shown = { ...detail, values: null };
  for (const tr of $("episode-rows").children) tr.classList.toggle("open", tr.dataset.id === String(id));
  $("viewer").hidden = false;
  $("v-id").textContent = id;
  const e = detail.episode;
  $("v-summary").textContent = `${e.protocol}${e.miss_mode ? ` (${e.miss_mode} miss)` : ""} · ${e.status} · seed ${e.seed} · by ${e.operator} · simulator says `
    + `${e.success === null ? "n/a" : e.success ? "success" : "failure"}`
    + (e.operator_success === null ? "" : ` · operator said ${e.operator_success ? "success" : "failure"}`);
  $("v-flags").replaceChildren(...e.flags.map((f) => Object.assign(document.createElement("li"), {
    textContent: `${f.name}, steps ${f.start_step}-${f.end_step}: ${f.reason}${f.dismissed ? " (dismissed)" : ""}`,
  })));
  const label = detail.label;
  $("v-label").textContent = !label ? "" : label.decided
    ? `Labelers: ${label.success ? "success" : "failure"} (${label.success_votes} of ${label.votes} votes for success, round ${label.round}).`
    : `Labelers: ${label.votes} of 3 votes so far; the label shows once decided.`;
  $("v-steps").textContent = detail.steps.length;
  $("v-checkpoint").value = "";
  $("v-branch").hidden = true;
  $("v-branch-heatmap").replaceChildren();
  $("v-branch-note").textContent = "";
  $("v-values-note").textContent = "";
  await seek(0);
}

// Observation i is the frame before step i's action; the last frame (T) follows the last step.
async function seek(index) {
  if (!shown) return;
  step = Math.max(0, Math.min(index, shown.steps.length));
  const s = shown.steps[Math.min(step, shown.steps.length - 1)];
  const after = step > 0 ? shown.steps[step - 1] : null;
  $("v-step").textContent = step;
  $("v-phase").textContent = s ? s.phase : "";
  $("v-lift").textContent = after ? `${Math.round(100 * after.lift_fraction)}%` : "0%";
  $("v-gripper").textContent = after?.gripper_closed ? "closed" : "open";
  $("v-reward").textContent = after ? after.reward.toFixed(2) : "-";
  drawTimeline();
  const mine = ++loading;
  const [wrist, overhead] = await Promise.all(["wrist", "overhead"].map((c) => frame(shown.episode.id, step, c)));
  if (mine !== loading) return; // a later step was asked for meanwhile
  $("v-wrist").src = wrist; // kept in `frames`: never revoked while the page lives
  $("v-overhead").src = overhead;
  $("v-wrist").dataset.step = step;
}

function drawTimeline() {
  const n = shown.steps.length;
  const x = (i) => PAD + (W - 2 * PAD) * (n ? i / n : 0);
  const values = shown.values;
  const all = values ? [...values.q, ...values.v, ...values.g] : [];
  const lo = Math.min(0, ...all), hi = Math.max(1, ...all);
  const y = (v) => H - PAD - (H - 2 * PAD) * (v - lo) / (hi - lo || 1);
  const line = (points, cls) => svg("polyline", { class: cls, points: points.map(([i, v]) => `${x(i)},${y(v)}`).join(" ") });
  // step i runs from observation i to i + 1: a flag on steps a..b shades x(a)..x(b + 1)
  const parts = shown.episode.flags.map((f) => {
    const mark = svg("rect", { class: "flag", x: x(f.start_step), width: x(f.end_step + 1) - x(f.start_step),
      y: PAD, height: H - 2 * PAD, "data-flag": f.name });
    mark.append(svg("title", {}, `${f.name}, steps ${f.start_step}-${f.end_step}: ${f.reason}`));
    return mark;
  });
  parts.push(line([[0, 0], ...shown.steps.map((s) => [s.index + 1, s.lift_fraction])], "lift"));
  shown.steps.forEach((s, i) => {
    const before = i ? shown.steps[i - 1].gripper_closed : false;
    if (s.gripper_closed !== before) parts.push(svg("line", { class: "toggle", x1: x(i + 1), x2: x(i + 1), y1: H - PAD, y2: H - PAD - 12 }));
    parts.push(svg("circle", { class: "reward", cx: x(i + 1), cy: y(Math.max(lo, Math.min(hi, s.reward))), r: 1.5 }));
  });
  for (const e of shown.episode.key_events) {
    const mark = svg("line", { class: "event", x1: x(e.step), x2: x(e.step), y1: PAD, y2: H - PAD, "data-kind": e.kind });
    mark.append(svg("title", {}, `${e.kind} at step ${e.step}`));
    parts.push(mark);
  }
  if (values) {
    parts.push(line(values.q.map((q, i) => [i, q]), "q"), line(values.v.map((v, i) => [i, v]), "v"),
      line(values.g.map((g, i) => [i, g]), "g"));
  }
  parts.push(svg("line", { class: "cursor", x1: x(step), x2: x(step), y1: 0, y2: H }));
  $("timeline").replaceChildren(...parts);
}

function stop() {
  if (timer) clearInterval(timer);
  timer = null;
  $("v-playing").textContent = "paused";
}

function play() {
  if (!shown) return;
  if (timer) return stop();
  if (step >= shown.steps.length) seek(0);
  $("v-playing").textContent = "playing";
  timer = setInterval(() => (step >= shown.steps.length ? stop() : seek(step + 1)), 1000 / CONTROL_HZ);
}

async function showValues() {
  const checkpoint = $("v-checkpoint").value;
  shown.values = null;
  $("v-values-note").textContent = "";
  if (checkpoint) {
    try {
      shown.values = await api(`/checkpoints/${checkpoint}/values?episode=${shown.episode.id}`);
      const bias = shown.values.q.reduce((sum, q, i) => sum + q - shown.values.g[i], 0) / shown.values.q.length;
      $("v-values-note").textContent = `Q and V at ${shown.values.q.length} steps; mean Q - G ${bias.toFixed(3)} `
        + `(G at gamma ${shown.values.gamma}).`;
    } catch (error) {
      $("v-values-note").textContent = error.message;
    }
  }
  drawTimeline();
}

$("timeline").addEventListener("click", (event) => {
  if (!shown) return;
  const box = $("timeline").getBoundingClientRect();
  const share = (event.clientX - box.left - PAD) / (box.width - 2 * PAD);
  stop();
  seek(Math.round(share * shown.steps.length));
});
document.addEventListener("keydown", (event) => {
  if ($("viewer").hidden || ["INPUT", "SELECT"].includes(event.target.tagName)) return;
  if (event.key === "ArrowRight" || event.key === "ArrowLeft") {
    event.preventDefault();
    stop();
    seek(step + (event.key === "ArrowRight" ? 1 : -1));
  } else if (event.key === " ") {
    event.preventDefault();
    play();
  }
});
$("filters").addEventListener("submit", (event) => {
  event.preventDefault();
  showList().catch((error) => { $("status").textContent = error.message; });
});
$("v-checkpoint").addEventListener("change", () => {
  $("v-branch").hidden = !$("v-checkpoint").value;
  showValues();
});

// --- branching from the step shown ---------------------------------------------------------
// Q over dx by dy (the stored dz), gripper open and closed; the stored action ringed.
function heatmap(grid) {
  const cell = 22, left = 40, top = 24, gap = 30;
  const all = [...grid.q_open.flat(), ...grid.q_closed.flat()];
  const lo = Math.min(...all), hi = Math.max(...all);
  const colour = (q) => `hsl(${220 - 220 * (q - lo) / (hi - lo || 1)}, 70%, 55%)`; // blue low, red high
  const parts = [];
  [["q_open", "gripper open", 0], ["q_closed", "gripper closed", 1]].forEach(([key, title, g], panel) => {
    const x0 = left + panel * (grid.dx.length * cell + gap);
    parts.push(svg("text", { x: x0, y: 14, "font-size": 12 }, `${title} (dz ${(100 * grid.dz).toFixed(1)} cm)`));
    grid[key].forEach((rowQ, j) => rowQ.forEach((q, i) => {
      const rect = svg("rect", { x: x0 + i * cell, y: top + (grid.dy.length - 1 - j) * cell, width: cell - 1,
        height: cell - 1, fill: colour(q), "data-q": q, "data-dx": grid.dx[i], "data-dy": grid.dy[j], "data-gripper": g });
      rect.append(svg("title", {}, `dx ${(100 * grid.dx[i]).toFixed(1)} cm, dy ${(100 * grid.dy[j]).toFixed(1)} cm: Q ${q.toFixed(3)}`));
      parts.push(rect);
    }));
    if ((grid.stored.gripper > 0.5 ? 1 : 0) === g) {
      const i = grid.dx.indexOf(grid.stored.dx), j = grid.dy.indexOf(grid.stored.dy);
      parts.push(svg("circle", { class: "stored", cx: x0 + i * cell + cell / 2, cy: top + (grid.dy.length - 1 - j) * cell + cell / 2,
        r: cell / 2 - 2, fill: "none", stroke: "#111", "stroke-width": 2 }));
    }
  });
  parts.push(svg("text", { x: left, y: top + grid.dy.length * cell + 16, "font-size": 11 },
    `dx across (-5..+5 cm), dy up; blue: Q ${lo.toFixed(3)}, red: Q ${hi.toFixed(3)}; ring: the stored action, Q ${grid.stored.q.toFixed(3)}`));
  $("v-branch-heatmap").replaceChildren(...parts);
}

const branchStep = () => Math.min(step, shown.steps.length - 1);

$("v-branch-grid").addEventListener("click", async () => {
  try {
    const grid = await api(`/checkpoints/${$("v-checkpoint").value}/q-grid?episode=${shown.episode.id}&step=${branchStep()}`);
    heatmap(grid);
    $("v-branch-note").textContent = `Q over actions at step ${grid.step}.`;
  } catch (error) {
    $("v-branch-note").textContent = error.message;
  }
});

$("v-branch-play").addEventListener("click", async () => {
  const at = branchStep();
  try {
    let job = await api("/jobs", { method: "POST", body: JSON.stringify({ kind: "analyze",
      checkpoint_id: Number($("v-checkpoint").value), episode_id: shown.episode.id, step: at,
      rollouts: Number($("v-branch-rollouts").value) }) });
    $("v-branch-note").textContent = `Playing on from step ${at} (job ${job.id})...`;
    while (!["done", "failed", "cancelled"].includes(job.status)) {
      await new Promise((resolve) => setTimeout(resolve, 1000));
      job = await api(`/jobs/${job.id}`);
      $("v-branch-note").textContent = `Playing on from step ${at} (job ${job.id}): ${Math.round(100 * job.progress)}%`;
    }
    if (job.status !== "done") throw new Error(`job ${job.id} ${job.status}: ${job.error ?? ""}`);
    const r = job.metrics[job.metrics.length - 1].summary;
    $("v-branch-note").textContent = `From step ${r.step}, the stored action then the policy, ${r.rollouts} rollouts: `
      + `mean discounted return ${r.mean_return.toFixed(3)}${r.se === null ? "" : ` ± ${r.se.toFixed(3)}`} `
      + `(${r.successes} succeeded) against the critic's Q ${r.q.toFixed(3)}.`;
  } catch (error) {
    $("v-branch-note").textContent = error.message;
  }
});

login(async (user) => {
  me = user;
  if (me.role === "labeler") throw new Error("Labelers see episodes only through the blinded labeling queue.");
  $("browser").hidden = false;
  if (me.role !== "operator") {
    const checkpoints = await api("/checkpoints");
    $("v-checkpoint").append(...checkpoints.filter((c) => c.algo !== "bc").map((c) => Object.assign(
      document.createElement("option"), { value: c.id, textContent: `${c.id}: ${c.algo} on ${c.dataset} v${c.dataset_version}, step ${c.step}` })));
    $("v-values-row").hidden = false;
  }
  const asked = new URLSearchParams(location.search);
  if (asked.get("dataset")) $("f-dataset").value = asked.get("dataset");
  const wanted = asked.get("episode");
  await showList();
  if (wanted) await openEpisode(Number(wanted));
  if (wanted && asked.get("checkpoint") && [...$("v-checkpoint").options].some((o) => o.value === asked.get("checkpoint"))) {
    $("v-checkpoint").value = asked.get("checkpoint");
    $("v-branch").hidden = false;
    await showValues();
  }
  if (wanted && asked.get("step")) await seek(Number(asked.get("step")));
});
