// The labeler's queue: one episode's final frames at a time; Y / N vote, S skips, L shows the
// last few frames, R brings skipped episodes back, C changes one's last vote (until decided). Nothing here says how an episode was made
// or what anyone else voted: the API does not send it.
import { $, api, image, login, setImage } from "./api.js";

let current = null; // {key, final, recent}: the key is all the API says of an episode
let skipped = [];
const MAX_SKIPS = 50; // app/db/label_queue.py: the queue lets no one look past more of their order
let busy = false;
let lastVote = null; // {key, success}: C turns it around while the episode is undecided

function showTally(tally, remaining) {
  $("tally-votes").textContent = tally.votes;
  $("tally-success").textContent = tally.success;
  $("tally-failure").textContent = tally.failure;
  $("remaining").textContent = remaining;
}

async function load() {
  $("queue").dataset.ready = "false";
  const query = skipped.map((key) => `skip=${encodeURIComponent(key)}`).join("&");
  const next = await api(`/labels/next${query ? `?${query}` : ""}`);
  showTally(next.tally, next.remaining);
  current = next.item;
  $("item").hidden = !current;
  $("empty").hidden = Boolean(current);
  $("skipped-note").hidden = skipped.length === 0;
  $("skipped-count").textContent = skipped.length;
  $("recent").hidden = true;
  $("recent").replaceChildren();
  if (current) {
    const [wrist, overhead] = await Promise.all([image(current.final.wrist), image(current.final.overhead)]);
    setImage($("final-wrist"), wrist);
    setImage($("final-overhead"), overhead);
  }
  $("queue").dataset.ready = "true";
}

async function act(action) {
  if (busy) return;
  busy = true;
  $("status").textContent = "";
  try {
    await action();
    await load();
  } catch (error) {
    $("status").textContent = error.message;
  } finally {
    busy = false;
  }
}

function showLastVote() {
  $("last-vote").hidden = !lastVote;
  if (lastVote) $("last-verdict").textContent = lastVote.success ? "success" : "failure";
}

const vote = (success) => act(async () => {
  if (!current) return;
  try {
    await api(`/labels/${current.key}/vote`, { method: "POST", body: JSON.stringify({ success }) });
    lastVote = { key: current.key, success };
  } catch (error) {
    if (error.status !== 404) throw error; // 404: no longer open (decided by others meanwhile); move on
    lastVote = null;
  }
  showLastVote();
});

const changeVote = () => act(async () => {
  if (!lastVote) return;
  const success = !lastVote.success;
  try {
    await api(`/labels/${lastVote.key}/vote`, { method: "PUT", body: JSON.stringify({ success }) });
    lastVote = { ...lastVote, success };
  } catch (error) {
    if (error.status !== 404) throw error;
    lastVote = null;
    throw new Error("That episode has been decided meanwhile: its votes are final.");
  } finally {
    showLastVote();
  }
});

const skip = () => act(async () => {
  if (!current) return;
  if (skipped.length >= MAX_SKIPS) {
    throw new Error(`You have skipped ${MAX_SKIPS}, the most one sitting may: vote on this one, or R brings the skipped back.`);
  }
  skipped.push(current.key);
});
const review = () => act(async () => { skipped = []; });

async function showRecent() {
  if (!current || !$("recent").hidden) return;
  const item = current;
  const figures = await Promise.all(item.recent.map(async (frames, i) => {
    const figure = document.createElement("figure");
    for (const camera of ["wrist", "overhead"]) {
      const img = document.createElement("img");
      img.alt = `${camera}, ${i + 1} before the final frame`;
      img.src = await image(frames[camera]);
      figure.append(img);
    }
    const caption = document.createElement("figcaption");
    caption.textContent = `final − ${i + 1}`;
    figure.append(caption);
    return figure;
  }));
  if (item !== current) return;
  $("recent").replaceChildren(...figures);
  $("recent").hidden = false;
}

const KEYS = { y: () => vote(true), n: () => vote(false), s: skip, l: showRecent, r: () => skipped.length && review(),
  c: changeVote };

document.addEventListener("keydown", (event) => {
  if ($("queue").hidden || event.target.tagName === "INPUT" || event.ctrlKey || event.metaKey || event.altKey) return;
  const handler = KEYS[event.key.toLowerCase()];
  if (handler) {
    event.preventDefault();
    handler();
  }
});
$("vote-yes").addEventListener("click", () => vote(true));
$("vote-no").addEventListener("click", () => vote(false));
$("skip").addEventListener("click", skip);
$("show-recent").addEventListener("click", showRecent);
$("review").addEventListener("click", review);
$("change-vote").addEventListener("click", changeVote);

login(async () => {
  $("queue").hidden = false;
  await load();
});
