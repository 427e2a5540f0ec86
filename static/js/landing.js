import { $, api, apiPage, login, row, setToken } from "./api.js";

async function showHome(me) {
  $("home").hidden = false;
  const config = await api("/config");
  $("cockpit-link").href = config.cockpit_url;
  if (me.role === "admin") {
    $("users").hidden = false;
    $("audit").hidden = false;
    await showUsers();
  }
  curator = me.role === "researcher" || me.role === "admin";
  $("curation").hidden = !curator;
  if (curator) {
    const { total } = await apiPage("/review?limit=1");
    $("review-waiting").hidden = false;
    $("review-waiting").textContent = `${total} flagged episode(s) wait for review.`;
  }
  if (me.role !== "labeler") await showEpisodes();
  else $("episodes").hidden = true;
}

let curator = false; // researchers and admins move episodes to the trash and back

async function showAudit() {
  const events = await api("/audit?limit=50");
  $("audit-rows").replaceChildren(...events.map((e) => row([
    e.at.slice(0, 19).replace("T", " "), e.actor ?? "command line", e.action, e.target,
    Object.entries(e.detail).map(([k, v]) => `${k}: ${v}`).join(", "),
  ])));
}

// Users and the audit trail together: every change to one is a new line in the other.
async function showUsers() {
  await showAudit();
  const users = await api("/users");
  $("user-rows").replaceChildren(...users.map((u) => {
    const tr = row([u.id, u.name, u.role, u.system ? "system account" : u.active ? "active" : "revoked", ""]);
    if (u.system) return tr; // the product's own account: never had a token
    const rotate = Object.assign(document.createElement("button"), { textContent: "New token" });
    rotate.onclick = () => tokenAction(u.name, "POST");
    tr.lastChild.append(rotate);
    if (u.active) {
      const revoke = Object.assign(document.createElement("button"), { textContent: "Revoke" });
      revoke.onclick = () => tokenAction(u.name, "DELETE");
      tr.lastChild.append(revoke);
    }
    return tr;
  }));
}

// A new token (the old one dies at once) or none at all (the user is disabled until a new one).
// The table is redrawn before the message shows, so the message means the table is current.
async function tokenAction(name, method) {
  let message;
  try {
    const body = await api(`/users/${encodeURIComponent(name)}/token`, { method });
    message = method === "POST" ? `New token for ${name} (shown once; the old one no longer works): ${body.token}`
      : `Revoked ${name}'s token: they are disabled until given a new one.`;
  } catch (error) {
    message = `Could not change ${name}'s token: ${error.message}`;
  }
  await showUsers();
  $("new-token").textContent = message;
}

async function showEpisodes() {
  const trashed = $("show-trash").checked;
  const { items: episodes, total } = await apiPage(`/episodes?trashed=${trashed}&newest_first=true`);
  $("episode-count").textContent = `${total} episode(s)${trashed ? " in the trash" : ""}, newest first`
    + (episodes.length < total ? `; the newest ${episodes.length} shown (the episode browser pages them all).` : ".");
  $("episode-rows").replaceChildren(...episodes.map((e) => {
    const tr = row([
      e.id, e.protocol, e.status, e.num_steps, e.success, e.lift_fraction?.toFixed(2), e.seed, e.operator,
      e.key_events.map((k) => `${k.kind}@${k.step}`).join(", "), trashed ? `trashed: ${e.trash_reason}` : "",
    ]);
    if (curator && e.status !== "recording") {
      const move = Object.assign(document.createElement("button"), { textContent: trashed ? "Restore" : "Trash" });
      move.onclick = () => moveEpisode(e.id, trashed);
      tr.lastChild.append(move);
    }
    return tr;
  }));
}

// To the trash (with the reason typed above the table) or back; the table redraws first.
async function moveEpisode(id, restore) {
  const reason = $("trash-reason").value.trim();
  let message;
  try {
    if (!restore && !reason) throw new Error("say why in the box above the table first");
    await api(`/episodes/${id}/${restore ? "restore" : "trash"}`,
      { method: "POST", body: restore ? undefined : JSON.stringify({ reason }) });
    message = restore ? `Episode ${id} is back.` : `Episode ${id} is in the trash.`;
  } catch (error) {
    message = `Could not move episode ${id}: ${error.message}`;
  }
  await showEpisodes();
  if ($("audit").hidden === false) await showAudit();
  $("trash-status").textContent = message;
}

$("show-trash").addEventListener("change", showEpisodes);

$("add-user").addEventListener("submit", async (event) => {
  event.preventDefault();
  try {
    const user = await api("/users", {
      method: "POST", body: JSON.stringify({ name: $("new-name").value, role: $("new-role").value }),
    });
    $("new-name").value = "";
    await showUsers();
    $("new-token").textContent = `Token for ${user.name} (shown once): ${user.token}`;
  } catch (error) {
    $("new-token").textContent = `Could not add: ${error.message}`;
  }
});

$("logout").addEventListener("click", () => { setToken(null); location.reload(); });

login(showHome);
