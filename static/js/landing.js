import { $, api, login, row, setToken } from "./api.js";

async function showHome(me) {
  $("home").hidden = false;
  const config = await api("/config");
  $("cockpit-link").href = config.cockpit_url;
  if (me.role === "admin") {
    $("users").hidden = false;
    await showUsers();
  }
  if (me.role !== "labeler") await showEpisodes();
  else $("episodes").hidden = true;
}

async function showUsers() {
  const users = await api("/users");
  $("user-rows").replaceChildren(...users.map((u) => row([u.id, u.name, u.role])));
}

async function showEpisodes() {
  const episodes = await api("/episodes");
  $("episode-rows").replaceChildren(...episodes.map((e) => row([
    e.id, e.protocol, e.status, e.num_steps, e.success, e.lift_fraction?.toFixed(2), e.seed, e.operator,
    e.key_events.map((k) => `${k.kind}@${k.step}`).join(", "),
  ])));
}

$("add-user").addEventListener("submit", async (event) => {
  event.preventDefault();
  try {
    const user = await api("/users", {
      method: "POST", body: JSON.stringify({ name: $("new-name").value, role: $("new-role").value }),
    });
    $("new-token").textContent = `Token for ${user.name} (shown once): ${user.token}`;
    $("new-name").value = "";
    await showUsers();
  } catch (error) {
    $("new-token").textContent = `Could not add: ${error.message}`;
  }
});

$("logout").addEventListener("click", () => { setToken(null); location.reload(); });

login(showHome);
