// The datasets page: every dataset (Export, its episodes), and a form that builds one, with a
// live preview of what it would hold and what the store still lacks, before anything is made.
import { $, api, login, row, svg } from "./api.js";
import { showDatasets } from "./datasets.js";

const PROTOCOLS = ["vbt", "success", "coverage", "play"];
let pending = null; // the debounce timer of the preview
let asked = 0; // previews in flight: only the last one asked is shown

function request() {
  const mix = {};
  for (const p of PROTOCOLS) {
    const share = Number($(`share-${p}`).value);
    if (share > 0) mix[p] = share;
  }
  return { mix, steps: Number($("build-steps").value), holdout: Number($("build-holdout").value),
    seed: Number($("build-seed").value), label_source: $("build-labels").value };
}

async function preview() {
  const mine = ++asked;
  let result;
  try {
    result = await api("/datasets/preview", { method: "POST", body: JSON.stringify(request()) });
  } catch (error) {
    if (mine !== asked) return;
    $("preview-rows").replaceChildren();
    $("preview-draw").textContent = `Not a valid request: ${error.message}`;
    $("build-create").disabled = true;
    return;
  }
  if (mine !== asked) return;
  $("preview-rows").replaceChildren(...result.protocols.map((p) => {
    const tr = row([p.protocol, p.share, p.complete_episodes, p.labelled_episodes, p.usable_episodes,
      p.usable_steps, p.needed_steps, p.missing_steps]);
    if (p.missing_steps) tr.lastChild.className = "missing";
    return tr;
  }));
  const d = result.draw;
  $("preview-draw").textContent = d
    ? `It would hold ${d.train_episodes} train episodes (${d.train_steps} steps) and ${d.heldout_episodes} held out `
      + `(${d.heldout_steps} steps): ${Object.entries(d.steps_by_protocol).map(([p, n]) => `${p} ${n}`).join(", ")}.`
    : `It cannot be drawn yet: ${result.problem}.`;
  $("build-create").disabled = !d;
}

function schedule() {
  clearTimeout(pending);
  pending = setTimeout(preview, 250);
}

$("build").addEventListener("input", schedule);
$("build").addEventListener("submit", async (event) => {
  event.preventDefault();
  try {
    const made = await api("/datasets", { method: "POST", body: JSON.stringify({ ...request(), name: $("build-name").value.trim() }) });
    $("build-status").textContent = `Created ${made.name} v${made.version}: ${made.train_episodes} train and `
      + `${made.heldout_episodes} held-out episodes.`;
    await showDatasets();
  } catch (error) {
    $("build-status").textContent = `Could not create: ${error.message}`;
  }
});

async function showCoverage() {
  const c = await api("/research/coverage");
  const points = [...c.shirt_outline.map(([x, y]) => ({ x, y, cls: "shirt", r: 1.5 })),
    ...Object.entries(c.grasps).flatMap(([kind, list]) => list.map((p) => ({ ...p, cls: kind, r: 3 })))];
  const xs = points.map((p) => p.x), ys = points.map((p) => p.y);
  const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const scale = Math.min(400 / (x1 - x0 || 1), 280 / (y1 - y0 || 1));
  $("grasp-plot").replaceChildren(...points.map((p) => svg("circle", {
    class: p.cls, r: p.r, cx: 10 + (p.x - x0) * scale, cy: 290 - (p.y - y0) * scale })));
  const pct = (r) => `${Math.round(100 * r.success_rate)}% of ${r.episodes}`;
  $("fold-rows").replaceChildren(...c.folds.map((r) => row([r.kind, r.episodes, pct(r)])));
  $("distractor-rows").replaceChildren(...c.distractors.map((r) => row([r.kind, r.episodes, pct(r)])));
  $("coverage-summary").textContent = `${c.episodes} complete episodes; ${c.grasps.missed_grasp.length} missed and `
    + `${c.grasps.successful_grasp.length} successful grasps.`;
  $("thinnest").textContent = `Seen least (${c.thinnest[0]?.episodes ?? 0} episodes each): `
    + c.thinnest.map((t) => `${t.fold} fold with ${t.distractors} distractor(s)`).join("; ") + ".";
}

login(async () => {
  $("datasets").hidden = false;
  await showDatasets();
  await preview();
  await showCoverage();
});
