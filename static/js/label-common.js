// Shared by the labeling pages: the token login, and images fetched with the token
// (an <img src> cannot send it), shown through object URLs.
import { api, setToken, token } from "./api.js";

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

// Show #login until a token works, then call start(me) with the logged-in user; what start
// throws goes to #status (a role without access stays logged in).
export function login(start) {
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
