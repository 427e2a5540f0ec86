// The REST API with the token kept in this browser's localStorage, and what every page
// does with it: the token login, and images fetched with the token (an <img src> cannot send it).
const KEY = "vbt-token";

export const token = () => localStorage.getItem(KEY);
export const setToken = (value) => (value ? localStorage.setItem(KEY, value) : localStorage.removeItem(KEY));

async function request(path, options) {
  const headers = { "Content-Type": "application/json", ...(options.headers || {}) };
  if (token()) headers.Authorization = `Bearer ${token()}`;
  const response = await fetch(`/api${path}`, { ...options, headers });
  const body = response.status === 204 ? null : await response.json();
  if (!response.ok) throw Object.assign(new Error(describe(body?.detail) ?? response.statusText), { status: response.status });
  return { body, response };
}

export async function api(path, options = {}) {
  return (await request(path, options)).body;
}

// A page of a list endpoint and how many items match in all (its X-Total-Count header).
export async function apiPage(path) {
  const { body, response } = await request(path, {});
  return { items: body, total: Number(response.headers.get("X-Total-Count") ?? body.length) };
}

// FastAPI's validation errors are a list of {loc, msg}: name each field.
const describe = (detail) => (Array.isArray(detail)
  ? detail.map((e) => `${(e.loc || []).slice(1).join(".") || "request"}: ${e.msg}`).join("; ") : detail);

export function row(cells) {
  const tr = document.createElement("tr");
  for (const cell of cells) {
    const td = document.createElement("td");
    td.textContent = cell ?? "";
    tr.append(td);
  }
  return tr;
}

export const $ = (id) => document.getElementById(id);

export async function image(url) {
  const response = await fetch(url, { headers: { Authorization: `Bearer ${token()}` } });
  if (!response.ok) throw new Error(`${url}: ${response.status}`);
  return URL.createObjectURL(await response.blob());
}

export function setImage(img, objectUrl) {
  if (img.src.startsWith("blob:")) URL.revokeObjectURL(img.src);
  img.src = objectUrl;
}

// Fill #login with the token form and show it until a token works, then call start(me) with
// the logged-in user; what start throws goes to #status (a role without access stays logged in).
const LOGIN_FORM = `
  <h2>Log in</h2>
  <form id="login-form">
    <input id="token" type="password" placeholder="token" autocomplete="off" size="40">
    <button type="submit">Log in</button>
  </form>
  <p id="login-error" class="error"></p>`;

export function login(start) {
  $("login").insertAdjacentHTML("afterbegin", LOGIN_FORM);
  const begin = async () => {
    const me = await api("/users/me");
    $("whoami").textContent = `${me.name} (${me.role})`;
    $("login").hidden = true;
    start(me).catch((error) => { $("status").textContent = error.message; });
  };
  $("login-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    setToken($("token").value.trim());
    try {
      await begin();
      $("login-error").textContent = "";
    } catch (error) {
      setToken(null);
      $("login-error").textContent = `Login failed: ${error.message}`;
    }
  });
  if (token()) begin().catch(() => setToken(null));
}

// An SVG element with attributes (and text): the pages draw their small charts by hand.
export function svg(tag, attrs, text) {
  const element = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) element.setAttribute(k, v);
  if (text !== undefined) element.textContent = text;
  return element;
}
