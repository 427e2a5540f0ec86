// The researcher's view of label quality: Fleiss' kappa, agreement with the simulator's
// ground truth, per-labeler agreement, and every episode decided 2-1, which an admin can reopen.
import { $, api, image, login, row } from "./api.js";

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

async function refresh(admin) {
  const [stats, disagreements] = await Promise.all([api("/labels/stats"), api("/labels/disagreements")]);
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
