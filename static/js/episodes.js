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
    ["f-operator", "operator"], ["f-dataset", "dataset"], ["f-event", "key_event"]]) {
    if ($(id).value.trim()) query.set(key, $(id).value.trim());
  }
  query.set("limit", "500");
  const { items, total } = await apiPage(`/episodes?${query}`);
  $("count").textContent = `${total} episode(s) match${items.length < total ? `; the first ${items.length} shown` : ""}.`;
  $("episode-rows").replaceChildren(...items.map((e) => {
    const tr = row([e.id, e.protocol, e.status, e.num_steps, e.success,
      e.operator, e.key_events.map((k) => `${k.kind}@${k.step}`).join(", ")]);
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
  $("v-summary").textContent = `${e.protocol} · ${e.status} · seed ${e.seed} · by ${e.operator} · simulator says `
    + `${e.success === null ? "n/a" : e.success ? "success" : "failure"}`
    + (e.operator_success === null ? "" : ` · operator said ${e.operator_success ? "success" : "failure"}`);
  const label = detail.label;
  $("v-label").textContent = !label ? "" : label.decided
    ? `Labelers: ${label.success ? "success" : "failure"} (${label.success_votes} of ${label.votes} votes for success, round ${label.round}).`
    : `Labelers: ${label.votes} of 3 votes so far; the label shows once decided.`;
  $("v-steps").textContent = detail.steps.length;
  $("v-checkpoint").value = "";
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
  const all = values ? [...values.q, ...values.v] : [];
  const lo = Math.min(0, ...all), hi = Math.max(1, ...all);
  const y = (v) => H - PAD - (H - 2 * PAD) * (v - lo) / (hi - lo || 1);
  const line = (points, cls) => svg("polyline", { class: cls, points: points.map(([i, v]) => `${x(i)},${y(v)}`).join(" ") });
  const parts = [line([[0, 0], ...shown.steps.map((s) => [s.index + 1, s.lift_fraction])], "lift")];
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
    parts.push(line(values.q.map((q, i) => [i, q]), "q"), line(values.v.map((v, i) => [i, v]), "v"));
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
      $("v-values-note").textContent = `Q and V at ${shown.values.q.length} steps.`;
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
$("v-checkpoint").addEventListener("change", showValues);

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
});
