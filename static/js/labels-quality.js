// The researcher's view of label quality: Fleiss' kappa, agreement with the simulator's
// ground truth, per-labeler agreement, the success model's held-out accuracy and calibration,
// and every episode decided 2-1, which an admin can reopen.
import { $, api, image, login, row, svg } from "./api.js";

const share = (value) => (value === null ? "n/a" : `${(100 * value).toFixed(1)}%`);
const verdict = (success) => (success === null ? "n/a" : success ? "success" : "failure");

async function thumbnail(url) {
  const td = document.createElement("td");
  const img = document.createElement("img");
  img.alt = "final frame";
  img.src = await image(url);
  td.append(img);
  return td;
}

// An admin withdraws a disputed episode's votes (kept in the audit trail) and queues it again.
function reopenCell(episodeId, onDone) {
  const td = document.createElement("td");
  const reason = Object.assign(document.createElement("input"), { placeholder: "reason", size: 14 });
  const button = Object.assign(document.createElement("button"), { textContent: "Reopen" });
  button.onclick = async () => {
    try {
      await api(`/episodes/${episodeId}/label/reopen`, { method: "POST", body: JSON.stringify({ reason: reason.value }) });
      $("status").textContent = "";
      await onDone();
    } catch (error) {
      $("status").textContent = `Could not reopen episode ${episodeId}: ${error.message}`;
    }
  };
  td.append(reason, button);
  return td;
}

async function disagreementRow(d, admin, refresh) {
  const votes = d.votes.map((v) => `${v.labeler}: ${verdict(v.success)}`).join(", ");
  const tr = row([d.episode_id, d.protocol]);
  tr.append(await thumbnail(d.final.wrist), await thumbnail(d.final.overhead),
    ...row([votes, verdict(d.majority), verdict(d.simulator)]).children);
  if (admin) tr.append(reopenCell(d.episode_id, refresh));
  return tr;
}

// The reliability line: each bin's mean prediction against the share that succeeded.
function calibrationPlot(model) {
  const size = 240, pad = 24, scale = (v) => pad + v * (size - 2 * pad);
  const line = (bins, cls) => svg("polyline", {
    class: cls, fill: "none", stroke: "currentColor", "stroke-dasharray": cls === "majority" ? "4 3" : "none",
    points: bins.map((b) => `${scale(b.predicted)},${size - scale(b.observed)}`).join(" "),
  });
  $("calibration").replaceChildren(
    svg("rect", { x: pad, y: pad, width: size - 2 * pad, height: size - 2 * pad, fill: "none", stroke: "#bbb" }),
    svg("line", { x1: scale(0), y1: size - scale(0), x2: scale(1), y2: size - scale(1), stroke: "#bbb" }),
    line(model.calibration_vs_simulator, "simulator"), line(model.calibration_vs_majority, "majority"),
    ...model.calibration_vs_simulator.map((b) => {
      const dot = svg("circle", { cx: scale(b.predicted), cy: size - scale(b.observed), r: 3, fill: "currentColor" });
      dot.append(svg("title", {}, `${b.n} episodes: predicted ${share(b.predicted)}, succeeded ${share(b.observed)}`));
      return dot;
    }));
}

function showModel({ model, uncertainty_first: first }) {
  $("queue-order").textContent = first ? "on" : "off: VBT_LABEL_QUEUE_UNCERTAINTY_FIRST";
  if (model === null) {
    $("model-trained").textContent = "no success model yet";
    return;
  }
  $("confident").textContent = model.confident.toFixed(2);
  $("model-trained").textContent = `${model.trained_on} (${model.successes} success), model ${model.id}`;
  $("model-vs-majority").textContent = share(model.accuracy_vs_majority);
  $("model-vs-simulator").textContent = `${share(model.accuracy_vs_simulator)} of ${model.simulator_compared}`;
  $("model-majority").textContent = share(model.majority_vs_simulator);
  $("model-flags").textContent = `${model.confident_disagreements} episode(s), on the review page`;
  $("model-left-out").textContent = model.left_out === null ? "none (trained before pruning)"
    : `${model.left_out} episode(s)`;
  calibrationPlot(model);
}

$("train-model").onclick = async () => {
  try {
    const job = await api("/jobs", { method: "POST", body: JSON.stringify({ kind: "success" }) });
    $("train-status").textContent = `Job ${job.id} queued: a worker trains it (a minute or two on a CPU).`;
  } catch (error) {
    $("train-status").textContent = `Could not queue it: ${error.message}`;
  }
};

async function refresh(admin) {
  const [stats, disagreements, model] = await Promise.all(
    [api("/labels/stats"), api("/labels/disagreements"), api("/labels/success-model")]);
  showModel(model);
  $("kappa").textContent = stats.fleiss_kappa === null ? "n/a" : stats.fleiss_kappa.toFixed(3);
  $("vs-simulator").textContent = `${share(stats.majority_vs_simulator)} of ${stats.simulator_compared}`;
  $("counts").textContent = `${stats.queued} / ${stats.decided}`;
  $("splits").textContent = `${stats.unanimous} / ${stats.split}`;
  $("labeler-rows").replaceChildren(...stats.labelers.map((l) => row([
    l.labeler, l.votes, l.decided_votes, share(l.agreement_with_majority), share(l.agreement_with_simulator),
  ])));
  $("disagreement-rows").replaceChildren(...await Promise.all(
    disagreements.map((d) => disagreementRow(d, admin, () => refresh(admin)))));
}

login(async (me) => {
  const admin = me.role === "admin";
  $("reopen-head").hidden = !admin;
  $("reopen-help").hidden = admin;
  await refresh(admin);
  $("quality").hidden = false;
});
