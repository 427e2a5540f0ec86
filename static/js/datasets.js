// The datasets table (research and datasets pages): every version with how it was drawn, and Export buttons that
// download it as LeRobot v3.0 (a zip of its folder) or robomimic HDF5. A download cannot send
// the token from a plain link, so it is fetched with the token and handed to the browser whole.
import { $, api, row, token } from "./api.js";

const FORMATS = { lerobot: "LeRobot v3.0", robomimic: "robomimic" };

async function download(dataset, format, split, status) {
  status.textContent = "exporting…";
  const query = new URLSearchParams({ format, split, version: dataset.version });
  const response = await fetch(`/api/datasets/${encodeURIComponent(dataset.name)}/export?${query}`,
    { headers: { Authorization: `Bearer ${token()}` } });
  if (!response.ok) {
    status.textContent = `failed: ${(await response.json()).detail}`;
    return;
  }
  const name = /filename="([^"]+)"/.exec(response.headers.get("content-disposition") || "")?.[1] || "export";
  const link = Object.assign(document.createElement("a"), { href: URL.createObjectURL(await response.blob()), download: name });
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(link.href), 60_000);
  status.textContent = `downloaded ${name}`;
}

function exportCell(dataset) {
  const td = document.createElement("td");
  const split = document.createElement("select");
  split.className = "export-split";
  split.append(...["all", "train", "heldout"].map((s) => new Option(s, s)));
  const status = Object.assign(document.createElement("span"), { className: "export-status" });
  td.append(split);
  for (const [format, label] of Object.entries(FORMATS)) {
    const button = Object.assign(document.createElement("button"), { textContent: label });
    button.dataset.format = format;
    button.onclick = async () => {
      button.disabled = true;
      try {
        await download(dataset, format, split.value, status);
      } catch (error) {
        status.textContent = `failed: ${error.message}`;
      } finally {
        button.disabled = false;
      }
    };
    td.append(" ", button);
  }
  td.append(" ", status);
  return td;
}

// The datasets table (with Export buttons and a link to each one's episodes); returns the list.
export async function showDatasets() {
  const datasets = await api("/datasets");
  $("dataset-rows").replaceChildren(...datasets.map((d) => {
    const mix = Object.entries(d.mix).map(([p, s]) => `${p}=${s}`).join(", ");
    const share = d.success_share === null ? "" : `, ${Math.round(100 * d.success_share)}% success`;
    const tr = row([d.name, d.version, mix, `${d.train_steps} / ${d.train_episodes}`,
      `${d.heldout_steps} / ${d.heldout_episodes}`, `${d.label_source}${share}`]);
    tr.dataset.dataset = `${d.name} v${d.version}`;
    tr.append(exportCell(d));
    const episodes = Object.assign(document.createElement("a"), {
      href: `/episodes.html?dataset=${encodeURIComponent(d.name)}`, textContent: "episodes" });
    tr.lastChild.append(" ", episodes);
    return tr;
  }));
  return datasets;
}
