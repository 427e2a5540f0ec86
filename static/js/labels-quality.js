// The researcher's view of label quality: Fleiss' kappa, agreement with the simulator's
// ground truth, per-labeler agreement, and every episode decided 2-1.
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

async function disagreementRow(d) {
  const votes = d.votes.map((v) => `${v.labeler}: ${verdict(v.success)}`).join(", ");
  const tr = row([d.episode_id, d.protocol]);
  tr.append(await thumbnail(d.final.wrist), await thumbnail(d.final.overhead),
    ...row([votes, verdict(d.majority), verdict(d.simulator)]).children);
  return tr;
}

login(async () => {
  const [stats, disagreements] = await Promise.all([api("/labels/stats"), api("/labels/disagreements")]);
  $("kappa").textContent = stats.fleiss_kappa === null ? "n/a" : stats.fleiss_kappa.toFixed(3);
  $("vs-simulator").textContent = `${share(stats.majority_vs_simulator)} of ${stats.simulator_compared}`;
  $("counts").textContent = `${stats.queued} / ${stats.decided}`;
  $("splits").textContent = `${stats.unanimous} / ${stats.split}`;
  $("labeler-rows").replaceChildren(...stats.labelers.map((l) => row([
    l.labeler, l.votes, l.decided_votes, share(l.agreement_with_majority), share(l.agreement_with_simulator),
  ])));
  $("disagreement-rows").replaceChildren(...await Promise.all(disagreements.map(disagreementRow)));
  $("quality").hidden = false;
});
