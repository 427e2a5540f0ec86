// The review queue: flagged episodes worst first. The first open flag's stretch plays (two
// steps either side, looping); K keeps the episode (its flags dismissed), T trashes it; both
// are in the audit trail, and the next episode comes up. Where a flag doubts the labelers'
// majority, an admin's O reopens its labels (votes withdrawn, audited, queued again).
import { $, api, apiPage, image, login } from "./api.js";

const DOUBTS_MAJORITY = ["label_vs_sim", "model_vs_label"];
let current = null, timer = null, frames = [], admin = false;

const stretchOf = (episode) => {
  const flag = episode.flags.find((f) => !f.dismissed);
  return [Math.max(0, flag.start_step - 2), Math.min(episode.num_steps, flag.end_step + 3)];
};

async function next() {
  clearInterval(timer);
  const { items, total } = await apiPage("/review?limit=1");
  $("r-count").textContent = `${total} flagged episode(s) wait for review.`;
  current = items[0] ?? null;
  $("r-item").hidden = !current;
  if (!current) return;
  const e = current;
  $("r-id").textContent = e.id;
  $("r-summary").textContent = `${e.protocol} · ${e.num_steps} steps · by ${e.operator} · simulator says `
    + (e.success === null ? "n/a" : e.success ? "success" : "failure");
  $("r-flags").replaceChildren(...e.flags.filter((f) => !f.dismissed).map((f) => Object.assign(document.createElement("li"), {
    textContent: `${f.name}, steps ${f.start_step}-${f.end_step}: ${f.reason}`,
  })));
  $("r-browse").href = `/episodes.html#${e.id}`;
  $("r-reopen").hidden = !(admin && e.flags.some((f) => !f.dismissed && DOUBTS_MAJORITY.includes(f.name)));
  const [first, last] = stretchOf(e);
  $("r-stretch").textContent = `${first}-${last}`;
  frames = await Promise.all(Array.from({ length: last - first + 1 }, (_, i) => Promise.all(["wrist", "overhead"].map(
    (camera) => image(`/api/episodes/${e.id}/frames/${first + i}/${camera}`)))));
  let i = 0;
  const show = () => {
    [$("r-wrist").src, $("r-overhead").src] = frames[i];
    $("r-step").textContent = first + i;
    $("r-wrist").dataset.step = first + i;
    i = (i + 1) % frames.length;
  };
  show();
  timer = setInterval(show, 100);
}

async function decide(key) {
  if (!current) return;
  const id = current.id;
  const names = current.flags.filter((f) => !f.dismissed).map((f) => f.name).join(", ");
  if (key === "o") {
    if ($("r-reopen").hidden) return;
    await api(`/episodes/${id}/label/reopen`, { method: "POST", body: JSON.stringify({ reason: `review: ${names}` }) });
    $("r-done").textContent = `Reopened episode ${id}'s labels (${names}): it waits for three new votes.`;
  } else if (key === "k") {
    await api(`/episodes/${id}/flags/dismiss`, { method: "POST", body: JSON.stringify({ note: "kept in review" }) });
    $("r-done").textContent = `Kept episode ${id} (${names} dismissed).`;
  } else {
    await api(`/episodes/${id}/trash`, { method: "POST", body: JSON.stringify({ reason: `review: ${names}` }) });
    $("r-done").textContent = `Trashed episode ${id} (${names}).`;
  }
  await next();
}

document.addEventListener("keydown", (event) => {
  const key = event.key.toLowerCase();
  if (!["k", "t", "o"].includes(key) || event.target.tagName === "INPUT") return;
  event.preventDefault();
  decide(key).catch((error) => { $("status").textContent = error.message; });
});

$("r-reopen-button").onclick = () => decide("o").catch((error) => { $("status").textContent = error.message; });

login(async (me) => {
  if (me.role !== "researcher" && me.role !== "admin") throw new Error("The review queue is for researchers and admins.");
  admin = me.role === "admin";
  $("review").hidden = false;
  await next();
});
